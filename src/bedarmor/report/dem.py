"""The DEM part of the reproduction: two driving speeds, their measurements, figures and claims 3-6.

Everything is measured the way the camera measures the experiment: phi_l(z, t) from virtual laser
sheets through the bed (`dem.sheets`, the driven top layer excluded), kinematics from the grains'
own tracks (`measure.kinematics.analyze`). This module only chooses, writes, draws and judges.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from bedarmor import physics
from bedarmor.continuum.calibrate import calibrate, write_calibrated
from bedarmor.continuum.model import run as run_model
from bedarmor.continuum.paper import estimates, paper_runs, run_name
from bedarmor.dem.batch import run_many
from bedarmor.dem.measurement import (
    STAGE_KEYS,
    armor_numbers,
    bedload_depth,
    dem_armor,
    dem_kinematics,
    dense_msd,
    end_mean,
    msd_record_numbers,
    msd_window_of,
    two_stage_numbers,
)
from bedarmor.dem.run import read_frames
from bedarmor.dem.settings import dem_config
from bedarmor.errors import InputError
from bedarmor.measure.armor import armor_metrics
from bedarmor.measure.top import bed_grains
from bedarmor.report import verdicts
from bedarmor.report.kinematics import figure_msd, figure_profiles, write_kinematics
from bedarmor.report.verdicts import claim_row


@dataclass(frozen=True)
class DemCase:
    """One reproduction run: its name (also its folder), u_top [m/s], and the equivalent experiment's
    tau*_s / tau*_cs (paper, Fig. 4D) whose continuum run it is compared with."""

    name: str
    u_top: float
    shields_over_critical: float

    @property
    def model_run(self):
        return run_name(self.shields_over_critical)


CASES = (DemCase("u_top_0.05", 0.05, 2.7), DemCase("u_top_0.08", 0.08, 4.1))
SLOW, FAST = CASES
PRESET = {"tiny": "tiny", "small": "small", "column": "column", "paper": "paper"}


def stage_config(scale, case):
    """The DEM settings of one reproduction run: the preset of the scale, frames every 0.01 s.

    Frames 0.01 s apart resolve the short-time MSD (Fig. 2B); at the paper's 24 Hz the near-surface
    vertical motion already looks diffusive in this dry DEM. `small` shears for 2.5 s at the
    validated 5e-6 s (issue 31 part 8: before, 5 s at 1e-5 s, a step the ensemble study rejected),
    the same number of steps.
    """
    values = {"u_top": case.u_top, "output_interval": 0.01, "restart_interval": 0.5}
    if scale == "small":
        values["shear_time"] = 2.5
    if scale == "column":  # the preset's own record: frames every 0.05 s, 100 Hz over the first 3 s
        values = {"u_top": case.u_top}
    if scale == "paper":
        values.update(output_interval=0.05, restart_interval=2.0)
    return dem_config(values, preset_name=PRESET[scale])


def run_dem_stage(out_dir, scale, progress=True, parallel=True):
    """Run (or finish) both cases; returns {case name: folder}. Two local processes unless under MPI."""
    folders = {case.name: Path(out_dir) / case.name for case in CASES}
    run_many([(stage_config(scale, case), folders[case.name]) for case in CASES], progress, parallel)
    return folders


def paper_model_series(speed, times, surface_velocity=None):
    """The paper's model (Table S1 run of the DEM case at this speed [m/s]) armor metrics at the
    DEM's times [s], or None where the paper has no case at this speed. With `surface_velocity`
    (the DEM bed surface's U_s [m/s]), at matched surface displacement: at the DEM's t the model is
    read at t U_s / U_sf (Table S1's U_sf of that run), indexed by the DEM's t (thickness columns)."""
    case = paper_case(speed)
    if case is None:
        return None
    times = np.asarray(times, float)
    if surface_velocity is None:
        return model_at_dem_times(case, times)
    factor = surface_velocity / table_s1_surface_velocity(case.shields_over_critical)
    model = model_at_dem_times(case, times * factor, t_end=float(times[-1] * factor))
    t_model = model.index.to_numpy(float)
    columns = {c: np.interp(times * factor, t_model, model[c].to_numpy(float)) for c in THICKNESSES}
    return pd.DataFrame(columns, index=pd.Index(times, name="t")).assign(t_model=times * factor)


THICKNESSES = ("thickness", "thickness_solid")


def paper_case(speed):
    """The DEM case (CASES) at this speed [m/s], or None."""
    return next((c for c in CASES if np.isclose(c.u_top, speed)), None)


def table_s1_surface_velocity(shields_over_critical):
    """Table S1's U_sf [m/s] of the run at tau*_s / tau*_cs = shields_over_critical (one of its rows)."""
    from bedarmor.continuum.paper import table_s1

    table = table_s1()
    row = table[np.isclose(table["shields_over_critical"], shields_over_critical)]
    return float(row["U_sf"].iloc[0])


def score_numbers(predicted, source, speed, d_small, prefix="calibrated_"):
    """Round 4's skill score (`measure.score.score_prediction`) of a predicted solid-equivalent series
    against the source's (references: no armor, straight growth, the paper's model at the drive) as
    flat numbers: each skill and its lower bound, the power, verdict and why."""
    from bedarmor.measure.score import score_prediction

    paper = paper_model_series(speed, source.index)
    references = {} if paper is None else {"the paper's model": paper["thickness_solid"]}
    try:
        score = score_prediction(predicted, source, references, scale=d_small)
    except InputError as err:
        return {f"{prefix}verdict": "not judged", f"{prefix}why": str(err)}
    names = {"no armor": "none", "straight growth": "straight", "the paper's model": "paper"}
    out = {
        f"{prefix}verdict": score["verdict"],
        f"{prefix}why": score["why"],
        f"{prefix}power": score["power"],
    }
    out[f"{prefix}snr"] = score["snr"]
    for name, skill in score["skill"].items():
        out[f"{prefix}skill_{names[name]}"] = skill["skill"]
        out[f"{prefix}skill_{names[name]}_lower"] = skill["lower"]
    return out


def analyze_run(folder, config):
    """All measurements of one DEM run, written beside it; returns (numbers, field, metrics, kinematics,
    frames). Everything is measured below one top, the driving layer's base (`measure.top`)."""
    folder = Path(folder)
    frames = read_frames(folder)
    field, metrics = dem_armor(frames, config)
    field.to_netcdf(folder / "phi_l.nc")
    top = field.attrs["z_s"]
    metrics.to_csv(folder / "armor.csv")
    bed = bed_grains(frames)
    late_start = float(bed.loc[bed["frame"] == bed["frame"].max() // 2, "t"].iloc[0])
    result = dem_kinematics(bed, top, config, profile_start=late_start, msd_window=msd_window_of(bed))
    result.top_method = field.attrs.get("top_method", result.top_method)  # the field's top, given on
    write_kinematics(result, folder / "kinematics")
    dense = write_dense_msd(folder, top, config)
    numbers = {
        **result.summary(),
        **msd_record_numbers(result.msd, dense, config, top),
        **armor_numbers(field, metrics, config),
        **calibrated_model_numbers(result, field, metrics, folder, config),
    }
    (folder / "measurements.json").write_text(json.dumps(numbers, indent=2))
    figure_profiles(result.profiles, result.fit, top, folder / "profiles.png")
    figure_msd(result.msd, folder / "msd.png", bedload_depth(result))
    return numbers, field, metrics, result, frames


def write_dense_msd(folder, z_s, config):
    """kinematics/msd_dense.nc and msd_dense.png of a run with a dense record; returns that MSD
    (None without a dense record)."""
    if not (Path(folder) / "particles_dense").exists():
        return None
    msd = dense_msd(read_frames(folder, dense=True), z_s, config)
    msd.to_netcdf(Path(folder) / "kinematics" / "msd_dense.nc")
    figure_msd(msd, Path(folder) / "kinematics" / "msd_dense.png")
    return msd


CALIBRATED_KEYS = ("calibrated_rms", "calibrated_end_gap")


def calibrated_model_numbers(kinematics, field, metrics, folder, config):
    """The model calibrated from this source's own kinematics and first profile (never a thickness),
    run over its span from its first time (model_calibrated.toml, model_calibrated_armor.csv), and
    compared on the solid-equivalent thickness (rule 4b): RMS and end gap [d_s], and the two-stage
    numbers of the source's (source_solid_*) and the model's (calibrated_*) series. NaN without
    an accepted velocity fit (calibration_why says why)."""
    missing = {k: np.nan for k in CALIBRATED_KEYS}
    missing.update({f"source_solid_{k}": np.nan for k in STAGE_KEYS})
    missing.update({f"calibrated_{k}": np.nan for k in STAGE_KEYS})
    try:
        model_config = calibrate(kinematics, field=field)
    except InputError as err:
        return {
            **missing,
            "calibrated_verdict": "not judged",
            "calibrated_why": str(err),
            "calibration_why": str(err),
        }
    write_calibrated(model_config, Path(folder) / "model_calibrated.toml")
    model = run_model(model_config)
    start = float(metrics.index[0])
    model_metrics = armor_metrics(model, z_s=model.attrs.get("z_s", float(model["z"].max())))
    model_metrics.index = model_metrics.index + start
    model_metrics.to_csv(Path(folder) / "model_calibrated_armor.csv")
    t = metrics.index.to_numpy()
    predicted = pd.Series(
        np.interp(t, model_metrics.index.to_numpy(), model_metrics["thickness_solid"].to_numpy()),
        index=pd.Index(t, name="t"),
    )
    source = metrics["thickness_solid"]
    d_s = config.d_small
    return {
        "calibrated_rms": float(np.sqrt(np.mean((predicted.to_numpy() - source.to_numpy()) ** 2)) / d_s),
        "calibrated_end_gap": (end_mean(predicted) - end_mean(source)) / d_s,
        **two_stage_numbers(pd.DataFrame({"h": source}), "h", "source_solid_"),
        **two_stage_numbers(pd.DataFrame({"h": predicted}), "h", "calibrated_"),
        **score_numbers(predicted, source, config.u_top, d_s),
        "calibration_why": "",
    }


def figure_map(field, metrics, path, title, d_small=physics.D_SMALL):
    """Fig. 2C analogue: phi_l(z, t) from the virtual laser sheets, with z_sa and z_i, z in units of
    d_small [m]."""
    fig, ax = plt.subplots(figsize=(6, 3.4), constrained_layout=True)
    mesh = ax.pcolormesh(
        field["t"].values,
        field["z"].values / d_small,
        field["phi_l"].values.T,
        vmin=0,
        vmax=1,
        shading="nearest",
    )
    ax.plot(metrics.index, metrics["z_sa"] / d_small, color="w", ls="--", lw=1.2, label="$z_{sa}$")
    ax.plot(metrics.index, metrics["z_i"] / d_small, color="r", lw=1.2, label="$z_i$")
    ax.set(xlabel="t [s]", ylabel="z / d_s", title=title)
    ax.legend(fontsize=8, loc="lower right")
    fig.colorbar(mesh, ax=ax, label=r"$\phi_l$")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_snapshots(frames, config, path):
    """Fig. 4B-C analogue: side views (grains within 2 d_l of the mid-plane) at the start and the end of
    shearing."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 4.6), sharex=True, constrained_layout=True)
    for ax, frame in zip(axes, (frames["frame"].min(), frames["frame"].max())):
        part = frames[
            (frames["frame"] == frame) & (np.abs(frames["y"] - config.width_y / 2) < config.d_large)
        ]
        x = np.mod(part["x"], config.length_x)
        colours = np.where(part["driven"], "0.4", np.where(part["species"] == "large", "C3", "C0"))
        ax.scatter(x * 1e3, part["z"] * 1e3, s=(part["d"] * 1e3) ** 2 * 9, c=colours, linewidths=0)
        ax.set(
            aspect="equal",
            ylabel="z [mm]",
            title=f"t = {part['t'].iloc[0]:.2f} s (red: large, blue: small, grey: driven layer)",
        )
    axes[-1].set_xlabel("x [mm]")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_thickness(results, model_metrics, path):
    """Fig. 4D analogue: armor thickness vs time, DEM at both speeds and the model at the equivalent
    stresses."""
    fig, ax = plt.subplots(figsize=(5.5, 3.8), constrained_layout=True)
    t_end = max(m.index.max() for m in results.values())
    for case, colour in zip(CASES, ("C0", "C3")):
        metrics = results[case.name]
        ax.plot(
            metrics.index,
            metrics["thickness"] / physics.D_SMALL,
            color=colour,
            label=f"DEM u_top = {case.u_top} m/s",
        )
        model = model_metrics[case.name]
        early = model[model.index <= max(t_end, 60.0)]
        ax.plot(
            early.index,
            early["thickness"] / physics.D_SMALL,
            color=colour,
            ls="--",
            label=f"model {case.shields_over_critical} $\\tau^*_{{cs}}$",
        )
    ax.set(xlabel="t [s]", ylabel="armor thickness / d_s", xlim=(0, max(t_end, 1e-9)))
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bedload_depth_of(numbers):
    """Depth of the bed-load/creep boundary below the top [m] from a run's numbers (None without an
    accepted fit)."""
    return numbers["z_s"] - numbers["z_c"] if numbers.get("fit_accepted") else None


def figure_calibrated(folders, path, d_small=physics.D_SMALL):
    """The source's armor thickness (phi_l and solid-equivalent, from the one top) and the model
    calibrated from its kinematics (solid-equivalent), one panel per run; folders: {name: folder
    holding armor.csv and model_calibrated_armor.csv}."""
    fig, axes = plt.subplots(
        1, len(folders), figsize=(5 * len(folders), 3.6), sharey=True, constrained_layout=True
    )
    for ax, (name, folder) in zip(np.atleast_1d(axes), folders.items()):
        source = pd.read_csv(Path(folder) / "armor.csv", index_col="t")
        ax.plot(source.index, source["thickness"] / d_small, color="0.6", lw=1, label="source, phi_l")
        ax.plot(
            source.index,
            source["thickness_solid"] / d_small,
            color="k",
            lw=1.3,
            label="source, solid-equivalent",
        )
        model_file = Path(folder) / "model_calibrated_armor.csv"
        if model_file.exists():
            model = pd.read_csv(model_file, index_col="t")
            early = model[model.index <= source.index.max()]
            ax.plot(early.index, early["thickness_solid"] / d_small, "r--", lw=1.3, label="calibrated model")
        ax.set(title=name, xlabel="t [s]")
    np.atleast_1d(axes)[0].set_ylabel("armor thickness / d_s")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


TIMESTEP_STATUS = {  # docs/dem.md, "Time step" and "Time step, with the corrected law"
    2e-6: "the paper's",
    5e-6: "validated: profiles by the 5-copy ensemble study, q over 5 seeds (docs/dem.md)",
    1e-5: "not validated: rejected by the 5-copy ensemble profile study (T); q 30 % high in the old-law "
    "study (docs/dem.md)",
}


def source_of(scale, config):
    """Where a DEM row comes from: scale, grains, shear time, dt and its validation status, frame rate."""
    status = TIMESTEP_STATUS.get(config.timestep, "not studied")
    return (
        f"DEM {scale}: {config.n_grains} grains, {config.shear_time:g} s of shear, dt {config.timestep:g} s "
        f"({status}), frames every {config.output_interval:g} s"
    )


def model_at_dem_times(case, dem_times, t_end=60.0):
    """ArmorMetrics of the case's continuum run sampled at the DEM's own times (and on to t_end [s])."""
    paper = next(run for run in paper_runs() if run.config.name == case.model_run)
    grid = np.linspace(0, max(t_end, dem_times[-1]), 241)
    times = np.unique(
        np.round(np.concatenate([[0.0], np.asarray(dem_times, float), grid]), 9)
    )  # 1 ns: no near-twins
    return armor_metrics(run_model(paper.config, t_hat=times / paper.config.scales.T), t_adv=paper.t_adv)


def stages_of(numbers, prefix, scale):
    """The stage numbers of one series (prefix "" for the phi_l thickness, "source_solid_" or
    "calibrated_") with its 3d verdict, as `verdicts.same_stages` takes them."""
    n = lambda key: numbers.get(prefix + key, np.nan)
    verdict = verdicts.two_stage(
        scale, n("rapid_rate"), n("slow_rate"), n("stage_ratio"), n("stage_ratio_se"), n("bic_margin")
    )
    return {
        "rapid": n("rapid_rate"),
        "rapid_se": n("rapid_se"),
        "slow": n("slow_rate"),
        "slow_se": n("slow_se"),
        "verdict": verdict,
    }


def stage_text(numbers, prefix=""):
    """The rates of a two-stage fit as one phrase [mm/s]."""
    n = lambda key: numbers.get(prefix + key, np.nan)
    return (
        f"rapid {n('rapid_rate') * 1e3:.3f} +- {n('rapid_se') * 1e3:.3f} mm/s until {n('t_break'):.1f} s, "
        f"slow {n('slow_rate') * 1e3:.4f} +- {n('slow_se') * 1e3:.4f} mm/s (ratio {n('stage_ratio'):.2f} +- "
        f"{n('stage_ratio_se'):.2f}), BIC margin over one stage {n('bic_margin'):.1f}"
    )


def stage_claim(n, scale):
    """3d for one run (round 4): the stage test's verdict on its phi_l thickness (column and paper
    scales; a few seconds cannot show a slow stage)."""
    if scale not in verdicts.JUDGING_SCALES:
        return verdicts.Verdict(None, f"a slow stage cannot show in the {scale} scale's few seconds")
    found = {"yes": True, "NO": False}.get(n.get("stage_verdict"))
    detail = (
        f"p = {n.get('stage_p', np.nan):.3f}, power {n.get('stage_power', np.nan):.2f}, rapid/slow "
        f"{n.get('stage_rapid_slow', np.nan):.3g}"
    )
    why = n.get("stage_why") if isinstance(n.get("stage_why"), str) else ""
    return verdicts.Verdict(found, f"{why} ({detail})" if why else detail)


def skill_claim(n, scale):
    """4b for one run (round 4): the calibrated model's skill score against no armor, straight growth
    and the paper's model (not judged at the tiny scale: no armor to predict)."""
    if scale == "tiny":
        return verdicts.Verdict(None, "the tiny scale's few seconds hold no armor to predict")
    found = {"yes": True, "NO": False}.get(n.get("calibrated_verdict"))
    why = n.get("calibrated_why") if isinstance(n.get("calibrated_why"), str) else ""
    skills = ", ".join(
        f"{label} {n[key]:.2f}"
        for label, key in (
            ("no armor", "calibrated_skill_none"),
            ("straight growth", "calibrated_skill_straight"),
        )
        if np.isfinite(n.get(key, np.nan))
    )
    detail = f"skill against {skills}, power {n.get('calibrated_power', np.nan):.2f}" if skills else ""
    return verdicts.Verdict(found, "; ".join(t for t in (why, detail) if t))


def claims(numbers, model_metrics, results, scale, config):
    """Claims 3-6 of the reproduction, each judged at both speeds by its rule in `verdicts`
    (docs/parameters.md, round 3)."""
    fast, slow = numbers[FAST.name], numbers[SLOW.name]
    t_end = float(results[FAST.name].index.max())
    model_at = {
        c.name: float(np.interp(t_end, model_metrics[c.name].index, model_metrics[c.name]["thickness"]))
        for c in CASES
    }
    model_ratio = estimates()["ratio"]
    frame_hz = 1 / config.output_interval
    msd_hz = fast.get("msd_hz", frame_hz)
    source = source_of(scale, config)
    mm = 1e3
    each = lambda text: "; ".join(f"u_top {c.u_top}: " + text(numbers[c.name]) for c in CASES)
    per_speed = lambda rule: verdicts.each_speed({f"u_top {c.u_top}": rule(numbers[c.name]) for c in CASES})
    rows = [
        claim_row(
            "3a",
            "DEM: large grains rise (Z_CM,l - Z_CM,s grows)",
            each(
                lambda n: (
                    f"q = {n['q'] * mm:.3f} +- {n['q_stderr'] * mm:.3f} mm/s (Newey-West), "
                    f"+{n['separation_end'] * mm:.2f} mm"
                )
            ),
            "large grains rise",
            per_speed(lambda n: verdicts.rise(n["q"], n["q_stderr"], n["separation_end"])),
            scale,
            source,
        ),
        claim_row(
            "3b",
            "DEM: streamwise velocity decays exponentially with depth, then more slowly in creep",
            each(
                lambda n: (
                    f"{n.get('form', 'two-part')} fit, beta H = {n['beta_hat']:.1f}, gamma/beta = "
                    f"{n['gamma'] / n['beta']:.2f}, z_c = {n['z_c'] * mm:.1f} +- "
                    f"{n.get('z_c_stderr', np.nan) * mm:.1f} of the top {n['z_s'] * mm:.1f} mm, rms log "
                    f"residual {n['rms_log_residual']:.2f}, creep u_x "
                    f"{n['u_creep'] * mm:.4f} +- {n['u_creep_se'] * mm:.4f} mm/s"
                    + ("" if n.get("fit_accepted", True) else f" (fit failed: {n.get('fit_why', '')})")
                )
            ),
            "exponential bed-load decay, then a much slower creep decay",
            per_speed(lambda n: verdicts.exponential_then_creep([n], [n["z_s"]])),
            scale,
            source,
        ),
        claim_row(
            "3c",
            "DEM: the zone beneath the armor is depleted of large grains",
            each(
                lambda n: (
                    f"phi_l in the 2 d_s below z_i {n['phi_below_start']:.2f} at the start, "
                    f"{n['phi_below_end']:.2f} at the end"
                )
            ),
            "almost entirely depleted (Fig. 4C): to <= 0.2 of the start",
            per_speed(lambda n: verdicts.depletion(n["phi_below_start"], n["phi_below_end"])),
            scale,
            source,
        ),
        claim_row(
            "3d",
            "DEM: two-stage armoring, a rapid then a slow growth of the armor (Fig. 4D)",
            each(lambda n: "phi_l thickness from the one top: " + stage_text(n)),
            "fast segregation, then a slow stage driven by creep; two stages beat one at the series' noise "
            "(round 4: p < 0.02 with power >= 0.8 on the paper's shape)",
            per_speed(lambda n: stage_claim(n, scale)),
            scale,
            source,
        ),
        claim_row(
            "4",
            "DEM armor thickness at u_top 0.05 / 0.08 m/s vs the model at 2.7 / 4.1 tau*_cs (Fig. 4D). "
            "Fig. 4D compares the DEM with the experiments, whose thickness series are not published; "
            "the model run from Table S1 stands in for them",
            f"DEM {slow['thickness_end'] * mm:.2f} / {fast['thickness_end'] * mm:.2f} mm at "
            f"t = {t_end:.2f} s "
            "(from the one top); model at the same time "
            + " / ".join(f"{model_at[c.name] * mm:.2f}" for c in CASES)
            + " mm",
            "reasonable agreement; thicker at the higher drive",
            verdicts.thickness_vs_model(
                scale, slow["thickness_end"], fast["thickness_end"], model_at[SLOW.name], model_at[FAST.name]
            ),
            scale,
            source + "; model: " + ", ".join(c.model_run for c in CASES),
        ),
        claim_row(
            "4b",
            "DEM: the model calibrated from the run's own kinematics predicts its armor "
            "(solid-equivalent thickness, from the one top)",
            each(
                lambda n: (
                    f"RMS {n['calibrated_rms']:.2f} d_s, end gap {n['calibrated_end_gap']:+.2f} d_s "
                    f"(source {n['thickness_solid_end'] * mm:.2f} mm); "
                    f"source {stage_text(n, 'source_solid_')}; "
                    f"model {stage_text(n, 'calibrated_')}"
                    + (f" (not calibrated: {n['calibration_why']})" if n.get("calibration_why") else "")
                )
            ),
            "the kinematics of a source, fed to the model, predict its armor (Fig. 3A: good agreement, "
            "fast and slow stages)",
            per_speed(lambda n: skill_claim(n, scale)),
            scale,
            source
            + "; model: continuum.calibrate of each run (D_r from S_rn/D_rn = 318, D_creep(z) from its MSD)",
        ),
        claim_row(
            "5",
            "MSD: near-surface grains advective at short times, deep grains caged then diffusive (Fig. 2B)",
            each(
                lambda n: (
                    f"shortest lag ({n.get('msd_hz', frame_hz):g}-Hz record): "
                    f"{n['alpha_shallow_short']:.2f} at "
                    f"depth {n['depth_shallow'] * mm:.1f} mm, {n['alpha_deep_short']:.2f} at "
                    f"{n['depth_deep'] * mm:.1f} mm; longest lags ({frame_hz:g}-Hz frames) at that depth: "
                    f"{n['alpha_deep_long']:.2f}"
                )
            )
            + f" (the paper's rate is 24 Hz; these records are {msd_hz:g} and {frame_hz:g} Hz)",
            "advective near the surface; caged then diffusive in creep (a rise >= 0.3)",
            per_speed(
                lambda n: verdicts.msd_regimes(
                    n["alpha_shallow_short"], n["alpha_deep_short"], n["alpha_deep_long"]
                )
            ),
            scale,
            source,
        ),
        claim_row(
            "6",
            "S_rn/D_rn = Pe (H/d) beta from the measured u_z, D_z and beta",
            each(
                lambda n: (
                    f"u_z = {n['u_z_bedload'] * mm:.3f} mm/s, D_z = {n['D_z_bedload'] * 1e6:.3f} mm^2/s, "
                    f"Pe = {n['Pe']:.2f}, beta H = {n['beta_hat']:.1f}: S_rn/D_rn = {n['ratio']:.0f}"
                )
            )
            + f" (tested against the model's {model_ratio:.0f}; the experiment's 140)",
            "318 in the model, 140 from the experiment's Pe",
            per_speed(lambda n: verdicts.ratio_vs_model(n["u_z_bedload"], n["ratio"], model_ratio)),
            scale,
            source,
        ),
    ]
    return pd.DataFrame(rows)


def reproduce_dem(out_dir, scale, progress=True, parallel=True):
    """DEM stage: run, measure, draw; returns (claims table, {case name: numbers})."""
    folders = run_dem_stage(Path(out_dir) / "dem", scale, progress, parallel)
    numbers, results = {}, {}
    for case in CASES:
        config = stage_config(scale, case)
        n, field, metrics, kinematics, frames = analyze_run(folders[case.name], config)
        numbers[case.name], results[case.name] = n, metrics
        if case is FAST:
            figure_map(
                field,
                metrics,
                Path(out_dir) / "fig2C_dem_concentration_map.png",
                "DEM, u_top = 0.08 m/s (laser sheets)",
            )
            figure_profiles(
                kinematics.profiles,
                kinematics.fit,
                n["z_s"],
                Path(out_dir) / "fig2A_dem_velocity_profiles.png",
            )
            figure_msd(
                kinematics.msd, Path(out_dir) / "fig2B_dem_msd_by_depth.png", bedload_depth(kinematics)
            )
            figure_snapshots(frames, config, Path(out_dir) / "fig4BC_dem_snapshots.png")
    model = {case.name: model_at_dem_times(case, results[case.name].index.to_numpy()) for case in CASES}
    for case in CASES:
        model[case.name].to_csv(folders[case.name] / f"model_{case.model_run}_armor.csv")
    figure_thickness(results, model, Path(out_dir) / "fig4D_armor_thickness_dem_vs_model.png")
    return claims(numbers, model, results, scale, stage_config(scale, FAST)), numbers
