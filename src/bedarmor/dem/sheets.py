"""What a camera would see of a DEM bed: virtual laser sheets through it, and their ConcentrationField.

The DEM is measured the way the experiment is (Methods; SI 2): phi_l(z, t) and the packing from
plane cuts through the bed grains; the bed's top is the driving layer's base (`measure.top`).
N_SHEETS evenly spaced sheets are laid side by side in x
(shifted by one cell length each), so they average like a longer image.
"""

import numpy as np
import pandas as pd

from bedarmor.errors import InputError
from bedarmor.measure.concentration import concentration_field, laser_sheet
from bedarmor.measure.top import bed_grains, driving_layer_base

N_SHEETS = 5


def sheet_section(particles, config, n_sheets=N_SHEETS):
    """The cuts of particles by n_sheets sheets across the cell width, side by side in x; a grain cut
    by several sheets is a separate disk in each (its id offset by the sheet's number times the
    largest id plus one), as in a longer image."""
    positions = np.linspace(config.d_large, config.width_y - config.d_large, n_sheets)
    stride = int(particles["particle"].max()) + 1 if "particle" in particles and len(particles) else 0
    return pd.concat(
        [
            laser_sheet(particles, y0)
            .assign(x=lambda t, k=k: t["x"] + k * config.length_x)
            .pipe(lambda t, k=k: t.assign(particle=t["particle"] + k * stride) if stride else t)
            for k, y0 in enumerate(positions)
        ],
        ignore_index=True,
    )


def sheet_field(frames, config, n_sheets=N_SHEETS, z_range=None):
    """phi_l(t, z) and packing of the bed grains, from virtual laser sheets; z_s the bed's top.

    The driving layer is not bed (`measure.top`): the field holds the bed grains only, and its
    z_s is the driving layer's base, found from the 3-D grains before the cut. z_range [m]
    defaults to the floor up to d_l above the highest centre.
    """
    z_range = z_range or (0.0, float(frames["z"].max()) + config.d_large)
    top = driving_layer_base(frames)
    bed = bed_grains(frames)
    field = concentration_field(
        sheet_section(bed, config, n_sheets),
        config.d_small / 2,
        z_range=z_range,
        width=n_sheets * config.length_x,
        top=top,
    )
    if "z_s" not in field.attrs:
        raise InputError(
            "no bed top found in the DEM run: it has no driving layer and its packing never "
            "reaches half its saturated value."
        )
    return field


def volume_field(frames, config, z_range=None):
    """phi_l(t, z) and packing of the bed grains from their exact sphere volumes in slabs of d_s/2
    over the whole cell: the least noisy measure of the DEM's armor (every grain counts, none is
    cut), beside the sheets that show what a camera sees. z_s, z_range: as `sheet_field`."""
    z_range = z_range or (0.0, float(frames["z"].max()) + config.d_large)
    return concentration_field(
        bed_grains(frames),
        config.d_small / 2,
        z_range=z_range,
        width=config.length_x,
        depth=config.width_y,
        volumetric=True,
        top=driving_layer_base(frames),
    )
