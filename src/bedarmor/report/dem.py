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
from bedarmor.continuum.paper import estimates, run_name
from bedarmor.dem.batch import run_many
from bedarmor.dem.run import read_frames
from bedarmor.dem.settings import dem_config
from bedarmor.dem.sheets import sheet_field
from bedarmor.measure import kinematics as kin
from bedarmor.measure.armor import armor_metrics, depletion_below
from bedarmor.report.kinematics import figure_msd, figure_profiles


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
PRESET = {"tiny": "tiny", "small": "small", "paper": "paper"}
ARMOR_SMOOTH = (
    0.5  # s, running mean of z_sa and z_i (the paper: 8.33 s for 24-Hz video; the DEM runs are seconds long)
)
ADVECTIVE_EXPONENT = 1.3  # near-surface local MSD exponent at the shortest lag: "approaches ballistic"
CAGED_EXPONENT = 0.8  # deepest bin at the shortest lag: "grows slowly or not at all"
RATIO_DECADE = 10.0  # S_rn/D_rn "same order of magnitude" as the model's 318: within a factor of 10
DEPLETION = 0.03  # phi_l below the armor falls by at least this much to count as depleted


def stage_config(scale, case):
    """The DEM settings of one reproduction run: the preset of the scale, frames every 0.01 s.

    Frames 0.01 s apart resolve the short-time MSD (Fig. 2B); at the paper's 24 Hz the near-surface
    vertical motion already looks diffusive in this dry DEM. `small` shears for 5 s.
    """
    values = {"u_top": case.u_top, "output_interval": 0.01, "restart_interval": 0.5}
    if scale == "small":
        values["shear_time"] = 5.0
    if scale == "paper":
        values.update(output_interval=0.05, restart_interval=2.0)
    return dem_config(values, preset_name=PRESET[scale])


def run_dem_stage(out_dir, scale, progress=True, parallel=True):
    """Run (or finish) both cases; returns {case name: folder}. Two local processes unless under MPI."""
    folders = {case.name: Path(out_dir) / case.name for case in CASES}
    run_many([(stage_config(scale, case), folders[case.name]) for case in CASES], progress, parallel)
    return folders


def analyze_run(folder, config):
    """All measurements of one DEM run, written beside it; returns (numbers, field, metrics, kinematics,
    frames)."""
    folder = Path(folder)
    frames = read_frames(folder)
    bed = frames[~frames["driven"]]
    field = sheet_field(frames, config)
    field.to_netcdf(folder / "phi_l.nc")
    z_s = field.attrs["z_s"]
    metrics = armor_metrics(field, z_s=z_s, smooth=ARMOR_SMOOTH)
    metrics.to_csv(folder / "armor.csv")
    late_start = float(bed.loc[bed["frame"] == bed["frame"].max() // 2, "t"].iloc[0])
    result = kin.analyze(
        bed,
        z_s,
        dz=config.d_small / 2,
        depth_step=config.d_small,
        max_lag=max(bed["frame"].nunique() // 3, 2),
        z_bottom=0.0,
        profile_start=late_start,
    )
    result.com.to_csv(folder / "com.csv")
    result.profiles.to_csv(folder / "profiles.csv")
    result.msd.to_netcdf(folder / "msd.nc")
    numbers = {
        **result.summary(),
        "thickness_end": float(metrics["thickness"].iloc[-3:].mean()),
        **depletion_below(field, metrics, 2 * config.d_small),
    }
    (folder / "measurements.json").write_text(json.dumps(numbers, indent=2))
    figure_profiles(result.profiles, result.fit, z_s, folder / "profiles.png")
    figure_msd(result.msd, folder / "msd.png", z_s - result.fit.z_c)
    return numbers, field, metrics, result, frames


def figure_map(field, metrics, path, title):
    """Fig. 2C analogue: phi_l(z, t) from the virtual laser sheets, with z_sa and z_i."""
    fig, ax = plt.subplots(figsize=(6, 3.4), constrained_layout=True)
    mesh = ax.pcolormesh(
        field["t"].values,
        field["z"].values / physics.D_SMALL,
        field["phi_l"].values.T,
        vmin=0,
        vmax=1,
        shading="nearest",
    )
    ax.plot(metrics.index, metrics["z_sa"] / physics.D_SMALL, "r--", lw=1, label="$z_{sa}$")
    ax.plot(metrics.index, metrics["z_i"] / physics.D_SMALL, "r:", lw=1.2, label="$z_i$")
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


def claims(numbers, model_metrics, results):
    """Claims 3-6 of the reproduction, verdicts computed from the numbers with the tolerances above."""
    fast, slow = numbers[FAST.name], numbers[SLOW.name]
    rise = all(n["q"] > 3 * n["q_stderr"] and n["separation_end"] > 0 for n in numbers.values())
    exponential = all(n["beta_hat"] > 1 and n["rms_log_residual"] < 0.5 for n in numbers.values())
    depleted = fast["phi_below_end"] < fast["phi_below_start"] - DEPLETION
    t_end = results[FAST.name].index.max()
    model_at = {
        c.name: float(np.interp(t_end, model_metrics[c.name].index, model_metrics[c.name]["thickness"]))
        for c in CASES
    }
    ordered = fast["thickness_end"] >= slow["thickness_end"] and fast["thickness_end"] > 0
    msd_ok = (
        fast["alpha_shallow_short"] >= ADVECTIVE_EXPONENT
        and fast["alpha_deep_short"] <= CAGED_EXPONENT
        and fast["alpha_deep_long"] > fast["alpha_deep_short"]
    )
    ratio = fast["ratio"]
    model_ratio = estimates()["ratio"]
    mm = 1e3
    return pd.DataFrame(
        [
            dict(
                id="3a",
                claim="DEM: large grains rise (Z_CM,l - Z_CM,s grows)",
                measured=", ".join(
                    f"u_top {c.u_top}: q = {numbers[c.name]['q'] * mm:.3f} +- "
                    f"{numbers[c.name]['q_stderr'] * mm:.3f} mm/s, "
                    f"+{numbers[c.name]['separation_end'] * mm:.2f} mm"
                    for c in CASES
                ),
                paper="large grains rise",
                holds=bool(rise),
            ),
            dict(
                id="3b",
                claim="DEM: streamwise velocity decays roughly exponentially with depth",
                measured=", ".join(
                    f"u_top {c.u_top}: beta H = {numbers[c.name]['beta_hat']:.1f}, z_c = "
                    f"{numbers[c.name]['z_c'] * mm:.1f} mm, "
                    f"rms log residual {numbers[c.name]['rms_log_residual']:.2f}"
                    for c in CASES
                ),
                paper="exponential bed-load decay, then creep",
                holds=bool(exponential),
            ),
            dict(
                id="3c",
                claim="DEM: the zone beneath the armor is depleted of large grains",
                measured=f"phi_l in the 2 d_s below z_i: {fast['phi_below_start']:.2f} at the start, "
                f"{fast['phi_below_end']:.2f} at the end (u_top 0.08)",
                paper="depletion beneath the armor (Fig. 4C)",
                holds=bool(depleted),
            ),
            dict(
                id="4",
                claim="DEM armor thickness at u_top 0.05 / 0.08 m/s vs the model at 2.7 / 4.1 tau*_cs (Fig. "
                "4D)",
                measured=f"DEM {slow['thickness_end'] * mm:.2f} / {fast['thickness_end'] * mm:.2f} mm at t "
                f"= {t_end:.1f} s; model " + " / ".join(f"{v * mm:.2f}" for v in model_at.values()) + " mm",
                paper="reasonable agreement; thicker at the higher drive",
                holds=bool(ordered),
            ),
            dict(
                id="5",
                claim="MSD: near-surface grains advective at short times, deep grains caged then diffusive "
                "(Fig. 2B)",
                measured=f"local exponent {fast['alpha_shallow_short']:.2f} at depth "
                f"{fast['depth_shallow'] * mm:.1f} mm; "
                f"{fast['alpha_deep_short']:.2f} -> {fast['alpha_deep_long']:.2f} at depth "
                f"{fast['depth_deep'] * mm:.1f} mm",
                paper="advective near the surface; caged then diffusive in creep",
                holds=bool(msd_ok),
            ),
            dict(
                id="6",
                claim="S_rn/D_rn = Pe (H/d) beta from the measured u_z, D_z and beta",
                measured=f"u_z = {fast['u_z_bedload'] * mm:.3f} mm/s, D_z = {fast['D_z_bedload'] * 1e6:.3f} "
                f"mm^2/s, Pe = {fast['Pe']:.2f}, "
                f"beta H = {fast['beta_hat']:.1f}: S_rn/D_rn = {ratio:.0f}",
                paper="140 (experiment), same order as the model's 318",
                holds=bool(model_ratio / RATIO_DECADE < ratio < model_ratio * RATIO_DECADE),
            ),
        ]
    )


def reproduce_dem(out_dir, scale, model_dir, progress=True, parallel=True):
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
                kinematics.msd, Path(out_dir) / "fig2B_dem_msd_by_depth.png", n["z_s"] - kinematics.fit.z_c
            )
            figure_snapshots(frames, config, Path(out_dir) / "fig4BC_dem_snapshots.png")
    model = {
        case.name: pd.read_csv(Path(model_dir) / f"{case.model_run}_armor.csv", index_col="t")
        for case in CASES
    }
    figure_thickness(results, model, Path(out_dir) / "fig4D_armor_thickness_dem_vs_model.png")
    return claims(numbers, model, results), numbers
