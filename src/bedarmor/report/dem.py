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
from bedarmor.continuum.settings import load_config
from bedarmor.dem.batch import run_many
from bedarmor.dem.run import read_frames
from bedarmor.dem.settings import dem_config
from bedarmor.dem.sheets import sheet_field
from bedarmor.errors import InputError
from bedarmor.measure import kinematics as kin
from bedarmor.measure.armor import armor_metrics, depletion_below, two_stage_fit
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
# s, running mean of z_sa and z_i (the paper: 8.33 s for 24-Hz video; the DEM runs are seconds long)
ARMOR_SMOOTH = 0.5


def stage_config(scale, case):
    """The DEM settings of one reproduction run: the preset of the scale, frames every 0.01 s.

    Frames 0.01 s apart resolve the short-time MSD (Fig. 2B); at the paper's 24 Hz the near-surface
    vertical motion already looks diffusive in this dry DEM. `small` shears for 5 s.
    """
    values = {"u_top": case.u_top, "output_interval": 0.01, "restart_interval": 0.5}
    if scale == "small":
        values["shear_time"] = 5.0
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


def bedload_depth(kinematics):
    """Depth of the bed-load/creep boundary below the surface [m] (None without a velocity fit)."""
    return kinematics.z_s - kinematics.fit.z_c if kinematics.fit else None


def two_stage_numbers(metrics):
    """The two-stage fit of the armor thickness [m, m/s] as flat numbers (NaN without enough samples)."""
    try:
        fit = two_stage_fit(metrics.index.to_numpy(), metrics["thickness"].to_numpy())
    except InputError:
        return dict.fromkeys(("t_break", "rapid_rate", "slow_rate", "stage_ratio", "stage_ratio_se"), np.nan)
    return {
        "t_break": fit.t_break,
        "rapid_rate": fit.rapid,
        "slow_rate": fit.slow,
        "stage_ratio": fit.ratio,
        "stage_ratio_se": fit.ratio_se,
    }


def analyze_run(folder, config):
    """All measurements of one DEM run, written beside it; returns (numbers, field, metrics, kinematics,
    frames)."""
    folder = Path(folder)
    frames = read_frames(folder)
    bed = frames[~frames["driven"]]
    field, metrics = dem_armor(frames, config)
    field.to_netcdf(folder / "phi_l.nc")
    z_s = field.attrs["z_s"]
    z_top = moving_bed_top(frames, z_s, config)
    metrics.to_csv(folder / "armor.csv")
    late_start = float(bed.loc[bed["frame"] == bed["frame"].max() // 2, "t"].iloc[0])
    result = dem_kinematics(bed, z_top, config, profile_start=late_start)
    write_kinematics(result, folder / "kinematics")
    dense = write_dense_msd(folder, z_top, config)
    numbers = {
        **result.summary(),
        **msd_record_numbers(result.msd, dense, config),
        "thickness_end": float(metrics["thickness"].iloc[-3:].mean()),
        **depletion_below(field, metrics, 2 * config.d_small),
        **two_stage_numbers(metrics),
        **calibrated_model_numbers(folder, metrics),
    }
    (folder / "measurements.json").write_text(json.dumps(numbers, indent=2))
    figure_profiles(result.profiles, result.fit, z_top, folder / "profiles.png")
    figure_msd(result.msd, folder / "msd.png", bedload_depth(result))
    return numbers, field, metrics, result, frames


def dem_armor(frames, config):
    """(phi_l field of the virtual laser sheets, its armor metrics) of a run's frames: the surface
    z_s from the packing with the driven layer, z_sa and z_i smoothed over ARMOR_SMOOTH [s]."""
    field = sheet_field(frames, config)
    return field, armor_metrics(field, z_s=field.attrs["z_s"], smooth=ARMOR_SMOOTH)


def moving_bed_top(frames, z_s, config):
    """The top [m] of the bed whose kinematics are measured: the surface z_s, or the base of the driven
    layer (its grains' mean centre over the record less d_l/2) where that is lower. Above it grains
    ride with the driving boundary at u_top, the DEM's stand-in for the fluid above the bed."""
    driven = frames.loc[frames["driven"], "z"]
    return min(z_s, float(driven.mean()) - config.d_large / 2) if len(driven) else z_s


def dense_msd(dense, z_s, config, max_lag=100):
    """MSD by depth (d_s bins below z_s [m]) of the bed grains of a dense record (a ParticleTable of
    particles_dense/), up to max_lag of its frames."""
    bed = dense[~dense["driven"]]
    edges = np.arange(0.0, z_s + config.d_small, config.d_small)
    return kin.msd_by_depth(bed, edges, max_lag=min(max_lag, bed["frame"].nunique() - 1), z_s=z_s)


def write_dense_msd(folder, z_s, config):
    """kinematics/msd_dense.nc and msd_dense.png of a run with a dense record; returns that MSD
    (None without a dense record)."""
    if not (Path(folder) / "particles_dense").exists():
        return None
    msd = dense_msd(read_frames(folder, dense=True), z_s, config)
    msd.to_netcdf(Path(folder) / "kinematics" / "msd_dense.nc")
    figure_msd(msd, Path(folder) / "kinematics" / "msd_dense.png")
    return msd


def msd_record_numbers(msd, dense, config):
    """The MSD exponents claim 5 is judged on, from all of a run's records: at the shortest lag from
    the densest record (the dense one where the run has one, made for short lags; else the frames),
    at the longest lag from the frames (the longer record). With the rate [Hz] and depths [m] of each
    and the frames' own shortest-lag exponents beside (frames_alpha_shallow_short and _deep_short)."""
    frames = msd_exponents_or_nan(msd)
    short = frames if dense is None else msd_exponents_or_nan(dense)
    return {
        **short,
        "alpha_deep_long": frames["alpha_deep_long"],
        "depth_deep_long": frames["depth_deep"],
        "frames_alpha_shallow_short": frames["alpha_shallow_short"],
        "frames_alpha_deep_short": frames["alpha_deep_short"],
        "msd_hz": 1 / (config.output_interval if dense is None else config.dense_interval),
    }


def msd_exponents_or_nan(msd):
    """`kinematics.msd_exponents`, NaN where no depth bin holds enough tracks (claim 5: not judged)."""
    try:
        return kin.msd_exponents(msd)
    except InputError:
        return dict.fromkeys(kin.EXPONENT_KEYS, np.nan)


def dem_kinematics(bed, z_s, config, profile_start=None):
    """`kinematics.analyze` of DEM bed grains: profiles in d_s/2 bins from the floor, MSD in d_s depth
    bins up to a third of the record's frames, the profile from profile_start [s] on, Pe with the
    run's d_l."""
    return kin.analyze(
        bed,
        z_s,
        dz=config.d_small / 2,
        depth_step=config.d_small,
        max_lag=max(bed["frame"].nunique() // 3, 2),
        z_bottom=0.0,
        profile_start=profile_start,
        d_large=config.d_large,
    )


def calibrated_model_numbers(folder, metrics):
    """The model calibrated from this run's own kinematics and first profile, run over its span from
    its first frame (model_calibrated.toml, model_calibrated_armor.csv): thickness RMS against the
    run's [d_s] and the model's own two-stage fit. NaN without a velocity fit."""
    missing = {
        "calibrated_rms": np.nan,
        "calibrated_stage_ratio": np.nan,
        "calibrated_stage_ratio_se": np.nan,
    }
    try:
        values = calibrate(
            folder / "kinematics", field=folder / "phi_l.nc", phi0_path=folder / "model_calibrated.phi0.csv"
        )
    except InputError:
        return missing
    write_calibrated(values, folder / "model_calibrated.toml")
    model = run_model(load_config(folder / "model_calibrated.toml"))
    start = float(metrics.index[0])
    model_metrics = armor_metrics(model, z_s=model.attrs.get("z_s", float(model["z"].max())))
    model_metrics.index = model_metrics.index + start
    model_metrics.to_csv(folder / "model_calibrated_armor.csv")
    t = metrics.index.to_numpy()
    predicted = np.interp(t, model_metrics.index.to_numpy(), model_metrics["thickness"].to_numpy())
    stages = two_stage_numbers(pd.DataFrame({"thickness": predicted}, index=pd.Index(t, name="t")))
    rms = np.sqrt(np.mean((predicted - metrics["thickness"].to_numpy()) ** 2)) / physics.D_SMALL
    return {
        "calibrated_rms": float(rms),
        "calibrated_stage_ratio": stages["stage_ratio"],
        "calibrated_stage_ratio_se": stages["stage_ratio_se"],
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


def claims(numbers, model_metrics, results, scale, config):
    """Claims 3-6 of the reproduction, each judged by its rule in `verdicts` (docs/parameters.md)."""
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
    each = lambda text: ", ".join(f"u_top {c.u_top}: " + text(numbers[c.name]) for c in CASES)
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
            verdicts.rise(
                [numbers[c.name]["q"] for c in CASES],
                [numbers[c.name]["q_stderr"] for c in CASES],
                [numbers[c.name]["separation_end"] for c in CASES],
            ),
            scale,
            source,
        ),
        claim_row(
            "3b",
            "DEM: streamwise velocity decays exponentially with depth, then more slowly in creep",
            each(
                lambda n: (
                    f"beta H = {n['beta_hat']:.1f}, gamma/beta = {n['gamma'] / n['beta']:.2f}, "
                    f"z_c = {n['z_c'] * mm:.1f} of z_s {n['z_s'] * mm:.1f} mm, rms log residual "
                    f"{n['rms_log_residual']:.2f}, creep u_x {n['u_creep'] * mm:.4f} +- "
                    f"{n['u_creep_se'] * mm:.4f} mm/s"
                )
            ),
            "exponential bed-load decay, then a much slower creep decay",
            verdicts.exponential_then_creep(
                [numbers[c.name] for c in CASES], [numbers[c.name]["z_s"] for c in CASES]
            ),
            scale,
            source,
        ),
        claim_row(
            "3c",
            "DEM: the zone beneath the armor is depleted of large grains",
            f"phi_l in the 2 d_s below z_i: {fast['phi_below_start']:.2f} at the start, "
            f"{fast['phi_below_end']:.2f} at the end (u_top 0.08)",
            "almost entirely depleted (Fig. 4C)",
            verdicts.depletion(fast["phi_below_start"], fast["phi_below_end"]),
            scale,
            source,
        ),
        claim_row(
            "3d",
            "DEM: two-stage armoring, a rapid then a slow growth of the armor (Fig. 4D)",
            f"thickness rates {fast['rapid_rate'] * 1e3:.3f} mm/s until t = {fast['t_break']:.2f} s, then "
            f"{fast['slow_rate'] * 1e3:.4f} mm/s: ratio {fast['stage_ratio']:.2f} "
            f"+- {fast['stage_ratio_se']:.2f} (u_top 0.08)",
            "fast segregation, then a slow stage driven by creep",
            verdicts.two_stage(
                scale, fast["rapid_rate"], fast["slow_rate"], fast["stage_ratio"], fast["stage_ratio_se"]
            ),
            scale,
            source,
        ),
        claim_row(
            "4",
            "DEM armor thickness at u_top 0.05 / 0.08 m/s vs the model at 2.7 / 4.1 tau*_cs (Fig. 4D)",
            f"DEM {slow['thickness_end'] * mm:.2f} / {fast['thickness_end'] * mm:.2f} mm at t = {t_end:.2f} "
            "s; "
            "model at the same time " + " / ".join(f"{model_at[c.name] * mm:.2f}" for c in CASES) + " mm",
            "reasonable agreement; thicker at the higher drive",
            verdicts.thickness_vs_model(
                scale, slow["thickness_end"], fast["thickness_end"], model_at[SLOW.name], model_at[FAST.name]
            ),
            scale,
            source + "; model: " + ", ".join(c.model_run for c in CASES),
        ),
        claim_row(
            "4b",
            "DEM: the model calibrated from the run's own kinematics predicts its armor (u_top 0.08)",
            f"thickness RMS {fast['calibrated_rms']:.2f} d_s over the run; the model's rapid/slow "
            f"{fast['calibrated_stage_ratio']:.2f} +- {fast['calibrated_stage_ratio_se']:.2f}",
            "the kinematics of a source, fed to the model, predict its armor (SI 6)",
            verdicts.calibrated_model(
                scale,
                fast["calibrated_rms"],
                fast["calibrated_stage_ratio"],
                fast["calibrated_stage_ratio_se"],
            ),
            scale,
            source + "; model: continuum.calibrate of this run (D_r from S_rn/D_rn = 318)",
        ),
        claim_row(
            "5",
            "MSD: near-surface grains advective at short times, deep grains caged then diffusive (Fig. 2B)",
            f"shortest lag ({msd_hz:g}-Hz frames; "
            f"{'the paper' if abs(msd_hz - 24) < 1e-9 else 'not the paper'}'s 24 Hz): local exponent "
            f"{fast['alpha_shallow_short']:.2f} at depth {fast['depth_shallow'] * mm:.1f} mm, "
            f"{fast['alpha_deep_short']:.2f} at depth {fast['depth_deep'] * mm:.1f} mm; longest lags "
            f"({frame_hz:g}-Hz frames): {fast['alpha_deep_long']:.2f} at depth "
            f"{fast.get('depth_deep_long', fast['depth_deep']) * mm:.1f} mm"
            + (
                f"; the {frame_hz:g}-Hz frames' shortest lag: {fast['frames_alpha_shallow_short']:.2f} "
                f"and {fast['frames_alpha_deep_short']:.2f}"
                if abs(msd_hz - frame_hz) > 1e-9
                else ""
            ),
            "advective near the surface; caged then diffusive in creep",
            verdicts.msd_regimes(
                fast["alpha_shallow_short"], fast["alpha_deep_short"], fast["alpha_deep_long"]
            ),
            scale,
            source,
        ),
        claim_row(
            "6",
            "S_rn/D_rn = Pe (H/d) beta from the measured u_z, D_z and beta",
            f"u_z = {fast['u_z_bedload'] * mm:.3f} mm/s, D_z = {fast['D_z_bedload'] * 1e6:.3f} mm^2/s, "
            f"Pe = {fast['Pe']:.2f}, beta H = {fast['beta_hat']:.1f}: S_rn/D_rn = {fast['ratio']:.0f} "
            f"(tested against the model's {model_ratio:.0f}; the experiment's 140)",
            "318 in the model, 140 from the experiment's Pe",
            verdicts.ratio_vs_model(fast["u_z_bedload"], fast["ratio"], model_ratio),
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
