"""The bed surface z_s: where the packing fraction crosses half its saturated value going up (paper
SI section 2: "fifty percent of its saturated value"; the paper's fixed 0.35 is that half for its
experiments, whose saturated packing did not vary). The saturated value is measured on each source:
the bulk packing of its time-averaged profile (virtual DEM sheets and sections of a random packing
saturate near 0.6, so their half is ~0.30)."""

import numpy as np

SURFACE_PACKING = 0.35  # the paper's fixed threshold: the first cut that finds the bed's bulk
SURFACE_FRACTION = 0.5  # z_s is where the packing crosses this share of its saturated value
SURFACE_WINDOW = 100.0  # s: the packing is averaged over the first 100 s first


def surface_elevation(packing, z, threshold=SURFACE_PACKING):
    """z_s per profile: the highest z where the packing falls through threshold going up (NaN if never)."""
    packing = np.atleast_2d(np.asarray(packing, dtype=float))
    z = np.asarray(z, dtype=float)
    packed = np.nan_to_num(packing) >= threshold
    crossing = packed[:, :-1] & ~packed[:, 1:]
    has = crossing.any(axis=1)
    k = z.size - 2 - np.argmax(crossing[:, ::-1], axis=1)
    rows = np.arange(packing.shape[0])
    lo, hi = packing[rows, k], packing[rows, k + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        z_s = z[k] + (lo - threshold) / (lo - hi) * (z[k + 1] - z[k])
    return np.where(has, z_s, np.nan)


def saturated_packing(packing, z, first_cut=SURFACE_PACKING):
    """The bulk packing of a time-averaged profile: its mean from the lowest z where it reaches
    first_cut up to three quarters of the way to its highest crossing of first_cut (the top quarter
    holds the surface's own transition); NaN where it never crosses first_cut."""
    packing = np.nan_to_num(np.asarray(packing, dtype=float))
    z = np.asarray(z, dtype=float)
    top = surface_elevation(packing, z, first_cut)[0]
    reached = np.flatnonzero(packing >= first_cut)
    if not np.isfinite(top) or reached.size == 0:
        return np.nan
    bottom = z[reached[0]]
    bulk = (z >= bottom) & (z <= bottom + 0.75 * (top - bottom))
    return float(packing[bulk].mean()) if bulk.any() else np.nan


def early_packing(field, window=SURFACE_WINDOW):
    """The packing profile averaged over the first `window` seconds."""
    t = field["t"].values
    return field["packing"].sel(t=t[t <= t[0] + window]).mean("t").values


def half_saturation(packing, z):
    """SURFACE_FRACTION x the saturated packing of a profile (the paper's 0.35 where it has none)."""
    saturated = saturated_packing(packing, z)
    return SURFACE_FRACTION * saturated if np.isfinite(saturated) else SURFACE_PACKING


def surface_and_threshold(field, threshold=None, window=SURFACE_WINDOW):
    """(z_s [m], the packing threshold it crosses): the packing averaged over the first `window`
    seconds, crossing threshold (default: half its saturated value)."""
    packing, z = early_packing(field, window), field["z"].values
    threshold = half_saturation(packing, z) if threshold is None else threshold
    return float(surface_elevation(packing, z, threshold)[0]), threshold


def surface(field, threshold=None, window=SURFACE_WINDOW):
    """Bed surface z_s [m] (`surface_and_threshold`)."""
    return surface_and_threshold(field, threshold, window)[0]
