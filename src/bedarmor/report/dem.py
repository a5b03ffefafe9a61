"""The DEM part of the reproduction: two driving speeds, their measurements, figures and claims 3-6.

Everything is measured the way the camera measures the experiment: phi_l(z, t) from virtual laser
sheets through the bed (the driven top layer excluded), kinematics from the grains' own tracks.
"""

import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from bedarmor import physics
from bedarmor.dem.run import read_frames, run_dem
from bedarmor.dem.settings import dem_config
from bedarmor.measure import kinematics as kin
from bedarmor.measure.armor import armor_metrics
from bedarmor.measure.concentration import concentration_field, laser_sheet
from bedarmor.report.kinematics import figure_msd, figure_profiles

SPEEDS = {0.05: 2.7, 0.08: 4.1}  # u_top [m/s] and the equivalent tau*_s / tau*_cs (paper)
PRESET = {"tiny": "tiny", "small": "small", "paper": "paper"}
N_SHEETS = 5
ARMOR_SMOOTH = 0.5  # s, running mean of z_sa and z_i (the paper: 8.33 s for 24-Hz video; the DEM runs are seconds long)
ADVECTIVE_EXPONENT = 1.3  # near-surface local MSD exponent at the shortest lag: "approaches ballistic"
CAGED_EXPONENT = 0.8  # deepest bin at the shortest lag: "grows slowly or not at all"
RATIO_DECADE = 10.0  # S_rn/D_rn "same order of magnitude" as the model's 318: within a factor of 10
DEPLETION = 0.03  # phi_l below the armor falls by at least this much to count as depleted


def stage_config(scale, u_top):
    """The DEM settings of one reproduction run: the preset of the scale, frames every 0.01 s.

    Frames 0.01 s apart resolve the short-time MSD (Fig. 2B); at the paper's 24 Hz the near-surface
    vertical motion already looks diffusive in this dry DEM. `small` shears for 5 s.
    """
    values = {"u_top": u_top, "output_interval": 0.01, "restart_interval": 0.5}
    if scale == "small":
        values["shear_time"] = 5.0
    if scale == "paper":
        values.update(output_interval=0.05, restart_interval=2.0)
    return dem_config(values, preset_name=PRESET[scale])


def _run_one(args):
    config, out, progress = args
    run_dem(config, out, resume=(Path(out) / "state.json").exists(), progress=progress)
    return str(out)


def run_dem_stage(out_dir, scale, progress=True, parallel=True):
    """Run (or finish) the two DEM runs; returns {u_top: folder}. Two local processes unless under MPI."""
    jobs = [(stage_config(scale, u), Path(out_dir) / f"u_top_{u:.2f}", progress and not parallel) for u in SPEEDS]
    todo = [job for job in jobs if not (job[1] / "performance.json").exists()]
    if parallel and len(todo) > 1:
        with ProcessPoolExecutor(len(todo)) as pool:
            running = [pool.submit(_run_one, job) for job in todo]
            watch_frames(todo, running, progress)
    else:
        for job in todo:
            _run_one(job)
    return {u: job[1] for u, job in zip(SPEEDS, jobs)}


def watch_frames(jobs, running, progress):
    """A progress bar over the frames the parallel runs have written, until they finish (errors re-raised)."""
    total = sum(int(round(config.shear_time / config.output_interval)) + 1 for config, _, _ in jobs)
    with tqdm(total=total, unit="frame", desc="DEM runs", disable=not progress, mininterval=2.0) as bar:
        while not all(future.done() for future in running):
            written = sum(len(list((Path(out) / "particles").glob("frame-*.parquet"))) for _, out, _ in jobs if (Path(out) / "particles").exists())
            bar.update(written - bar.n)
            bar.set_postfix_str("inserting and settling" if written == 0 else "shearing")
            time.sleep(2.0)
        bar.update(total - bar.n)
    for future in running:
        future.result()


def sheet_section(bed, config, n_sheets=N_SHEETS):
    """The bed's cuts by n_sheets evenly spaced virtual laser sheets, side by side (x shifted by one cell each)."""
    positions = np.linspace(config.d_large, config.width_y - config.d_large, n_sheets)
    return pd.concat([laser_sheet(bed, y0).assign(x=lambda t, k=k: t["x"] + k * config.length_x) for k, y0 in enumerate(positions)],
                     ignore_index=True)


def dem_field(frames, config):
    """phi_l(t, z) of the bed grains and the packing of all grains, from virtual laser sheets.

    z_s is where that packing, averaged over the first 100 s (the whole run here), crosses 0.35
    (SI 2). The driven layer counts for the packing: it is the top of the granular pack, the DEM's
    stand-in for the fluid above the bed; without it the sheared, dilated bed-load layer would sit
    above the surface.
    """
    z_range = (0.0, float(frames["z"].max()) + config.d_large)
    width = N_SHEETS * config.length_x
    pack = concentration_field(sheet_section(frames, config), config.d_small / 2, z_range=z_range, width=width)
    field = concentration_field(sheet_section(frames[~frames["driven"]], config), config.d_small / 2, z_range=z_range, width=width)
    field["packing"] = pack["packing"]
    field.attrs.update(z_s=pack.attrs["z_s"], packing="all grains, driven layer included")
    return field


def analyze_run(folder, config):
    """All measurements of one DEM run, written beside it; returns a dict of numbers and the objects behind them."""
    folder = Path(folder)
    frames = read_frames(folder)
    bed = frames[~frames["driven"]]
    field = dem_field(frames, config)
    field.to_netcdf(folder / "phi_l.nc")
    z_s = field.attrs["z_s"]
    metrics = armor_metrics(field, z_s=z_s, smooth=ARMOR_SMOOTH)
    metrics.to_csv(folder / "armor.csv")
    com = kin.center_of_mass(bed)
    com.to_csv(folder / "com.csv")
    q = kin.segregation_velocity(com, (0.0, 0.25 * com.index.max()))
    late = bed[bed["frame"] >= bed["frame"].max() // 2]
    profiles = kin.velocity_profiles(late, config.d_small / 2, (0.0, z_s))
    profiles.to_csv(folder / "profiles.csv")
    fit = kin.fit_velocity_profile(profiles.index.to_numpy(), profiles["u_x"].to_numpy(), z_s, profiles["u_x_se"].to_numpy())
    edges = np.arange(0.0, z_s + config.d_small, config.d_small)
    msd = kin.msd_by_depth(bed, edges, max_lag=max(bed["frame"].nunique() // 3, 2), z_s=z_s)
    msd.attrs["depth_edges"] = list(edges)
    msd.to_netcdf(folder / "msd.nc")
    bedload = bed[bed["z"] > fit.z_c]
    mean_rise = kin.velocity_profiles(bedload, z_s - fit.z_c, (fit.z_c, z_s))["u_z_l"].iloc[0]
    depth_bl = msd["depth"].values < z_s - fit.z_c
    pooled = msd["msd"].where(msd["n_tracks"] > 0).isel(depth=np.flatnonzero(depth_bl)).mean("depth")
    msd_fit = kin.fit_msd(msd["lag"].values, pooled.values)
    pe = kin.peclet(abs(mean_rise), msd_fit.D_z)
    numbers = {"q": q.value, "q_stderr": q.stderr, "separation_end": float(com["separation"].iloc[-1]), "beta": fit.beta,
               "beta_hat": fit.beta_hat, "z_c": fit.z_c, "z_s": z_s, "rms_log_residual": fit.rms_log_residual,
               "u_z_bedload": float(mean_rise), "D_z_bedload": msd_fit.D_z, "Pe": pe,
               "ratio": kin.bedload_ratio(pe, fit.beta_hat, z_s), "thickness_end": float(metrics["thickness"].iloc[-3:].mean())}
    numbers.update(msd_exponents(msd))
    numbers.update(depletion(field, metrics, config))
    (folder / "measurements.json").write_text(json.dumps(numbers, indent=2))
    figure_profiles(profiles, fit, z_s, folder / "profiles.png")
    figure_msd(msd, folder / "msd.png", z_s - fit.z_c)
    return numbers, field, metrics, profiles, fit, msd, frames


def msd_exponents(msd):
    """Local MSD exponents at the shortest and longest lags, in the shallowest and deepest populated bins."""
    alpha = msd["local_exponent"].where(msd["n_tracks"] >= 5)
    populated = np.flatnonzero(np.isfinite(alpha.values[:, 0]))
    shallow, deep = alpha.isel(depth=populated[0]), alpha.isel(depth=populated[-1])
    return {"alpha_shallow_short": float(shallow[0]), "alpha_deep_short": float(deep[0]),
            "alpha_deep_long": float(np.nanmean(deep.values[-3:])), "depth_shallow": float(msd["depth"][populated[0]]),
            "depth_deep": float(msd["depth"][populated[-1]])}


def depletion(field, metrics, config):
    """phi_l in the 2 d_s just below the armor interface at the end, and in the same layer at the start."""
    z_i = metrics["z_i"].dropna()
    if z_i.empty:
        return {"phi_below_start": np.nan, "phi_below_end": np.nan}
    z = field["z"].values
    layer = (z < z_i.iloc[-1]) & (z > z_i.iloc[-1] - 2 * config.d_small)
    phi = field["phi_l"].values
    return {"phi_below_start": float(np.nanmean(phi[:3, layer])), "phi_below_end": float(np.nanmean(phi[-3:, layer]))}


def figure_map(field, metrics, path, title):
    """Fig. 2C analogue: phi_l(z, t) from the virtual laser sheets, with z_sa and z_i."""
    fig, ax = plt.subplots(figsize=(6, 3.4), constrained_layout=True)
    mesh = ax.pcolormesh(field["t"].values, field["z"].values / physics.D_SMALL, field["phi_l"].values.T, vmin=0, vmax=1, shading="nearest")
    ax.plot(metrics.index, metrics["z_sa"] / physics.D_SMALL, "r--", lw=1, label="$z_{sa}$")
    ax.plot(metrics.index, metrics["z_i"] / physics.D_SMALL, "r:", lw=1.2, label="$z_i$")
    ax.set(xlabel="t [s]", ylabel="z / d_s", title=title)
    ax.legend(fontsize=8, loc="lower right")
    fig.colorbar(mesh, ax=ax, label=r"$\phi_l$")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_snapshots(frames, config, path):
    """Fig. 4B-C analogue: side views (grains within 2 d_l of the mid-plane) at the start and the end of shearing."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 4.6), sharex=True, constrained_layout=True)
    for ax, frame in zip(axes, (frames["frame"].min(), frames["frame"].max())):
        part = frames[(frames["frame"] == frame) & (np.abs(frames["y"] - config.width_y / 2) < config.d_large)]
        x = np.mod(part["x"], config.length_x)
        colours = np.where(part["driven"], "0.4", np.where(part["species"] == "large", "C3", "C0"))
        ax.scatter(x * 1e3, part["z"] * 1e3, s=(part["d"] * 1e3) ** 2 * 9, c=colours, linewidths=0)
        ax.set(aspect="equal", ylabel="z [mm]", title=f"t = {part['t'].iloc[0]:.2f} s (red: large, blue: small, grey: driven layer)")
    axes[-1].set_xlabel("x [mm]")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_thickness(results, model_metrics, path):
    """Fig. 4D analogue: armor thickness vs time, DEM at both speeds and the model at the equivalent stresses."""
    fig, ax = plt.subplots(figsize=(5.5, 3.8), constrained_layout=True)
    for (u_top, metrics), colour in zip(results.items(), ("C0", "C3")):
        ax.plot(metrics.index, metrics["thickness"] / physics.D_SMALL, color=colour, label=f"DEM u_top = {u_top} m/s")
    t_end = max(m.index.max() for m in results.values())
    for (shields, metrics), colour in zip(model_metrics.items(), ("C0", "C3")):
        early = metrics[metrics.index <= max(t_end, 60.0)]
        ax.plot(early.index, early["thickness"] / physics.D_SMALL, color=colour, ls="--", label=f"model {shields} $\\tau^*_{{cs}}$")
    ax.set(xlabel="t [s]", ylabel="armor thickness / d_s", xlim=(0, max(t_end, 1e-9)))
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def claims(numbers, model_metrics, results):
    """Claims 3-6 of the reproduction, verdicts computed from the numbers with the tolerances above."""
    fast, slow = numbers[0.08], numbers[0.05]
    rise = all(n["q"] > 3 * n["q_stderr"] and n["separation_end"] > 0 for n in numbers.values())
    exponential = all(n["beta_hat"] > 1 and n["rms_log_residual"] < 0.5 for n in numbers.values())
    depleted = fast["phi_below_end"] < fast["phi_below_start"] - DEPLETION
    t_end = results[0.08].index.max()
    model_at = {s: float(np.interp(t_end, m.index, m["thickness"])) for s, m in model_metrics.items()}
    ordered = fast["thickness_end"] >= slow["thickness_end"] and fast["thickness_end"] > 0
    msd_ok = fast["alpha_shallow_short"] >= ADVECTIVE_EXPONENT and fast["alpha_deep_short"] <= CAGED_EXPONENT \
        and fast["alpha_deep_long"] > fast["alpha_deep_short"]
    ratio = fast["ratio"]
    mm = 1e3
    return pd.DataFrame([
        dict(id="3a", claim="DEM: large grains rise (Z_CM,l - Z_CM,s grows)",
             measured=", ".join(f"u_top {u}: q = {n['q'] * mm:.3f} +- {n['q_stderr'] * mm:.3f} mm/s, +{n['separation_end'] * mm:.2f} mm" for u, n in numbers.items()),
             paper="large grains rise", holds=bool(rise)),
        dict(id="3b", claim="DEM: streamwise velocity decays roughly exponentially with depth",
             measured=", ".join(f"u_top {u}: beta H = {n['beta_hat']:.1f}, z_c = {n['z_c'] * mm:.1f} mm, rms log residual {n['rms_log_residual']:.2f}" for u, n in numbers.items()),
             paper="exponential bed-load decay, then creep", holds=bool(exponential)),
        dict(id="3c", claim="DEM: the zone beneath the armor is depleted of large grains",
             measured=f"phi_l in the 2 d_s below z_i: {fast['phi_below_start']:.2f} at the start, {fast['phi_below_end']:.2f} at the end (u_top 0.08)",
             paper="depletion beneath the armor (Fig. 4C)", holds=bool(depleted)),
        dict(id="4", claim="DEM armor thickness at u_top 0.05 / 0.08 m/s vs the model at 2.7 / 4.1 tau*_cs (Fig. 4D)",
             measured=f"DEM {slow['thickness_end'] * mm:.2f} / {fast['thickness_end'] * mm:.2f} mm at t = {t_end:.1f} s; model "
                      + " / ".join(f"{v * mm:.2f}" for v in model_at.values()) + " mm",
             paper="reasonable agreement; thicker at the higher drive", holds=bool(ordered)),
        dict(id="5", claim="MSD: near-surface grains advective at short times, deep grains caged then diffusive (Fig. 2B)",
             measured=f"local exponent {fast['alpha_shallow_short']:.2f} at depth {fast['depth_shallow'] * mm:.1f} mm; "
                      f"{fast['alpha_deep_short']:.2f} -> {fast['alpha_deep_long']:.2f} at depth {fast['depth_deep'] * mm:.1f} mm",
             paper="advective near the surface; caged then diffusive in creep", holds=bool(msd_ok)),
        dict(id="6", claim="S_rn/D_rn = Pe (H/d) beta from the measured u_z, D_z and beta",
             measured=f"u_z = {fast['u_z_bedload'] * mm:.3f} mm/s, D_z = {fast['D_z_bedload'] * 1e6:.3f} mm^2/s, Pe = {fast['Pe']:.2f}, "
                      f"beta H = {fast['beta_hat']:.1f}: S_rn/D_rn = {ratio:.0f}",
             paper="140 (experiment), same order as the model's 318", holds=bool(318 / RATIO_DECADE < ratio < 318 * RATIO_DECADE)),
    ])


def reproduce_dem(out_dir, scale, model_dir, progress=True, parallel=True):
    """DEM stage: run, measure, draw; returns (claims table, {u_top: numbers})."""
    out = Path(out_dir) / "dem"
    folders = run_dem_stage(out, scale, progress, parallel)
    numbers, results = {}, {}
    for u_top, folder in folders.items():
        config = stage_config(scale, u_top)
        n, field, metrics, profiles, fit, msd, frames = analyze_run(folder, config)
        numbers[u_top], results[u_top] = n, metrics
        if u_top == 0.08:
            figure_map(field, metrics, Path(out_dir) / "fig2C_dem_concentration_map.png", "DEM, u_top = 0.08 m/s (laser sheets)")
            figure_profiles(profiles, fit, n["z_s"], Path(out_dir) / "fig2A_dem_velocity_profiles.png")
            figure_msd(msd, Path(out_dir) / "fig2B_dem_msd_by_depth.png", n["z_s"] - fit.z_c)
            figure_snapshots(frames, config, Path(out_dir) / "fig4BC_dem_snapshots.png")
    model = {s: pd.read_csv(Path(model_dir) / f"shields_{s}_armor.csv", index_col="t") for s in SPEEDS.values()}
    figure_thickness(results, model, Path(out_dir) / "fig4D_armor_thickness_dem_vs_model.png")
    return claims(numbers, model, results), numbers
