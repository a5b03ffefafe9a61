"""Grain detection in laser-sheet frames (SI "Imaging technique and particle detection/tracking").

1. Background removal (`background.grain_map`): grains ~1, fluid ~0.
2. Multi-scale fast radial symmetry (Loy & Zelinsky 2003) on the grain map at half resolution, over
   radii sampled linearly in log-radius: each strong-gradient pixel votes at the point one radius
   along its gradient (towards a grain's centre). Candidates are the peaks in (x, z, R): a pixel
   search, then a quadratic fit in log R.
3. Sub-pixel centre and radius: from each candidate, rays find the edge where the grain map crosses
   1/2 (linear interpolation between samples), and a circle is fitted to those edge points by least
   squares, twice, dropping outlying rays (rays into a touching neighbour find no edge and are
   skipped, so touching disks give one detection each).
"""

from dataclasses import dataclass

import numba
import numpy as np
import pandas as pd
from scipy import ndimage
from skimage.feature import peak_local_max

from bedarmor.imaging.background import block_mean, grain_map


@dataclass(frozen=True)
class DetectorSettings:
    """Radii in full-resolution pixels; ray count and the radial-symmetry parameters."""

    r_min: float
    r_max: float
    radius_ratio: float = 1.2  # successive probe radii differ by this factor (linear in log R)
    n_rays: int = 64
    alpha: float = 2.0  # radial strictness of Loy & Zelinsky
    gradient_threshold: float = 0.1  # relative to the largest gradient
    min_rays: int = 12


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
    reduced = block_mean(grain, scale)
    gy, gx = ndimage.sobel(reduced, axis=0), ndimage.sobel(reduced, axis=1)
    magnitude = np.hypot(gx, gy)
    radii = probe_radii(settings, scale)
    O, M = _vote(gx, gy, magnitude, settings.gradient_threshold * magnitude.max(), radii)
    response = np.empty_like(O)
    for k, n in enumerate(radii):
        kn = 9.9 if n > 1 else 8.0
        F = M[k] / kn * (np.minimum(O[k], kn) / kn) ** settings.alpha
        response[k] = ndimage.gaussian_filter(F, 0.25 * n, truncate=2.5) * n  # a disk of radius n peaks alike at every n
    return response, radii


def candidates(response, radii, scale=2):
    """(column, row, radius) in full-resolution pixels of the peaks of the (x, z, R) response."""
    best = response.max(axis=0)
    peaks = peak_local_max(best, min_distance=max(int(radii[0] * 0.7), 1), threshold_rel=0.08, exclude_border=False)
    out = []
    for i, j in peaks:
        k = int(np.argmax(response[:, i, j]))
        log_r = np.log(radii[k])
        if 0 < k < radii.size - 1:  # quadratic fit in log R
            a, b, c = response[k - 1, i, j], response[k, i, j], response[k + 1, i, j]
            curvature = a - 2 * b + c
            if curvature < 0:
                log_r += 0.5 * (a - c) / curvature * np.log(radii[1] / radii[0])
        out.append(((j + 0.5) * scale - 0.5, (i + 0.5) * scale - 0.5, np.exp(log_r) * scale))
    return np.array(out).reshape(-1, 3)


@numba.njit(cache=True)
def _edge_points(grain, cx, cy, radius, n_rays):
    """Edge points (x, y) where the grain map first falls below 1/2 along rays from (cx, cy); NaN if none."""
    rows, cols = grain.shape
    points = np.full((n_rays, 2), np.nan)
    step = 0.25
    for k in range(n_rays):
        angle = 2 * np.pi * k / n_rays
        dx, dy = np.cos(angle), np.sin(angle)
        previous = -1.0
        r = 0.4 * radius
        while r <= 1.5 * radius + 2:
            x, y = cx + r * dx, cy + r * dy
            if x < 0 or y < 0 or x >= cols - 1 or y >= rows - 1:
                break
            j, i = int(x), int(y)
            fx, fy = x - j, y - i
            value = (grain[i, j] * (1 - fx) * (1 - fy) + grain[i, j + 1] * fx * (1 - fy)
                     + grain[i + 1, j] * (1 - fx) * fy + grain[i + 1, j + 1] * fx * fy)
            if previous < 0:
                if value < 0.5:
                    break  # the ray does not start inside a grain
            elif value < 0.5:
                t = (previous - 0.5) / (previous - value)
                edge = r - step + t * step
                points[k, 0], points[k, 1] = cx + edge * dx, cy + edge * dy
                break
            previous = value
            r += step
    return points


def fit_circle(points):
    """Least-squares circle (cx, cy, R, rms residual) through points (n, 2) (Kasa, then Gauss-Newton)."""
    x, y = points[:, 0], points[:, 1]
    A = np.column_stack([x, y, np.ones_like(x)])
    (a, b, c), *_ = np.linalg.lstsq(A, x * x + y * y, rcond=None)
    cx, cy = a / 2, b / 2
    R = np.sqrt(max(c + cx * cx + cy * cy, 1e-12))
    for _ in range(3):
        dx, dy = x - cx, y - cy
        dist = np.hypot(dx, dy)
        J = np.column_stack([-dx / dist, -dy / dist, -np.ones_like(x)])
        step, *_ = np.linalg.lstsq(J, -(dist - R), rcond=None)
        cx, cy, R = cx + step[0], cy + step[1], R + step[2]
    residual = np.hypot(x - cx, y - cy) - R
    return cx, cy, R, float(np.sqrt(np.mean(residual ** 2)))


def refine(grain, cx, cy, radius, settings):
    """Sub-pixel (cx, cy, R, n_rays_used, rms) of one candidate, or None when it is not a grain."""
    for _ in range(2):
        points = _edge_points(grain, cx, cy, radius, settings.n_rays)
        points = points[np.isfinite(points[:, 0])]
        if len(points) < settings.min_rays:
            return None
        cx, cy, radius, rms = fit_circle(points)
        distance = np.hypot(points[:, 0] - cx, points[:, 1] - cy) - radius
        spread = 1.4826 * np.median(np.abs(distance - np.median(distance))) + 0.05
        keep = np.abs(distance) < 3 * spread
        if keep.sum() >= settings.min_rays and keep.sum() < len(points):
            cx, cy, radius, rms = fit_circle(points[keep])
    if not settings.r_min * 0.8 <= radius <= settings.r_max * 1.2:
        return None
    return cx, cy, radius, int(keep.sum()), rms


def detect_frame(image, settings, grain=None):
    """Detections in one frame: DataFrame of column, row, radius [px], rays, rms [px]."""
    grain = grain_map(image, 2 * settings.r_max) if grain is None else grain
    response, radii = radial_symmetry(grain, settings)
    found = []
    for cx, cy, r in candidates(response, radii):
        result = refine(grain, cx, cy, r, settings)
        if result is not None:
            found.append(result)
    table = pd.DataFrame(found, columns=["column", "row", "radius", "rays", "rms"])
    return deduplicate(table)


def deduplicate(table):
    """Keep one detection per grain: of two whose centres are closer than half the smaller radius, the one fitted with more rays."""
    if table.empty:
        return table
    table = table.sort_values(["rays", "rms"], ascending=[False, True]).reset_index(drop=True)
    kept = []
    positions = table[["column", "row"]].to_numpy()
    radii = table["radius"].to_numpy()
    for k in range(len(table)):
        if all(np.hypot(*(positions[k] - positions[m])) > 0.5 * min(radii[k], radii[m]) for m in kept):
            kept.append(k)
    return table.iloc[kept].sort_values(["row", "column"]).reset_index(drop=True)
