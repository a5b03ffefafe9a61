"""A KinematicsResult on disk: the files `bedarmor analyze kinematics` writes and reads back (profiles.csv,
com.csv, msd.nc, msd_fit.csv, velocity_fit.json, summary.json). The figures drawn beside them are
the report's (`report.kinematics.write_kinematics`)."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from bedarmor.errors import InputError, brief
from bedarmor.measure.kinematics.bedload import BedloadKinematics
from bedarmor.measure.kinematics.msd import EXPONENT_KEYS
from bedarmor.measure.kinematics.rates import Rate
from bedarmor.measure.kinematics.result import KinematicsResult
from bedarmor.measure.kinematics.velocity_fit import MIN_BEDLOAD_BINS, VelocityFit, zones_found


def read_kinematics(folder):
    """The KinematicsResult of a folder `write_kinematics` wrote (`bedarmor analyze kinematics`).

    A velocity fit written before bedarmor 0.9 (no `accepted`) is accepted only where it found
    the two zones (`kinematics.zones_found`).
    """
    folder = Path(folder)
    needed = ["summary.json", "velocity_fit.json", "profiles.csv", "msd_fit.csv", "com.csv", "msd.nc"]
    missing = [name for name in needed if not (folder / name).exists()]
    if missing:
        raise InputError(
            f"{str(folder)!r} lacks {', '.join(missing)}; give the output folder of `bedarmor analyze "
            "kinematics`."
        )
    try:
        return _parsed(folder)
    except (KeyError, TypeError, ValueError, AttributeError, OSError) as err:  # json's errors are ValueErrors
        detail = f"no {err}" if isinstance(err, KeyError) else brief(err)
        raise InputError(
            f"kinematics folder {str(folder)!r} holds files that `bedarmor analyze kinematics` did not write "
            f"({detail}); analyze the tracks again."
        ) from None


def typed_fields(record, cls):
    """The keys of a JSON record that name fields of dataclass `cls`, each as its field's type (float
    from a number or null; str; bool); ValueError where a value is not of it."""
    out = {}
    for name, field in cls.__dataclass_fields__.items():
        if name not in record:
            continue
        value = record[name]
        kind = field.type if isinstance(field.type, str) else field.type.__name__
        if kind == "float" and (
            value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))
        ):
            out[name] = float("nan") if value is None else float(value)
        elif kind in ("str", "bool") and type(value).__name__ == kind:
            out[name] = value
        else:
            raise ValueError(f"{name} = {value!r} is not a {kind}")
    return out


def _parsed(folder):
    """read_kinematics's result from a folder that has every file (raises on malformed contents)."""
    summary = json.loads((folder / "summary.json").read_text())
    fitted = json.loads((folder / "velocity_fit.json").read_text())
    if not isinstance(summary, dict) or not isinstance(fitted, (dict, type(None))):
        raise ValueError("summary.json and velocity_fit.json must each hold one JSON object")
    fit = None
    if fitted is not None:
        fit = VelocityFit(**typed_fields(fitted, VelocityFit))
        if "accepted" not in fitted:
            fit.why = zones_found(fit.beta, fit.gamma, fit.z_c, -np.inf, fit.H, MIN_BEDLOAD_BINS)
            fit.accepted = not fit.why
    q = Rate(summary["q"], summary["q_stderr"], summary.get("q_t0", np.nan), summary.get("q_t1", np.nan))
    bedload = (
        BedloadKinematics(summary["u_z_bedload"], summary["D_z_bedload"], summary["Pe"], summary["ratio"])
        if np.isfinite(summary.get("u_z_bedload", np.nan))
        else None
    )
    exponents = {k: summary[k] for k in EXPONENT_KEYS} if all(k in summary for k in EXPONENT_KEYS) else None
    windows = {
        part: (summary[f"{part}_t0"], summary[f"{part}_t1"])
        for part in ("q", "profile", "msd")
        if f"{part}_t0" in summary
    }
    return KinematicsResult(
        float(summary["z_s"]),
        pd.read_csv(folder / "profiles.csv", index_col="z"),
        pd.read_csv(folder / "com.csv", index_col="t"),
        q,
        fit,
        xr.load_dataset(folder / "msd.nc"),
        pd.read_csv(folder / "msd_fit.csv"),
        exponents,
        bedload,
        windows,
        summary.get("top_method", ""),
    )


def write_kinematics_files(result, out_dir):
    """Write a KinematicsResult's files (profiles.csv, com.csv, msd.nc, msd_fit.csv, velocity_fit.json,
    summary.json) into out_dir; return the folder."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result.profiles.to_csv(out / "profiles.csv")
    result.com.to_csv(out / "com.csv")
    result.msd.to_netcdf(out / "msd.nc")
    result.msd_fits.to_csv(out / "msd_fit.csv", index=False)
    (out / "velocity_fit.json").write_text(json.dumps(result.fit.as_dict() if result.fit else None, indent=2))
    (out / "summary.json").write_text(json.dumps(result.summary(), indent=2))
    return out
