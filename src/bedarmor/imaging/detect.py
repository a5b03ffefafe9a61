"""Grain detection in laser-sheet frames (SI "Imaging technique and particle detection/tracking").

1. Background removal (`background.grain_map`): grains ~1, fluid ~0.
2. Multi-scale fast radial symmetry (Loy & Zelinsky 2003) on the grain map at half resolution, over
   radii sampled linearly in log-radius: each strong-gradient pixel votes at the point one radius
   along its gradient (towards a grain's centre). Candidates are the peaks in (x, z, R): a pixel
   search, then quadratic fits in log R and, at the best radius, in x and z.
3. Sub-pixel centre and radius: from each candidate, rays find the edge where the grain map crosses
   1/2 (linear interpolation between samples; the measuring rays' samples each the mean of three
   points 1 px apart along the edge), and a circle is fitted to those edge points by least squares,
   twice, dropping outlying rays (rays into a touching neighbour find no edge and are skipped, so
   touching disks give one detection each).
"""

from dataclasses import dataclass

import numba
import numpy as np
import pandas as pd
from scipy import ndimage
from scipy.spatial import cKDTree

from bedarmor.imaging.background import block_mean, grain_map_and_background, grain_map_around
from bedarmor.imaging.disk_fit import fitted_centres
from bedarmor.imaging.edges import bilinear, measure_edge


@dataclass(frozen=True)
class DetectorSettings:
    """Radii in full-resolution pixels; ray count and the radial-symmetry parameters; centre_fit: the
    centre averaged with a least-squares fit of the grain's edge (`disk_fit.fitted_centres`: smaller
    centre errors on noisy, low-contrast frames at about three times the cost of a frame)."""

    r_min: float
    r_max: float
    radius_ratio: float = 1.7  # successive probe radii differ by this factor (linear in log R)
    n_rays: int = 48
    alpha: float = 2.0  # radial strictness of Loy & Zelinsky
    gradient_threshold: float = 0.1  # relative to the largest gradient
    min_rays: int = 10
    scale: int = 2  # the radial-symmetry vote runs on the grain map reduced by this factor
    centre_fit: bool = False  # centres also fitted to every pixel of the edge (`disk_fit`; ~3x slower)


def probe_radii(settings, scale=2):
    """Probe radii at the reduced resolution (pixels / scale), log-spaced from r_min to r_max."""
    n = int(np.ceil(np.log(settings.r_max / settings.r_min) / np.log(settings.radius_ratio))) + 1
    return np.geomspace(settings.r_min, settings.r_max, n) / scale


@numba.njit(cache=True)
def _vote(gx, gy, magnitude, threshold, radii):
    """Orientation and magnitude projections O_n, M_n for every probe radius (positive votes)."""
    n_r = radii.size
    rows, cols = gx.shape
    O = np.zeros((n_r, rows, cols), dtype=np.float32)
    M = np.zeros((n_r, rows, cols), dtype=np.float32)
    for i in range(rows):
        for j in range(cols):
            g = magnitude[i, j]
            if g < threshold:
                continue
            ux, uy = gx[i, j] / g, gy[i, j] / g
            for k in range(n_r):
                pi = int(round(i + uy * radii[k]))
                pj = int(round(j + ux * radii[k]))
                if 0 <= pi < rows and 0 <= pj < cols:
                    O[k, pi, pj] += 1.0
                    M[k, pi, pj] += g
    return O, M


def radial_symmetry(grain, settings, scale=2):
    """Fast radial symmetry response S_n(x, z) per probe radius, on the grain map reduced by `scale`."""
    reduced = block_mean(grain, scale).astype(np.float32)
    gy, gx = ndimage.sobel(reduced, axis=0), ndimage.sobel(reduced, axis=1)
    magnitude = np.hypot(gx, gy)
    radii = probe_radii(settings, scale)
    threshold = max(settings.gradient_threshold * float(magnitude.max()), 1e-30)  # a flat map has no edge
    O, M = _vote(gx, gy, magnitude, threshold, radii)
    widths = np.array([box_width(0.25 * n) for n in radii], dtype=np.int64)
    return _response(O, M, radii.astype(np.float32), widths, np.float32(settings.alpha)), radii


def box_width(sigma):
    """Width [px] of a box filter that, applied twice, has the variance of a Gaussian of width sigma."""
    return max(int(round(np.sqrt(6 * sigma**2 + 1))), 1)


@numba.njit(cache=True)
def _box_rows(image, width, out, half):
    """out = running mean of `width` samples along each row (axis 1), samples k - half .. k - half +
    width - 1 (centred for an odd width; an even width's two passes take half = width // 2 and
    (width - 1) // 2, so that their half-pixel shifts cancel), clamped at the ends."""
    rows, cols = image.shape
    scale = 1.0 / width
    for i in range(rows):
        line = image[i]
        target = out[i]
        total = 0.0
        for k in range(-half, width - half):
            total += line[min(max(k, 0), cols - 1)]
        first, last = half, cols - (width - half)  # where neither end needs clamping
        for k in range(min(first, cols)):
            target[k] = total * scale
            total += line[min(k + width - half, cols - 1)] - line[max(k - half, 0)]
        for k in range(first, max(last, first)):
            target[k] = total * scale
            total += line[k + width - half] - line[k - half]
        for k in range(max(last, first), cols):
            target[k] = total * scale
            total += line[min(k + width - half, cols - 1)] - line[min(max(k - half, 0), cols - 1)]


@numba.njit(cache=True)
def _box_columns(image, width, out, total, half):
    """out = running mean of `width` samples down each column (axis 0), whole rows at a time (half: as
    in `_box_rows`)."""
    rows, cols = image.shape
    scale = 1.0 / width
    total[:] = 0.0
    for k in range(-half, width - half):
        q = min(max(k, 0), rows - 1)
        for j in range(cols):
            total[j] += image[q, j]
    for k in range(rows):
        add, drop = min(k + width - half, rows - 1), min(max(k - half, 0), rows - 1)
        for j in range(cols):
            out[k, j] = total[j] * scale
            total[j] += image[add, j] - image[drop, j]


@numba.njit(cache=True)
def _response(O, M, radii, widths, alpha):
    """S_n = smoothed(M_n / k_n (min(O_n, k_n) / k_n)^alpha) x n per probe radius n, smoothed by two
    box passes per axis of widths[n] (an approximate Gaussian of 0.25 n): a disk of radius n peaks
    alike at every n."""
    n_r, rows, cols = O.shape
    response = np.empty_like(O)
    a = np.empty((rows, cols), dtype=np.float32)
    b = np.empty((rows, cols), dtype=np.float32)
    total = np.empty(cols)
    for k in range(n_r):
        kn = 9.9 if radii[k] > 1 else 8.0
        for i in range(rows):
            for j in range(cols):
                strictness = min(O[k, i, j], kn) / kn
                a[i, j] = M[k, i, j] / kn * (strictness * strictness if alpha == 2 else strictness**alpha)
        if widths[k] > 1:
            ahead, behind = widths[k] // 2, (widths[k] - 1) // 2  # even widths: shifts that cancel
            _box_rows(a, widths[k], b, ahead)
            _box_rows(b, widths[k], a, behind)
            _box_columns(a, widths[k], b, total, ahead)
            _box_columns(b, widths[k], a, total, behind)
        for i in range(rows):
            for j in range(cols):
                response[k, i, j] = a[i, j] * radii[k]
    return response


def candidates(response, radii, scale=2):
    """(column, row, radius) in full-resolution pixels of the peaks of the (x, z, R) response."""
    best = response.max(axis=0)
    distance = max(int(radii[0] * 0.7), 1)
    is_peak = (best == ndimage.maximum_filter(best, 2 * distance + 1, mode="nearest")) & (
        best > PEAK_FRACTION * best.max()
    )
    peaks = np.argwhere(is_peak)  # local maxima above PEAK_FRACTION of the strongest
    i, j = peaks[:, 0], peaks[:, 1]
    along = response[:, i, j]  # (radii, peaks)
    k = np.argmax(along, axis=0)
    log_r = np.log(radii[k])
    inner = (k > 0) & (k < radii.size - 1)  # a quadratic fit in log R around the best radius
    a = along[np.clip(k - 1, 0, None), np.arange(k.size)]
    b = along[k, np.arange(k.size)]
    c = along[np.clip(k + 1, None, radii.size - 1), np.arange(k.size)]
    curvature = a - 2 * b + c
    fit = inner & (curvature < 0)
    step = np.log(radii[1] / radii[0]) if radii.size > 1 else 0.0
    log_r[fit] += 0.5 * (a[fit] - c[fit]) / curvature[fit] * step
    di, dj = peak_offsets(response, k, i, j, along=0), peak_offsets(response, k, i, j, along=1)
    out = np.column_stack(
        [(j + dj + 0.5) * scale - 0.5, (i + di + 0.5) * scale - 0.5, np.exp(log_r) * scale, best[i, j]]
    )
    return merge_candidates(out.reshape(-1, 4))


def peak_offsets(response, k, i, j, along):
    """Sub-pixel offsets (in [-1/2, 1/2] px) of peaks (i, j) of response[k] (k: each peak's best probe
    radius), from a parabola through the peak and its two neighbours along axis `along` (0: rows, 1:
    columns); 0 at the map's border or where the three do not curve down."""
    size = response.shape[1 + along]
    at = (i, j)[along]
    inside = (at > 0) & (at < size - 1)
    lower, upper = np.clip(at - 1, 0, size - 1), np.clip(at + 1, 0, size - 1)
    if along == 0:
        a, b, c = response[k, lower, j], response[k, i, j], response[k, upper, j]
    else:
        a, b, c = response[k, i, lower], response[k, i, j], response[k, i, upper]
    curvature = a - 2 * b + c
    offset = np.zeros(len(i))
    ok = inside & (curvature < 0)
    offset[ok] = np.clip(0.5 * (a[ok] - c[ok]) / curvature[ok], -0.5, 0.5)
    return offset


def merge_candidates(found):
    """(column, row, radius) of the candidates (column, row, radius, strength) not within reach of a stronger
    one."""
    found = found[np.argsort(-found[:, 3])]
    return found[strongest_apart(found[:, :2], found[:, 2]), :3]


def strongest_apart(positions, radii):
    """Keep mask over points ordered strongest first: a point within half the larger radius of a kept,
    stronger point is dropped (two grains' disks never come that close)."""
    kept = np.ones(len(positions), dtype=bool)
    if len(positions) < 2:
        return kept
    pairs = cKDTree(positions).query_pairs(0.5 * radii.max(), output_type="ndarray")  # i < j: i stronger
    if len(pairs) == 0:
        return kept
    distance = np.hypot(*(positions[pairs[:, 0]] - positions[pairs[:, 1]]).T)
    close = pairs[distance < 0.5 * np.maximum(radii[pairs[:, 0]], radii[pairs[:, 1]])]
    for i, j in close[np.lexsort((close[:, 1], close[:, 0]))]:
        if kept[i]:
            kept[j] = False
    return kept


FAINT = 0.8  # a grain whose interior's median grain map is under this is a faint (polar) cut
MAX_ROUNDS = 4  # detections and the B read around them, at most this many times on a record's first frame
SETTLED = 0.005  # ... until B moves by less than this (median relative change of its blocks)
PEAK_FRACTION = 0.04  # candidates: local maxima of the response above this share of the strongest
OPEN_REACH = 4.0  # px beyond an edge that a ray must show fluid in, to count as open
FLUID_SAMPLES = int(OPEN_REACH) + 3  # 1-px samples beyond an edge read for it (`fluid_floor`)
CLIMB = 0.3  # a ray's grain map rising this far above its lowest beyond an edge meets a neighbour


@numba.njit(cache=True)
def ray_directions(n_rays):
    """(n_rays, 2) unit vectors (cos, sin) of rays at the angles 2 pi k / n_rays, k = 0 .. n_rays - 1."""
    out = np.empty((n_rays, 2))
    for k in range(n_rays):
        angle = 2 * np.pi * k / n_rays
        out[k, 0], out[k, 1] = np.cos(angle), np.sin(angle)
    return out


@numba.njit(cache=True)
def arc_sample(grain, cx, cy, r, dx, dy):
    """The grain map at radius r [px] from (cx, cy) along the ray (dx, dy): the mean of three points 1
    px apart on the circle of radius r, the ray's and its neighbours at angles +-1/r (noise averaged
    along the edge, not across it); -1 where any lies outside the image."""
    centre = bilinear(grain, cx + r * dx, cy + r * dy)
    if r < 1.0 or centre == -1.0:
        return centre
    a = 1.0 / r  # the neighbours' angle [rad], r >= 1: the series place them within 2e-4 px (refine_all
    a2 = a * a  # 5-10 % faster than with np.cos and np.sin, interleaved runs)
    c, s = 1.0 - a2 / 2 * (1.0 - a2 / 12 * (1.0 - a2 / 30)), a * (1.0 - a2 / 6 * (1.0 - a2 / 20))
    ahead = bilinear(grain, cx + r * (dx * c - dy * s), cy + r * (dx * s + dy * c))
    behind = bilinear(grain, cx + r * (dx * c + dy * s), cy + r * (dy * c - dx * s))
    if ahead == -1.0 or behind == -1.0:
        return -1.0
    return (centre + ahead + behind) / 3.0


@numba.njit(cache=True)
def _edge_points(grain, cx, cy, radius, directions, levels, start, along=True):
    """Edge points (x, y) where the grain map first falls below its ray's level (levels: one per ray)
    along rays from (cx, cy) in `directions` (`ray_directions`), starting at start x radius (NaN if
    none), and whether each ray is open.

    A ray marches in 1-px steps (each sample an `arc_sample` where `along`, else one point); the step
    that crosses the level is halved once and the crossing interpolated linearly in the half it lies
    in. A ray is open when, within OPEN_REACH px beyond its edge, the map (3-sample mean, 1-px samples)
    falls below level - 1/4 and never climbs 0.3 above its minimum: it ends in fluid, not in a
    touching neighbour whose blur would pull the crossing outward.
    """
    n_rays = directions.shape[0]
    points = np.full((n_rays, 2), np.nan)
    is_open = np.zeros(n_rays, dtype=np.bool_)
    for k in range(n_rays):
        dx, dy = directions[k, 0], directions[k, 1]
        level = levels[k]
        previous = -1.0
        r = start * radius
        edge = np.nan
        while r <= 1.5 * radius + 2:
            value = (
                arc_sample(grain, cx, cy, r, dx, dy) if along else bilinear(grain, cx + r * dx, cy + r * dy)
            )
            if value == -1.0:
                break
            if previous < 0:
                if value < level:
                    break  # the ray does not start inside a grain
            elif value < level:
                middle = (
                    arc_sample(grain, cx, cy, r - 0.5, dx, dy)
                    if along
                    else bilinear(grain, cx + (r - 0.5) * dx, cy + (r - 0.5) * dy)
                )
                if middle < level:
                    edge = r - 1.0 + 0.5 * (previous - level) / (previous - middle)
                else:
                    edge = r - 0.5 + 0.5 * (middle - level) / (middle - value)
                points[k, 0], points[k, 1] = cx + edge * dx, cy + edge * dy
                break
            previous = value
            r += 1.0
        if np.isfinite(edge):
            is_open[k] = fluid_floor(grain, cx, cy, edge, dx, dy, FLUID_SAMPLES) < level - 0.25
    return points, is_open


@numba.njit(cache=True)
def fluid_floor(grain, cx, cy, start, dx, dy, samples):
    """The lowest 3-sample mean of the grain map along the ray (dx, dy) over `samples` 1-px samples
    from `start` px out, or NaN where the map climbs CLIMB above it (the ray runs into a neighbour or
    its blur instead of ending in fluid) or a sample lies outside the image."""
    lowest, a, b = np.inf, np.nan, np.nan
    for m in range(samples):
        value = bilinear(grain, cx + (start + m) * dx, cy + (start + m) * dy)
        if value == -1.0:
            return np.nan
        if m >= 2:
            mean = (a + b + value) / 3
            lowest = min(lowest, mean)
            if mean > lowest + CLIMB:
                return np.nan
        a, b = b, value
    return lowest


@numba.njit(cache=True)
def _median_in_place(values, n):
    """Median of values[:n] (insertion sort in place: n is small)."""
    for i in range(1, n):
        v = values[i]
        j = i - 1
        while j >= 0 and values[j] > v:
            values[j + 1] = values[j]
            j -= 1
        values[j + 1] = v
    return values[n // 2] if n % 2 else 0.5 * (values[n // 2 - 1] + values[n // 2])


@numba.njit(cache=True)
def _local_levels(grain, cx, cy, radius, directions, contrast, inset=4.0, reach=3):
    """Per ray, the level half-way between this grain's interior and the fluid around it: the grain map
    `inset` px inside and outside the circle (outside samples darker than 1/2, neighbours, left out,
    and those of rays that run into a neighbour's blur, `fluid_floor`: in a dense bed they read the
    fluid too dark and moved edges inward by 0.1-0.2 px, docs/imaging.md),
    each the median over the ray and its `reach` neighbours on either side. It cancels the error of
    the background estimate, including its variation around the grain (stripes). 0.5 where a ray's
    neighbourhood has no sample on one side.

    A faint cut (a grain cut near its pole by a thick sheet: its interior's median under FAINT) is
    measured where it is half as dark as a whole grain, its truth, not half as dark as itself (which
    put its edge outside by ~0.5 px in radius, docs/imaging.md): with B read too bright by e, the fluid
    reads e / c and a whole grain 1 + (1 - c) e / c (c: the frame's contrast), so the half-way level is
    1/2 + (1 - c / 2) x the outside level. contrast 0 (unknown) keeps the interior's level."""
    n_rays = directions.shape[0]
    inside = np.full(n_rays, np.nan)
    outside = np.full(n_rays, np.nan)
    depth = min(inset, 0.5 * radius)
    reach_out = int(inset) + 4  # from the circle to 3 px beyond the outside sample (its 3-sample mean)
    for k in range(n_rays):
        dx, dy = directions[k, 0], directions[k, 1]
        a = bilinear(grain, cx + (radius - depth) * dx, cy + (radius - depth) * dy)
        b = bilinear(grain, cx + (radius + inset) * dx, cy + (radius + inset) * dy)
        if a != -1.0:
            inside[k] = a
        if b != -1.0 and b < 0.5 and np.isfinite(fluid_floor(grain, cx, cy, radius, dx, dy, reach_out)):
            outside[k] = b
    levels = np.full(n_rays, 0.5)
    own = np.full(n_rays, 0.5)
    n_inside = n_low = 0  # faint: over half the interior samples under FAINT (their median, unsorted)
    for k in range(n_rays):
        if np.isfinite(inside[k]):
            n_inside += 1
            n_low += inside[k] < FAINT
    faint = contrast > 0 and 2 * n_low > n_inside
    window_in = np.empty(2 * reach + 1)
    window_out = np.empty(2 * reach + 1)
    for k in range(n_rays):
        n_in = n_out = 0
        for m in range(-reach, reach + 1):
            q = k + m  # the ray index, wrapped (reach < n_rays; a modulo costs more than the samples)
            if q < 0:
                q += n_rays
            elif q >= n_rays:
                q -= n_rays
            if np.isfinite(inside[q]):
                window_in[n_in] = inside[q]
                n_in += 1
            if np.isfinite(outside[q]):
                window_out[n_out] = outside[q]
                n_out += 1
        if n_out == 0:
            continue
        out = _median_in_place(window_out, n_out)
        if n_in > 0:
            own[k] = min(max(0.5 * (_median_in_place(window_in, n_in) + out), 0.3), 0.7)
        levels[k] = min(max(0.5 + (1 - 0.5 * contrast) * out, 0.3), 0.7) if faint else own[k]
    return levels, own, faint


@numba.njit(cache=True)
def _det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    """Determinant of a 3 x 3 matrix given by rows (cofactors of the first row)."""
    return a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)


@numba.njit(cache=True)
def _solve3(A, b):
    """Solve a 3 x 3 linear system (Cramer's rule, no temporaries); NaNs when singular."""
    det = _det3(A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2])
    out = np.full(3, np.nan)
    if abs(det) < 1e-300:
        return out
    out[0] = _det3(b[0], A[0, 1], A[0, 2], b[1], A[1, 1], A[1, 2], b[2], A[2, 1], A[2, 2]) / det
    out[1] = _det3(A[0, 0], b[0], A[0, 2], A[1, 0], b[1], A[1, 2], A[2, 0], b[2], A[2, 2]) / det
    out[2] = _det3(A[0, 0], A[0, 1], b[0], A[1, 0], A[1, 1], b[1], A[2, 0], A[2, 1], b[2]) / det
    return out


@numba.njit(cache=True)
def _accumulate(A, b, row, target):
    """Normal equations: A += row row^T, b += row target."""
    for i in range(3):
        b[i] += row[i] * target
        for j in range(3):
            A[i, j] += row[i] * row[j]


@numba.njit(cache=True)
def fit_circle(x, y):
    """Least-squares circle (cx, cy, R, rms residual) through points: Kasa's algebraic fit, then
    Gauss-Newton."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    row = np.ones(3)
    for k in range(x.size):
        row[0], row[1] = x[k], y[k]
        _accumulate(A, b, row, x[k] * x[k] + y[k] * y[k])
    a = _solve3(A, b)
    cx, cy = a[0] / 2, a[1] / 2
    R = np.sqrt(max(a[2] + cx * cx + cy * cy, 1e-12))
    for _ in range(3):
        A[:] = 0.0
        b[:] = 0.0
        for k in range(x.size):
            dx, dy = x[k] - cx, y[k] - cy
            dist = max(np.sqrt(dx * dx + dy * dy), 1e-12)
            row[0], row[1], row[2] = -dx / dist, -dy / dist, -1.0
            _accumulate(A, b, row, R - dist)
        step = _solve3(A, b)
        if not np.isfinite(step[0]):
            break
        cx, cy, R = cx + step[0], cy + step[1], R + step[2]
    residual = np.sqrt((x - cx) ** 2 + (y - cy) ** 2) - R
    return cx, cy, R, np.sqrt(np.mean(residual**2))


@numba.njit(cache=True)
def _fitted_edge(points, is_open, min_rays):
    """Circle fit with 3-MAD outlier rejection to a round of edge points (`_edge_points`), the open
    rays' where there are enough: (cx, cy, R, rays used, rms); rays = 0 where too few."""
    ok = np.isfinite(points[:, 0])
    if is_open.sum() >= min_rays:
        ok = is_open
    if ok.sum() < min_rays:
        return np.nan, np.nan, np.nan, 0, np.nan
    x, y = points[ok, 0], points[ok, 1]
    cx, cy, radius, rms = fit_circle(x, y)
    distance = np.sqrt((x - cx) ** 2 + (y - cy) ** 2) - radius
    spread = 1.4826 * np.median(np.abs(distance - np.median(distance))) + 0.05
    keep = np.abs(distance) < 3 * spread
    used = int(keep.sum())
    if min_rays <= used < x.size:
        cx, cy, radius, rms = fit_circle(x[keep], y[keep])
    elif used < min_rays:
        used = x.size
    return cx, cy, radius, used, rms


@numba.njit(cache=True)
def _refine(grain, cx, cy, radius, placing, measuring, min_rays, contrast):
    """Edge rays + circle fits (`_fitted_edge`); (cx, cy, R, rays, rms, centre x, centre y), rays = 0
    on failure. The placing round (the `placing` rays, half of them, level 1/2, from 0.5 R, one point
    a sample) places the circle; the measuring round (the `measuring` rays, each at its local level,
    from 0.8 R, arc samples) measures it. The centre reported is the mean of the placing round's and
    the measuring round's: two estimates from other samples and levels, whose errors are partly
    independent (small-grain centre RMS 0.357 -> 0.327 px on the index-matched small bed). A faint
    cut's measuring centre comes from a third round at its own half darkness (where its edge is
    steepest), its circle (and the edge model) from the second."""
    px, py, pr, used, rms = _fitted_edge(
        *_edge_points(grain, cx, cy, radius, placing, np.full(placing.shape[0], 0.5), 0.5, False), min_rays
    )
    if used == 0:
        return cx, cy, radius, 0, np.nan, cx, cy
    levels, own, faint = _local_levels(grain, px, py, pr, measuring, contrast)
    cx, cy, radius, used, rms = _fitted_edge(
        *_edge_points(grain, px, py, pr, measuring, levels, 0.8, True), min_rays
    )
    if used == 0:
        return px, py, pr, 0, np.nan, px, py
    ox, oy = 0.5 * (cx + px), 0.5 * (cy + py)
    if faint:
        centred = _fitted_edge(*_edge_points(grain, px, py, pr, measuring, own, 0.8, True), min_rays)
        if centred[3] > 0 and np.hypot(centred[0] - cx, centred[1] - cy) < 0.5 * radius:
            ox, oy = 0.5 * (centred[0] + px), 0.5 * (centred[1] + py)
    return cx, cy, radius, used, rms, ox, oy


@numba.njit(cache=True)
def refine_all(grain, found, n_rays, min_rays, r_low, r_high, contrast):
    """Refine candidates (n, 3) of (column, row, radius); returns (n, 7): column, row, radius, rays, rms
    and the centre to report (column, row: two rounds' mean, `_refine`), with
    rays = 0 where rejected. contrast: the frame's (0: unknown; see `_local_levels`)."""
    out = np.zeros((found.shape[0], 7))
    placing, measuring = ray_directions(max(n_rays // 2, min_rays + 2)), ray_directions(n_rays)
    for k in range(found.shape[0]):
        cx, cy, radius, used, rms, ox, oy = _refine(
            grain, found[k, 0], found[k, 1], found[k, 2], placing, measuring, min_rays, contrast
        )
        if not (r_low <= radius <= r_high) or not np.isfinite(cx):
            used = 0
        out[k, 0], out[k, 1], out[k, 2], out[k, 3], out[k, 4] = cx, cy, radius, used, rms
        out[k, 5], out[k, 6] = ox, oy
    return out


def detect_frame(image, settings, grain=None, edge=None):
    """Detections in one frame: DataFrame of column, row, radius [px], rays, rms [px].

    Radii are corrected by the frame's measured edge (`edges`; in attrs["edge"]), or by `edge`, an
    EdgeModel measured on an earlier frame of the same record (faster; the optics do not change);
    EdgeModel() switches the correction off."""
    table, edge, _ = detect_in_record(image, settings, edge, grain=grain)
    table.attrs["edge"] = edge
    return table


def detect_in_record(image, settings, edge=None, background=None, grain=None):
    """(detections, edge model, block background) of one frame of a record: `edge` and `background`
    (the block B of the frame before) carry over from earlier frames when given (see detect_frame).

    Where no background carries over (a record's first frame, or the lighting moved), the frame is
    detected again against the fluid's brightness read around the last pass's grains
    (`background.grain_map_around`), which tells a grain from a stripe's trough where the blocks' own
    brightness cannot (few grains, low contrast, stripes as dark as a grain), until B settles
    (SETTLED, at most MAX_ROUNDS times); later frames start from that B."""
    settled, contrast = True, 0.0  # a background carried from the frame before needs no second look
    if grain is None:
        grain, background, settled, contrast = grain_map_and_background(image, 2 * settings.r_max, background)
    refined, measured = _detections(grain, settings, edge, contrast if settled else 0.0)
    first, rounds = background, 0
    while not settled and len(refined) and rounds < MAX_ROUNDS:
        grain, blocks, contrast = grain_map_around(
            image, refined[:, :3], measured.sigma, grain, 2 * settings.r_max, first
        )
        refined, measured = _detections(grain, settings, edge, contrast)
        settled = float(np.median(np.abs(blocks / np.maximum(background, 1e-12) - 1))) < SETTLED
        background, rounds = blocks, rounds + 1
    refined[:, :2] = refined[:, 5:7]  # the centres to report (`_refine`); B's rounds read the circles
    refined = deduplicate(refined[:, :5])
    if settings.centre_fit and len(refined):
        refined[:, :2] = fitted_centres(grain, refined, measured.sigma)
    table = pd.DataFrame(refined, columns=["column", "row", "radius", "rays", "rms"])
    return table, measured, background


def _detections(grain, settings, edge=None, contrast=0.0):
    """(refined detections (n, 7) as `refine_all` gives them, radii corrected, edge model) of a grain
    map; the edge model is measured on it unless given. contrast: the frame's (darkness of a whole
    grain; 0: unknown), which sets the edge level of faint polar cuts (`_local_levels`)."""
    response, radii = radial_symmetry(grain, settings, settings.scale)
    grain = grain.astype(np.float64)
    refined = refine_all(
        grain,
        candidates(response, radii, settings.scale),
        settings.n_rays,
        settings.min_rays,
        0.8 * settings.r_min,
        1.2 * settings.r_max,
        contrast,
    )
    refined = well_fitted(refined[refined[:, 3] > 0])
    if edge is None:
        edge = measure_edge(grain, refined, settings.n_rays)
    refined[:, 2] = edge.corrected_radius(refined[:, 2])
    return refined, edge


def well_fitted(found, factor=4.0, relative=0.08):
    """Refined detections (n, 5) whose circle fits its edge points: rms residual at most `factor` x the
    frame's median rms or `relative` x the radius, whichever is larger. A circle forced onto a blob
    of two touching small caps leaves residuals far above the frame's typical ones."""
    if len(found) == 0:
        return found
    limit = np.maximum(factor * np.median(found[:, 4]), relative * found[:, 2])
    return found[found[:, 4] <= limit]


def deduplicate(found):
    """One detection per grain among refined detections (n, 5: column, row, radius, rays, rms): of two
    detections of one grain, the one fitted with more rays (then smaller rms); sorted by row, column."""
    found = found[np.lexsort((found[:, 4], -found[:, 3]))]
    found = found[strongest_apart(found[:, :2], found[:, 2])]
    return found[np.lexsort((found[:, 0], found[:, 1]))]
