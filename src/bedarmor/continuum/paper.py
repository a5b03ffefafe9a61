"""The paper's five continuum runs (Table S1), with the unprinted inputs estimated.

Estimates (docs/parameters.md): one shear-independent creep diffusivity D_creep [m^2/s] for all
runs; the creep-zone top z_c is where the bed-load diffusivity of Eq. 3 has decayed to D_creep
(so D_rn is continuous); q = a U_sf (1 - z_c), because a U_sf is the mean large-grain rise speed
inside the bed-load layer while q is the column average of S_rn; S_r = L q / (H <u_x>).
"""

import math
import tomllib
from dataclasses import dataclass
from importlib import resources

import pandas as pd
from scipy.optimize import brentq, minimize_scalar

from bedarmor import physics
from bedarmor.continuum.profiles import bedload_shape, creep_diffusivity, diffusivity_from_ratio
from bedarmor.continuum.settings import ModelParams, RunConfig, Scales, SolverParams
from bedarmor.errors import InputError


def table_s1():
    """Table S1 as a DataFrame: shields_over_critical, beta, U_sf [m/s], u_mean [m/s]."""
    with resources.files("bedarmor.data").joinpath("table_s1.csv").open() as handle:
        return pd.read_csv(handle)


def estimates():
    """The shipped estimates of the unprinted inputs (data/paper_estimates.toml)."""
    return tomllib.loads(resources.files("bedarmor.data").joinpath("paper_estimates.toml").read_text())


@dataclass(frozen=True)
class PaperRun:
    """One of the five runs: its config and the derived quantities the figures need."""

    shields_over_critical: float
    U_sf: float
    q: float  # bulk segregation velocity [m/s]
    h_bl: float  # bed-load thickness H (1 - z_c) [m]
    t_adv: float  # h_bl / (a U_sf) [s]
    config: RunConfig


def creep_top(beta_hat, u_mean, U_sf, a, ratio, D_creep, H, L):
    """z_c_hat where the bed-load diffusivity (Eq. 3, dimensional) equals D_creep [m^2/s], with q = a U_sf (1
    - z_c)."""
    T = L / u_mean

    def mismatch(z_c):
        S_r = L * a * U_sf * (1 - z_c) / (H * u_mean)
        D_r = diffusivity_from_ratio(S_r, beta_hat, ratio)
        return math.log(D_r * H**2 / T * bedload_shape(z_c, beta_hat)) - math.log(D_creep)

    # q -> 0 as z_c -> 1, so the mismatch rises then falls: take the lower (physical) root,
    # where the exponential decay of the bed-load diffusivity meets D_creep.
    peak = minimize_scalar(lambda z: -mismatch(z), bounds=(0.0, 1.0 - 1e-9), method="bounded").x
    if mismatch(peak) < 0:
        raise InputError(
            f"creep_diffusivity = {D_creep:g} m^2/s exceeds the bed-load diffusivity at every depth."
        )
    if mismatch(0.0) >= 0:
        return 0.0
    return brentq(mismatch, 0.0, peak)


def run_name(shields_over_critical):
    """The name of the model run at tau*_s / tau*_cs (its files are NAME.nc and NAME_armor.csv)."""
    return f"shields_{shields_over_critical:.1f}"


def paper_run(row, est, n_cells=None, duration=None, frame_interval=None):
    """PaperRun for one row of Table S1."""
    H, L = physics.BED_HEIGHT, physics.FLUME_LENGTH
    beta_hat, U_sf, u_mean = float(row.beta), float(row.U_sf), float(row.u_mean)
    a, ratio = est["a"], est["ratio"]
    z_c = creep_top(beta_hat, u_mean, U_sf, a, ratio, est["creep_diffusivity"], H, L)
    q = a * U_sf * (1 - z_c)
    S_r = L * q / (H * u_mean)
    scales = Scales(H=H, L=L, u_mean=u_mean)
    duration = duration or est["duration"]
    frame_interval = frame_interval or est["frame_interval"]
    solver = SolverParams(
        t_end=duration / scales.T,
        n_cells=n_cells or est["n_cells"],
        n_out=int(round(duration / frame_interval)) + 1,
        rtol=est["rtol"],
        atol=est["atol"],
    )
    model = ModelParams(
        beta_hat=beta_hat,
        S_r=S_r,
        D_r=diffusivity_from_ratio(S_r, beta_hat, ratio),
        z_c_hat=z_c,
        phi0=est["phi0"],
    )
    name = run_name(row.shields_over_critical)
    h_bl = H * (1 - z_c)
    return PaperRun(
        float(row.shields_over_critical),
        U_sf,
        q,
        h_bl,
        physics.advection_time(h_bl, U_sf, a),
        RunConfig(model, solver, scales, name),
    )


def paper_runs(n_cells=None, duration=None, frame_interval=None):
    """The five PaperRuns in Table S1 order; n_cells, duration [s], frame_interval [s] override the
    estimates."""
    est = estimates()
    return [paper_run(row, est, n_cells, duration, frame_interval) for row in table_s1().itertuples()]


def summary(runs):
    """One row per run: the inputs actually used, dimensional and dimensionless."""
    rows = []
    for run in runs:
        m, s = run.config.model, run.config.scales
        rows.append(
            dict(
                shields_over_critical=run.shields_over_critical,
                beta=m.beta_hat,
                U_sf=run.U_sf,
                u_mean=s.u_mean,
                q=run.q,
                S_r=m.S_r,
                D_r=m.D_r,
                ratio=m.ratio,
                z_c=m.z_c_hat,
                h_bl=run.h_bl,
                h_bl_over_ds=run.h_bl / physics.D_SMALL,
                t_adv=run.t_adv,
                T=s.T,
                D_creep=creep_diffusivity(m.beta_hat, m.D_r, m.z_c_hat) * s.H**2 / s.T,
            )
        )
    return pd.DataFrame(rows)
