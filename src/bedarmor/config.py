"""Typed, validated settings for a continuum-model run, loaded from TOML.

Every wrong value is reported as one sentence naming the section, the key and the allowed range
(an ``InputError``); the command line prints it and exits with status 2.
"""

import math
import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.continuum.profiles import BETA_MIN, bedload_scale, diffusivity_from_ratio
from bedarmor.errors import InputError


@dataclass(frozen=True)
class Key:
    """One allowed TOML key: its type, its closed or open range, and what it means (with units)."""

    help: str
    kind: type = float
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    default: object = None
    required: bool = False
    choices: tuple = ()


MODEL_KEYS = {
    "beta": Key("decay constant of the bed-load velocity profile in z_hat (Eq. 4), dimensionless; 0 = uniform coefficients", low=0.0, required=True),
    "S_r": Key("segregation-velocity scale S_r = L q / (H <u_x>), dimensionless", low=0.0, required=True),
    "D_r": Key("diffusive-remixing constant D_r = D L / (H^2 <u_x>), dimensionless (give D_r or ratio)", low=0.0, low_open=True),
    "ratio": Key("bed-load ratio S_rn / D_rn = S_r beta / D_r (the paper's 318), dimensionless (give D_r or ratio)", low=0.0, low_open=True),
    "z_c": Key("top of the creep zone, z_c / H, dimensionless; 0 = no creep zone", low=0.0, high=1.0, default=0.0),
    "D_creep": Key("constant creep-zone diffusivity, dimensionless; default makes D_rn continuous at z_c", low=0.0, low_open=True),
    "phi0": Key("initial large-grain concentration: a number in [0, 1], or a CSV file with header z_hat,phi", kind=object, required=True),
}
SOLVER_KEYS = {
    "n_cells": Key("number of uniform finite-volume cells", kind=int, low=4, high=1_000_000, default=200),
    "t_end": Key("end time in t_hat = t <u_x> / L", low=0.0, low_open=True, required=True),
    "n_out": Key("number of output times from 0 to t_end inclusive", kind=int, low=2, high=1_000_000, default=201),
    "spacing": Key("output-time spacing: 'linear', or 'log' (0, then logarithmic from t_first)", kind=str, default="linear", choices=("linear", "log")),
    "t_first": Key("first non-zero output time for log spacing, in t_hat", low=0.0, low_open=True),
    "rtol": Key("relative tolerance of the time integrator", low=1e-14, high=1e-2, default=1e-8),
    "atol": Key("absolute tolerance of the time integrator", low=1e-16, high=1e-2, default=1e-10),
}
SCALES_KEYS = {
    "H": Key("height of the granular pack [m]", low=0.0, low_open=True, required=True),
    "L": Key("length of the flume centreline [m]", low=0.0, low_open=True, required=True),
    "u_mean": Key("depth-averaged streamwise grain velocity <u_x> [m/s]; time scale T = L / <u_x>", low=0.0, low_open=True, required=True),
}
SECTIONS = {"model": MODEL_KEYS, "solver": SOLVER_KEYS, "scales": SCALES_KEYS}


def _check_value(section, name, key, value):
    """Return value converted to key.kind, or raise one sentence saying what is wrong."""
    where = f"[{section}] {name}"
    if key.kind is object:
        return value
    if key.kind is str:
        if not isinstance(value, str) or (key.choices and value not in key.choices):
            raise InputError(f"{where} = {value!r} must be one of {', '.join(map(repr, key.choices))}.")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where} = {value!r} is not a number; it is the {key.help}.")
    if key.kind is int and value != int(value):
        raise InputError(f"{where} = {value!r} must be a whole number.")
    value = key.kind(value)
    below = value <= key.low if key.low_open else value < key.low
    if not math.isfinite(value) or below or value > key.high:
        low = "(" if key.low_open else "["
        raise InputError(f"{where} = {value!r} is outside the allowed range {low}{key.low:g}, {key.high:g}]; it is the {key.help}.")
    return value


def check_section(section, values, keys=None):
    """Validate one TOML table against its allowed keys (default: SECTIONS[section]); fill defaults."""
    keys = keys if keys is not None else SECTIONS[section]
    unknown = sorted(set(values) - set(keys))
    if unknown:
        raise InputError(f"[{section}] has unknown key {unknown[0]!r}; allowed keys are {', '.join(keys)}.")
    checked = {}
    for name, key in keys.items():
        if name in values:
            checked[name] = _check_value(section, name, key, values[name])
        elif key.required:
            raise InputError(f"[{section}] is missing the required key {name!r} ({key.help}).")
        else:
            checked[name] = key.default
    return checked


@dataclass(frozen=True)
class ModelParams:
    """Dimensionless coefficients of Eqs. 1–3 (see docs/parameters.md for the paper's values)."""

    beta: float
    S_r: float
    D_r: float
    z_c: float = 0.0
    D_creep: float | None = None
    phi0: object = 1.0 / 3.0  # a number, or a path to a z_hat,phi CSV

    @property
    def ratio(self):
        """Bed-load ratio S_rn / D_rn = S_r beta / D_r (S_r / D_r when beta = 0)."""
        return bedload_scale(self.S_r, self.beta) / self.D_r


@dataclass(frozen=True)
class SolverParams:
    """Grid, output times and tolerances; times in t_hat."""

    t_end: float
    n_cells: int = 200
    n_out: int = 201
    spacing: str = "linear"
    t_first: float | None = None
    rtol: float = 1e-8
    atol: float = 1e-10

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


def model_from_dict(values, base_dir=None):
    """ModelParams from a [model] table; D_r is derived from 'ratio' when that is given instead."""
    checked = check_section("model", values)
    if (checked["D_r"] is None) == (checked["ratio"] is None):
        raise InputError("[model] needs exactly one of 'D_r' or 'ratio' (S_rn/D_rn = S_r beta / D_r).")
    if 0 < checked["beta"] < BETA_MIN:
        raise InputError(f"[model] beta = {checked['beta']!r} must be 0 (uniform coefficients) or at least {BETA_MIN:g}.")
    D_r = checked["D_r"]
    if D_r is None:
        D_r = diffusivity_from_ratio(checked["S_r"], checked["beta"], checked["ratio"])
    phi0 = checked["phi0"]
    if isinstance(phi0, str):
        path = Path(phi0)
        phi0 = str(path if path.is_absolute() or base_dir is None else Path(base_dir) / path)
        read_initial_profile(phi0)  # validate now, not mid-run
    else:
        phi0 = _check_value("model", "phi0", Key("initial concentration", low=0.0, high=1.0), phi0)
    return ModelParams(checked["beta"], checked["S_r"], D_r, checked["z_c"], checked["D_creep"], phi0)


def config_from_dict(values, base_dir=None, name="run"):
    """RunConfig from nested dicts shaped like the TOML file."""
    unknown = sorted(set(values) - set(SECTIONS))
    if unknown:
        raise InputError(f"unknown section [{unknown[0]}]; allowed sections are [model], [solver], [scales].")
    if "model" not in values or "solver" not in values:
        raise InputError("a model config needs a [model] and a [solver] section.")
    model = model_from_dict(values["model"], base_dir)
    solver_values = check_section("solver", values["solver"])
    solver = SolverParams(**solver_values)
    scales = Scales(**check_section("scales", values["scales"])) if "scales" in values else None
    return RunConfig(model, solver, scales, name)


def read_toml(path):
    """The tables of a TOML file (InputError, one sentence, when it is missing or malformed)."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(f"config file {str(path)!r} does not exist.") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"config file {str(path)!r} is not valid TOML ({err}).") from None


def load_config(path):
    """Read and validate a TOML run config; relative CSV paths are taken from the file's folder."""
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


def to_toml(values, prefix=""):
    """A nested dict of numbers, strings and booleans as TOML text (tables for nested dicts)."""
    scalars = {k: v for k, v in values.items() if not isinstance(v, dict)}
    lines = [f"[{prefix}]"] if prefix and scalars else []
    for key, value in scalars.items():
        text = ("true" if value else "false") if isinstance(value, bool) else repr(value) if isinstance(value, (int, float)) else f'"{value}"'
        lines.append(f"{key} = {text}")
    for key, value in values.items():
        if isinstance(value, dict):
            lines.append("")
            lines.append(to_toml(value, f"{prefix}.{key}" if prefix else key))
    return "\n".join(lines) + "\n"
