"""Settings of a continuum-model run: the [model], [solver] and [scales] TOML tables (paper Eqs. 1-4).

Dimensionless model quantities carry a hat: beta_hat = beta H, z_c_hat = z_c / H.
"""

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.continuum.profiles import bedload_ratio, check_beta, diffusivity_from_ratio
from bedarmor.errors import InputError
from bedarmor.settings import Key, check_section, check_value, read_toml

MODEL_KEYS = {
    "beta_hat": Key(
        "decay constant of the bed-load velocity profile in z_hat (Eq. 4), beta H, dimensionless; "
        "0 = uniform coefficients",
        low=0.0,
        required=True,
    ),
    "S_r": Key("segregation-velocity scale S_r = L q / (H <u_x>), dimensionless", low=0.0, required=True),
    "D_r": Key(
        "diffusive-remixing constant D_r = D L / (H^2 <u_x>), dimensionless (give D_r or ratio)",
        low=0.0,
        low_open=True,
    ),
    "ratio": Key(
        "bed-load ratio S_rn / D_rn = S_r beta_hat / D_r (the paper's 318), dimensionless (give D_r or "
        "ratio)",
        low=0.0,
        low_open=True,
    ),
    "z_c_hat": Key(
        "top of the creep zone, z_c / H, dimensionless; 0 = no creep zone", low=0.0, high=1.0, default=0.0
    ),
    "D_creep": Key(
        "constant creep-zone diffusivity, dimensionless; default makes D_rn continuous at z_c",
        low=0.0,
        low_open=True,
    ),
    "phi0": Key(
        "initial large-grain concentration: a number in [0, 1], or a CSV file with header z_hat,phi",
        kind=object,
        required=True,
    ),
}
SOLVER_KEYS = {
    "n_cells": Key("number of uniform finite-volume cells", kind=int, low=4, high=1_000_000, default=200),
    "t_end": Key("end time in t_hat = t <u_x> / L", low=0.0, low_open=True, required=True),
    "n_out": Key(
        "number of output times from 0 to t_end inclusive", kind=int, low=2, high=1_000_000, default=201
    ),
    "spacing": Key(
        "output-time spacing: 'linear', or 'log' (0, then logarithmic from t_first)",
        kind=str,
        default="linear",
        choices=("linear", "log"),
    ),
    "t_first": Key("first non-zero output time for log spacing, in t_hat", low=0.0, low_open=True),
    "rtol": Key("relative tolerance of the time integrator", low=1e-14, high=1e-2, default=1e-8),
    "atol": Key("absolute tolerance of the time integrator", low=1e-16, high=1e-2, default=1e-10),
}
SCALES_KEYS = {
    "H": Key("height of the granular pack [m]", low=0.0, low_open=True, required=True),
    "L": Key("length of the flume centreline [m]", low=0.0, low_open=True, required=True),
    "u_mean": Key(
        "depth-averaged streamwise grain velocity <u_x> [m/s]; time scale T = L / <u_x>",
        low=0.0,
        low_open=True,
        required=True,
    ),
}
SECTIONS = {"model": MODEL_KEYS, "solver": SOLVER_KEYS, "scales": SCALES_KEYS}
ALIASES = {"beta": "beta_hat", "z_c": "z_c_hat"}  # the [model] names of bedarmor 0.1, still accepted


@dataclass(frozen=True)
class ModelParams:
    """Dimensionless coefficients of Eqs. 1–3 (see docs/parameters.md for the paper's values).

    beta_hat = beta H; z_c_hat = z_c / H; D_creep: creep-zone D_rn (None: continuous at z_c);
    phi0: a number, or a path to a z_hat,phi CSV.
    """

    beta_hat: float
    S_r: float
    D_r: float
    z_c_hat: float = MODEL_KEYS["z_c_hat"].default
    D_creep: float | None = MODEL_KEYS["D_creep"].default
    phi0: object = 1.0 / 3.0

    @property
    def ratio(self):
        """Bed-load ratio S_rn / D_rn (`profiles.bedload_ratio`)."""
        return bedload_ratio(self.S_r, self.beta_hat, self.D_r)


@dataclass(frozen=True)
class SolverParams:
    """Grid, output times and tolerances; times in t_hat."""

    t_end: float
    n_cells: int = SOLVER_KEYS["n_cells"].default
    n_out: int = SOLVER_KEYS["n_out"].default
    spacing: str = SOLVER_KEYS["spacing"].default
    t_first: float | None = SOLVER_KEYS["t_first"].default
    rtol: float = SOLVER_KEYS["rtol"].default
    atol: float = SOLVER_KEYS["atol"].default

    def output_times(self):
        """Output times in t_hat, from 0 to t_end inclusive."""
        if self.spacing == "linear":
            return np.linspace(0.0, self.t_end, self.n_out)
        first = self.t_first if self.t_first is not None else self.t_end * 1e-5
        return np.concatenate([[0.0], np.geomspace(first, self.t_end, self.n_out - 1)])


@dataclass(frozen=True)
class Scales:
    """Dimensional scales: z = H z_hat [m], t = T t_hat [s] with T = L / <u_x>."""

    H: float
    L: float
    u_mean: float

    @property
    def T(self):
        """Time scale L / <u_x> [s]."""
        return self.L / self.u_mean


@dataclass(frozen=True)
class RunConfig:
    """Everything one continuum run needs."""

    model: ModelParams
    solver: SolverParams
    scales: Scales | None = None
    name: str = "run"

    def to_dict(self):
        """Plain nested dict, as written to a TOML file and into NetCDF attributes."""
        out = {"model": {k: v for k, v in asdict(self.model).items() if v is not None}}
        out["solver"] = {k: v for k, v in asdict(self.solver).items() if v is not None}
        if self.scales is not None:
            out["scales"] = asdict(self.scales)
        return out


def _renamed(values):
    """The [model] table with the 0.1 names (beta, z_c) replaced by beta_hat, z_c_hat."""
    if not isinstance(values, dict):
        return values
    out = dict(values)
    for old, new in ALIASES.items():
        if old in out:
            if new in out:
                raise InputError(f"[model] give {new!r} or its old name {old!r}, not both.")
            out[new] = out.pop(old)
    return out


def model_from_dict(values, base_dir=None):
    """ModelParams from a [model] table; D_r is derived from 'ratio' when that is given instead."""
    checked = check_section("model", _renamed(values), MODEL_KEYS)
    if (checked["D_r"] is None) == (checked["ratio"] is None):
        raise InputError("[model] needs exactly one of 'D_r' or 'ratio' (S_rn/D_rn = S_r beta_hat / D_r).")
    check_beta(checked["beta_hat"], "[model] beta_hat")
    D_r = checked["D_r"]
    if D_r is None:
        D_r = diffusivity_from_ratio(checked["S_r"], checked["beta_hat"], checked["ratio"])
    phi0 = checked["phi0"]
    if isinstance(phi0, str):
        path = Path(phi0)
        phi0 = str(path if path.is_absolute() or base_dir is None else Path(base_dir) / path)
        read_initial_profile(phi0)  # validate now, not mid-run
    else:
        phi0 = check_value("model", "phi0", Key("initial concentration", low=0.0, high=1.0), phi0)
    return ModelParams(checked["beta_hat"], checked["S_r"], D_r, checked["z_c_hat"], checked["D_creep"], phi0)


def config_from_dict(values: dict, base_dir=None, name: str = "run") -> RunConfig:
    """A validated RunConfig from nested dicts shaped like the TOML file.

    Parameters
    ----------
    values : dict
        {"model": {...}, "solver": {...}, "scales": {...} (optional)}; keys in `SECTIONS`.
    base_dir : path, optional
        Folder that a relative phi0 CSV path is taken from.
    name : str
        Name of the run (written into its field's attrs).

    Returns
    -------
    RunConfig
    """
    unknown = sorted(set(values) - set(SECTIONS))
    if unknown:
        raise InputError(f"unknown section [{unknown[0]}]; allowed sections are [model], [solver], [scales].")
    if "model" not in values or "solver" not in values:
        raise InputError("a model config needs a [model] and a [solver] section.")
    model = model_from_dict(values["model"], base_dir)
    solver = SolverParams(**check_section("solver", values["solver"], SOLVER_KEYS))
    if solver.spacing == "log" and solver.t_first is not None and solver.t_first >= solver.t_end:
        raise InputError(
            f"[solver] t_first = {solver.t_first!r} must be below t_end = {solver.t_end!r} for log spacing."
        )
    scales = Scales(**check_section("scales", values["scales"], SCALES_KEYS)) if "scales" in values else None
    return RunConfig(model, solver, scales, name)


def load_config(path) -> RunConfig:
    """Read and validate a TOML run config of the continuum model.

    Parameters
    ----------
    path : path
        TOML file with [model], [solver] and optional [scales]; a relative phi0 CSV path is taken
        from the file's folder.

    Returns
    -------
    RunConfig
    """
    path = Path(path)
    return config_from_dict(read_toml(path), base_dir=path.parent, name=path.stem)


def read_initial_profile(path):
    """(z_hat, phi) samples of an initial profile from a CSV file with header z_hat,phi."""
    try:
        table = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, UnicodeDecodeError) as err:
        raise InputError(f"initial profile {str(path)!r} could not be read ({err}).") from None
    if list(table.columns) != ["z_hat", "phi"]:
        raise InputError(f"initial profile {str(path)!r} must have the header line 'z_hat,phi'.")
    z_hat = pd.to_numeric(table["z_hat"], errors="coerce").to_numpy()
    phi = pd.to_numeric(table["phi"], errors="coerce").to_numpy()
    if len(z_hat) < 2 or not (np.all(np.isfinite(z_hat)) and np.all(np.isfinite(phi))):
        raise InputError(f"initial profile {str(path)!r} needs at least two rows of numbers.")
    if np.any(np.diff(z_hat) <= 0) or z_hat[0] < 0 or z_hat[-1] > 1:
        raise InputError(f"initial profile {str(path)!r}: z_hat must increase strictly within [0, 1].")
    if np.any((phi < 0) | (phi > 1)):
        raise InputError(f"initial profile {str(path)!r}: phi must lie in [0, 1].")
    return z_hat, phi
