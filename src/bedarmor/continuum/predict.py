"""Armor at a drive never run (issue 32): the model config for a drive u_top from laws fitted to the
kinematics of a study's runs (every speed and seed), with the band the laws' errors give.

The laws, in SI, from each run's calibration (`calibrate.dimensional_kinematics` of its joined
model_calibrated.toml), each with the scatter between the runs as its error:

- q = a u_top and <u_x> = c u_top: the bed-load advection scales with the granular shear rate, and
  the shear rate with the drive (through the origin: no drive, no shear); least squares;
- beta and z_c: straight lines in u_top through the speeds' means (smooth in the drive: Table S1's
  beta and the creep zone move with the Shields number), least squares over the runs;
- the creep diffusivity D(depth): independent of the drive (creep is not driven by the bed load's
  shear), the log-mean over every run at each depth all of them cover;
- the top H and the first profile phi0: the bed as prepared, the same for every drive (means);
- D_r from S_rn/D_rn (the paper's 318);
- the bed surface's velocity U_s = s u_top (each run's velocity fit; through the origin), for a
  drive given as a Shields number: the paper matched its DEM to its experiments by "adjusting the
  velocity of surface grains", so tau*_s / tau*_cs maps to Table S1's U_sf (log-linear between its
  rows) and U_sf to the u_top whose U_s it is (`drive_for_shields`).

The band: the model run at N_BAND parameter sets drawn from the laws' errors (normal, independent),
its 16th and 84th percentiles at each time.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.continuum.calibrate import dimensional_kinematics
from bedarmor.continuum.paper import estimates
from bedarmor.continuum.profiles import diffusivity_from_ratio
from bedarmor.continuum.settings import config_from_dict, depth_profile, load_config
from bedarmor.errors import InputError

N_BAND = 24  # parameter sets drawn from the laws' errors for the band
DURATION = 60.0  # s, the prediction's span (the study's runs' span)
LAW_KEYS = ("q", "u_mean", "beta", "z_c")


@dataclasses.dataclass
class Laws:
    """The kinematics laws of a study: {key: (coefficients, covariance, form)}, the creep profile
    (depth [m], D [m^2/s]), the mean top H [m] and phi0 profile (z_hat, phi), the speeds' range."""

    laws: dict
    creep: tuple | None
    surface: tuple | None
    H: float
    phi0: tuple
    speeds: tuple
    residuals: dict

    def value(self, key, u_top, coefficients=None):
        """A law's value at u_top [m/s] (at other coefficients where given)."""
        c = self.laws[key][0] if coefficients is None else coefficients
        return float(c[0] * u_top) if self.laws[key][2] == "proportional" else float(c[0] + c[1] * u_top)


def study_runs(study):
    """(u_top, calibrated RunConfig, the bed surface's velocity U_s [m/s] or None) of every run of a
    study folder with a calibration (U_s from its joined kinematics' velocity fit)."""
    study = Path(study)
    numbers = study / "numbers.csv"
    if not study.is_dir():
        raise InputError(
            f"{str(study)!r} is not a study folder (give the folder `bedarmor dem study` wrote)."
        )
    if not numbers.exists():
        raise InputError(f"{str(study)!r} is not a joined study (no numbers.csv); join it first (--join).")
    table = pd.read_csv(numbers)
    runs = []
    for row in table.itertuples():
        toml = study / "runs" / row.run / "joined" / "model_calibrated.toml"
        if toml.exists():
            runs.append((float(row.u_top), load_config(toml), surface_velocity(toml.parent)))
    if len({u for u, *_ in runs}) < 2:
        raise InputError(
            f"{str(study)!r} has calibrated runs at fewer than two speeds; laws need two or more."
        )
    return runs


def surface_velocity(joined):
    """U_s [m/s] of a joined run's accepted velocity fit (kinematics/velocity_fit.json), else None."""
    from bedarmor.fileio import read_json

    path = Path(joined) / "kinematics" / "velocity_fit.json"
    if not path.exists():
        return None
    fit = read_json(path, what="a run's velocity fit")
    value = fit.get("U_s")
    ok = fit.get("accepted") and isinstance(value, (int, float)) and np.isfinite(value) and value > 0
    return float(value) if ok else None


def fit_law(u, y, form):
    """(coefficients, covariance, residuals) of y(u): proportional (y = a u) or line (y = b + m u)."""
    u, y = np.asarray(u, float), np.asarray(y, float)
    design = u[:, None] if form == "proportional" else np.column_stack([np.ones_like(u), u])
    coefficients, *_ = np.linalg.lstsq(design, y, rcond=None)
    residuals = y - design @ coefficients
    dof = max(y.size - design.shape[1], 1)
    covariance = np.linalg.pinv(design.T @ design) * (residuals @ residuals) / dof
    return coefficients, covariance, residuals


def study_laws(study) -> Laws:
    """The kinematics laws of a study (module docstring)."""
    runs = study_runs(study)
    u = np.array([speed for speed, *_ in runs])
    measured = [dimensional_kinematics(config) for _, config, _ in runs]
    laws, residuals = {}, {}
    for key in LAW_KEYS:
        form = "proportional" if key in ("q", "u_mean") else "line"
        coefficients, covariance, res = fit_law(u, [m[key] for m in measured], form)
        laws[key], residuals[key] = (coefficients, covariance, form), res
    creeps = [m["creep"] for m in measured if m["creep"] is not None]
    creep = None
    if creeps:
        low, high = max(c[0].min() for c in creeps), min(c[0].max() for c in creeps)
        depths = np.linspace(high, low, 12) if high > low else np.array([high])
        logs = [np.interp(depths, c[0][::-1], np.log(c[1][::-1])) for c in creeps]
        creep = (depths, np.exp(np.mean(logs, axis=0)))
    grid = np.linspace(0.0, 1.0, 41)
    phi0 = np.mean([profile_at(config.model.phi0, grid) for _, config, _ in runs], axis=0)
    H = float(np.mean([config.scales.H for _, config, _ in runs]))
    surfaces = [(speed, U_s) for speed, _, U_s in runs if U_s is not None]
    surface = None
    if len({speed for speed, _ in surfaces}) >= 2:
        surface = fit_law(*zip(*surfaces), "proportional")[:2]
    return Laws(laws, creep, surface, H, (grid, phi0), (float(u.min()), float(u.max())), residuals)


def model_at(laws, u_top, values=None, L=1.0, duration=DURATION, n_cells=200, n_out=201, ratio=None):
    """The RunConfig at a drive u_top [m/s] from the laws (or from `values`, {key: SI value})."""
    values = values or {key: laws.value(key, u_top) for key in LAW_KEYS}
    if not (values["q"] > 0 and values["u_mean"] > 0 and values["beta"] > 0):
        raise InputError(f"the laws give no rising large grains or no motion at u_top = {u_top:g} m/s.")
    H = laws.H
    T = L / values["u_mean"]
    beta_hat, z_c_hat = values["beta"] * H, float(np.clip(values["z_c"] / H, 0.0, 1.0))
    S_r = L * values["q"] / (H * values["u_mean"])
    used_ratio = estimates()["ratio"] if ratio is None else ratio
    model = {
        "beta_hat": beta_hat,
        "S_r": S_r,
        "D_r": diffusivity_from_ratio(S_r, beta_hat, used_ratio),
        "z_c_hat": z_c_hat,
        "phi0": depth_profile(laws.phi0[0], laws.phi0[1], "phi", (0.0, 1.0), "the study's first profile"),
    }
    if laws.creep is not None:
        depths, D = laws.creep
        model["D_creep"] = depth_profile(1.0 - depths / H, D * T / H**2, "D_rn", (0.0, None), "creep law")
    config = config_from_dict(
        {
            "model": model,
            "solver": {"t_end": duration / T, "n_cells": n_cells, "n_out": n_out},
            "scales": {"H": H, "L": L, "u_mean": values["u_mean"]},
        },
        name="predicted",
    )
    notes = {
        "predicted": f"u_top = {u_top:g} m/s from the kinematics laws of a study (continuum/predict.py)",
        "laws": "; ".join(f"{k} = {values[k]:.4g}" for k in LAW_KEYS),
    }
    return dataclasses.replace(config, notes=notes)


def check_drive(laws, u_top, extrapolate=False):
    """One sentence for a drive that is not positive, or outside the study's speeds (unless asked)."""
    if not (np.isfinite(u_top) and u_top > 0):
        raise InputError(f"--u-top must be a positive drive in m/s (got {u_top:g}).")
    low, high = laws.speeds
    if not low <= u_top <= high and not extrapolate:
        raise InputError(
            f"u_top = {u_top:g} m/s lies outside the study's speeds ({low:g}-{high:g} m/s); give "
            "--extrapolate to predict there anyway."
        )


def shields_surface_velocity(shields):
    """Table S1's surface velocity U_sf [m/s] at tau*_s / tau*_cs = shields, log-linear between its
    rows (U_sf spans a decade there); one sentence outside its 2.7-4.7."""
    from bedarmor.continuum.paper import table_s1

    table = table_s1().sort_values("shields_over_critical")
    x, U = table["shields_over_critical"].to_numpy(float), table["U_sf"].to_numpy(float)
    if not (np.isfinite(shields) and x[0] <= shields <= x[-1]):
        raise InputError(
            f"--shields {shields:g} lies outside Table S1's {x[0]:g}-{x[-1]:g} tau*_cs, where the paper "
            "gives no surface velocity; give the drive as --u-top."
        )
    return float(np.exp(np.interp(shields, x, np.log(U))))


def drive_for_shields(laws, shields):
    """(u_top [m/s], U_sf [m/s]): the drive whose bed surface moves at Table S1's U_sf for the Shields
    number `shields` (in tau*_cs), by the study's law U_s = s u_top."""
    U_sf = shields_surface_velocity(shields)
    if laws.surface is None:
        raise InputError(
            "the study's runs give no accepted velocity fit at two speeds, so its surface velocity law "
            "is unknown and --shields cannot be mapped to a drive; give --u-top."
        )
    return U_sf / float(laws.surface[0][0]), U_sf


def predict_model(study, u_top=None, *, shields=None, extrapolate=False, band=N_BAND, seed=0) -> tuple:
    """The model at a drive u_top [m/s] from a study's kinematics laws (module docstring).

    Parameters
    ----------
    study : path
        A joined `bedarmor dem study` folder (numbers.csv, runs/*/joined/model_calibrated.toml) with
        runs at two or more speeds.
    u_top : float
        The drive: the top layer's speed [m/s], inside the study's speeds unless `extrapolate`.
    shields : float, optional
        The drive as a Shields number tau*_s / tau*_cs instead (`drive_for_shields`; Table S1's
        2.7-4.7): the u_top whose bed surface moves at Table S1's U_sf.
    extrapolate : bool
        Allow a drive outside the study's speeds (the config's notes then say so).
    band : int
        Runs at parameters drawn from the laws' errors for the band.
    seed : int
        Seed of those draws.

    Returns
    -------
    (RunConfig, DataFrame, DataFrame)
        The config, its armor metrics (indexed by t [s]) and the band: the 16th and 84th percentiles
        of the thickness and the solid-equivalent thickness [m] at each time.
    """
    from bedarmor.continuum.model import run as run_model
    from bedarmor.measure.armor import armor_metrics

    laws = study_laws(study)
    if (u_top is None) == (shields is None):
        raise InputError("give the drive as either u_top or shields, not both or neither.")
    notes = {}
    if shields is not None:
        u_top, U_sf = drive_for_shields(laws, shields)
        notes["shields"] = (
            f"Table S1's U_sf = {U_sf:.3g} m/s at tau*_s = {shields:g} tau*_cs and the study's surface "
            f"velocity law U_s = {laws.surface[0][0]:.3g} u_top"
        )
    try:
        check_drive(laws, u_top, extrapolate)
    except InputError as err:
        if shields is None:
            raise
        raise InputError(
            f"--shields {shields:g} maps to u_top = {u_top:.3g} m/s by {notes['shields']}; {err}"
        ) from None
    config = model_at(laws, u_top)
    config = dataclasses.replace(config, notes={**config.notes, **notes})
    metrics = armor_of(run_model(config), armor_metrics)
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(band):
        values = {}
        for key in LAW_KEYS:
            coefficients, covariance, _ = laws.laws[key]
            values[key] = laws.value(key, u_top, rng.multivariate_normal(coefficients, covariance))
        try:
            draws.append(armor_of(run_model(model_at(laws, u_top, values)), armor_metrics))
        except InputError:
            continue  # a draw with no rising grains has no armor to add
    t = metrics.index.to_numpy(float)
    columns = {}
    for column in ("thickness", "thickness_solid"):
        stack = np.array([np.interp(t, d.index.to_numpy(float), d[column].to_numpy(float)) for d in draws])
        columns[f"{column}_low"] = np.percentile(stack, 16, axis=0)
        columns[f"{column}_high"] = np.percentile(stack, 84, axis=0)
    band_table = pd.DataFrame(columns, index=pd.Index(t, name="t"))
    if extrapolate and not laws.speeds[0] <= u_top <= laws.speeds[1]:
        config = dataclasses.replace(
            config, notes={**config.notes, "extrapolated": "outside the study's speeds"}
        )
    return config, metrics, band_table


def profile_at(profile, grid):
    """A phi0 (a DepthProfile or a number) on the z_hat grid."""
    return profile.at(grid) if hasattr(profile, "at") else np.full(grid.size, float(profile))


def armor_of(field, armor_metrics):
    """The armor metrics of a model field, times in s."""
    return armor_metrics(field, z_s=field.attrs.get("z_s", float(field["z"].max())))
