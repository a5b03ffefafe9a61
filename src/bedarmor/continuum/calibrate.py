"""The continuum model calibrated from a source's measured kinematics (paper SI 6; issues 11 and 21).

Input: the KinematicsResult of `measure.kinematics.analyze` (`measure.kinematics.read_kinematics`
reads one back from the folder `bedarmor analyze kinematics` writes) and, optionally, the
source's ConcentrationField. Output: a RunConfig whose run predicts that source's phi_l(z, t) in
seconds and metres. The calibration never sees a thickness.

- H = the bed's top z_s of the kinematics (`measure.top`: a driving layer's base, else the
  half-saturated packing); <u_x> = the depth average of the measured u_x(z) over [0, H]; L only
  sets the time unit T = L / <u_x> (S_r, D_r and t_hat all scale with it), default the paper's
  flume centreline.
- beta_hat = beta H and z_c_hat = z_c / H from the velocity fit, which must have found the two
  zones (`VelocityFit.accepted`).
- S_r = L q / (H <u_x>) from the centre-of-mass rate q (SI 6: "q ... measured from Z_CM").
- D_r, either from the paper's bed-load ratio S_rn/D_rn (D_r = S_r beta_hat / ratio; `ratio`), or
  from the measured bed-load diffusivity (`msd`): D_r such that the model's D_rn averaged over
  the bed-load zone [z_c_hat, 1] equals D_z T / H^2, i.e.
  D_r = D_hat beta_hat (e^beta_hat - 1)(1 - z_c_hat) / (e^beta_hat - e^(beta_hat z_c_hat)).
- D_creep, a depth profile D_rn(z_hat) = D_z T / H^2 of the MSD bins whose centre lies below z_c
  with >= MIN_TRACKS tracks and D_z > 0 (`creep_bins`); without any, D_rn is continuous at z_c.
  Its scalar summary (provenance) is the depth-weighted log-mean.
- phi0 = the field's first profile phi_l(z / H) below the top, else 1/3.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor import physics
from bedarmor.continuum.paper import estimates
from bedarmor.continuum.profiles import diffusivity_from_ratio
from bedarmor.continuum.settings import DepthProfile, RunConfig, config_from_dict, depth_profile
from bedarmor.errors import InputError
from bedarmor.measure.field import read_field
from bedarmor.settings import to_toml, toml_comment

DIFFUSIVITY_SOURCES = ("ratio", "msd")
MIN_TRACKS = 5


def depth_mean_velocity(profiles, z_s):
    """<u_x> [m/s]: the mean of the measured u_x(z) over the bins from the bottom to z_s."""
    inside = (profiles.index.to_numpy() <= z_s) & np.isfinite(profiles["u_x"].to_numpy())
    if not inside.any():
        raise InputError("the velocity profile has no finite u_x below the surface.")
    return float(np.mean(profiles["u_x"].to_numpy()[inside]))


def bedload_diffusivity_constant(D_hat, beta_hat, z_c_hat):
    """D_r whose D_rn, averaged over [z_c_hat, 1], equals D_hat (all dimensionless)."""
    if beta_hat == 0:
        return D_hat
    return (
        D_hat
        * beta_hat
        * np.expm1(beta_hat)
        * (1 - z_c_hat)
        / (np.exp(beta_hat) - np.exp(beta_hat * z_c_hat))
    )


def initial_profile(field, H):
    """The field's first profile below the top H [m] as a DepthProfile of phi(z / H)."""
    z_hat = field["z"].values / H
    phi = field["phi_l"].isel(t=0).values
    keep = np.isfinite(phi) & (z_hat >= 0) & (z_hat <= 1)
    if keep.sum() < 2:
        raise InputError(
            "the field's first profile has fewer than two finite phi_l values below the bed's top."
        )
    return depth_profile(
        z_hat[keep], np.clip(phi[keep], 0.0, 1.0), "phi", (0.0, 1.0), "the field's first profile"
    )


def creep_bins(msd_fits, H, z_c, min_tracks=MIN_TRACKS):
    """The MSD-fit rows that give the creep diffusivity: bin centre below z_c [m] (depth > H - z_c),
    >= min_tracks tracks and D_z > 0, shallowest first."""
    chosen = msd_fits[
        (msd_fits["depth"] > H - z_c) & (msd_fits["n_tracks"] >= min_tracks) & (msd_fits["D_z"] > 0)
    ]
    return chosen.sort_values("depth")


def log_mean(values, weights):
    """exp(sum w ln v / sum w): the weighted log-mean (for values spanning decades)."""
    values, weights = np.asarray(values, float), np.asarray(weights, float)
    return float(np.exp(np.sum(weights * np.log(values)) / np.sum(weights)))


def creep_profile(bins, H, T):
    """D_rn(z_hat) of the creep bins (DepthProfile, deepest first), or None without any bin."""
    if bins.empty:
        return None
    ordered = bins.sort_values("depth", ascending=False)
    z_hat = 1.0 - ordered["depth"].to_numpy() / H
    return depth_profile(
        z_hat, ordered["D_z"].to_numpy() * T / H**2, "D_rn", (0.0, None), "the creep diffusivity profile"
    )


def accepted_fit(kinematics):
    """The kinematics' velocity fit, or one sentence saying why it cannot calibrate a model."""
    fit = kinematics.fit
    if fit is None:
        raise InputError(
            "the kinematics have no velocity fit (too few moving samples), so beta and z_c are unknown."
        )
    if not fit.accepted:
        raise InputError(
            f"the velocity fit did not find the paper's two zones ({fit.why}); it cannot give z_c."
        )
    return fit


def calibrate(
    kinematics,
    field=None,
    *,
    diffusivity="ratio",
    ratio=None,
    length=physics.FLUME_LENGTH,
    duration=None,
    n_cells=200,
    n_out=201,
) -> RunConfig:
    """The model config calibrated from a source's kinematics (and its first profile).

    Parameters
    ----------
    kinematics : KinematicsResult
        What `analyze_kinematics` measured on the source (`measure.kinematics.read_kinematics`
        reads a folder of `bedarmor analyze kinematics`).
    field : xarray.Dataset or path, optional
        The source's ConcentrationField: its first profile becomes phi0, its duration t_end.
    diffusivity : {"ratio", "msd"}
        D_r from the bed-load ratio, or from the measured bed-load MSD diffusivity.
    ratio : float, optional
        S_rn/D_rn for `ratio` (default: the paper's 318, `paper_estimates.toml`).
    length : float
        L [m]; sets only the time unit T = L / <u_x>.
    duration : float, optional
        t_end [s] (default: the field's duration, else 60 s).
    n_cells, n_out : int
        Solver cells and output times.

    Returns
    -------
    RunConfig
        Validated; its `notes` say what went in (bins, lags, tracks, time windows);
        `write_calibrated` writes it as TOML with its profiles as CSV beside it.
    """
    if diffusivity not in DIFFUSIVITY_SOURCES:
        raise InputError(f"diffusivity {diffusivity!r} must be one of {', '.join(DIFFUSIVITY_SOURCES)}.")
    fit = accepted_fit(kinematics)
    summary = kinematics.summary()
    H = float(kinematics.z_s)
    u_mean = depth_mean_velocity(kinematics.profiles, H)
    if not u_mean > 0:
        raise InputError(
            f"the depth-averaged u_x is {u_mean:g} m/s; a calibration needs a bed that moves downstream."
        )
    T = length / u_mean
    beta_hat, z_c_hat = float(fit.beta * H), float(np.clip(fit.z_c / H, 0.0, 1.0))
    q = float(kinematics.q.value)
    if not q > 0:
        raise InputError(
            f"q = {q:g} m/s: the large grains do not rise, so S_r = L q / (H <u_x>) is not positive."
        )
    S_r = length * q / (H * u_mean)
    if diffusivity == "ratio":
        used_ratio = estimates()["ratio"] if ratio is None else ratio
        D_r = diffusivity_from_ratio(S_r, beta_hat, used_ratio)
        how = f"D_r from S_rn/D_rn = {used_ratio:g}"
    else:
        D_z = float(summary["D_z_bedload"])
        if not D_z > 0:
            raise InputError("the bed-load MSD diffusivity is not positive; use --diffusivity ratio.")
        D_r = float(bedload_diffusivity_constant(D_z * T / H**2, beta_hat, z_c_hat))
        how = f"D_r from the bed-load MSD diffusivity D_z = {D_z:.4g} m^2/s"
    bins = creep_bins(kinematics.msd_fits, H, fit.z_c)
    creep = creep_profile(bins, H, T)
    t_end = duration if duration is not None else 60.0
    phi0 = 1.0 / 3.0
    if field is not None:
        field = read_field(field) if not hasattr(field, "data_vars") else field
        if duration is None:
            t_end = float(field["t"].values[-1] - field["t"].values[0]) or 60.0
        phi0 = initial_profile(field, H)
    model = {"beta_hat": beta_hat, "S_r": S_r, "D_r": D_r, "z_c_hat": z_c_hat, "phi0": phi0}
    if creep is not None:
        model["D_creep"] = creep
    config = config_from_dict(
        {
            "model": model,
            "solver": {"t_end": t_end / T, "n_cells": n_cells, "n_out": n_out},
            "scales": {"H": H, "L": length, "u_mean": u_mean},
        },
        name="calibrated",
    )
    config = dataclasses.replace(config, notes=provenance(kinematics, fit, bins, how, q, u_mean, T, H))
    return config


def provenance(kinematics, fit, bins, how, q, u_mean, T, H):
    """What went into a calibration, as {name: one line}."""
    windows = kinematics.windows
    span = lambda part: "{:.4g}-{:.4g} s".format(*windows[part]) if part in windows else "not recorded"
    lags = (
        f"lags {bins['lag_min'].min():.3g}-{bins['lag_max'].max():.3g} s"
        if {"lag_min", "lag_max"} <= set(bins) and not bins.empty
        else "lags: the MSD fit's default (last decade)"
    )
    creep = (
        f"D_creep(z) from {len(bins)} MSD bins at depths {bins['depth'].min() * 1e3:.2f}-"
        f"{bins['depth'].max() * 1e3:.2f} mm below the top (centres below z_c, >= {MIN_TRACKS} tracks, "
        f"{int(bins['n_tracks'].min())}-{int(bins['n_tracks'].max())} tracks each), {lags}, MSD window "
        f"{span('msd')}; depth-weighted log-mean {log_mean(bins['D_z'], np.ones(len(bins))):.3g} m^2/s"
        if not bins.empty
        else "D_creep continuous at z_c (no MSD bin below z_c with enough tracks)"
    )
    return {
        "top": f"H = {H:.6g} m ({kinematics.top_method or 'given'})",
        "velocity fit": f"{fit.form}: beta = {fit.beta:.4g} +- {fit.beta_stderr:.2g} /m, "
        f"z_c = {fit.z_c:.5g} +- "
        f"{fit.z_c_stderr:.2g} m, profile window {span('profile')}",
        "q": f"{q:.4g} +- {kinematics.q.stderr:.2g} m/s over {span('q')}",
        "u_mean": f"{u_mean:.4g} m/s; T = L / <u_x> = {T:.4g} s",
        "diffusivity": how,
        "creep": creep,
    }


def profile_csv(profile, path):
    """Write a DepthProfile as a z_hat,<name> CSV; return the file name."""
    pd.DataFrame({"z_hat": profile.z_hat, profile.name: profile.value}).to_csv(path, index=False)
    return Path(path).name


def write_calibrated(config, path):
    """Write a calibrated RunConfig as TOML (its notes as comments), its profiles as CSV files beside
    it (PATH.phi0.csv, PATH.creep.csv); return the path."""
    path = Path(path)
    values = config.to_dict()
    for key, suffix in (("phi0", "phi0"), ("D_creep", "creep")):
        value = getattr(config.model, key)
        if isinstance(value, DepthProfile):
            values["model"][key] = profile_csv(value, path.with_name(f"{path.stem}.{suffix}.csv"))
    config_from_dict(values, base_dir=path.parent)
    comments = "".join(toml_comment(f"{key}: {value}") for key, value in config.notes.items())
    path.write_text(
        "# bedarmor model calibrate (docs/parameters.md, continuum/calibrate.py)\n"
        + comments
        + to_toml(values)
    )
    return path


def dimensional_kinematics(config):
    """The kinematics a calibrated RunConfig holds, in SI: beta [1/m], z_c [m], q [m/s], u_mean [m/s],
    and its creep diffusivity as (depth below the top [m], D [m^2/s]) (None without one)."""
    m, s = config.model, config.scales
    creep = None
    if isinstance(m.D_creep, DepthProfile):
        z_hat, value = np.asarray(m.D_creep.z_hat, float), np.asarray(m.D_creep.value, float)
        creep = ((1.0 - z_hat) * s.H, value * s.H**2 / s.T)
    return {
        "beta": m.beta_hat / s.H,
        "z_c": m.z_c_hat * s.H,
        "q": m.S_r * s.H * s.u_mean / s.L,
        "u_mean": s.u_mean,
        "creep": creep,
    }


def pooled_calibration(others, own, ratio=None):
    """The model of one source (own: its calibrated RunConfig) from the kinematics of other sources
    of the same drive (others: their calibrated RunConfigs): beta, z_c, q and <u_x> their means, the
    creep diffusivity their log-mean at each depth all of them cover, D_r from S_rn/D_rn (the paper's
    318 by default). Only own's top H, first profile phi0 and duration are its own: nothing of its
    kinematics or its armor goes in (leave one out, issue 31 part 2)."""
    if not others:
        raise InputError("a pooled calibration needs the calibrations of at least one other source.")
    measured = [dimensional_kinematics(c) for c in others]
    mean = {k: float(np.mean([m[k] for m in measured])) for k in ("beta", "z_c", "q", "u_mean")}
    H, L = own.scales.H, own.scales.L
    T = L / mean["u_mean"]
    beta_hat, z_c_hat = mean["beta"] * H, float(np.clip(mean["z_c"] / H, 0.0, 1.0))
    S_r = L * mean["q"] / (H * mean["u_mean"])
    used_ratio = estimates()["ratio"] if ratio is None else ratio
    model = {
        "beta_hat": beta_hat,
        "S_r": S_r,
        "D_r": diffusivity_from_ratio(S_r, beta_hat, used_ratio),
        "z_c_hat": z_c_hat,
        "phi0": own.model.phi0,
    }
    creeps = [m["creep"] for m in measured if m["creep"] is not None]
    if len(creeps) == len(measured):
        low, high = max(c[0].min() for c in creeps), min(c[0].max() for c in creeps)
        depths = np.linspace(high, low, 12) if high > low else np.array([high])
        logs = [np.interp(depths, c[0][::-1], np.log(c[1][::-1])) for c in creeps]
        D = np.exp(np.mean(logs, axis=0))
        model["D_creep"] = depth_profile(1.0 - depths / H, D * T / H**2, "D_rn", (0.0, None), "pooled creep")
    duration = own.solver.t_end * own.scales.T
    config = config_from_dict(
        {
            "model": model,
            "solver": {"t_end": duration / T, "n_cells": own.solver.n_cells, "n_out": own.solver.n_out},
            "scales": {"H": H, "L": L, "u_mean": mean["u_mean"]},
        },
        name="pooled",
    )
    notes = {"pooled": f"kinematics of {len(others)} other sources (means), own H, phi0 and span"}
    return dataclasses.replace(config, notes=notes)
