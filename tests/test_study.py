"""`bedarmor dem study`: runs in legs under a budget, resumed on "another machine" from what the study
folder keeps, joined when all end (issue 22, part 2)."""

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from bedarmor.cli import main
from bedarmor.dem.settings import dem_config
from bedarmor.errors import InputError
from bedarmor.report import ensemble, study
from bedarmor.report.ensemble import ensemble_claims
from bedarmor.report.study import load_study, parse_budget

SPEC = '[study]\npreset = "tiny"\nspeeds = [0.08]\nseeds = [3]\n[dem]\nrestart_interval = 0.1\n'


def test_a_study_goes_in_legs_resumes_from_its_carry_and_joins(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "study"
    assert main(["dem", "study", str(spec), "--out", str(out), "--budget", "1s", "--quiet"]) == 0
    kept = out / "runs" / "u_top_0.08-seed_3"
    first = json.loads((kept / "legs.json").read_text())
    assert len(first) == 1 and first[0]["t1"] < 0.6  # stopped at a restart after the budget
    assert first[0]["particle_steps_per_s"] > 1e4 and first[0]["wall_s"] > 0  # the leg's own rate
    assert (kept / "carry" / "state.json").exists() and not (out / "numbers.csv").exists()
    volume = xr.load_dataset(kept / "leg-01" / "phi_l_volume.nc")  # every bed grain, whole cell
    assert volume.attrs["mode"] == "3-D sphere volumes" and volume.attrs["z_s"] == first[0]["z_s"]
    assert main(["dem", "study", str(spec), "--out", str(out), "--measure"]) == 0  # nothing new: no leg
    assert len(json.loads((kept / "legs.json").read_text())) == 1
    shutil.rmtree(out / "scratch")  # what another machine would not have
    assert main(["dem", "study", str(spec), "--out", str(out), "--quiet"]) == 0
    legs = json.loads((kept / "legs.json").read_text())
    assert len(legs) == 2 and legs[1]["first_frame"] == first[0]["last_frame"] + 1
    assert legs[-1]["t1"] == pytest.approx(0.6)
    numbers = pd.read_csv(out / "numbers.csv")
    assert list(numbers["run"]) == ["u_top_0.08-seed_3"] and numbers["z_s"].iloc[0] > 0
    every_grain = pd.read_csv(kept / "joined" / "armor_volume.csv", index_col="t")  # both legs, joined
    assert every_grain.index.equals(pd.read_csv(kept / "joined" / "armor.csv", index_col="t").index)
    ensemble = pd.read_csv(out / "ensemble.csv")
    assert ensemble["seeds"].tolist() == [1] and ensemble["q_se"].isna().all()  # one seed: no spread
    assert "2 legs, t = 0.60 of 0.6 s" in capsys.readouterr().out
    joined_at = (out / "numbers.csv").stat().st_mtime_ns  # the join is a runner stage (stages/join.json)
    assert json.loads((out / "stages" / "join.json").read_text())["inputs"]["legs"]["u_top_0.08-seed_3"]
    assert main(["dem", "study", str(spec), "--out", str(out), "--quiet"]) == 0  # ended, same legs
    assert (out / "numbers.csv").stat().st_mtime_ns == joined_at  # not joined again
    assert main(["dem", "study", str(spec), "--out", str(out), "--join"]) == 0  # asked for: joined again
    assert (out / "numbers.csv").stat().st_mtime_ns > joined_at
    capsys.readouterr()
    # the ended run joins another study (seeds 3 and 4) without being sheared again
    wider = tmp_path / "wider.toml"
    wider.write_text(SPEC.replace("seeds = [3]", "seeds = [3, 4]"))
    other = tmp_path / "other"
    adopt = ["dem", "study", str(wider), "--out", str(other), "--adopt"]
    assert main([*adopt, str(kept)]) == 0
    assert json.loads((other / "runs" / "u_top_0.08-seed_3" / "legs.json").read_text()) == legs
    assert not (other / "runs" / "u_top_0.08-seed_3" / "joined").exists()
    assert not (other / "runs" / "u_top_0.08-seed_3" / ".bedarmor.lock").exists()  # another study's lock
    assert (kept / ".bedarmor.lock").exists()
    status = capsys.readouterr().out
    assert f"adopted {kept} as the study's run u_top_0.08-seed_3" in status
    assert "2 legs, t = 0.60 of 0.6 s" in status and not (other / "scratch").exists()
    assert main([*adopt, str(kept)]) == 2  # it has legs there now: not replaced
    assert main([*adopt, str(out)]) == 2  # not a run's kept folder
    elsewhere = tmp_path / "elsewhere.toml"
    elsewhere.write_text(SPEC.replace("seeds = [3]", "seeds = [5]"))
    assert main(["dem", "study", str(elsewhere), "--out", str(tmp_path / "e"), "--adopt", str(kept)]) == 2
    changed = tmp_path / "changed.toml"
    changed.write_text(SPEC.replace("restart_interval = 0.1", "restart_interval = 0.2"))
    assert main(["dem", "study", str(changed), "--out", str(tmp_path / "c"), "--adopt", str(kept)]) == 2
    errors = capsys.readouterr().err.splitlines()
    assert len(errors) == 4 and "already has legs" in errors[0] and "not a run's kept folder" in errors[1]
    assert "seed 3, which is not in the study" in errors[2] and "restart_interval" in errors[3]
    # carried on past its end: a longer shear_time goes on from the kept restart; a shorter is refused
    longer = tmp_path / "longer.toml"
    longer.write_text(SPEC + "shear_time = 0.8\n")
    carried = tmp_path / "carried"
    assert main(["dem", "study", str(longer), "--out", str(carried), "--adopt", str(kept), "--quiet"]) == 0
    assert "2 legs, t = 0.60 of 0.8 s" in capsys.readouterr().out  # adopted, not yet carried on
    assert main(["dem", "study", str(longer), "--out", str(carried), "--quiet"]) == 0
    legs_on = json.loads((carried / "runs" / "u_top_0.08-seed_3" / "legs.json").read_text())
    assert legs_on[:2] == legs and len(legs_on) == 3 and legs_on[2]["t0"] > legs[1]["t1"]
    assert legs_on[2]["t1"] == pytest.approx(0.8) and legs_on[2]["first_frame"] == legs[1]["last_frame"] + 1
    joined = pd.read_csv(carried / "runs" / "u_top_0.08-seed_3" / "joined" / "armor.csv", index_col="t")
    assert joined.index.max() == pytest.approx(0.8) and joined.index.is_monotonic_increasing
    shorter = tmp_path / "shorter.toml"
    shorter.write_text(SPEC + "shear_time = 0.4\n")
    assert main(["dem", "study", str(shorter), "--out", str(tmp_path / "s"), "--adopt", str(kept)]) == 2
    assert "never cut shorter" in capsys.readouterr().err


def test_a_study_folder_refuses_another_spec(tmp_path):
    spec, other = tmp_path / "a.toml", tmp_path / "b.toml"
    spec.write_text(SPEC)
    other.write_text(SPEC.replace("seeds = [3]", "seeds = [4]"))
    assert main(["dem", "study", str(spec), "--out", str(tmp_path / "s"), "--list"]) == 0
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "spec.toml").write_text(SPEC)
    assert main(["dem", "study", str(other), "--out", str(tmp_path / "s"), "--join"]) == 2


@pytest.mark.parametrize(
    "text, message",
    [
        ('[study]\npreset = "tiny"\nseeds = [1]\n', "speeds must be a non-empty list"),
        ('[study]\npreset = "huge"\nspeeds = [0.05]\n', "preset 'huge'"),
        ('[study]\npreset = "tiny"\nspeeds = [0.05, 0.05]\n', "twice"),
        ('[study]\npreset = "tiny"\nspeeds = [0.05]\n[dem]\nu_top = 0.1\n', "may not set u_top"),
        ('[study]\npreset = "tiny"\nspeeds = [0.05]\n[dem]\nn_grains = 10\n', "too shallow"),
        ("[dem]\nu_top = 0.05\n", r"needs a \[study\] table"),
        ('[study]\npreset = "tiny"\nspeeds = [0.05]\nseeds = [1.5]\n', "whole numbers"),
        ('[study]\npreset = "tiny"\nspeeds = [0.05]\nseeds = [0]\n', "seed = 0 is outside the allowed range"),
        ('[study]\npreset = "tiny"\nspeeds = [0.05]\n[[dem]]\nskin = 1e-4\n', r"one table of overrides"),
        ('[study]\npreset = "paper"\nspeeds = [1e9]\n', "small-grain diameters a step"),
        ('[study]\npreset = "tiny"\nspeeds = [0.05, 2.0]\n', "0.013 small-grain diameters a step"),
    ],
)
def test_a_bad_spec_is_one_sentence(tmp_path, text, message):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        load_study(path)


@pytest.mark.parametrize("text, seconds", [("90m", 5400.0), ("2h", 7200.0), ("30s", 30.0), ("12", 12.0)])
def test_budgets(text, seconds):
    assert parse_budget(text) == seconds


@pytest.mark.parametrize("text", ["0", "-1h", "two hours", "h"])
def test_bad_budgets(text):
    with pytest.raises(InputError, match="budget"):
        parse_budget(text)


TOP, Z_C = 0.030, 0.022  # m: the synthetic runs' top and bed-load/creep breakpoint


def two_zone_profile(rng, gamma=150.0):
    """u_x(z) [m/s]: exponential bed load (beta 1250 /m) above Z_C, a decay of rate gamma [1/m] below;
    2 % scatter a seed."""
    z = np.arange(0.000375, TOP, 0.00075)
    u = 0.04 * np.exp(-1250 * (TOP - z))
    below = z < Z_C
    u[below] = 0.04 * np.exp(-1250 * (TOP - Z_C)) * np.exp(-gamma * (Z_C - z[below]))
    u = u * (1 + 0.02 * rng.normal(size=z.size))
    return pd.DataFrame({"z": z, "u_x": u, "u_x_se": 0.01 * u})


D_SMALL, D_LARGE = 1.5e-3, 3e-3


def write_run(folder, thickness, model, profile, depleted=True, surface_velocity=None):
    """A joined run: its u_x profile, armor series (with z_i) and calibrated model series, and a phi_l
    field whose large grains leave the zone below the armor (depleted) or every depth alike; with
    `surface_velocity` [m/s], an accepted velocity fit with that U_s."""
    (folder / "kinematics").mkdir(parents=True)
    profile.to_csv(folder / "kinematics" / "profiles.csv", index=False)
    if surface_velocity is not None:
        fit = {"U_s": surface_velocity, "accepted": True}
        (folder / "kinematics" / "velocity_fit.json").write_text(json.dumps(fit))
    t = np.arange(0.0, 60.0, 0.5)
    z_i = np.where(thickness(t) > 0, TOP - thickness(t), np.nan)
    pd.DataFrame({"t": t, "thickness": thickness(t), "thickness_solid": thickness(t), "z_i": z_i}).to_csv(
        folder / "armor.csv", index=False
    )
    pd.DataFrame({"t": t, "thickness_solid": model(t)}).to_csv(
        folder / "model_calibrated_armor.csv", index=False
    )
    z = np.arange(0.000375, TOP, 0.00075)
    kept = np.linspace(1.0, 0.05, t.size)[:, None]  # the share of large grains left, start to end
    zone = (z > z_i[-1] - 2 * D_SMALL) & (z < z_i[-1])  # the 2 d_s below the last interface
    loss = np.where(zone[None, :], kept, 1.0) if depleted else np.broadcast_to(kept, (t.size, z.size))
    phi = 0.33 * loss
    xr.Dataset({"phi_l": (("t", "z"), phi)}, coords={"t": t, "z": z}).to_netcdf(folder / "phi_l.nc")


def synthetic_study(tmp_path, rng, depleted=True, noise=1e-5):
    """Six synthetic runs, three seeds a speed: rapid-then-slow armor (three times faster at 0.08) that
    the calibrated model follows exactly, large grains rising, a two-zone profile at 0.08."""
    rows = []
    for speed, scale in ((0.05, 1.0), (0.08, 1.5)):
        for seed in (1, 2, 3):
            name = f"u_top_{speed:g}-seed_{seed}"
            jitter = rng.normal(0, noise, 120)
            truth = lambda t, s=scale: s * np.where(t < 10, 2e-4 * t, 2e-3 + 2e-5 * (t - 10))
            h = lambda t, f=truth, n=jitter: np.maximum(f(t) + n, 0.0)
            write_run(
                tmp_path / "runs" / name / "joined",
                h,
                truth,
                two_zone_profile(rng, gamma=150.0 if speed > 0.06 else 3000.0),
                depleted,
                surface_velocity=0.8 * speed,
            )
            rows.append(
                {
                    "run": name,
                    "u_top": speed,
                    "seed": seed,
                    "z_s": TOP,
                    "z_c": Z_C,
                    "q": 2e-4 + 1e-5 * seed,
                    "separation_end": 1e-3 + 1e-5 * seed,
                    "alpha_shallow_short": 1.5,
                    "alpha_deep_short": 0.5 + 0.01 * seed,
                    "alpha_deep_long": 0.95 + 0.02 * seed,
                    "depth_deep": TOP - 2 * D_LARGE,
                    "u_z_bedload": 2e-4 + 1e-5 * seed,
                    "ratio": 300.0 + 10 * seed,
                    "thickness_end": float(h(np.array([59.5]))[0]),
                }
            )
    return pd.DataFrame(rows)


CONFIG = dem_config(preset_name="column")


def test_ensemble_claims_judge_each_speed_over_its_seeds_by_their_intervals(tmp_path):
    """Round 4 on synthetic truth: every claim the synthetic runs satisfy is yes at both speeds (3b
    fails at 0.05, whose 'creep' decays faster than its bed load); claim 4 is NO, the Table S1 model
    at matched surface displacement (U_s = 0.8 u_top: its times to 340 s at 0.05 m/s, 63 s at 0.08)
    predicting the armor worse than straight growth;
    with two seeds a speed nothing is judged."""
    numbers = synthetic_study(tmp_path, np.random.default_rng(0))
    claims = ensemble_claims(numbers, tmp_path, "column", CONFIG).set_index("id")
    assert (claims.loc[["3a", "3c", "3d", "4b", "5", "6"], "verdict"] == "yes").all(), claims.to_dict()
    assert "the virtual sheets" in claims.loc["3d", "measured"]
    four = claims.loc["4"]  # thicker at 0.08, but the Table S1 model there is worse than straight growth
    assert four["verdict"] == "NO" and "u_top 0.08: no better than straight growth" in four["why"]
    assert "u_top 0.05: at matched surface displacement (model times to 340, 340, 340 s)" in four["measured"]
    why = claims.loc["3b", "why"]
    assert claims.loc["3b", "verdict"] == "NO" and why.startswith("u_top 0.05: the velocity fit did not find")
    mean_fit = claims.loc["3b", "measured"].split("u_top 0.08: the seeds' mean profile: ")[1]
    assert float(mean_fit.split("z_c ")[1].split(" ")[0]) == pytest.approx(Z_C * 1e3, abs=0.75)
    assert "seed 1 0.21, seed 2 0.22, seed 3 0.23; mean 0.22 +- 0.0058 mm/s" in claims.loc["3a", "per_seed"]
    few = ensemble_claims(numbers[numbers["seed"] < 3], tmp_path, "column", CONFIG).set_index("id")
    assert (few["verdict"] == "not judged").all() and "fewer than 3 seeds" in few.loc["3a", "why"]


def test_look_alikes_of_the_ensemble_claims_are_never_yes(tmp_path):
    """Large grains lost at every depth alike (3c), u_z within its scatter of zero (6), a deep MSD bin
    on the floor (5), a model that predicts no armor (4b): none is yes."""
    numbers = synthetic_study(tmp_path, np.random.default_rng(1), depleted=False)
    numbers["u_z_bedload"] = [3e-5, -4e-5, 2e-5] * 2
    numbers["depth_deep"] = TOP - 1e-3
    for folder in (tmp_path / "runs").glob("*/joined"):
        model = pd.read_csv(folder / "model_calibrated_armor.csv")
        model.assign(thickness_solid=0.0).to_csv(folder / "model_calibrated_armor.csv", index=False)
    claims = ensemble_claims(numbers, tmp_path, "column", CONFIG).set_index("id")
    assert claims.loc["3c", "verdict"] == "NO" and "deep minus zone" in claims.loc["3c", "why"]
    assert claims.loc["6", "verdict"] == "not judged" and "u_z,l" in claims.loc["6", "why"]
    assert claims.loc["5", "verdict"] == "not judged" and "floor" in claims.loc["5", "why"]
    assert claims.loc["4b", "verdict"] == "NO" and "no armor" in claims.loc["4b", "why"]


@pytest.mark.slow
def test_a_seeds_pair_is_judged_alone_as_the_column_report_judged_it(tmp_path, capsys):
    """The committed column pair (seed 12345), adopted into a study and joined, is judged alone by the
    reproduction's rules (claims_seed_12345.csv) exactly as the column report judged it
    (docs/dem_column/claims.csv); its ensemble claims are not judged (one seed)."""
    committed = Path(__file__).parents[1] / "docs" / "dem_column"
    spec = tmp_path / "spec.toml"
    spec.write_text('[study]\npreset = "column"\nspeeds = [0.05, 0.08]\nseeds = [12345]\n')
    out = tmp_path / "study"
    runs = [str(committed / "u_top_0.05"), str(committed / "u_top_0.08")]
    assert main(["dem", "study", str(spec), "--out", str(out), "--adopt", *runs]) == 0
    assert main(["dem", "study", str(spec), "--out", str(out), "--join"]) == 0
    alone = pd.read_csv(out / "claims_seed_12345.csv").set_index("id")
    report = pd.read_csv(committed / "claims.csv").set_index("id")
    assert list(alone.index) == list(report.index)
    assert (alone["verdict"] == report["verdict"]).all() and (alone["measured"] == report["measured"]).all()
    assert (out / "thickness_calibrated_seed_12345.png").stat().st_size > 10_000
    ensemble = pd.read_csv(out / "claims.csv")
    assert (ensemble["verdict"] == "not judged").all()


def test_legs_msds_pool_on_one_lag_axis_though_their_frame_intervals_differ_in_the_last_bits():
    from bedarmor.dem.legs import pooled_msd
    from bedarmor.measure.kinematics import msd_by_depth

    rng = np.random.default_rng(4)

    def leg(t0, n_frames, n_grains=30):
        frames = np.arange(n_frames)
        steps = rng.normal(0.0, 1e-4, (n_grains, n_frames)).cumsum(axis=1)
        return pd.DataFrame(
            {
                "particle": np.repeat(np.arange(n_grains), n_frames),
                "frame": np.tile(frames, n_grains),
                "t": np.tile(t0 + 0.05 * frames, n_grains),  # 3.0 + 0.05 k is not 0.05 k + 3.0's interval
                "z": (0.01 + steps).ravel(),
                "species": "large",
            }
        )

    legs = [msd_by_depth(leg(t0, 40), [0.0, 0.02], max_lag=10) for t0 in (0.0, 3.05, 6.1)]
    assert len({float(d["lag"][0]) for d in legs}) > 1  # the legs' lag axes differ by round-off
    pooled = pooled_msd(legs)
    assert pooled.sizes["lag"] == 10 and np.allclose(pooled["lag"], 0.05 * np.arange(1, 11))
    by_hand = sum(d["msd"].values * d["pairs"].values for d in legs) / sum(d["pairs"].values for d in legs)
    assert np.allclose(pooled["msd"].values, by_hand, rtol=1e-12)
    assert np.all(np.abs(pooled["local_exponent"].values) < 3)  # a diffusive MSD: about 1, never 1e13


def test_a_runs_first_leg_ends_at_the_msd_span_whatever_the_budget_and_the_call_goes_on(
    tmp_path, monkeypatch
):

    monkeypatch.setattr(study, "MSD_SPAN", 0.3)  # the column's 12 s, scaled to the tiny run's 0.6 s
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "study"
    assert main(["dem", "study", str(spec), "--out", str(out), "--quiet"]) == 0
    legs = json.loads((out / "runs" / "u_top_0.08-seed_3" / "legs.json").read_text())
    assert [round(leg["t1"], 6) for leg in legs] == [0.3, 0.6]  # one call, two legs, the first to 0.3 s
    assert legs[1]["first_frame"] == legs[0]["last_frame"] + 1 and (out / "numbers.csv").exists()


def test_no_leg_straddles_the_msd_span(tmp_path):
    from bedarmor.dem.settings import dem_config
    from bedarmor.report.study import msd_span_stop

    column = dem_config({"shear_time": 60.0}, preset_name="tiny")
    kept = tmp_path / "run"
    kept.mkdir()
    assert msd_span_stop(kept, column) == 12.0  # no leg yet
    for reached, stop in [(8.0, 12.0), (11.9, 12.0), (12.0, None), (30.0, None)]:
        (kept / "legs.json").write_text(json.dumps([{"leg": 1, "t0": 0.0, "t1": reached}]))
        assert msd_span_stop(kept, column) == stop
    (kept / "legs.json").unlink()
    assert msd_span_stop(kept, dem_config({"shear_time": 5.0}, preset_name="tiny")) is None


def test_several_early_legs_give_the_bedload_of_their_pooled_samples(tmp_path):
    from types import SimpleNamespace

    from bedarmor.dem.legs import joined_bedload, pooled_msd
    from bedarmor.dem.settings import dem_config
    from bedarmor.measure import kinematics as kin
    from bedarmor.measure.synthetic import random_walk_tracks

    config = dem_config({}, preset_name="tiny")
    top, z_c, D = 0.02, 0.015, 2e-7
    legs, msds = [], []
    for k, (n_above, u_above) in enumerate([(100, 1e-4), (300, 3e-4)]):
        folder = tmp_path / f"leg-{k + 1:02d}"
        folder.mkdir()
        pd.DataFrame(
            {"z": [0.010, 0.016, 0.018], "n_u_z_l": [50, n_above, n_above], "u_z_l": [9.0, u_above, u_above]}
        ).to_csv(folder / "profiles_blocks.csv", index=False)
        legs.append(folder)
        walks = random_walk_tracks(300, 120, 1 / 20, D=D, z0=0.0175, seed=k)  # all in the bed-load zone
        msds.append(kin.msd_by_depth(walks, np.arange(0.0, top + 1e-3, 1e-3), max_lag=30, z_s=top))
    fit = SimpleNamespace(z_c=z_c, beta_hat=30.0)
    bedload = joined_bedload(pooled_msd(msds), legs, fit, top, config)
    assert bedload.u_z == pytest.approx((2 * 100 * 1e-4 + 2 * 300 * 3e-4) / 800)  # the bins above z_c only
    assert bedload.D_z == pytest.approx(D, rel=0.1)
    assert bedload.Pe == pytest.approx(kin.peclet(bedload.u_z, bedload.D_z, config.d_large))
    assert bedload.ratio == pytest.approx(kin.bedload_ratio(bedload.Pe, 30.0, top, config.d_large))
    assert joined_bedload(pooled_msd(msds), legs, None, top, config) is None  # no accepted fit


def test_each_seeds_number_is_shown_with_the_mean_and_its_standard_error():
    numbers = pd.DataFrame(
        {"u_top": [0.05, 0.05, 0.05, 0.08], "seed": [1, 2, 3, 1], "q": [1e-5, 2e-5, 3e-5, 4e-5]}
    )
    text = ensemble.seed_values(numbers, "3a")
    # the mean of 0.01, 0.02, 0.03 mm/s is 0.02, SD 0.01, SE 0.01 / sqrt(3) = 0.0058
    assert "u_top 0.05: q seed 1 0.01, seed 2 0.02, seed 3 0.03; mean 0.02 +- 0.0058 mm/s" in text
    assert "u_top 0.08: q seed 1 0.04; mean 0.04 (no scatter from one seed) mm/s" in text
    assert "nan" not in text


def test_claim_4_orders_the_drives_by_welchs_interval():
    """Thicker at the higher drive (2.5 against 1.5 mm, seeds scattered by 0.1 mm): yes; a thinner fast
    bed: NO; an overlap of the two: not judged."""
    from bedarmor.report import verdicts as v

    slow, fast = 1.5e-3 + 1e-4 * np.array([-1, 0, 1]), 2.5e-3 + 1e-4 * np.array([-1, 0, 1])
    assert v.thicker_round4(slow, fast).holds is True
    assert v.thicker_round4(fast, slow).holds is False
    assert v.thicker_round4(slow, slow + 1e-4).holds is None
    assert ensemble.paper_model_series(0.065, np.arange(0.0, 60.0, 1.0)) is None


def test_the_interpolation_peer_lies_between_the_speeds_in_proportion(tmp_path):
    """At 0.065 m/s, half way between 0.05 and 0.08, the peer is the mean of the two speeds' mean
    series (the synthetic armor at 0.08 is 1.5x that at 0.05: the peer is 1.25x)."""
    numbers = synthetic_study(tmp_path, np.random.default_rng(2), noise=0.0)
    numbers.to_csv(tmp_path / "numbers.csv", index=False)
    peer = ensemble.interpolation_peer(tmp_path, 0.065)
    slow = ensemble.interpolation_peer(tmp_path, 0.05)
    late = peer.index > 5
    np.testing.assert_allclose(peer[late], 1.25 * slow[late], rtol=1e-9)


def test_the_table_s1_model_at_matched_surface_displacement_is_read_at_t_u_s_over_u_sf():
    """Issue 31 part 7: at a surface twice as fast as Table S1's U_sf (0.06 m/s at 4.1 tau*_cs), the
    model's armor at the DEM's t is its armor at 2 t in seconds; at U_s = U_sf it is the same series."""
    t = np.arange(0.0, 30.0, 0.5)
    matched = ensemble.paper_model_series(0.08, t, surface_velocity=0.12)
    seconds = ensemble.paper_model_series(0.08, 2 * t).reindex(2 * t, method="nearest")
    assert np.allclose(matched["t_model"], 2 * t)
    assert np.allclose(matched["thickness"], seconds["thickness"], rtol=1e-6, atol=1e-9)
    assert matched["thickness"].iloc[-1] > 0
    same = ensemble.paper_model_series(0.08, t, surface_velocity=0.06)
    plain = ensemble.paper_model_series(0.08, t).reindex(t, method="nearest")
    assert np.allclose(same["thickness"], plain["thickness"], rtol=1e-6, atol=1e-9)


def test_claim_4_needs_the_seeds_surface_velocities(tmp_path):
    """Without accepted velocity fits (U_s) on 3 seeds, a drive is not judged, saying why; with them, the
    Table S1 model is scored at matched surface displacement."""
    numbers = synthetic_study(tmp_path, np.random.default_rng(4))
    rows = numbers[numbers["u_top"] == 0.08]
    folders = [tmp_path / "runs" / name / "joined" for name in rows["run"]]
    for folder in folders:
        (folder / "kinematics" / "velocity_fit.json").unlink()
    verdict, text = ensemble.paper_model_skill(rows, folders, 0.08, CONFIG)
    assert verdict.holds is None and "0 seeds have an accepted velocity fit" in text
    for folder in folders:
        fit = {"U_s": 0.065, "accepted": True}
        (folder / "kinematics" / "velocity_fit.json").write_text(json.dumps(fit))
    verdict, text = ensemble.paper_model_skill(rows, folders, 0.08, CONFIG)
    assert "at matched surface displacement (model times to 64, 64, 64 s)" in text  # 59.5 s x 0.065 / 0.06
    assert "skill against no armor" in text


def test_two_calls_may_shear_different_runs_of_one_study_but_never_one_run_twice(tmp_path, capsys):
    """A job array (`--only`) runs the tasks of one study side by side: each call locks its own run
    (the study-wide lock of issue 34 had refused the second task); a second call on the same run, or a
    whole-study call while a run is held, is one sentence."""
    from bedarmor.fileio import one_writer

    spec = tmp_path / "spec.toml"
    spec.write_text('[study]\npreset = "tiny"\nspeeds = [0.05, 0.08]\nseeds = [3]\n')
    out = tmp_path / "study"
    with study.run_locks(out, ["u_top_0.05-seed_3"]):
        with study.run_locks(out, ["u_top_0.08-seed_3"]):  # another run of the same study: free
            pass
        with pytest.raises(InputError, match="being written by another bedarmor process"):
            with study.run_locks(out, ["u_top_0.05-seed_3"]):
                pass
        for only in (["--only", "u_top_0.05-seed_3"], []):  # the held run, alone or in the whole study
            assert (
                main(["dem", "study", str(spec), "--out", str(out), "--budget", "1s", "--quiet", *only]) == 2
            )
            assert "being written by another bedarmor process" in capsys.readouterr().err
    with one_writer(out):  # a whole-study call (join, adopt, measure) holds the study: a run's leg goes on
        with study.run_locks(out, ["u_top_0.08-seed_3"]):
            pass


def held_out_study(tmp_path, rng, scale=2.0, predicted_scale=2.0):
    """(numbers, spec) of three synthetic seeds at 0.065 m/s whose armor is `scale` x the synthetic
    study's 0.05 m/s armor, a peer study (the synthetic 0.05 and 0.08 m/s, whose interpolation at
    0.065 is 1.25 x) and a prediction of `predicted_scale` x."""
    from bedarmor.report.study import StudySpec

    peer = tmp_path / "peer"
    synthetic_study(peer, rng).to_csv(peer / "numbers.csv", index=False)
    truth = lambda t, s: s * np.where(t < 10, 2e-4 * t, 2e-3 + 2e-5 * (t - 10))  # noqa: E731
    t = np.arange(0.0, 60.0, 0.5)
    prediction = tmp_path / "prediction"
    prediction.mkdir()
    pd.DataFrame(
        {"t": t, "thickness": truth(t, predicted_scale), "thickness_solid": truth(t, predicted_scale)}
    ).to_csv(prediction / "armor.csv", index=False)
    rows = []
    for seed in (7, 8, 9):
        name = f"u_top_0.065-seed_{seed}"
        jitter = rng.normal(0, 1e-5, t.size)
        h = lambda x, n=jitter: np.maximum(truth(x, scale) + n, 0.0)  # noqa: E731
        write_run(tmp_path / "held" / "runs" / name / "joined", h, h, two_zone_profile(rng, gamma=150.0))
        rows.append({"run": name, "u_top": 0.065, "seed": seed})
    spec = StudySpec("column", (0.065,), (7, 8, 9), {}, prediction, peer)
    return pd.DataFrame(rows), spec


@pytest.mark.parametrize(
    "predicted, verdict",
    [(2.0, "yes"), (1.25, "NO"), (0.0, "NO")],
    ids=["the right armor", "the interpolation itself", "no armor"],
)
def test_a_held_out_study_judges_its_committed_prediction_against_interpolation(tmp_path, predicted, verdict):
    """Issue 32 part 3: seeds at 0.065 m/s whose armor is 2x the 0.05 m/s seeds' (not the 1.25x that
    interpolating 0.05 and 0.08 gives): a prediction of 2x beats no armor, straight growth and the
    interpolation (yes); predicting the interpolation itself, or no armor, is no better than one of
    them (NO)."""
    numbers, spec = held_out_study(tmp_path, np.random.default_rng(7), predicted_scale=predicted)
    row = ensemble.prediction_claim(numbers, tmp_path / "held", spec, D_SMALL)
    assert row["id"] == "predict" and row["verdict"] == verdict, row["why"]
    assert "interpolation" in row["measured"]


def test_a_held_out_study_with_too_few_seeds_is_not_judged(tmp_path):
    numbers, spec = held_out_study(tmp_path, np.random.default_rng(8))
    row = ensemble.prediction_claim(numbers.iloc[:2], tmp_path / "held", spec, D_SMALL)
    assert row["verdict"] == "not judged" and "at least 3 seeds" in row["why"]


def test_the_prediction_figure_draws_the_held_out_seeds(tmp_path):
    numbers, spec = held_out_study(tmp_path, np.random.default_rng(9))
    (spec.prediction / "band.csv").write_text(
        "t,thickness_solid_low,thickness_solid_high\n0,0,0\n30,0.001,0.002\n59.5,0.002,0.003\n"
    )
    folders = ensemble.runs_joined(numbers, tmp_path / "held")
    path = ensemble.figure_prediction(
        spec.peer, spec.prediction, 0.065, tmp_path / "p.png", D_SMALL, seeds=folders
    )
    assert path.stat().st_size > 10_000


def test_a_study_spec_names_its_prediction_and_peer_relative_to_itself(tmp_path):
    from bedarmor.report.study import load_study

    (tmp_path / "prediction").mkdir()
    (tmp_path / "prediction" / "armor.csv").write_text("t,thickness_solid\n0,0\n")
    (tmp_path / "peer").mkdir()
    spec = tmp_path / "spec.toml"
    head = '[study]\npreset = "tiny"\nspeeds = [0.065]\nseeds = [7]\n'
    spec.write_text(head + 'prediction = "prediction"\npeer = "peer"\n')
    loaded = load_study(spec)
    assert (
        loaded.prediction == (tmp_path / "prediction").resolve()
        and loaded.peer == (tmp_path / "peer").resolve()
    )
    plain = tmp_path / "plain.toml"
    plain.write_text(head)
    assert load_study(plain).prediction is None and load_study(plain).peer is None
    for bad, words in [
        ('prediction = "prediction"\n', "go together"),
        ('prediction = "nowhere"\npeer = "peer"\n', "holds no armor.csv"),
        ('prediction = "prediction"\npeer = "nowhere"\n', "is not a folder"),
        ("prediction = 3\npeer = 4\n", "go together"),
    ]:
        spec.write_text(head + bad)
        with pytest.raises(InputError, match=words):
            load_study(spec)


def test_a_call_with_a_longest_leg_keeps_a_leg_each_time_it_passes(tmp_path, capsys):
    """`--leg 1s` (no budget): the run goes to its end in one call, a leg measured and carried at the
    first restart after each second of wall time, the legs back to back."""
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "study"
    assert main(["dem", "study", str(spec), "--out", str(out), "--leg", "1s", "--quiet"]) == 0
    legs = json.loads((out / "runs" / "u_top_0.08-seed_3" / "legs.json").read_text())
    assert len(legs) >= 2 and legs[-1]["t1"] == pytest.approx(0.6)
    assert all(b["first_frame"] == a["last_frame"] + 1 for a, b in zip(legs, legs[1:]))
    assert main(["dem", "study", str(spec), "--out", str(tmp_path / "other"), "--leg", "0"]) == 2
    assert "--leg '0' must be a positive time" in capsys.readouterr().err


@pytest.mark.parametrize("late, started", [(True, 1), (False, 3)])
def test_one_after_another_no_run_begins_after_the_deadline(tmp_path, monkeypatch, late, started):
    """--serial: the first run always shears to its first restart; the others begin only before the
    deadline (they began after it and each sheared to its first restart: a 45-min leg ran 25 min long)."""
    from bedarmor.dem import batch

    calls = []
    monkeypatch.setattr(batch, "_run_one", lambda job: calls.append(job[1]))
    config = dem_config({"shear_time": 1.0}, "tiny")
    runs = [(config, tmp_path / f"run{k}") for k in range(3)]
    deadline = time.time() + (-1.0 if late else 3600.0)
    walls = batch.run_many(runs, progress=False, parallel=False, deadline=deadline)
    assert calls == [tmp_path / f"run{k}" for k in range(started)]
    assert sorted(walls) == calls and all(w >= 0 for w in walls.values())  # each run's own wall time


def test_a_run_not_begun_has_no_leg_to_measure(tmp_path):
    """One after another, a run left for the next leg has no scratch folder yet: its measure is
    'nothing measured', not a TypeError (which ended a --serial call after its first leg)."""
    from bedarmor.dem.legs import measure_leg

    (tmp_path / "kept").mkdir()
    assert measure_leg(tmp_path / "scratch-not-begun", tmp_path / "kept", CONFIG) is None
