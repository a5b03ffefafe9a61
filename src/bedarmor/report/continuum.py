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
from bedarmor.continuum.paper import estimates, paper_run, paper_runs, summary, table_s1
from bedarmor.errors import InputError
from bedarmor.measure.armor import armor_metrics
from bedarmor.report import verdicts
from bedarmor.report.verdicts import RAPID_WINDOW, SLOW_WINDOW, claim_row

SOURCE = "continuum model: Table S1 + estimates (docs/parameters.md)"
CREEP_FACTORS = (0.1, 1.0, 10.0)  # the sensitivity of the model-consistency claims to D_creep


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


def solve_all(runs, progress=True):
    """(fields, metrics) of PaperRuns, metrics with t/t_adv."""
    fields, metrics = [], []
    for paper in tqdm(runs, desc="continuum runs", unit="run", disable=not progress):
        field = run(paper.config)
        fields.append(field)
        metrics.append(armor_metrics(field, t_adv=paper.t_adv))
    return fields, metrics


def run_all(out_dir, n_cells=None, duration=None, frame_interval=None, progress=True):
    """Solve the five runs; write their fields (NetCDF) and metrics (CSV); return (runs, fields, metrics)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = paper_runs(n_cells=n_cells, duration=duration, frame_interval=frame_interval)
    fields, metrics = [], []
    for paper in tqdm(runs, desc="continuum runs", unit="run", disable=not progress):
        field = run(paper.config)
        field.attrs.update(shields_over_critical=paper.shields_over_critical, t_adv=paper.t_adv, q=paper.q)
        field.to_netcdf(out_dir / f"{paper.config.name}.nc")
        table = armor_metrics(field, t_adv=paper.t_adv)
        table.to_csv(out_dir / f"{paper.config.name}_armor.csv")
        fields.append(field)
        metrics.append(table)
    summary(runs).to_csv(out_dir / "runs.csv", index=False)
    return runs, fields, metrics


def stage_numbers(metrics):
    """(rapid rates, slow rates [m/s], 1/e crossings [t/t_adv]) of the five runs' metrics."""
    rapid = np.array([stage_rate(m, RAPID_WINDOW) for m in metrics])
    slow = np.array([stage_rate(m, SLOW_WINDOW) for m in metrics])
    return rapid, slow, np.array([e_folding_time(m) for m in metrics])


def claims(runs, metrics, scale="small"):
    """The paper's continuum claims, each with the measured number and a computed verdict.

    1b and 2 are labelled model consistency: one estimated creep diffusivity sets z_c, q and t_adv
    of all five runs, so they test the model's arithmetic; the sensitivity table shows how they move.
    """
    rapid, slow, crossings = stage_numbers(metrics)
    hour = 3600.0
    rows = [
        claim_row(
            "1a",
            "Rapid first stage (1e2-1e3 s) whose rate rises with Shields number",
            "rates " + ", ".join(f"{r / physics.D_SMALL * hour:.2f}" for r in rapid) + " d_s/h",
            "rate strongly Shields-dependent (round 3: rising, and >= 3x from 2.7 to 4.7 tau*_cs)",
            verdicts.rapid_stage(rapid, [run.shields_over_critical for run in runs]),
            scale,
            SOURCE,
        ),
        claim_row(
            "1b",
            "Model consistency: slow second stage, rate nearly the same for all five",
            "rates "
            + ", ".join(f"{s / physics.D_SMALL * hour:.3f}" for s in slow)
            + f" d_s/h (max/min {slow.max() / slow.min():.2f})",
            "insensitive to Shields number",
            verdicts.slow_stage(rapid, slow),
            scale,
            SOURCE + "; one estimated D_creep for all five",
        ),
        claim_row(
            "2",
            "Model consistency: J/J(0) falls to 1/e at t/t_adv of order 1 for all five",
            "t/t_adv = "
            + ", ".join(f"{c:.2f}" for c in crossings)
            + f" (max/min {np.nanmax(crossings) / np.nanmin(crossings):.2f})",
            "O(1), curves collapse",
            verdicts.collapse(crossings),
            scale,
            SOURCE + "; one estimated D_creep for all five",
        ),
    ]
    return pd.DataFrame(rows)


def creep_sensitivity(n_cells=None, factors=CREEP_FACTORS):
    """The five runs with D_creep x factor: z_c, t_adv, stage rates and 1/e crossings, one row per run.

    A run for which D_creep exceeds the bed-load diffusivity at every depth has no creep zone and
    no row values (NaN), with the reason in `note`.
    """
    base = estimates()["creep_diffusivity"]
    rows = []
    for factor in factors:
        est = {**estimates(), "creep_diffusivity": base * factor}
        for row in table_s1().itertuples():
            entry = dict(
                D_creep_factor=factor, D_creep=base * factor, shields_over_critical=row.shields_over_critical
            )
            try:
                paper = paper_run(row, est, n_cells=n_cells)
            except InputError:
                rows.append(
                    {**entry, "note": "D_creep above the bed-load diffusivity everywhere: no creep zone"}
                )
                continue
            (_,), (metrics,) = solve_all([paper], progress=False)
            (rapid,), (slow,), (crossing,) = stage_numbers([metrics])
            rows.append(
                {
                    **entry,
                    "z_c_hat": paper.config.model.z_c_hat,
                    "t_adv": paper.t_adv,
                    "rapid_rate_ds_per_h": rapid / physics.D_SMALL * 3600,
                    "slow_rate_ds_per_h": slow / physics.D_SMALL * 3600,
                    "crossing_t_over_t_adv": crossing,
                    "note": "",
                }
            )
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
    c.set(
        xscale="log",
        yscale="log",
        xlabel="$t/t_{adv}$",
        ylabel="J/J(0), J(0) = first armored sample",
        title="C",
        ylim=(1e-4, 2),
    )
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


def reproduce_continuum(out_dir, scale="small", progress=True):
    """Run the five paper runs and write fields, metrics, figures and the claims table into out_dir."""
    out_dir = Path(out_dir)
    n_cells = n_cells_for(scale)
    runs, fields, metrics = run_all(out_dir / "continuum", n_cells=n_cells, progress=progress)
    figure_maps(runs, fields, out_dir / "fig2D_S4-S8C_concentration_maps.png")
    figure_armor(runs, metrics, out_dir / "fig3_armor_thickness_flux_collapse.png")
    figure_profiles(runs, fields, out_dir / "figS4D_coefficient_profiles.png")
    table = claims(runs, metrics, scale)
    table.to_csv(out_dir / "continuum_claims.csv", index=False)
    creep_sensitivity(n_cells).to_csv(out_dir / "continuum" / "creep_sensitivity.csv", index=False)
    return table


def n_cells_for(scale):
    """Finite-volume cells of the paper runs at a reproduction scale (None: the estimates' 200)."""
    return 400 if scale == "paper" else None
