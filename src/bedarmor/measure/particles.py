"""ParticleTable: one row per particle per frame, SI units (ARCHITECTURE.md).

Columns: frame (int), t [s], x, z [m] (z up from the channel bottom), d [m] (true diameter for
DEM, apparent cross-section diameter for images), species (categorical small/large); optional
y [m] (3-D sources), particle (track id, the trackpy convention), vx, vz [m/s], driven (a DEM's
driving layer, true/false: never bed, `measure.top`). Any other column (an image's `mass`) is
kept, after these.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.errors import InputError, brief
from bedarmor.fileio import is_text_table, read_csv_table

REQUIRED = ("frame", "t", "x", "z", "d", "species")
OPTIONAL = ("y", "particle", "vx", "vz", "driven")
SPECIES = pd.CategoricalDtype(["small", "large"])
#: The paper's fixed apparent-diameter threshold between small and large grains (SI section 3) [m].
PAPER_THRESHOLD = 1.38e-3


def assign_species(d, threshold=PAPER_THRESHOLD):
    """Species from diameter d [m]: 'large' where d > threshold [m], else 'small'."""
    d = np.asarray(d, dtype=float)
    return pd.Categorical(np.where(d > threshold, "large", "small"), dtype=SPECIES)


def _check_finite(table, column, name):
    values = pd.to_numeric(table[column], errors="coerce").to_numpy(float)
    bad = ~np.isfinite(values)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{name}: column {column!r} has {bad.sum()} NaN, infinite or non-numeric values (first at row "
            f"{row})."
        )
    return values


def particle_table(data, threshold: float | None = None, name: str = "particle table") -> pd.DataFrame:
    """A validated ParticleTable (a new DataFrame) from any DataFrame-like with the schema's columns.

    Parameters
    ----------
    data : DataFrame-like
        Columns frame, t, x, z, d, species (and optionally y, particle, vx, vz), SI units. Without
        a frame column, frames are numbered in the order of the distinct times t.
    threshold : float, optional
        Assign species from d [m] (large above it), ignoring any species column; without it a
        species column is required.
    name : str
        What the data is, for the error message.

    Returns
    -------
    DataFrame
        The ParticleTable; extra columns and attrs are kept. Raises InputError, one sentence, on
        the first problem found.
    """
    table = pd.DataFrame(data).reset_index(drop=True)
    if "frame" not in table and "t" in table:
        table["frame"] = frames_from_times(table, name)
    needed = [c for c in REQUIRED if c != "species" or threshold is None]
    missing = [c for c in needed if c not in table]
    if missing:
        hint = " (or a diameter threshold [m], --threshold, to assign it)" if missing == ["species"] else ""
        raise InputError(
            f"{name}: missing column(s) {', '.join(missing)}; a ParticleTable needs "
            f"{', '.join(REQUIRED)}{hint}."
        )
    if table.empty:
        raise InputError(f"{name}: it has no rows.")
    out = pd.DataFrame({"frame": _integers(table, "frame", name)})
    for column in ("t", "x", "z", "d") + tuple(c for c in ("y", "vx", "vz") if c in table):
        out[column] = _check_finite(table, column, name)
    if (out["d"] <= 0).any():
        raise InputError(f"{name}: diameters must be positive; {(out['d'] <= 0).sum()} rows have d <= 0.")
    if threshold is not None and len(out) > 1 and not out["d"].min() <= threshold < out["d"].max():
        raise InputError(
            f"{name}: a threshold of {threshold:g} m puts every grain in one species (its diameters are "
            f"{out['d'].min():g}-{out['d'].max():g} m); it is a diameter in metres (the paper's 1.38 mm is "
            "1.38e-3)."
        )
    out["species"] = (
        assign_species(out["d"], threshold) if threshold is not None else _species(table["species"], name)
    )
    if "particle" in table:
        out["particle"] = _integers(table, "particle", name)
        repeated = out.duplicated(["frame", "particle"])
        if repeated.any():  # a frame's packing would count such grains twice
            row = out[repeated].iloc[0]
            raise InputError(
                f"{name}: particle {int(row['particle'])} appears twice in frame {int(row['frame'])} "
                f"({int(repeated.sum())} repeated (frame, particle) rows)."
            )
    if "driven" in table:
        out["driven"] = _flags(table["driven"], "driven", name)
    _check_time_order(out, name)
    extra = [c for c in table.columns if c not in out and c not in REQUIRED + OPTIONAL]
    result = pd.concat([out[[c for c in REQUIRED + OPTIONAL if c in out]], table[extra]], axis=1)
    result.attrs = dict(getattr(data, "attrs", {}))  # provenance (e.g. an image record's species threshold)
    return result


TRUE, FALSE = {"true", "1", "1.0", "yes"}, {"false", "0", "0.0", "no", "", "nan", "none"}


def _flags(column, label, name):
    """A boolean column (a DEM's `driven` flag) from booleans, 0/1 or true/false text; missing is
    false; anything else is one sentence."""
    if column.dtype == bool:
        return column.to_numpy()
    text = column.fillna(False).astype(str).str.strip().str.lower()
    bad = ~text.isin(TRUE | FALSE)
    if bad.any():
        raise InputError(
            f"{name}: column {label!r} must hold true/false (or 1/0); row {int(np.flatnonzero(bad)[0])} "
            f"holds {column[bad].iloc[0]!r}."
        )
    return text.isin(TRUE).to_numpy()


def frames_from_times(table, name):
    """Frame numbers 0, 1, ... in the order of the distinct times t [s] of a table without a frame
    column."""
    times = _check_finite(table, "t", name)
    return np.unique(times, return_inverse=True)[1].astype(np.int64)


def _integers(table, column, name):
    values = _check_finite(table, column, name)
    if np.any(values != np.round(values)):
        raise InputError(f"{name}: column {column!r} must hold whole numbers.")
    return values.astype(np.int64)


def _species(column, name):
    values = pd.Categorical(column)
    if (values.codes < 0).any():
        raise InputError(f"{name}: column 'species' has {(values.codes < 0).sum()} missing values.")
    names = [str(c).strip().lower() for c in values.categories]
    unknown = sorted(set(names) - set(SPECIES.categories))
    if unknown:
        raise InputError(
            f"{name}: unknown species {', '.join(map(repr, unknown[:3]))}; allowed are 'small' and 'large'."
        )
    mapping = np.array([SPECIES.categories.get_loc(n) for n in names])
    return pd.Categorical.from_codes(mapping[values.codes], dtype=SPECIES)


def _check_time_order(table, name):
    times = table.groupby("frame", sort=True)["t"].agg(["min", "max"])
    if (times["max"] - times["min"]).abs().max() > 0:
        frame = times.index[(times["max"] > times["min"]).to_numpy()][0]
        raise InputError(f"{name}: frame {frame} has more than one time t.")
    if np.any(np.diff(times["min"].to_numpy()) <= 0):
        raise InputError(f"{name}: frames are out of time order (t must increase with frame).")


def write_particles(table, path):
    """Write a ParticleTable to Parquet (validated first)."""
    particle_table(table).to_parquet(path, index=False)


def read_particles(path, threshold: float | None = None) -> pd.DataFrame:
    """Read and validate a ParticleTable.

    Parameters
    ----------
    path : path
        Parquet or CSV file (told by its content, whatever its name).
    threshold : float, optional
        Assign species from d [m] instead of the species column.

    Returns
    -------
    DataFrame
        The ParticleTable (`particle_table`).
    """
    path = Path(path)
    what = f"particle file {str(path)!r}"
    if is_text_table(path):
        data = read_csv_table(path, what)
    else:
        try:
            data = pd.read_parquet(path)
        except (OSError, ValueError) as err:
            raise InputError(f"{what} could not be read ({brief(err)}).") from None
    return particle_table(data, threshold=threshold, name=what)


SIZE_FACTOR = 3.0  # a species' median table diameter may differ from the size given by this factor at most


def check_table_sizes(table, d_small, d_large, name="particle table"):
    """One sentence where a species' median diameter in the table is more than SIZE_FACTOR from the
    size the measurement takes (d_small, d_large [m]): the table is in other units (mm), or the
    sizes given are not its grains'. A laser sheet's cut disks (apparent diameters, 0.5-1 x the
    true) stay well inside the factor."""
    for species, size in (("small", d_small), ("large", d_large)):
        median = float(table.loc[table["species"] == species, "d"].median())
        if np.isfinite(median) and not size / SIZE_FACTOR <= median <= size * SIZE_FACTOR:
            raise InputError(
                f"{name}: its {species} grains are {median:.3g} across (median d), {median / size:.3g} x the "
                f"d_{species} = {size:g} m the measurement takes; give the table in metres, or --d-small "
                "and --d-large of its grains."
            )
