"""ConcentrationField from a ParticleTable: phi_l(t, z) and the packing C(z) (Methods; SI 2 and 5).

- 2-D (image detections, or a virtual laser sheet through 3-D particles): each disk adds to a z bin
  the exact area of the disk inside the bin (the integral of its chord), so
  phi_l = <A_l>_x / <A_l + A_s>_x and C = occupied area / (bin height x width).
- 3-D (DEM): each sphere adds the exact volume of the sphere inside the slab;
  phi_l = V_l / (V_l + V_s) and C = solid volume / (slab height x width x depth).
The bed's top z_s is `measure.top`'s: a driving layer's base (its grains are never bed), else
where C crosses half its saturated value (SI 2; 0.35 in the paper's experiments), after averaging
C over the first 100 s. Image detections can be
corrected for large cuts classified small (`measure.stereology`).
"""

import numba
import numpy as np
import pandas as pd
import xarray as xr

from bedarmor.errors import InputError
from bedarmor.measure.field import make_field
from bedarmor.measure.particles import particle_table
from bedarmor.measure.stereology import check_threshold, corrected_concentration, grain_diameters
from bedarmor.measure.top import bed_grains, driving_layer_base, mark_top


@numba.njit(cache=True)
def _part_below(h, r, solid):
    """Area of a disk (or volume of a sphere, solid=True) of radius r below height h from its centre."""
    h = min(max(h, -r), r)
    if solid:
        return np.pi * (r * r * h - h**3 / 3.0) + 2.0 * np.pi * r**3 / 3.0
    return h * np.sqrt(r * r - h * h) + r * r * np.arcsin(h / r) + 0.5 * np.pi * r * r


MAX_BINS = 100_000  # bins of a field: d_s / 2 bins of a 1-m deep bed are 1,333
FINEST_BIN = 0.01  # dz below this share of the grains' median diameter: other units than the table's


@numba.njit(cache=True)
def _bin_amounts(frame_index, z, r, large, z0, dz, n_bins, n_frames, solid):
    """Area (or volume) per frame, species (0 small, 1 large) and z bin: (n_frames, 2, n_bins)."""
    out = np.zeros((n_frames, 2, n_bins))
    for i in range(z.size):
        first = max(int(np.floor((z[i] - r[i] - z0) / dz)), 0)
        last = min(int(np.floor((z[i] + r[i] - z0) / dz)), n_bins - 1)
        below = _part_below(z0 + first * dz - z[i], r[i], solid)
        for k in range(first, last + 1):
            upper = _part_below(z0 + (k + 1) * dz - z[i], r[i], solid)
            out[frame_index[i], large[i], k] += upper - below
            below = upper
    return out


def laser_sheet(table, y0, thickness=0.0):
    """The 2-D section of 3-D particles cut by the sheet |y - y0| <= thickness/2 [m].

    Each sphere that reaches the sheet becomes a disk of the largest radius it shows inside it,
    sqrt(R^2 - dy^2) with dy its centre's distance to the sheet (0 inside); species stay the true ones.
    """
    if "y" not in table:
        raise InputError("a laser-sheet slice needs 3-D particles with a 'y' column.")
    dy = np.maximum(np.abs(table["y"].to_numpy() - y0) - 0.5 * thickness, 0.0)
    radius = 0.5 * table["d"].to_numpy()
    cut = dy < radius
    if not cut.any():
        raise InputError(f"the laser sheet at y = {y0} m cuts no particle.")
    section = table.loc[cut].drop(columns="y").copy()
    section["d"] = 2.0 * np.sqrt(radius[cut] ** 2 - dy[cut] ** 2)
    return section.reset_index(drop=True)


def _extent(low, high):
    return float(np.max(high) - np.min(low))


def concentration_field(
    table: pd.DataFrame,
    dz: float,
    *,
    z_range: tuple[float, float] | None = None,
    width: float | None = None,
    depth: float | None = None,
    volumetric: bool = False,
    slice_y: float | None = None,
    cut_threshold: float | None = None,
    top: float | None = None,
) -> xr.Dataset:
    """ConcentrationField phi_l(t, z) and packing(t, z) of a ParticleTable (Methods; SI 2, 5).

    Parameters
    ----------
    table : DataFrame
        A ParticleTable.
    dz : float
        Bin height [m].
    z_range : (z_min, z_max), optional
        Binned span [m] (default: the particles' extent).
    width : float, optional
        Streamwise span averaged over [m] (default: the particles' x extent).
    depth : float, optional
        Cross-stream span for volumetric packing [m] (default: the y extent).
    volumetric : bool
        3-D sphere volumes instead of 2-D disk areas.
    slice_y : float, optional
        First cut 3-D particles by a laser sheet at y = slice_y [m].
    cut_threshold : float, optional
        The species threshold [m] the 2-D cuts were classified with: phi_l is corrected for the
        large cuts that look smaller than it (`stereology.corrected_concentration`; it must be at
        or above d_s). The grain diameters are those the table's attrs record
        (`stereology.grain_diameters`; the paper's by default).
    top : float, optional
        The bed's top [m] where it is known already (the base of a driving layer cut away before).
        By default a table with a driving layer (`driven` rows) gets that layer's base, and any
        other the half-saturated packing surface (`measure.top`).

    Returns
    -------
    xarray.Dataset
        The ConcentrationField (`measure.field`) of the bed grains (a driving layer is never bed),
        with the bed's top z_s, top_method, packing_saturated and surface_packing in attrs
        (`top.mark_top`).
    """
    if not dz > 0:
        raise InputError(f"bin height dz must be positive (got {dz}).")
    diameters = grain_diameters(getattr(table, "attrs", {}))
    if cut_threshold is not None:
        if volumetric:
            raise InputError("the cut correction is for 2-D cuts, not volumetric concentration.")
        check_threshold(cut_threshold, diameters[0])
    table = particle_table(table)
    if top is None:
        top = driving_layer_base(table)
    table = bed_grains(table)
    if table.empty:
        raise InputError("every grain of the table belongs to the driving layer (`driven`); there is no bed.")
    mode = "2-D disk areas"
    if slice_y is not None:
        if volumetric:
            raise InputError("choose either a laser-sheet slice or volumetric concentration, not both.")
        table = laser_sheet(table, slice_y)
        mode = f"laser sheet at y = {slice_y} m"
    elif volumetric:
        if "y" not in table:
            raise InputError("volumetric concentration needs 3-D particles with a 'y' column.")
        mode = "3-D sphere volumes"
    r = 0.5 * table["d"].to_numpy()
    z = table["z"].to_numpy()
    x = table["x"].to_numpy()
    z_min, z_max = z_range if z_range is not None else (float(np.min(z - r)), float(np.max(z + r)))
    if not z_max > z_min:
        raise InputError(f"z_range must have z_max > z_min (got {z_min}, {z_max}).")
    n_bins = max(int(np.ceil((z_max - z_min) / dz - 1e-9)), 1)
    if n_bins > MAX_BINS:  # the field would not fit in memory, nor resolve anything a grain can
        raise InputError(
            f"bin height dz = {dz:g} gives {n_bins:.3g} bins over {z_max - z_min:.3g} (units of z); give "
            f"dz >= {(z_max - z_min) / MAX_BINS:.3g} (at most {MAX_BINS} bins)."
        )
    grain = float(np.median(table["d"]))
    if dz < grain * FINEST_BIN:  # a table in mm binned at the default dz in m, most often
        raise InputError(
            f"bin height dz = {dz:g} is 1/{grain / dz:.3g} of the grains' median diameter {grain:.3g} "
            f"(units of z); give the table and dz in the same units (metres: the default dz is d_s / 6)."
        )
    if n_bins < 2:  # a profile needs two bins
        raise InputError(
            f"bin height dz = {dz:g} gives one bin over {z_max - z_min:.3g} (units of z); give dz <= "
            f"{(z_max - z_min) / 2:.3g} (a profile needs at least two bins)."
        )
    frames, frame_index = np.unique(table["frame"].to_numpy(), return_inverse=True)
    amounts = _bin_amounts(
        frame_index,
        z,
        r,
        (table["species"] == "large").to_numpy().astype(np.int64),
        z_min,
        dz,
        n_bins,
        frames.size,
        volumetric,
    )
    width = width if width is not None else _extent(x - r, x + r)
    cross_section = width * dz
    if volumetric:
        y = table["y"].to_numpy()
        depth = depth if depth is not None else _extent(y - r, y + r)
        cross_section *= depth
    total = amounts.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = np.where(total > 0, amounts[:, 1] / total, np.nan)
    if cut_threshold is not None:
        phi = corrected_concentration(phi, cut_threshold, *diameters)
        mode += f", cut-corrected for threshold {cut_threshold:.4g} m"
    t = table.groupby("frame", sort=True)["t"].first().to_numpy()
    z_centres = z_min + dz * (np.arange(n_bins) + 0.5)
    attrs = {
        "source": "particles",
        "mode": mode,
        "dz": dz,
        "width": width,
        **({"depth": depth} if volumetric else {}),
    }
    field = make_field(phi, t, z_centres, packing=total / cross_section, attrs=attrs).assign_coords(
        frame=("t", frames)
    )
    return mark_top(field, top)


def bin_time(field, width):
    """Average a ConcentrationField over consecutive time bins of `width` seconds (t = bin centres)."""
    if not width > 0:
        raise InputError(f"time-bin width must be positive (got {width}).")
    t = field["t"].values
    edges = np.arange(t[0], t[-1] + width, width)
    if edges.size < 2:
        edges = np.array([t[0], t[0] + width])
    binned = field.drop_vars("frame", errors="ignore").groupby_bins("t", edges, right=False).mean()
    centres = np.array([interval.mid for interval in binned["t_bins"].values])
    return binned.rename({"t_bins": "t"}).assign_coords(t=("t", centres, {"units": "s"})).transpose("t", "z")


def bed_surface(particles, dz):
    """The bed's top [m] of a ParticleTable (`top.bed_top`): a driving layer's base, else the
    half-saturated packing (volumetric for 3-D particles with y, disk areas for 2-D)."""
    from bedarmor.measure.top import bed_top

    return bed_top(particles, dz)[0]
