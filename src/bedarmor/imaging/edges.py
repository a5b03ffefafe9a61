"""The edge spread function of a frame, measured from its own grains, and the radius correction it gives.

The detector puts a grain's edge where the grain map crosses 1/2 along rays (`detect`). That
crossing is the true edge only for a sharp, symmetric step: a wider point-spread function moves it
inward on a curved edge (by sigma^2 / 2R), and a bright refraction halo outside the grain or a
grain interior that is not fully dark moves it further. So each frame measures its own optics:
1. The grain map is sampled along every ray of the well-fitted grains, at distances x from each
   grain's fitted edge, leaving out the samples that fall near another detection (chosen by
   geometry, not by their values, so the noise selects nothing); the median over rays and grains
   at each x is the frame's edge spread function (ESF).
2. The ESF is fitted by a Gaussian-blurred step with a halo outside the edge:
       g(x) = g_out + (g_in - g_out) [Phi((x0 - x) / sigma) - a EMG(x - x0; sigma, w)],
   EMG the exponentially modified Gaussian: a bright rim a exp(-(x - x0) / w) beyond the edge,
   blurred by the same point-spread function (a = 0 fits a plain blurred step).
3. The detector's own measurement (a crossing of 1/2, the local level half-way between the grain's
   interior and the fluid around it, a crossing of that level; not a faint polar cut's level,
   `detect._local_levels`: a whole disk of R >= 2.5 sigma never reads faint) is simulated on the exact radial
   profile of a disk with that blur and halo (a Gaussian blur in polar coordinates: the Hankel form
   with the Bessel I0 kernel), for true radii from 2 to 80 px. That table of true - measured radius
   holds the halo's pull (a bright rim moves the crossing inward), the curvature's (the blur moves a
   curved edge's crossing inward by ~sigma^2 / 2R) and a small disk's (its interior never reaches
   the grain level), and each radius is corrected by it. The fitted x0, the offset of the ESF's own
   step from its crossing, is kept as a check of the fit (~0 when the model describes the edge),
   not used: it also absorbs the background estimate's small errors next to the grains.
"""

from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np
from scipy.spatial import cKDTree
from scipy.special import erfc, i0e

OFFSETS = np.arange(-6.0, 7.01, 0.5)  # px from the 1/2-level edge, inward negative
MIN_RADIUS = 8.0  # px: smaller grains are not used to measure the ESF
MAX_HALO_WIDTH = 3.0  # px: a refraction halo is a thin rim; a longer, shallow tail is background error
# px: a narrower rim is blurred into a shift of the step, which the fit cannot tell apart
MIN_HALO_WIDTH = 1.0


@dataclass(frozen=True)
class EdgeModel:
    """A frame's measured edge: offset x0 of the fitted step from the ESF's crossing [px] (a check), the
    point-spread sigma [px], halo amplitude a (relative to the grain's contrast) and width w [px], the
    number of grains it was measured from (0: not measured, no correction)."""

    x0: float = 0.0
    sigma: float = 0.0
    halo: float = 0.0
    halo_width: float = 0.0
    grains: int = 0

    def corrected_radius(self, radius):
        """Radius [px] of the true edge, from the detector's radius [px]."""
        radius = np.asarray(radius, float)
        if self.grains == 0:
            return radius
        measured, offset, _ = offset_table(  # quantized: frames of one record share a table
            round(self.sigma * 20) / 20, round(self.halo * 20) / 20, round(self.halo_width * 4) / 4
        )
        return radius + np.interp(radius, measured, offset)


@numba.njit(cache=True)
def bilinear(grain, x, y):
    """Grain map at (x, y) [px] by bilinear interpolation; -1 outside the image."""
    rows, cols = grain.shape
    if x < 0 or y < 0 or x >= cols - 1 or y >= rows - 1:
        return -1.0
    j, i = int(x), int(y)
    fx, fy = x - j, y - i
    return (
        grain[i, j] * (1 - fx) * (1 - fy)
        + grain[i, j + 1] * fx * (1 - fy)
        + grain[i + 1, j] * (1 - fx) * fy
        + grain[i + 1, j + 1] * fx * fy
    )


@numba.njit(cache=True)
def _profiles(grain, circles, chosen, starts, neighbours, n_rays, offsets, margin):
    """(chosen grains * n_rays, offsets) grain-map samples along rays at radius + offset; NaN outside the
    image and within `margin` px of a neighbouring detection's circle (neighbours of chosen[g] are
    neighbours[starts[g]:starts[g + 1]]), so no sample is chosen by its own noise."""
    rows, cols = grain.shape
    out = np.full((chosen.size * n_rays, offsets.size), np.nan)
    for g in range(chosen.size):
        cx, cy, radius = circles[chosen[g], 0], circles[chosen[g], 1], circles[chosen[g], 2]
        for k in range(n_rays):
            angle = 2 * np.pi * k / n_rays
            dx, dy = np.cos(angle), np.sin(angle)
            for m in range(offsets.size):
                r = radius + offsets[m]
                x, y = cx + r * dx, cy + r * dy
                if x < 0 or y < 0 or x >= cols - 1 or y >= rows - 1:
                    continue
                near = False
                for q in range(starts[g], starts[g + 1]):
                    n = neighbours[q]
                    if np.hypot(x - circles[n, 0], y - circles[n, 1]) < circles[n, 2] + margin:
                        near = True
                        break
                if not near:
                    out[g * n_rays + k, m] = bilinear(grain, x, y)
    return out


def edge_spread(grain, found, n_rays=48, min_rays=30, margin=3.0):
    """The frame's ESF at OFFSETS (median over rays of the well-fitted grains, samples near another
    detection left out) and those grains' radii [px]."""
    chosen = np.flatnonzero((found[:, 3] >= min_rays) & (found[:, 2] >= MIN_RADIUS))
    if chosen.size == 0:
        return None, found[chosen, 2]
    reach = found[chosen, 2] + found[:, 2].max() + OFFSETS[-1] + margin
    tree = cKDTree(found[:, :2])
    lists = [[n for n in tree.query_ball_point(found[g, :2], r) if n != g] for g, r in zip(chosen, reach)]
    starts = np.concatenate([[0], np.cumsum([len(x) for x in lists])]).astype(np.int64)
    neighbours = np.array([n for x in lists for n in x], dtype=np.int64)
    samples = _profiles(grain, found[:, :3].copy(), chosen, starts, neighbours, n_rays, OFFSETS, margin)
    counts = np.isfinite(samples).sum(axis=0)
    if counts.min() < 100:
        return None, found[chosen, 2]
    return np.nanmedian(samples, axis=0), found[chosen, 2]


def measure_edge(grain, refined, n_rays=48):
    """The EdgeModel of a frame from its grain map and refined detections (n, 5): column, row, radius,
    rays, rms."""
    return fit_edge(*edge_spread(grain, refined, n_rays))


def blurred_edge(x, g_in, g_out, x0, sigma, halo, halo_width):
    """Model ESF: a step from g_in (x < x0) to g_out blurred by a Gaussian sigma, with a halo outside."""
    u = (x - x0) / sigma
    step = 0.5 * erfc(u / np.sqrt(2))
    lam = sigma / halo_width
    # exponentially modified Gaussian, written with erfcx-free exponent bounds for stability
    emg = 0.5 * np.exp(np.clip(0.5 * lam**2 - lam * u, -700, 700)) * erfc((lam - u) / np.sqrt(2))
    return g_out + (g_in - g_out) * (step - halo * emg)


def fit_edge(esf, radii):
    """EdgeModel fitted to a measured ESF (None -> no correction)."""
    ok = np.isfinite(esf) if esf is not None else None
    if esf is None or ok.sum() < 12:
        return EdgeModel()
    x, y = OFFSETS[ok], esf[ok]
    inner, outer = float(np.median(y[:3])), float(np.median(y[-3:]))
    bounds = ([-1, -1, -4, 0.2, 0.0, MIN_HALO_WIDTH], [3, 1, 4, 5.0, 3.0, MAX_HALO_WIDTH])
    if not (bounds[0][0] < inner < bounds[1][0] and bounds[0][1] < outer < bounds[1][1]):
        return EdgeModel()  # no grain-and-fluid step to fit (a saturated or badly lit frame): no correction
    start = [inner, outer, 0.0, 1.0, 0.05, 2.0]
    from scipy.optimize import least_squares  # here: 0.4 s to import, used once per record

    fit = least_squares(lambda p: blurred_edge(x, *p) - y, start, bounds=bounds, x_scale="jac")
    g_in, g_out, x0, sigma, halo, width = fit.x
    return EdgeModel(
        x0=float(x0), sigma=float(sigma), halo=float(halo), halo_width=float(width), grains=int(radii.size)
    )


def blurred_disk(rho, radius, sigma, halo=0.0, halo_width=1.0):
    """Radial profile at rho [px] of a disk (1 inside `radius`, a halo -halo exp(-(r - radius) / halo_width)
    outside) blurred by a 2-D Gaussian sigma [px]: int u(r) r / sigma^2 exp(-(r - rho)^2 / 2 sigma^2)
    i0e(r rho / sigma^2) dr."""
    rho = np.atleast_1d(np.asarray(rho, float))
    step = min(sigma / 8, halo_width / 4, 0.25)
    low = radius - step * np.floor((radius - max(rho.min() - 7 * sigma, 0.0)) / step)  # cells meet at radius
    r = np.arange(low, rho.max() + 7 * sigma + 8 * halo_width, step) + step / 2
    u = np.where(r < radius, 1.0, -halo * np.exp(-(r - radius) / halo_width))
    gauss = np.exp(-((r - rho[:, None]) ** 2) / (2 * sigma**2))
    return (r / sigma**2 * gauss * i0e(r * rho[:, None] / sigma**2)) @ u * step


def _first_crossing(rho, profile, level, start):
    """First rho >= start where the profile falls below level (linear interpolation); NaN if none."""
    inside = rho >= start
    rho, profile = rho[inside], profile[inside]
    if profile.size == 0 or profile[0] < level:
        return np.nan
    k = int(np.argmax(profile < level))
    if profile[k] >= level:
        return np.nan
    a, b = profile[k - 1], profile[k]
    return rho[k - 1] + (a - level) / (a - b) * (rho[k] - rho[k - 1])


def simulated_radius(radius, sigma, halo, halo_width, inset=4.0):
    """The radius [px] the detector reports for a true disk `radius` [px] (crossing of 1/2, then of the
    local level half-way between `inset` px inside and outside that circle, as in detect._refine);
    radius=inf: the position it reports for a straight edge at 0."""
    margin = inset + 3 * sigma + 2
    if np.isinf(radius):
        rho = np.arange(-margin, margin, RHO_STEP)
        profile = blurred_edge(rho, 1.0, 0.0, 0.0, sigma, halo, halo_width)
        return _measure(rho, profile, inset, rho[0], -np.inf)
    near = max(0.5 * radius, radius - margin)  # fine samples near the edge, coarse ones inside
    rho = np.concatenate([np.arange(0.5 * radius, near, 1.0), np.arange(near, radius + margin, RHO_STEP)])
    return _measure(rho, blurred_disk(rho, radius, sigma, halo, halo_width), inset, 0.5 * radius, 0.0)


RHO_STEP = 0.2  # px between the simulated profile's samples


def _measure(rho, profile, inset, start, centre):
    """The detector's two crossings on one radial profile from `start` (see simulated_radius); the
    inside sample is at most half-way to the disk's centre."""
    first = _first_crossing(rho, profile, 0.5, start)
    if not np.isfinite(first):
        return np.nan
    depth = min(inset, 0.5 * (first - centre))
    level = 0.5 * (np.interp(first - depth, rho, profile) + np.interp(first + inset, rho, profile))
    return _first_crossing(rho, profile, min(max(level, 0.3), 0.7), start)


@lru_cache(maxsize=64)
def offset_table(sigma, halo, halo_width):
    """(measured radii, true - measured, true - measured on a straight edge) [px] for true radii 2-80 px."""
    true = np.geomspace(2.0, 80.0, 24)
    measured = np.array([simulated_radius(r, sigma, halo, halo_width) for r in true])
    ok = np.isfinite(measured)
    straight = -simulated_radius(np.inf, sigma, halo, halo_width)
    return measured[ok], (true - measured)[ok], straight
