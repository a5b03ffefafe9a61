"""The continuum part of the reproduction: the five Table S1 runs, their figures and claims."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from bedarmor import physics
from bedarmor.continuum.model import run
from bedarmor.continuum.paper import paper_runs, summary
from bedarmor.measure.armor import armor_metrics

RAPID_WINDOW = (1e2, 1e3)  # s, the paper's rapid stage
SLOW_WINDOW = (2e4, 8.64e4)  # s, late in the 24-h runs
SLOW_SPREAD_TOLERANCE = 1.5  # slow-stage rates "nearly the same": max/min below this
COLLAPSE_RANGE = (0.1, 10.0)  # "of order 1" for t/t_adv at J/J(0) = 1/e


def stage_rate(metrics, window):
    """Mean growth rate of the armor thickness over a time window [m/s] (endpoint difference)."""
    t = metrics.index.to_numpy()
    thickness = metrics["thickness"].to_numpy()
    start, end = np.interp(window, t, thickness)
    return (end - start) / (window[1] - window[0])


def e_folding_time(metrics):
    """First t/t_adv at which J/J(0) has fallen below 1/e (NaN if it never does)."""
    ratio = metrics["J_over_J0"].to_numpy()
    below = np.flatnonzero(np.isfinite(ratio) & (ratio < 1 / np.e))
    return float(metrics["t_over_t_adv"].to_numpy()[below[0]]) if below.size else float("nan")


def run_all(out_dir, n_cells=None, duration=None, frame_interval=None):
    """Solve the five runs; write their fields (NetCDF) and metrics (CSV); return (runs, fields, metrics)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = paper_runs(n_cells=n_cells, duration=duration, frame_interval=frame_interval)
    fields, metrics = [], []
    for paper in tqdm(runs, desc="continuum runs", unit="run"):
        field = run(paper.config)
        field.attrs.update(shields_over_critical=paper.shields_over_critical, t_adv=paper.t_adv, q=paper.q)
        field.to_netcdf(out_dir / f"{paper.config.name}.nc")
        table = armor_metrics(field, t_adv=paper.t_adv)
        table.to_csv(out_dir / f"{paper.config.name}_armor.csv")
        fields.append(field)
        metrics.append(table)
    summary(runs).to_csv(out_dir / "runs.csv", index=False)
    return runs, fields, metrics


def claims(runs, metrics):
    """The paper's continuum claims, each with the measured number and a computed verdict."""
    rapid = np.array([stage_rate(m, RAPID_WINDOW) for m in metrics])
    slow = np.array([stage_rate(m, SLOW_WINDOW) for m in metrics])
    crossings = np.array([e_folding_time(m) for m in metrics])
    hour = 3600.0
    rows = [
        dict(
            id="1a",
            claim="Rapid first stage (1e2-1e3 s) whose rate rises with Shields number",
            measured="rates " + ", ".join(f"{r / physics.D_SMALL * hour:.2f}" for r in rapid) + " d_s/h",
            paper="rate strongly Shields-dependent",
            holds=bool(np.all(np.diff(rapid) > 0)),
        ),
        dict(
            id="1b",
            claim="Slow second stage, rate nearly the same for all five",
            measured="rates "
            + ", ".join(f"{s / physics.D_SMALL * hour:.3f}" for s in slow)
            + f" d_s/h (max/min {slow.max() / slow.min():.2f})",
            paper="insensitive to Shields number",
            holds=bool(
                slow.min() > 0
                and slow.max() / slow.min() < SLOW_SPREAD_TOLERANCE
                and np.all(rapid > 10 * slow)
            ),
        ),
        dict(
            id="2",
            claim="J/J(0) falls to 1/e at t/t_adv of order 1 for all five",
            measured="t/t_adv = " + ", ".join(f"{c:.2f}" for c in crossings),
            paper="O(1), curves collapse",
            holds=bool(np.all((crossings > COLLAPSE_RANGE[0]) & (crossings < COLLAPSE_RANGE[1]))),
        ),
    ]
    return pd.DataFrame(rows)


def _label(paper):
    return f"{paper.shields_over_critical:.1f} $\\tau^*_{{cs}}$"


def figure_maps(runs, fields, path):
    """phi_l(z, t) maps of all five runs (Fig. 2D and S4-S8 C), log time axis."""
    fig, axes = plt.subplots(
        1, len(runs), figsize=(3.2 * len(runs), 3.2), sharey=True, constrained_layout=True
    )
    for ax, paper, field in zip(np.atleast_1d(axes), runs, fields):
        t = field["t"].values[1:]
        mesh = ax.pcolormesh(
            t,
            field["z"].values / physics.D_SMALL,
            field["phi_l"].values[1:].T,
            vmin=0,
            vmax=1,
            cmap="viridis",
            shading="nearest",
        )
        ax.set_xscale("log")
        ax.set_title(_label(paper))
        ax.set_xlabel("t [s]")
    np.atleast_1d(axes)[0].set_ylabel("z / d_s")
    fig.colorbar(mesh, ax=axes, label="$\\phi_l$")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_armor(runs, metrics, path):
    """Fig. 3A-C: thickness, J/A and J/J(0) against t/t_adv for the five runs."""
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    for paper, m in zip(runs, metrics):
        t = m.index.to_numpy()
        a.plot(t, m["thickness"] / physics.D_SMALL, label=_label(paper))
        b.plot(t, m["J_per_A"], label=_label(paper))
        c.plot(m["t_over_t_adv"], m["J_over_J0"], label=_label(paper))
    a.set(xscale="log", xlabel="t [s]", ylabel="armor thickness $(z_{sa}-z_i)/d_s$", title="A")
    b.set(xscale="log", yscale="log", xlabel="t [s]", ylabel="J/A [m/s]", title="B")
    c.axhline(1 / np.e, color="k", lw=0.8, ls="--")
    c.set(xscale="log", yscale="log", xlabel="$t/t_{adv}$", ylabel="J/J(0)", title="C", ylim=(1e-4, 2))
    a.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_profiles(runs, fields, path):
    """Fig. S4 D analogue: S_rn and D_rn against z_hat for the five runs."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(8, 3.8), sharey=True, constrained_layout=True)
    for paper, field in zip(runs, fields):
        z_hat = field["z_face"].values / paper.config.scales.H
        a.plot(field["S_rn"].values, z_hat, label=_label(paper))
        b.semilogx(field["D_rn"].values, z_hat)
    a.set(xlabel="$S_{rn}$", ylabel="$\\hat z$")
    b.set(xlabel="$D_{rn}$")
    a.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reproduce_continuum(out_dir, scale="small"):
    """Run the five paper runs and write fields, metrics, figures and the claims table into out_dir."""
    out_dir = Path(out_dir)
    n_cells = None if scale == "small" else 400
    runs, fields, metrics = run_all(out_dir / "continuum", n_cells=n_cells)
    figure_maps(runs, fields, out_dir / "fig2D_S4-S8C_concentration_maps.png")
    figure_armor(runs, metrics, out_dir / "fig3_armor_thickness_flux_collapse.png")
    figure_profiles(runs, fields, out_dir / "figS4D_coefficient_profiles.png")
    table = claims(runs, metrics)
    table.to_csv(out_dir / "continuum_claims.csv", index=False)
    return table
