"""ConcentrationField: phi_l(t, z) as an xarray Dataset, with one builder, one checker and one reader.

Layout (ARCHITECTURE.md): `phi_l(t, z)` (1) and, where the source has it, `packing(t, z)` (1);
coordinates `t` and `z` in s and m (or dimensionless, said in their `units`); provenance in
attrs (`source`, and `z_s`, the bed surface, where known). Every source builds its field with
`make_field`, and every reader of a field (the CLI, the armor metrics) gets it through
`check_field`, so a model run, a DEM run and an experiment are measured alike.
"""

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bedarmor.errors import InputError, brief
from bedarmor.fileio import is_text_table

if TYPE_CHECKING:  # xarray is imported where a Dataset is made or read (slow to import)
    import xarray as xr


def field_layout(phi, t, z, packing=None, t_units="s", z_units="m", attrs=None):
    """The ConcentrationField's variables as plain arrays: {"data_vars", "coords", "attrs"}, as
    xarray.Dataset takes them (`make_field`) and `fileio.write_netcdf` writes them without xarray."""
    data = {
        "phi_l": (
            ("t", "z"),
            np.asarray(phi, float),
            {"long_name": "large-grain concentration", "units": "1"},
        )
    }
    if packing is not None:
        data["packing"] = (
            ("t", "z"),
            np.asarray(packing, float),
            {"long_name": "packing fraction C", "units": "1"},
        )
    coords = {
        "t": ("t", np.asarray(t, float), {"units": t_units, "long_name": "time"}),
        "z": (
            "z",
            np.asarray(z, float),
            {"units": z_units, "long_name": "elevation above the channel bottom"},
        ),
    }
    return {"data_vars": data, "coords": coords, "attrs": dict(attrs or {})}


def make_field(phi, t, z, packing=None, t_units="s", z_units="m", attrs=None):
    """A ConcentrationField from phi_l (n_t, n_z) at times t and elevations z (increasing).

    packing: the packing fraction C (n_t, n_z), optional; attrs: provenance (copied).
    """
    import xarray as xr

    return check_field(xr.Dataset(**field_layout(phi, t, z, packing, t_units, z_units, attrs)))


def check_field(field, name="concentration field"):
    """The field, checked: phi_l(t, z) present, finite coordinates, t increasing; z sorted upwards.

    A field whose z runs downward is returned with z increasing (the same field).
    """
    import xarray as xr

    if not isinstance(field, xr.Dataset) or "phi_l" not in field or set(field["phi_l"].dims) != {"t", "z"}:
        found = (
            ", ".join(f"{k}({', '.join(map(str, v.dims))})" for k, v in field.data_vars.items())
            if isinstance(field, xr.Dataset)
            else type(field).__name__
        )
        raise InputError(f"{name} needs a variable phi_l(t, z); it has {found or 'no variables'}.")
    t, z = field["t"].values, field["z"].values
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(z))):
        raise InputError(f"{name}: its t and z coordinates must be finite numbers.")
    if z.size < 2 or t.size < 1:
        raise InputError(f"{name} needs at least one time and two elevations (has {t.size} and {z.size}).")
    if np.any(np.diff(t) <= 0):
        raise InputError(f"{name}: its times t must increase strictly.")
    if np.any(np.diff(z) == 0):
        raise InputError(f"{name}: its elevations z repeat.")
    if np.any(np.diff(z) < 0):
        field = field.sortby("z")
        if np.any(np.diff(field["z"].values) <= 0):
            raise InputError(f"{name}: its elevations z are not monotonic.")
    check_number_attrs(field, name)
    check_packing(field, name)
    return field.transpose("t", "z", ...)


NUMBER_ATTRS = ("z_s", "packing_saturated", "surface_packing", "dz", "width")  # read as numbers downstream


def check_number_attrs(field, name):
    """One sentence where an attribute the measurements read as a number (NUMBER_ATTRS) is not one
    (a text, a list); NaN is allowed (unknown)."""
    for key in NUMBER_ATTRS:
        if key not in field.attrs:
            continue
        value = np.asarray(field.attrs[key])
        if value.size != 1 or value.dtype.kind not in "iuf":
            raise InputError(
                f"{name}: its attribute {key} must be one number (it holds {field.attrs[key]!r})."
            )
        field.attrs[key] = float(value.item())


def check_packing(field, name):
    """One sentence where a packing C(t, z) is given but is not finite and >= 0 wherever phi_l is
    finite, or is 0 there everywhere (the solid-equivalent thickness would be 0 or negative)."""
    if "packing" not in field:
        return
    if set(field["packing"].dims) != {"t", "z"}:
        raise InputError(f"{name}: its packing must be a variable packing(t, z), like phi_l.")
    defined = np.isfinite(field["phi_l"].transpose("t", "z").values)
    packing = field["packing"].transpose("t", "z").values[defined]
    if packing.size and not (np.all(np.isfinite(packing)) and packing.min() >= 0 and packing.max() > 0):
        low, high = (f(packing) if np.isfinite(packing).any() else np.nan for f in (np.nanmin, np.nanmax))
        raise InputError(
            f"{name}: its packing must be finite, at least 0 and not all 0 wherever phi_l is defined (it "
            f"holds {low:.3g} to {high:.3g}); drop the variable to weigh every bin alike."
        )


def read_field(path) -> "xr.Dataset":
    """Read and check a ConcentrationField.

    Parameters
    ----------
    path : path
        NetCDF file with phi_l(t, z), or a CSV table of (t, z, phi_l) rows (told by its content).

    Returns
    -------
    xarray.Dataset
        The field, z increasing (`check_field`).
    """
    import xarray as xr

    if Path(path).is_dir():
        raise InputError(f"concentration field {str(path)!r} is a folder, not a NetCDF file.")
    if is_text_table(path):
        return field_from_table(path)
    try:
        field = xr.load_dataset(path)
    except (OSError, ValueError) as err:
        raise InputError(
            f"concentration field {str(path)!r} could not be read as NetCDF ({brief(err)})."
        ) from None
    return check_field(field, f"concentration field {str(path)!r}")


def field_from_table(path):
    """A ConcentrationField from a long CSV table: one row per (t, z) with columns t [s], z [m], phi_l
    and optionally packing; (t, z) pairs missing from the table are NaN, a repeated pair is refused.
    It carries no z_s (the readers then find the surface themselves)."""
    import pandas as pd

    from bedarmor.fileio import read_csv_table

    name = f"concentration field {str(path)!r}"
    table = read_csv_table(path, name)
    needed = ["t", "z", "phi_l"]
    if not set(needed) <= set(table.columns):
        raise InputError(
            f"{name} needs a NetCDF file or a CSV with columns t, z, phi_l (one row per time and "
            f"elevation); it has {', '.join(map(str, table.columns)) or 'no columns'}."
        )
    columns = needed + (["packing"] if "packing" in table else [])
    numbers = table[columns].apply(pd.to_numeric, errors="coerce")
    if (numbers.isna() & table[columns].notna()).any().any():  # a blank cell is a missing value
        raise InputError(f"{name} holds a value in columns {', '.join(columns)} that is not a number.")
    if numbers.duplicated(["t", "z"]).any():
        raise InputError(f"{name} gives one (t, z) more than once.")
    grid = numbers.set_index(["t", "z"]).to_xarray()
    return check_field(grid, name)
