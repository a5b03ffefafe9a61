"""The continuum model calibrated from a source's measured kinematics (issue 11, part 4; paper SI 6).

Input: the folder `bedarmor analyze kinematics` writes (summary.json, velocity_fit.json,
profiles.csv, msd_fit.csv) and, optionally, the source's ConcentrationField. Output: a model config
whose run predicts that source's phi_l(z, t) in seconds and metres:

- H = z_s, the measured surface; <u_x> = the depth average of the measured u_x(z) over [0, z_s];
  L only sets the time unit T = L / <u_x> (S_r, D_r and t_hat all scale with it), default the
  paper's flume centreline.
- beta_hat = beta H and z_c_hat = z_c / H from the two-exponential velocity fit.
- S_r = L q / (H <u_x>) from the centre-of-mass rate q (SI 6: "q ... measured from Z_CM").
- D_r, either from the paper's bed-load ratio S_rn/D_rn (D_r = S_r beta_hat / ratio; `ratio`), or
  from the measured bed-load diffusivity (`msd`): D_r such that the model's D_rn averaged over
  the bed-load zone [z_c_hat, 1] equals D_z T / H^2, i.e.
  D_r = D_hat beta_hat (e^beta_hat - 1)(1 - z_c_hat) / (e^beta_hat - e^(beta_hat z_c_hat)).
- D_creep = D_z T / H^2 of the creep-zone MSD bins (depth > z_s - z_c) holding >= 5 tracks;
  without any, D_rn is continuous at z_c (the Eq. 3 default).
- phi0 = the field's first profile phi_l(z_hat, t_0) (a CSV beside the config), else 1/3.
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor import physics
from bedarmor.continuum.paper import estimates
from bedarmor.continuum.profiles import diffusivity_from_ratio
from bedarmor.continuum.settings import config_from_dict
from bedarmor.errors import InputError
from bedarmor.measure.field import read_field
from bedarmor.settings import to_toml

DIFFUSIVITY_SOURCES = ("ratio", "msd")
MIN_TRACKS = 5


def read_kinematics(folder):
    """(summary dict, velocity-fit dict, profiles, msd fits) of an `analyze kinematics` folder."""
    folder = Path(folder)
    needed = ["summary.json", "velocity_fit.json", "profiles.csv", "msd_fit.csv"]
    missing = [name for name in needed if not (folder / name).exists()]
    if missing:
        raise InputError(
            f"{str(folder)!r} lacks {', '.join(missing)}; give the output folder of `bedarmor analyze "
            "kinematics`."
        )
    fit = json.loads((folder / "velocity_fit.json").read_text())
    if fit is None:
        raise InputError(
            f"{str(folder)!r} has no velocity fit (too few moving samples), so beta and z_c are unknown."
        )
    summary = json.loads((folder / "summary.json").read_text())
    return (
        summary,
        fit,
        pd.read_csv(folder / "profiles.csv", index_col="z"),
        pd.read_csv(folder / "msd_fit.csv"),
    )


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
    """(z_hat, phi) of the field's first time, within [0, 1] and finite."""
    z_hat = field["z"].values / H
    phi = field["phi_l"].isel(t=0).values
    keep = np.isfinite(phi) & (z_hat >= 0) & (z_hat <= 1)
    if keep.sum() < 2:
        raise InputError(
            "the field's first profile has fewer than two finite phi_l values below the surface."
        )
    return z_hat[keep], np.clip(phi[keep], 0.0, 1.0)


def calibrate(
    kinematics_dir,
    field=None,
    diffusivity="ratio",
    ratio=None,
    length=physics.FLUME_LENGTH,
    duration=None,
    n_cells=200,
    n_out=201,
    phi0_path=None,
) -> dict:
    """A model config (nested dict, as in TOML) calibrated from measured kinematics.

    Parameters
    ----------
    kinematics_dir : path
        The output folder of `bedarmor analyze kinematics`.
    field : path or xarray.Dataset, optional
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
    phi0_path : path, optional
        Where to write the initial profile CSV (needed with a field).

    Returns
    -------
    dict
        {"model": ..., "solver": ..., "scales": ..., "calibration": provenance}; `write_calibrated`
        writes it; `config_from_dict` validates it.
    """
    if diffusivity not in DIFFUSIVITY_SOURCES:
        raise InputError(f"diffusivity {diffusivity!r} must be one of {', '.join(DIFFUSIVITY_SOURCES)}.")
    summary, fit, profiles, msd_fits = read_kinematics(kinematics_dir)
    H = float(summary["z_s"])
    u_mean = depth_mean_velocity(profiles, H)
    if not u_mean > 0:
        raise InputError(
            f"the depth-averaged u_x is {u_mean:g} m/s; a calibration needs a bed that moves downstream."
        )
    T = length / u_mean
    beta_hat, z_c_hat = float(fit["beta"] * H), float(np.clip(fit["z_c"] / H, 0.0, 1.0))
    q = float(summary["q"])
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
    model = {"beta_hat": beta_hat, "S_r": S_r, "D_r": D_r, "z_c_hat": z_c_hat}
    creep = msd_fits[
        (msd_fits["depth"] > H - fit["z_c"]) & (msd_fits["n_tracks"] >= MIN_TRACKS) & (msd_fits["D_z"] > 0)
    ]
    if not creep.empty:
        model["D_creep"] = float(creep["D_z"].mean() * T / H**2)
    t_end = duration if duration is not None else 60.0
    model["phi0"] = 1.0 / 3.0
    if field is not None:
        field = read_field(field) if not hasattr(field, "data_vars") else field
        if duration is None:
            t_end = float(field["t"].values[-1] - field["t"].values[0]) or 60.0
        if phi0_path is None:
            raise InputError("a calibration from a field needs a path for its initial-profile CSV.")
        z_hat, phi = initial_profile(field, H)
        pd.DataFrame({"z_hat": z_hat, "phi": phi}).to_csv(phi0_path, index=False)
        model["phi0"] = str(phi0_path)
    provenance = {
        "kinematics": str(kinematics_dir),
        "q": q,
        "u_mean": u_mean,
        "diffusivity": how,
        "creep": f"D_creep from {len(creep)} MSD bins" if not creep.empty else "D_creep continuous at z_c",
    }
    return {
        "model": model,
        "solver": {"t_end": t_end / T, "n_cells": n_cells, "n_out": n_out},
        "scales": {"H": H, "L": length, "u_mean": u_mean},
        "calibration": provenance,
    }


def write_calibrated(values, path):
    """Write a calibrated config as TOML (the provenance as comments) after validating it; return the path."""
    path = Path(path)
    config = {k: v for k, v in values.items() if k != "calibration"}
    model = dict(config["model"])
    if isinstance(model["phi0"], str) and Path(model["phi0"]).resolve().parent == path.parent.resolve():
        model["phi0"] = Path(model["phi0"]).name  # beside the config: found from its folder
    config["model"] = model
    config_from_dict(config, base_dir=path.parent)
    comments = "".join(f"# {key}: {value}\n" for key, value in values.get("calibration", {}).items())
    path.write_text(
        "# bedarmor model calibrate (docs/parameters.md, continuum/calibrate.py)\n"
        + comments
        + to_toml(config)
    )
    return path
