"""`bedarmor model predict` (issue 32): the model at a drive never run, from laws across a study."""

import json

import numpy as np
import pandas as pd
import pytest

from bedarmor.cli import main
from bedarmor.continuum.calibrate import dimensional_kinematics, write_calibrated
from bedarmor.continuum.predict import drive_for_shields, predict_model, shields_surface_velocity, study_laws
from bedarmor.continuum.settings import config_from_dict

H, L = 0.030, 1.0


def truth(u):
    """Known laws: q = 6e-4 u, <u_x> = 0.05 u, beta = 1800 - 8000 u, z_c = 0.026 - 0.05 u (SI)."""
    return {"q": 6e-4 * u, "u_mean": 0.05 * u, "beta": 1800 - 8000 * u, "z_c": 0.026 - 0.05 * u}


def synthetic_study(folder, speeds=(0.05, 0.08), seeds=(1, 2, 3), scatter=0.0, rng=None, surface=None):
    """A joined study of calibrated runs from `truth` (each key scattered by `scatter` where rng is
    given); with `surface`, each run's accepted velocity fit has U_s = surface x u_top."""
    rows = []
    for u in speeds:
        for seed in seeds:
            k = {
                key: value * (1 + scatter * rng.normal()) if rng else value for key, value in truth(u).items()
            }
            config = config_from_dict(
                {
                    "model": {
                        "beta_hat": k["beta"] * H,
                        "S_r": L * k["q"] / (H * k["u_mean"]),
                        "D_r": 0.1,
                        "z_c_hat": k["z_c"] / H,
                        "phi0": 1 / 3,
                        "D_creep": 1e-5,
                    },
                    "solver": {"t_end": 60.0 * k["u_mean"] / L, "n_out": 61},
                    "scales": {"H": H, "L": L, "u_mean": k["u_mean"]},
                }
            )
            name = f"u_top_{u:g}-seed_{seed}"
            (folder / "runs" / name / "joined").mkdir(parents=True)
            write_calibrated(config, folder / "runs" / name / "joined" / "model_calibrated.toml")
            if surface is not None:
                (folder / "runs" / name / "joined" / "kinematics").mkdir()
                fit = {"U_s": surface * u, "accepted": True}
                (folder / "runs" / name / "joined" / "kinematics" / "velocity_fit.json").write_text(
                    json.dumps(fit)
                )
            rows.append({"run": name, "u_top": u, "seed": seed})
    pd.DataFrame(rows).to_csv(folder / "numbers.csv", index=False)
    return folder


def test_the_laws_recover_the_kinematics_they_were_made_from(tmp_path):
    laws = study_laws(synthetic_study(tmp_path))
    for u in (0.05, 0.065, 0.08):
        for key, value in truth(u).items():
            assert laws.value(key, u) == pytest.approx(value, rel=1e-9)


def test_a_stronger_drive_grows_thicker_armor_within_its_band(tmp_path):
    study = synthetic_study(tmp_path, rng=np.random.default_rng(0), scatter=0.05)
    ends = []
    for u in (0.05, 0.065, 0.08):
        config, metrics, band = predict_model(study, u, band=8)
        assert dimensional_kinematics(config)["q"] == pytest.approx(6e-4 * u, rel=0.1)
        end = metrics["thickness"].iloc[-1]
        assert band["thickness_low"].iloc[-1] <= end * 1.05 and band["thickness_high"].iloc[-1] >= end * 0.95
        ends.append(end)
    assert ends[0] < ends[1] < ends[2]


@pytest.mark.parametrize(
    "u, words", [("0.03", "outside the study's speeds"), ("0", "positive"), ("-0.1", "positive")]
)
def test_a_drive_it_cannot_predict_is_one_sentence(tmp_path, capsys, u, words):
    study = synthetic_study(tmp_path)
    assert main(["model", "predict", str(study), "--u-top", u, "-o", str(tmp_path / "m.toml")]) == 2
    assert words in capsys.readouterr().err


def test_the_command_writes_the_model_its_armor_and_band_and_extrapolates_when_asked(tmp_path, capsys):
    study = synthetic_study(tmp_path / "s")
    out = tmp_path / "m.toml"
    assert main(["model", "predict", str(study), "--u-top", "0.065", "-o", str(out)]) == 0
    armor = pd.read_csv(out.with_suffix(".armor.csv"), index_col="t")
    band = pd.read_csv(out.with_suffix(".band.csv"), index_col="t")
    assert armor.index[-1] == pytest.approx(60.0) and len(band) == len(armor)
    assert main(["model", "predict", str(study), "--u-top", "0.1", "--extrapolate", "-o", str(out)]) == 0
    assert "extrapolated" in capsys.readouterr().out and "extrapolated" in out.read_text()
    assert main(["model", "predict", str(tmp_path), "--u-top", "0.065", "-o", str(out)]) == 2  # not a study
    assert "not a joined study" in capsys.readouterr().err
    assert main(["model", "predict", str(tmp_path / "none"), "--u-top", "0.065", "-o", str(out)]) == 2
    assert "not a study folder" in capsys.readouterr().err


def test_table_s1_surface_velocity_is_its_rows_and_log_linear_between():
    assert shields_surface_velocity(2.7) == pytest.approx(7.0e-3, rel=1e-12)
    assert shields_surface_velocity(4.1) == pytest.approx(6.0e-2, rel=1e-12)
    assert shields_surface_velocity(4.25) == pytest.approx(np.sqrt(6.0e-2 * 8.5e-2), rel=1e-12)


def test_a_shields_number_is_the_drive_whose_surface_moves_at_table_s1_u_sf(tmp_path):
    """U_s = 0.8 u_top in every run: tau* = 4.1 tau*_cs (U_sf 0.06 m/s) is u_top = 0.075 m/s, and the
    model there is the model predicted at that u_top."""
    study = synthetic_study(tmp_path, surface=0.8)
    u_top, U_sf = drive_for_shields(study_laws(study), 4.1)
    assert u_top == pytest.approx(0.075, rel=1e-9) and U_sf == pytest.approx(0.06)
    by_shields, armor, _ = predict_model(study, shields=4.1, band=2)
    by_speed, same, _ = predict_model(study, 0.075, band=2)
    assert dimensional_kinematics(by_shields)["q"] == pytest.approx(dimensional_kinematics(by_speed)["q"])
    assert np.allclose(armor["thickness"], same["thickness"]) and "4.1 tau*_cs" in by_shields.notes["shields"]


@pytest.mark.parametrize(
    "argv, surface, words",
    [
        (["--shields", "5"], 0.8, "outside Table S1's 2.7-4.7"),
        (["--shields", "2.7"], 0.8, "maps to u_top = 0.00875 m/s"),
        (["--shields", "4.1"], None, "no accepted velocity fit at two speeds"),
        (["--shields", "nan"], 0.8, "outside Table S1's"),
    ],
    ids=["above the table", "outside the speeds", "no velocity fits", "nan"],
)
def test_a_shields_number_it_cannot_map_is_one_sentence(tmp_path, capsys, argv, surface, words):
    study = synthetic_study(tmp_path / "s", surface=surface)
    assert main(["model", "predict", str(study), *argv, "-o", str(tmp_path / "m.toml")]) == 2
    assert words in capsys.readouterr().err


def test_both_drives_or_neither_is_a_usage_error(tmp_path, capsys):
    study = synthetic_study(tmp_path / "s", surface=0.8)
    for drive in (["--shields", "4.1", "--u-top", "0.06"], []):
        with pytest.raises(SystemExit) as stop:
            main(["model", "predict", str(study), *drive, "-o", str(tmp_path / "m.toml")])
        assert stop.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
