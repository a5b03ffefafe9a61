"""One top of the bed for every source (docs/parameters.md, "One top of the bed"; issue 21).

- A source with a driving boundary (a DEM ParticleTable whose `driven` column flags the driving
  layer): the driving layer is not bed. The bed's top is the layer's base, its grains' mean centre
  less half their mean diameter, averaged over the first SURFACE_WINDOW seconds (SI 2's window; the
  paper: "driven by a layer of large grains deposited at the surface"). The packing is not used,
  so a bed-load layer dilated by the drive stays under the top.
- A source without one (an experiment, any other ParticleTable): z_s, where the packing averaged
  over the first 100 s crosses half its saturated value (SI 2; `measure.surface`).

Bed grains above the top (large grains risen into the driving layer's gaps) are excluded on both
sides: the armor is sought at and below the top, the kinematics are measured below it, and the
model calibrated from the source has H = top.
"""

import numpy as np

from bedarmor.errors import InputError
from bedarmor.measure.surface import (
    SURFACE_WINDOW,
    early_packing,
    half_saturation,
    saturated_packing,
    surface_elevation,
)

DRIVING_BASE = "base of the driving layer"
HALF_SATURATED = "packing at half its saturated value (SI 2)"


def driven_mask(table):
    """Boolean array: the rows of the driving layer (all False without a `driven` column)."""
    if "driven" not in table:
        return np.zeros(len(table), dtype=bool)
    return table["driven"].fillna(False).to_numpy(dtype=bool)


def bed_grains(table):
    """The table without its driving layer (the table itself when it has none)."""
    driven = driven_mask(table)
    return table.loc[~driven] if driven.any() else table


def driving_layer_base(table, window=SURFACE_WINDOW):
    """Base [m] of the driving layer over the first `window` s: mean centre less half the mean
    diameter of its grains (true diameters: call it before any laser-sheet cut); None without one."""
    driven = driven_mask(table)
    if not driven.any():
        return None
    layer = table.loc[driven]
    t = layer["t"].to_numpy(float)
    early = layer.loc[t <= t.min() + window]
    return float(early["z"].mean() - 0.5 * early["d"].mean())


def check_bed_below(table, top):
    """Refuse, in one sentence, a table whose bed grains all lie above its top [m]."""
    bed = bed_grains(table)
    if bed.empty or not (bed["z"] < top).any():
        raise InputError(
            f"no bed grain lies below the driving layer's base at z = {top:.4g} m; the table holds "
            "a driving layer but no bed under it."
        )


def bed_top(table, dz=None, window=SURFACE_WINDOW):
    """(top [m], how it was found) of a ParticleTable: the driving layer's base where the table has
    one, else the half-saturated packing surface of its grains in bins of dz [m] (default d_s / 2
    of the table's grains: `stereology.grain_diameters`), in 2-D disk areas as `analyze
    concentration` measures by default, so that every command finds one top (a laser sheet cut
    from a DEM table has y but too few grains in it for a volumetric packing)."""
    base = driving_layer_base(table, window)
    if base is not None:
        check_bed_below(table, base)
        return base, DRIVING_BASE
    from bedarmor.measure.concentration import concentration_field
    from bedarmor.measure.stereology import grain_diameters

    d_small, d_large = grain_diameters(getattr(table, "attrs", {}))
    dz = dz if dz is not None else 0.5 * d_small
    radius = 0.5 * table["d"].to_numpy(float)
    z = table["z"].to_numpy(float)
    z_range = (float(np.min(z - radius)), float(np.max(z + radius)) + d_large)  # room above the top
    field = concentration_field(
        table, dz, z_range=z_range
    )  # 2-D disk areas: `analyze concentration`'s default
    if "z_s" not in field.attrs:
        raise InputError(
            "no bed surface found (the packing never reaches half its saturated value); give the surface z_s."
        )
    return float(field.attrs["z_s"]), HALF_SATURATED


def mark_top(field, top=None):
    """Write the bed's top into a ConcentrationField's attrs (in place; returns the field).

    z_s = top where given (a driving layer's base), else where the packing averaged over the first
    100 s crosses half its saturated value (left unset where it never does); top_method says which;
    packing_saturated = that saturated packing C_sat (for the solid-equivalent thickness) and
    surface_packing = C_sat / 2 (the paper's 0.35 where no saturated value is found).
    """
    packing, z = early_packing(field), field["z"].values
    saturated = saturated_packing(packing, z)
    threshold = half_saturation(packing, z)
    field.attrs.update(surface_packing=threshold)
    if np.isfinite(saturated):
        field.attrs.update(packing_saturated=saturated)
    if top is not None:
        field.attrs.update(z_s=float(top), top_method=DRIVING_BASE)
        return field
    z_s = float(surface_elevation(packing, z, threshold)[0])
    if np.isfinite(z_s):
        field.attrs.update(z_s=z_s, top_method=HALF_SATURATED)
    return field
