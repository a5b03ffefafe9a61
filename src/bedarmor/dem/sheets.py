"""What a camera would see of a DEM bed: virtual laser sheets through it, and their ConcentrationField.

The DEM is measured the way the experiment is (Methods; SI 2): phi_l(z, t) from plane cuts, the
surface z_s from the packing of the cuts. N_SHEETS evenly spaced sheets are laid side by side in x
(shifted by one cell length each), so they average like a longer image.
"""

import numpy as np
import pandas as pd

from bedarmor.errors import InputError
from bedarmor.measure.concentration import concentration_field, laser_sheet

N_SHEETS = 5


def sheet_section(particles, config, n_sheets=N_SHEETS):
    """The cuts of particles by n_sheets sheets across the cell width, side by side in x."""
    positions = np.linspace(config.d_large, config.width_y - config.d_large, n_sheets)
    return pd.concat(
        [
            laser_sheet(particles, y0).assign(x=lambda t, k=k: t["x"] + k * config.length_x)
            for k, y0 in enumerate(positions)
        ],
        ignore_index=True,
    )


def sheet_field(frames, config, n_sheets=N_SHEETS, z_range=None):
    """phi_l(t, z) of the bed grains and the packing of all grains, from virtual laser sheets.

    z_s is where that packing, averaged over the first 100 s (the whole run here), crosses half
    its saturated value (SI 2; `measure.surface`). The driven layer counts for the packing: it is
    the top of the granular pack, the DEM's stand-in for the fluid above the bed; without it the
    sheared, dilated bed-load layer would sit above the surface. z_range [m] defaults to the floor
    up to d_l above the highest centre.
    """
    z_range = z_range or (0.0, float(frames["z"].max()) + config.d_large)
    width = n_sheets * config.length_x
    dz = config.d_small / 2
    pack = concentration_field(sheet_section(frames, config, n_sheets), dz, z_range=z_range, width=width)
    bed = frames[~frames["driven"]]
    field = concentration_field(sheet_section(bed, config, n_sheets), dz, z_range=z_range, width=width)
    if "z_s" not in pack.attrs:
        raise InputError(
            "no bed surface found in the DEM run: the packing of its laser sheets never reaches 0.35."
        )
    field["packing"] = pack["packing"]
    field.attrs.update(z_s=pack.attrs["z_s"], packing="all grains, driven layer included")
    return field
