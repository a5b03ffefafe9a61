"""`model calibrate`: a model config from measured kinematics, for any source (issue 11, part 4)."""

import dataclasses
import shutil

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from bedarmor.cli import main
from bedarmor.continuum.calibrate import bedload_diffusivity_constant, calibrate, write_calibrated
from bedarmor.continuum.profiles import diffusivity_profile
from bedarmor.continuum.settings import load_config
from bedarmor.errors import InputError
from bedarmor.measure import kinematics as kin
from bedarmor.measure.kinematics import read_kinematics
from bedarmor.measure.particles import SPECIES
from bedarmor.measure.top import driving_layer_base
from bedarmor.report.kinematics import write_kinematics

Z_S, Z_C, BETA, GAMMA, U_TOP = 0.02, 0.012, 600.0, 150.0, 0.05  # m, m, 1/m, 1/m, m/s
U_Z, D = 2e-4, 2e-8  # large-grain rise [m/s] and vertical diffusivity [m^2/s]


def u_x(z):
    return U_TOP * np.exp(np.where(z >= Z_C, BETA * (z - Z_S), BETA * (Z_C - Z_S) + GAMMA * (z - Z_C)))


def synthetic_bed(n_tracks=400, n_frames=200, dt=0.02, seed=0):
    """Tracks of a sheared bed with known kinematics: u_x(z) two exponentials, large grains rising
    at U_Z with diffusivity D, small grains diffusing in place."""
    rng = np.random.default_rng(seed)
    z0 = rng.uniform(0.001, Z_S - 0.001, n_tracks)
    large = np.arange(n_tracks) % 2 == 0
    t = np.arange(n_frames) * dt
    steps = rng.normal(0, np.sqrt(2 * D * dt), (n_tracks, n_frames))
    steps[:, 0] = 0
    z = z0[:, None] + np.cumsum(steps, axis=1) + np.where(large, U_Z, 0.0)[:, None] * t
    x = u_x(z0)[:, None] * t
    return pd.DataFrame(
        {
            "frame": np.tile(np.arange(n_frames), n_tracks),
            "t": np.tile(t, n_tracks),
            "x": x.ravel(),
            "z": z.ravel(),
            "d": np.repeat(np.where(large, 3e-3, 1.5e-3), n_frames),
            "species": pd.Categorical(np.repeat(np.where(large, "large", "small"), n_frames), dtype=SPECIES),
            "particle": np.repeat(np.arange(n_tracks), n_frames),
        }
    )


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    out = tmp_path_factory.mktemp("kinematics")
    result = kin.analyze(synthetic_bed(), Z_S, dz=1e-3, depth_step=2e-3, max_lag=40)
    write_kinematics(result, out)
    return out, result


def test_calibration_recovers_the_known_kinematics(measured):
    _, result = measured
    config = calibrate(result, diffusivity="msd")
    model, scales = config.model, config.scales
    assert scales.H == Z_S
    assert model.beta_hat == pytest.approx(BETA * Z_S, rel=0.05)
    assert model.z_c_hat == pytest.approx(Z_C / Z_S, abs=0.05)
    T = scales.T
    assert model.S_r * Z_S / T == pytest.approx(result.q.value, rel=1e-12)  # S_r = T q / H
    assert abs(result.q.value - U_Z) < 3 * result.q.stderr  # q is the known rise, within its Newey-West error
    # D_r from the MSD: the model's D_rn averaged over the bed-load zone is the measured D (dimensionless)
    z_hat = np.linspace(model.z_c_hat, 1, 2001)
    mean_D_rn = diffusivity_profile(z_hat, model.beta_hat, model.D_r, model.z_c_hat).mean()
    assert mean_D_rn * Z_S**2 / T == pytest.approx(D, rel=0.15)
    # the creep zone's diffusivity is a depth profile of the MSD bins below z_c; every bin diffuses alike
    creep = np.asarray(model.D_creep.value) * Z_S**2 / T
    assert len(creep) >= 3 and np.all(np.abs(creep / D - 1) < 0.35)
    assert max(model.D_creep.z_hat) < model.z_c_hat
    assert "depth-weighted log-mean" in config.notes["creep"] and "tracks" in config.notes["creep"]


def test_the_folder_gives_the_same_calibration_as_the_object(measured, tmp_path):
    folder, result = measured
    from_folder = calibrate(read_kinematics(folder))
    from_object = calibrate(result)
    assert from_folder.model == from_object.model and from_folder.scales == from_object.scales
    path = write_calibrated(from_object, tmp_path / "m.toml")
    again = load_config(path)
    assert again.model.beta_hat == from_object.model.beta_hat
    np.testing.assert_allclose(again.model.D_creep.value, from_object.model.D_creep.value, rtol=1e-12)


def test_ratio_calibration_uses_the_papers_318(measured):
    config = calibrate(measured[1])
    m = config.model
    assert m.S_r * m.beta_hat / m.D_r == pytest.approx(318.0)
    assert "318" in config.notes["diffusivity"]


def test_a_fit_that_found_no_two_zones_gives_no_model(measured):
    _, result = measured
    failed = dataclasses.replace(result.fit, gamma=2 * result.fit.beta, accepted=False, why="gamma >= beta")
    with pytest.raises(InputError, match="two zones"):
        calibrate(dataclasses.replace(result, fit=failed))


def test_bedload_diffusivity_constant_inverts_the_zone_average():
    D_r = bedload_diffusivity_constant(0.01, 13.0, 0.58)
    z_hat = np.linspace(0.58, 1, 100001)
    assert diffusivity_profile(z_hat, 13.0, D_r, 0.58).mean() == pytest.approx(0.01, rel=1e-4)


def test_calibrate_without_a_fit_is_one_sentence(measured, tmp_path, capsys):
    folder, _ = measured
    shutil.copytree(folder, tmp_path / "k")
    (tmp_path / "k" / "velocity_fit.json").write_text("null")
    assert main(["model", "calibrate", str(tmp_path / "k"), "-o", str(tmp_path / "m.toml")]) == 2
    assert "no velocity fit" in capsys.readouterr().err
    assert (
        main(["model", "calibrate", str(tmp_path), "-o", str(tmp_path / "m.toml")]) == 2
    )  # not a folder of it


def test_tiny_dem_end_to_end_kinematics_calibrate_run_fit(tiny_dem, tmp_path):
    """DEM frames as the run writes them (driving layer flagged) -> analyze concentration/kinematics ->
    model calibrate -> model run: every step below the one top, the driving layer's base."""
    config, out, frames = tiny_dem
    frames.to_parquet(tmp_path / "grains.parquet")
    top = driving_layer_base(frames)
    assert (
        main(
            [
                "analyze",
                "kinematics",
                str(tmp_path / "grains.parquet"),
                "-o",
                str(tmp_path / "kin"),
                "--max-lag",
                "10",
            ]
        )
        == 0
    )
    assert read_kinematics(tmp_path / "kin").z_s == pytest.approx(top, rel=1e-12)
    assert (
        main(
            [
                "analyze",
                "concentration",
                str(tmp_path / "grains.parquet"),
                "-o",
                str(tmp_path / "phi.nc"),
                "--slice-y",
                str(config.width_y / 2),
                "--dz",
                "7.5e-4",
            ]
        )
        == 0
    )
    assert xr.load_dataset(tmp_path / "phi.nc").attrs["z_s"] == pytest.approx(top, rel=1e-12)
    assert read_kinematics(tmp_path / "kin").fit.accepted  # the tiny run's 0.6 s find the two zones
    assert (
        main(
            [
                "model",
                "calibrate",
                str(tmp_path / "kin"),
                "--field",
                str(tmp_path / "phi.nc"),
                "-o",
                str(tmp_path / "model.toml"),
            ]
        )
        == 0
    )
    assert (tmp_path / "model.phi0.csv").exists()
    assert main(["model", "run", str(tmp_path / "model.toml"), "-o", str(tmp_path / "model.nc")]) == 0
    predicted = xr.load_dataset(tmp_path / "model.nc")
    assert predicted["t"].attrs["units"] == "s" and float(predicted["t"][-1]) == pytest.approx(
        config.shear_time, rel=0.05
    )
    assert np.isfinite(predicted["phi_l"]).all()
    # the model conserves the large grains it starts from
    phi = predicted["phi_l"].values
    assert phi[-1].mean() == pytest.approx(phi[0].mean(), abs=1e-6)


def test_the_peclet_number_uses_the_large_grains_diameter_it_is_given(measured):
    _, paper = measured
    doubled = kin.analyze(synthetic_bed(), Z_S, dz=1e-3, depth_step=2e-3, max_lag=40, d_large=6e-3)
    assert np.isfinite(paper.bedload.Pe)
    assert doubled.bedload.Pe == pytest.approx(2 * paper.bedload.Pe, rel=1e-12)  # Pe = u_z d_l / D_z
    assert doubled.bedload.ratio == pytest.approx(paper.bedload.ratio, rel=1e-12)  # Pe (H/d_l) beta_hat


def test_a_pooled_calibration_takes_the_others_kinematics_and_only_the_top_and_start_of_its_own():
    """Leave one out (issue 31 part 2): pooled from itself alone a calibration is itself; from two
    others its beta, z_c, q and <u_x> are their means in SI, whatever their tops, and its phi0, top
    and span stay its own."""
    import dataclasses

    from bedarmor.continuum.calibrate import dimensional_kinematics, pooled_calibration
    from bedarmor.continuum.settings import config_from_dict

    def source(H, beta, z_c, q, u):
        L = 1.0
        return config_from_dict(
            {
                "model": {
                    "beta_hat": beta * H,
                    "S_r": L * q / (H * u),
                    "D_r": 0.1,
                    "z_c_hat": z_c / H,
                    "phi0": 0.3,
                },
                "solver": {"t_end": 60.0 * u / L},
                "scales": {"H": H, "L": L, "u_mean": u},
            }
        )

    own = dataclasses.replace(source(0.030, 1400.0, 0.024, 3e-5, 2.5e-3))
    alone = pooled_calibration([own], own)
    assert alone.model.beta_hat == pytest.approx(own.model.beta_hat)
    assert alone.model.S_r == pytest.approx(own.model.S_r) and alone.scales == own.scales
    others = [source(0.029, 1200.0, 0.022, 2e-5, 2e-3), source(0.031, 1600.0, 0.026, 4e-5, 3e-3)]
    pooled = dimensional_kinematics(pooled_calibration(others, own))
    assert pooled["beta"] == pytest.approx(1400.0) and pooled["z_c"] == pytest.approx(0.024)
    assert pooled["q"] == pytest.approx(3e-5) and pooled["u_mean"] == pytest.approx(2.5e-3)
    made = pooled_calibration(others, own)
    assert made.scales.H == own.scales.H and made.model.phi0 == own.model.phi0
    assert made.solver.t_end * made.scales.T == pytest.approx(60.0)
    with pytest.raises(InputError, match="at least one other source"):
        pooled_calibration([], own)
