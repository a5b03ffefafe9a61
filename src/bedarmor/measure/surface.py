"""The bed surface z_s: where the packing fraction crosses 0.35 going up (paper SI section 2)."""

import numpy as np

SURFACE_PACKING = 0.35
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


def surface(field, threshold=SURFACE_PACKING, window=SURFACE_WINDOW):
    """Bed surface z_s [m]: where the packing averaged over the first `window` seconds crosses threshold."""
    t = field["t"].values
    early = field["packing"].sel(t=t[t <= t[0] + window]).mean("t")
    return float(surface_elevation(early.values, field["z"].values, threshold)[0])
