"""DEM on LAMMPS (tiny preset): physics checks, resume after a kill, the standalone deck, settings."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from bedarmor.cli import main
from bedarmor.dem import deck
from bedarmor.dem.run import read_dumps, read_frames, run_dem
from bedarmor.dem.settings import dem_config
from bedarmor.errors import InputError
from bedarmor.measure import kinematics as kin
from bedarmor.measure.concentration import concentration_field
from bedarmor.measure.particles import particle_table


@pytest.fixture
def tiny(tiny_dem):
    return tiny_dem


def test_no_atom_is_lost_and_the_bed_packs_physically(tiny):
    config, out, frames = tiny
    thermo = pd.read_csv(out / "thermo.csv")
    n_top = int(frames["driven"].sum() / frames["frame"].nunique())
    assert (thermo["atoms"] == config.n_grains + n_top).all()
    assert n_top > 0 and thermo["step"].is_monotonic_increasing and thermo["step"].is_unique
    settled = json.loads((out / "settle.json").read_text())
    assert 0.55 <= settled["packing"] <= 0.65
    particle_table(frames)  # a valid ParticleTable


def test_driven_layer_moves_at_u_top_without_spin(tiny):
    config, _, frames = tiny
    top = frames[frames["driven"]]
    np.testing.assert_allclose(top["vx"], config.u_top, rtol=1e-9)


def test_streamwise_velocity_decays_with_depth(tiny):
    config, _, frames = tiny
    bed = frames[~frames["driven"] & (frames["frame"] >= frames["frame"].max() // 2)]
    z_s = concentration_field(frames[frames["frame"] == 0], config.d_small / 2, volumetric=True).attrs["z_s"]
    profile = kin.velocity_profiles(bed, config.d_small, (0.0, z_s))
    fit = kin.fit_velocity_profile(
        profile.index.to_numpy(), profile["u_x"].to_numpy(), z_s, profile["u_x_se"].to_numpy()
    )
    assert fit.beta > 0 and fit.beta_hat > 3
    upper, lower = profile["u_x"].iloc[-3], profile["u_x"].iloc[1]
    assert upper > 10 * lower


def test_large_grains_rise(tiny):
    _, _, frames = tiny
    com = kin.center_of_mass(frames[~frames["driven"]])
    # a rise beyond the realisation's noise: the fitted rate is positive by more than 2 standard
    # errors, and the record ends above where it started (0.17 mm in 0.6 s on the lean style, over
    # 0.2 mm in pair granular's realisation: one realisation of 600 grains scatters)
    rise = kin.segregation_velocity(com)
    assert rise.value > 2 * rise.stderr
    assert com["separation"].iloc[-1] > com["separation"].iloc[0]


# No test asserts near-surface enrichment on the tiny bed: in 0.6 s of 600 grains it is not beyond
# one realisation's noise (five laser sheets scatter by 0.15 in phi_l's top bin; the lean style's
# realisation ends 0.19 above the bulk, pair granular's ended over 0.2). The reproduction judges it
# at the small and column scales (claim 3a and the armor claims).


def dem_run_command(out, config_file=None):
    """`bedarmor dem run` of the tiny preset into out, in a process of its own (to be killed)."""
    config = [str(config_file)] if config_file else []
    return [
        sys.executable,
        "-m",
        "bedarmor.cli",
        "dem",
        "run",
        *config,
        "--preset",
        "tiny",
        "--out",
        str(out),
        "--quiet",
    ]


def test_resume_after_kill_loses_and_duplicates_no_frame(tmp_path):
    config_file = tmp_path / "run.toml"
    config_file.write_text("[dem]\nshear_time = 0.6\nrestart_interval = 0.06\noutput_interval = 0.02\n")
    out = tmp_path / "run"
    process = subprocess.Popen(
        dem_run_command(out, config_file), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 300  # generous: a loaded machine settles slowly
    while time.time() < deadline:  # wait until a restart beyond t = 0 exists, then kill mid-run
        state = out / "state.json"
        if state.exists() and json.loads(state.read_text())["step"] >= 12000:
            break
        time.sleep(0.2)
    time.sleep(0.5)
    process.send_signal(signal.SIGKILL)
    process.wait()
    killed_frames = len(list((out / "particles").glob("frame-*.parquet")))
    assert 0 < killed_frames < 31
    with open(out / "thermo.csv", "a") as torn:  # a row torn by the kill, mid-write
        torn.write("9999")
    resumed_from = json.loads((out / "state.json").read_text())["step"]
    assert (
        main(["dem", "run", str(config_file), "--preset", "tiny", "--out", str(out), "--resume", "--quiet"])
        == 0
    )
    resumes = json.loads((out / "provenance.json").read_text())["resumes"]
    assert [r["step"] for r in resumes] == [resumed_from]  # where the run resumed, in its provenance
    assert not list(out.glob(".*.partial"))
    assert (
        main(["dem", "run", str(config_file), "--preset", "tiny", "--out", str(out), "--resume", "--quiet"])
        == 0
    )
    frames = read_frames(out)
    assert sorted(frames["frame"].unique()) == list(range(31))
    assert frames.groupby("frame").size().nunique() == 1  # every frame whole
    thermo = pd.read_csv(out / "thermo.csv")
    assert thermo["step"].is_unique and thermo["step"].is_monotonic_increasing
    assert list(thermo["step"]) == list(range(0, 60001, 1000))


def test_ctrl_c_ends_a_run_in_one_sentence_and_leaves_it_resumable(tmp_path):
    out = tmp_path / "run"
    config = tmp_path / "long.toml"
    config.write_text("[dem]\nshear_time = 6.0\n")  # 10x the tiny preset's: still shearing when Ctrl-C comes
    process = subprocess.Popen(
        dem_run_command(out, config),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        # a suite started in the background of a shell inherits SIGINT ignored, and Python then keeps it
        # ignored: the run would never see the Ctrl-C. A terminal's Ctrl-C reaches a run started there.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 300
    while time.time() < deadline and not (out / "state.json").exists():
        time.sleep(0.2)
    time.sleep(1.0)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130
    assert "Traceback" not in err and "interrupted" in err and "--resume" in err
    assert (out / "state.json").exists()


def test_a_handful_of_grains_is_refused_in_one_sentence():
    with pytest.raises(InputError, match="too shallow for a bed under the driven layer"):
        dem_config({"n_grains": 20}, preset_name="tiny")


def test_a_second_run_into_a_used_folder_is_refused(tiny):
    config, out, _ = tiny
    with pytest.raises(InputError, match="already holds a run"):
        run_dem(config, out, progress=False)


def test_standalone_deck_runs_with_lmp_and_reads_back(tmp_path):
    config_file = tmp_path / "deck.toml"
    config_file.write_text("[dem]\nshear_time = 0.04\noutput_interval = 0.02\n")
    assert main(["dem", "deck", str(config_file), "--preset", "tiny", "-o", str(tmp_path / "deck")]) == 0
    lmp = os.path.join(os.path.dirname(sys.executable), "lmp")
    subprocess.run(
        [lmp, "-in", "in.bedarmor", "-screen", "none"], cwd=tmp_path / "deck", check=True, timeout=300
    )
    table = read_dumps(tmp_path / "deck")
    assert sorted(table["frame"].unique()) == [0, 1, 2]
    assert (table.groupby("frame").size() > 600).all()
    particle_table(table)


def test_lammps_loads_from_a_clean_environment():
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    code = "from bedarmor.dem.engine import new_lammps; l = new_lammps(); print(l.version())"
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert int(result.stdout.strip()) >= 20250722


def test_insertion_is_mixed_without_overlap_and_two_to_one_by_volume():
    config = dem_config({"n_grains": 900}, preset_name="tiny")
    positions, d, types = deck.random_bed(config)
    n_small, n_large = (types == deck.SMALL).sum(), (types == deck.LARGE).sum()
    assert n_small * config.d_small**3 / (n_large * config.d_large**3) == pytest.approx(2.0, rel=0.05)
    gap = positions[:, None, :] - positions[None, :, :]
    gap[..., 0] -= config.length_x * np.round(gap[..., 0] / config.length_x)
    distance = np.sqrt((gap**2).sum(-1)) + np.eye(len(d))
    assert np.all(distance >= (d[:, None] + d[None, :]) / 2 - 1e-12)
    assert np.all(positions[:, 1] >= d / 2) and np.all(positions[:, 1] <= config.width_y - d / 2)


def test_grains_grow_in_place_to_their_exact_size_and_mass_before_gravity(tmp_path):
    """'grow': inserted at inserted_scale of their size (the box at insert_fraction), grown under the
    lid without gravity to exactly d_s and d_l with mass rho pi d^3 / 6, packed to about grow_fraction
    and still mixed: no grain is pushed further than a large grain's radius grows, so neither can
    the species' mean heights be (gravity's sieving lifts the large grains by d_s/3, docs/dem.md)."""
    from bedarmor.dem.engine import new_lammps

    config = dem_config(preset_name="tiny")
    positions, d, types = deck.random_bed(config)
    full = np.where(types == deck.SMALL, config.d_small, config.d_large)
    np.testing.assert_allclose(d, full * deck.inserted_scale(config), rtol=1e-12)
    box = config.length_x * config.width_y * (deck.insertion_height(config) - config.d_large)
    assert (np.pi / 6 * d**3).sum() / box == pytest.approx(config.insert_fraction, rel=1e-9)
    deck.write_data_file(tmp_path / "bed.data", config)
    lmp = new_lammps(tmp_path / "log.lammps")
    lmp.commands_list(deck.setup_commands(config, tmp_path / "bed.data") + deck.grow_commands(config))
    radius = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1)).copy()
    mass = np.ctypeslib.as_array(lmp.gather_atoms("rmass", 1, 1)).copy()
    z = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(-1, 3)[:, 2].copy()
    lmp.close()
    np.testing.assert_allclose(2 * radius, full, rtol=1e-12)
    np.testing.assert_allclose(mass, config.density * np.pi / 6 * full**3, rtol=1e-9)
    grown = (np.pi / 6 * full**3).sum() / box
    assert grown == pytest.approx(config.grow_fraction, rel=1e-9)
    large = types == deck.LARGE
    before = positions[large, 2].mean() - positions[~large, 2].mean()
    after = z[large].mean() - z[~large].mean()
    assert abs(after - before) < (1 - deck.inserted_scale(config)) * config.d_large / 2


def test_the_paper_s_fall_protocol_is_still_there():
    config = dem_config({"deposit": "fall"}, preset_name="tiny")
    _, d, _ = deck.random_bed(config)
    assert set(np.round(d, 12)) == {config.d_small, config.d_large}
    assert deck.deposit_commands(config) == deck.settle_commands(config)
    assert "unfix gravity" in deck.deposit_commands(dem_config(preset_name="tiny"))


@pytest.mark.parametrize(
    "values, words",
    [
        ({"dt": 5e-5}, "exceeds 0.2 x the Rayleigh time"),
        ({"dt": 1e-6, "dt_fraction": 0.03}, "dt or dt_fraction"),
        ({"restart_interval": 0.05}, "whole multiple"),
        ({"frobnicate": 1}, "unknown key 'frobnicate'"),
        ({"restitution": 0.0}, "outside the allowed range"),
        ({"insert_fraction": 0.35, "grow_fraction": 0.35}, "insert_fraction must be below grow_fraction"),
        ({"deposit": "pour"}, "must be one of 'grow', 'fall'"),
    ],
)
def test_bad_settings_are_one_sentence(values, words):
    with pytest.raises(InputError, match=words):
        dem_config(values, preset_name="tiny")


def test_dt_as_a_fraction_of_the_rayleigh_time():
    config = dem_config({"dt_fraction": 0.031}, preset_name="paper")
    assert config.rayleigh_time == pytest.approx(6.5e-5, rel=0.01)
    assert config.timestep == pytest.approx(2.0e-6, rel=0.02)


def test_the_same_command_runs_on_two_mpi_ranks(tmp_path):
    config_file = tmp_path / "run.toml"
    config_file.write_text("[dem]\nshear_time = 0.06\noutput_interval = 0.02\nrestart_interval = 0.06\n")
    mpirun = os.path.join(os.path.dirname(sys.executable), "mpirun")
    command = [
        mpirun,
        "-np",
        "2",
        sys.executable,
        "-m",
        "bedarmor.cli",
        "dem",
        "run",
        str(config_file),
        "--preset",
        "tiny",
        "--out",
        str(tmp_path / "run"),
        "--quiet",
    ]
    subprocess.run(command, check=True, timeout=300, capture_output=True)
    assert json.loads((tmp_path / "run" / "performance.json").read_text())["ranks"] == 2
    frames = read_frames(tmp_path / "run")
    assert sorted(frames["frame"].unique()) == [0, 1, 2, 3]
    assert frames.groupby("frame").size().nunique() == 1


def test_missing_lammps_is_one_sentence_with_the_fix(monkeypatch):
    from bedarmor.dem import engine

    monkeypatch.setitem(sys.modules, "lammps", None)  # as if the wheel were not installed
    with pytest.raises(InputError, match=r"pip install 'lammps\[mpi\]'"):
        engine.lammps_module()


def test_the_column_preset_is_an_eighth_of_the_papers_bed(tmp_path):
    """The paper's depth and width, 1/8 of its length: 38,812 / 8 grains at 2:1 small:large volume."""
    config = dem_config(preset_name="column")
    paper = dem_config(preset_name="paper")
    assert config.length_x == pytest.approx(paper.length_x / 8) and config.width_y == paper.width_y
    n_small, n_large = deck.grain_counts(config)
    paper_small, paper_large = deck.grain_counts(paper)
    assert (
        n_small + n_large == 4852
        and abs(n_large - paper_large / 8) < 1
        and abs(n_small - paper_small / 8) < 1
    )
    assert config.shear_time == 60.0 and config.output_interval == 0.05
    assert main(["dem", "deck", "--preset", "column", "-o", str(tmp_path / "deck")]) == 0
    text = (tmp_path / "deck" / "in.bedarmor").read_text()
    assert "tangential mindlin/force" in text and "4852 atoms" in (tmp_path / "deck" / "bed.data").read_text()


def test_the_dense_record_holds_every_dense_interval_of_its_window(tmp_path):
    """Frames every 0.004 s over the first 0.04 s beside the 0.02-s ones; the same grains, times on the
    grid."""
    config = dem_config(
        {"shear_time": 0.06, "dense_interval": 0.004, "dense_window": 0.04}, preset_name="tiny"
    )
    run_dem(config, tmp_path / "run", progress=False)
    dense, sparse = read_frames(tmp_path / "run", dense=True), read_frames(tmp_path / "run")
    assert sorted(dense["t"].unique()) == pytest.approx(np.arange(0, 0.0401, 0.004), abs=1e-9)
    assert sorted(sparse["t"].unique()) == pytest.approx([0.0, 0.02, 0.04, 0.06], abs=1e-9)
    same = dense[dense["t"].round(9) == 0.02].set_index("particle")["z"]
    np.testing.assert_array_equal(same, sparse[sparse["t"].round(9) == 0.02].set_index("particle")["z"])


def test_a_run_with_a_dense_record_gets_its_short_lag_msd(tmp_path):
    """analyze_run writes the dense record's MSD by depth at the dense interval's lags, and near the
    surface the grains move further in 0.01 s than deep ones do."""
    import xarray as xr

    from bedarmor.report.dem import write_dense_msd

    config = dem_config({"shear_time": 0.1, "dense_interval": 0.005, "dense_window": 0.1}, preset_name="tiny")
    run_dem(config, tmp_path / "run", progress=False)
    (tmp_path / "run" / "kinematics").mkdir()
    z_s = float(read_frames(tmp_path / "run")["z"].max())
    write_dense_msd(tmp_path / "run", z_s, config)
    msd = xr.open_dataset(tmp_path / "run" / "kinematics" / "msd_dense.nc")
    assert msd["lag"].values[0] == pytest.approx(0.005, rel=1e-6)
    curves = msd["msd"].isel(lag=1).values
    finite = np.isfinite(curves)
    assert curves[finite][0] > 10 * curves[finite][-1]  # shallow (depth 0 first) vs deep
