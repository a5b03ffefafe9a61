"""Settings of a continuum-model run: the [model], [solver] and [scales] TOML tables (paper Eqs. 1-4).

Dimensionless model quantities carry a hat: beta_hat = beta H, z_c_hat = z_c / H.
"""

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from bedarmor.continuum.keys import ALIASES, MODEL_KEYS, SCALES_KEYS, SECTIONS, SOLVER_KEYS  # noqa: F401
from bedarmor.continuum.profiles import bedload_ratio, check_beta, diffusivity_from_ratio
from bedarmor.errors import InputError
from bedarmor.settings import Key, check_section, check_value, read_toml


@dataclass(frozen=True)
class ModelParams:
    """Dimensionless coefficients of Eqs. 1–3 (see docs/parameters.md for the paper's values).

    beta_hat = beta H; z_c_hat = z_c / H; D_creep: creep-zone D_rn, a number or a DepthProfile
    (None: continuous at z_c); phi0: a number, or a DepthProfile of phi.
    """

    beta_hat: float
    S_r: float
    D_r: float
    z_c_hat: float = MODEL_KEYS["z_c_hat"].default
    D_creep: "float | DepthProfile | None" = MODEL_KEYS["D_creep"].default
    phi0: "float | DepthProfile" = 1.0 / 3.0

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
    """Everything one continuum run needs; notes: where its values came from (a calibration's)."""

    model: ModelParams
    solver: SolverParams
    scales: Scales | None = None
    name: str = "run"
    notes: dict = field(default_factory=dict, compare=False)

    def to_dict(self):
        """Plain nested dict, as written to a TOML file and into NetCDF attributes (a DepthProfile as
        its file name, or a description where it has none)."""
        model = {k: getattr(self.model, k) for k in asdict(self.model)}
        out = {
            "model": {
                k: str(v) if isinstance(v, DepthProfile) else v for k, v in model.items() if v is not None
            }
        }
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
        phi0 = read_profile(resolve(phi0, base_dir), "phi", (0.0, 1.0), "initial profile")
    elif not isinstance(phi0, DepthProfile):
        phi0 = check_value("model", "phi0", Key("initial concentration", low=0.0, high=1.0), phi0)
    creep = checked["D_creep"]
    if isinstance(creep, str):
        creep = read_profile(resolve(creep, base_dir), "D_rn", (0.0, None), "creep diffusivity profile")
    elif creep is not None and not isinstance(creep, DepthProfile):
        creep = check_value("model", "D_creep", Key("creep diffusivity", low=0.0, low_open=True), creep)
    return ModelParams(checked["beta_hat"], checked["S_r"], D_r, checked["z_c_hat"], creep, phi0)


def resolve(name, base_dir):
    """A config's file name as a path: absolute, or taken from the config's folder."""
    path = Path(name)
    return str(path if path.is_absolute() or base_dir is None else Path(base_dir) / path)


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


@dataclass(frozen=True)
class DepthProfile:
    """Samples of a depth profile (z_hat strictly increasing in [0, 1]) joined linearly, or in log
    where `log`, and held constant beyond the first and last sample; path: the CSV it came from."""

    z_hat: tuple
    value: tuple
    name: str = "phi"
    path: str = ""

    def __str__(self):
        return self.path or f"{len(self.z_hat)}-point {self.name} profile"

    def at(self, z_hat, log=False):
        """The profile at z_hat (linear interpolation, of log value where log)."""
        values = np.asarray(self.value, float)
        if log:
            return np.exp(np.interp(z_hat, self.z_hat, np.log(values)))
        return np.interp(z_hat, self.z_hat, values)


def depth_profile(z_hat, value, name, bounds, what):
    """A checked DepthProfile; InputError (one sentence naming `what`) where it is not one."""
    z_hat, value = np.asarray(z_hat, float), np.asarray(value, float)
    low, high = bounds
    if not (np.all(np.isfinite(z_hat)) and np.all(np.isfinite(value))):
        raise InputError(f"{what}: every z_hat and {name} must be a finite number (a cell holds text).")
    if np.any(np.diff(z_hat) <= 0) or z_hat.min() < 0 or z_hat.max() > 1:
        raise InputError(f"{what}: z_hat must increase strictly within [0, 1].")
    if high is not None and np.any((value < low) | (value > high)):
        raise InputError(f"{what}: {name} must lie in [{low:g}, {high:g}].")
    if high is None and np.any(value <= low):
        raise InputError(f"{what}: {name} must be above {low:g}.")
    return DepthProfile(tuple(z_hat.tolist()), tuple(value.tolist()), name)


def read_profile(path, name, bounds, what):
    """A DepthProfile from a CSV file with header z_hat,<name>."""
    import pandas as pd  # only where a profile file is given: `model run` starts faster without it

    from bedarmor.fileio import read_csv_table

    what = f"{what} {str(path)!r}"
    table = read_csv_table(path, what)
    if list(table.columns) != ["z_hat", name]:
        raise InputError(f"{what} must have the header line 'z_hat,{name}'.")
    z_hat = pd.to_numeric(table["z_hat"], errors="coerce").to_numpy()
    value = pd.to_numeric(table[name], errors="coerce").to_numpy()
    minimum = 2 if name == "phi" else 1
    if len(z_hat) < minimum:
        raise InputError(f"{what} needs at least {minimum} rows of numbers.")
    profile = depth_profile(z_hat, value, name, bounds, what)
    return DepthProfile(profile.z_hat, profile.value, name, str(path))


def read_initial_profile(path):
    """(z_hat, phi) samples of an initial profile from a CSV file with header z_hat,phi."""
    profile = read_profile(path, "phi", (0.0, 1.0), "initial profile")
    return np.asarray(profile.z_hat), np.asarray(profile.value)
