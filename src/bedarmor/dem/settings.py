"""DEM settings: the [dem] TOML table, its presets (tiny, small, column, paper) and validation.

Material and geometry defaults are the paper's (Methods "Implementation of DEM", Table S2); the
rest are documented choices (docs/dem.md, docs/parameters.md).
"""

import math
import tomllib
from dataclasses import asdict, dataclass
from importlib import resources

from bedarmor import physics
from bedarmor.errors import InputError
from bedarmor.settings import Key, check_section, read_toml, to_toml

SETTLED_PACKING = 0.6  # solid fraction of a settled random bed (estimate; the column settles at 0.59-0.61)
MIN_BED_DEPTH = 3  # large-grain diameters: the least bed under the driven layer (bed load over creep)

DEM_KEYS = {
    "n_grains": Key(
        "number of bed grains (the driven top layer comes on top)",
        kind=int,
        low=2,
        high=10_000_000,
        required=True,
    ),
    "length_x": Key("periodic cell length in x [m]", low=0.0, low_open=True, required=True),
    "width_y": Key("cell width between the frictional side walls [m]", low=0.0, low_open=True, required=True),
    "d_small": Key("small-grain diameter [m]", low=0.0, low_open=True, default=physics.D_SMALL),
    "d_large": Key("large-grain diameter [m]", low=0.0, low_open=True, default=physics.D_LARGE),
    "volume_ratio": Key(
        "total volume of small grains over that of large grains", low=0.0, low_open=True, default=2.0
    ),
    "density": Key("grain density [kg/m^3]", low=0.0, low_open=True, default=physics.RHO_GRAIN),
    "youngs_modulus": Key("Young's modulus E [Pa]", low=0.0, low_open=True, default=5e6),
    "poisson_ratio": Key("Poisson ratio nu", low=0.0, high=0.5, low_open=True, default=0.45),
    "friction": Key("Coulomb friction coefficient mu (grains and walls)", low=0.0, default=0.5),
    "restitution": Key(
        "normal coefficient of restitution e_n", low=0.0, high=1.0, low_open=True, default=0.01
    ),
    "gravity": Key("gravitational acceleration [m/s^2]", low=0.0, default=physics.G),
    "dt": Key("time step [s]; give dt or dt_fraction", low=0.0, low_open=True),
    "dt_fraction": Key(
        "time step as a fraction of the small grains' Rayleigh time (the paper's 2e-6 s is 0.031)",
        low=0.0,
        high=0.5,
        low_open=True,
    ),
    "insert_fraction": Key(
        "solid fraction of the random initial insertion", low=0.01, high=0.35, default=0.3
    ),
    "deposit": Key(
        "how the bed is formed: 'grow' (inserted at a reduced size in a closed box, grown to full size "
        "without gravity, then settled; no kinetic sieving) or 'fall' (inserted at full size and "
        "dropped under gravity, as in the paper; sieving lifts the large grains, docs/dem.md)",
        kind=str,
        choices=("grow", "fall"),
        default="grow",
    ),
    "grow_fraction": Key(
        "packing fraction of the closed box the grains grow in (deposit = 'grow')",
        low=0.35,
        high=0.64,
        default=0.57,
    ),
    "grow_time": Key(
        "duration of the growth to full size [s] (deposit = 'grow')", low=0.0, low_open=True, default=0.05
    ),
    "settle_time": Key(
        "longest settling under gravity [s] (the paper: 20)", low=0.0, low_open=True, default=20.0
    ),
    "settle_speed": Key(
        "settling ends early once the rms grain speed falls below this [m/s]", low=0.0, default=1e-3
    ),
    "u_top": Key(
        "speed of the driven top layer in x [m/s] (the paper: 0.05 and 0.08)", low=0.0, default=0.08
    ),
    "shear_time": Key("duration of shearing [s] (the paper: 60)", low=0.0, low_open=True, required=True),
    "output_interval": Key("time between particle frames [s]", low=0.0, low_open=True, default=0.05),
    "dense_interval": Key(
        "time between the frames of the dense record for short-lag MSD [s] (none by default)",
        low=0.0,
        low_open=True,
    ),
    "dense_window": Key(
        "the dense record covers the first this many seconds of shear", low=0.0, low_open=True, default=3.0
    ),
    "restart_interval": Key(
        "time between restart files [s] (a multiple of output_interval)", low=0.0, low_open=True, default=1.0
    ),
    "thermo_interval": Key("time between thermo rows [s]", low=0.0, low_open=True, default=0.01),
    "skin": Key(
        "neighbour-list skin [m] (0.1 d_s: fastest in benchmarks/dem.py)",
        low=0.0,
        low_open=True,
        default=1.5e-4,
    ),
    "neigh_every": Key("neighbour-list check interval [steps]", kind=int, low=1, high=1000, default=1),
    "seed": Key("random seed of the insertion", kind=int, low=1, high=2**31 - 1, default=12345),
    "contact_engine": Key(
        "the LAMMPS style that computes the contacts: 'lean' (bedarmor's plugin pair style "
        "bedarmor/granular: LAMMPS's law to round-off, walls included, 1.7x faster; docs/dem.md) or "
        "'granular' (LAMMPS's pair granular and fix wall/gran)",
        kind=str,
        choices=("lean", "granular"),
        default="lean",
    ),
    "tangential_law": Key(
        "the tangential contact law: 'mindlin/force' (LAMMPS's, the deck's) or 'history' (LIGGGHTS's "
        "'tangential history', the paper's engine's; contact_engine = 'lean' only)",
        kind=str,
        choices=("mindlin/force", "history"),
        default="mindlin/force",
    ),
}
PRESETS = ("tiny", "small", "column", "paper")


@dataclass(frozen=True)
class DemConfig:
    """One DEM run: geometry, materials, protocol and engine settings (SI units)."""

    n_grains: int
    length_x: float
    width_y: float
    shear_time: float
    d_small: float = DEM_KEYS["d_small"].default
    d_large: float = DEM_KEYS["d_large"].default
    volume_ratio: float = DEM_KEYS["volume_ratio"].default
    density: float = DEM_KEYS["density"].default
    youngs_modulus: float = DEM_KEYS["youngs_modulus"].default
    poisson_ratio: float = DEM_KEYS["poisson_ratio"].default
    friction: float = DEM_KEYS["friction"].default
    restitution: float = DEM_KEYS["restitution"].default
    gravity: float = DEM_KEYS["gravity"].default
    dt: float | None = DEM_KEYS["dt"].default
    dt_fraction: float | None = DEM_KEYS["dt_fraction"].default
    insert_fraction: float = DEM_KEYS["insert_fraction"].default
    deposit: str = DEM_KEYS["deposit"].default
    grow_fraction: float = DEM_KEYS["grow_fraction"].default
    grow_time: float = DEM_KEYS["grow_time"].default
    settle_time: float = DEM_KEYS["settle_time"].default
    settle_speed: float = DEM_KEYS["settle_speed"].default
    u_top: float = DEM_KEYS["u_top"].default
    output_interval: float = DEM_KEYS["output_interval"].default
    dense_interval: float | None = DEM_KEYS["dense_interval"].default
    dense_window: float = DEM_KEYS["dense_window"].default
    restart_interval: float = DEM_KEYS["restart_interval"].default
    thermo_interval: float = DEM_KEYS["thermo_interval"].default
    skin: float = DEM_KEYS["skin"].default
    neigh_every: int = DEM_KEYS["neigh_every"].default
    seed: int = DEM_KEYS["seed"].default
    contact_engine: str = DEM_KEYS["contact_engine"].default
    tangential_law: str = DEM_KEYS["tangential_law"].default

    @property
    def rayleigh_time(self):
        """Rayleigh time of the small grains [s]."""
        return physics.rayleigh_time(self.d_small, self.density, self.youngs_modulus, self.poisson_ratio)

    @property
    def timestep(self):
        """The time step [s]: dt, or dt_fraction x the Rayleigh time, or the paper's 2e-6 s."""
        if self.dt is not None:
            return self.dt
        return self.dt_fraction * self.rayleigh_time if self.dt_fraction is not None else 2e-6

    def grain_counts(self):
        """(n_small, n_large) with total small:large volume as close to volume_ratio as whole grains
        allow."""
        per_large = self.volume_ratio * (self.d_large / self.d_small) ** 3  # small grains per large grain
        n_large = max(int(round(self.n_grains / (1 + per_large))), 1)
        return self.n_grains - n_large, n_large

    def bed_height(self, fraction=SETTLED_PACKING):
        """Height [m] the bed's grains fill at solid fraction `fraction` (default: a settled bed's)."""
        n_small, n_large = self.grain_counts()
        solid = math.pi / 6 * (n_small * self.d_small**3 + n_large * self.d_large**3)
        return solid / (fraction * self.length_x * self.width_y)

    def steps(self, seconds):
        """A duration [s] in whole time steps (at least 1)."""
        return max(int(round(seconds / self.timestep)), 1)

    def to_dict(self):
        return {"dem": {k: v for k, v in asdict(self).items() if v is not None}}

    def to_toml(self):
        return to_toml(self.to_dict())


def preset(name):
    """The [dem] values of a named preset (one of PRESETS)."""
    if name not in PRESETS:
        raise InputError(f"unknown DEM preset {name!r}; choose one of {', '.join(PRESETS)}.")
    text = resources.files("bedarmor.data").joinpath("dem_presets.toml").read_text()
    return tomllib.loads(text)[name]


DRIVE_STEP = 0.01  # most small-grain diameters the driven layer may move in one step (the paper: 1e-4)


def dem_config(values: dict | None = None, preset_name: str | None = None) -> DemConfig:
    """A validated DemConfig from [dem] values laid over a preset's values.

    Parameters
    ----------
    values : dict, optional
        [dem] keys (`DEM_KEYS`, SI units).
    preset_name : str, optional
        One of PRESETS.

    Returns
    -------
    DemConfig
    """
    values = dict(values or {})
    merged = dict(preset(preset_name)) if preset_name else {}
    for given, other in (("dt", "dt_fraction"), ("dt_fraction", "dt")):
        if given in values:
            merged.pop(other, None)  # the config's time step replaces the preset's, in either form
    merged.update(values)
    checked = check_section("dem", merged, DEM_KEYS)
    if checked["dt"] is not None and checked["dt_fraction"] is not None:
        raise InputError("[dem] give dt or dt_fraction, not both.")
    config = DemConfig(**{k: v for k, v in checked.items()})
    if not config.d_small < config.d_large:  # a bidisperse bed: equal sizes do not segregate
        raise InputError(
            f"[dem] d_small must be below d_large (got {config.d_small:g} and {config.d_large:g} m): the "
            "bed is bidisperse."
        )
    if config.timestep > 0.2 * config.rayleigh_time:
        raise InputError(
            f"[dem] the time step {config.timestep:.3g} s exceeds 0.2 x the Rayleigh time "
            f"({config.rayleigh_time:.3g} s); contacts would not be resolved."
        )
    if config.u_top * config.timestep > DRIVE_STEP * config.d_small:
        raise InputError(
            f"[dem] u_top = {config.u_top:g} m/s moves the driven layer "
            f"{config.u_top * config.timestep / config.d_small:.2g} small-grain diameters a step (dt "
            f"{config.timestep:.3g} s), over {DRIVE_STEP:g}: its contacts would not be resolved; lower u_top "
            "or dt."
        )
    ratio = config.restart_interval / config.output_interval
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise InputError("[dem] restart_interval must be a whole multiple of output_interval.")
    if config.tangential_law == "history" and config.contact_engine != "lean":
        raise InputError("[dem] tangential_law = 'history' (LIGGGHTS's) needs contact_engine = 'lean'.")
    if config.deposit == "grow" and config.insert_fraction >= config.grow_fraction:
        raise InputError("[dem] insert_fraction must be below grow_fraction: the grains grow into the box.")
    if config.width_y < 2 * config.d_large or config.length_x < 2 * config.d_large:
        raise InputError("[dem] the cell must be at least two large grains long and wide.")
    if config.bed_height() < MIN_BED_DEPTH * config.d_large:
        raise InputError(
            f"[dem] {config.n_grains} grains make a bed {config.bed_height() * 1e3:.2g} mm deep on this "
            "cell, "
            f"under {MIN_BED_DEPTH} large grains: too shallow for a bed under the driven layer; give more "
            "n_grains or a smaller cell."
        )
    return config


def load_dem_config(path=None, preset_name: str | None = None) -> DemConfig:
    """DemConfig from a TOML file with a [dem] table over a preset.

    Parameters
    ----------
    path : path, optional
        TOML file with a [dem] table.
    preset_name : str, optional
        One of PRESETS (default `small` when there is no file).

    Returns
    -------
    DemConfig
    """
    values = {}
    if path is not None:
        document = read_toml(path)
        unknown = sorted(set(document) - {"dem"})
        if unknown:
            raise InputError(
                f"config file {str(path)!r} has unknown section [{unknown[0]}]; a DEM config has [dem]."
            )
        values = document.get("dem", {})
        if not isinstance(values, dict):  # [[dem]] makes an array of tables
            raise InputError(
                f"config file {str(path)!r}: [dem] must be one table of keys, not {type(values).__name__}."
            )
    if path is None and preset_name is None:
        preset_name = "small"
    return dem_config(values, preset_name)
