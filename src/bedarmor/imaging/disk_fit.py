"""Sub-pixel grain centres from a least-squares fit of each grain's blurred edge to the grain map.

The ray fit (`detect`) places a circle through edge crossings, one noisy sample per ray. Here every
pixel of an annulus around that circle counts: the grain map there is fitted by an error-function
step in the distance rho from the centre,

    g = g_out + (g_in - g_out) erfc((rho - R) / (sqrt(2) w)) / 2,

with six free parameters (centre x, y, radius R, the inside and outside levels, the edge width w,
which absorbs the blur and the soft rim of a grain cut near its pole), by Gauss-Newton with a small
Levenberg damping. A pixel belongs to the grain whose edge is nearest (rho_k - R_k smallest), so a
touching neighbour's disk is not fitted as this grain's fluid. The centre is what is kept; the radius
stays the ray fit's, which the edge model corrects (`edges`). A fit that fails, or moves the centre
by more than MAX_SHIFT px, keeps the ray fit's centre.
"""

import math

import numba
import numpy as np
from scipy.spatial import cKDTree

REACH = 3.0  # the annulus reaches this many edge widths (at least MIN_REACH px) either side of R
MIN_REACH = 3.0
MAX_SHIFT = 1.5  # px: a larger move of the centre is taken for a failed fit
ITERATIONS = 3  # Gauss-Newton steps from the ray fit's circle


def fitted_centres(grain, circles, sigma):
    """(n, 2) centres (column, row) [px] of the circles (n, >= 3: column, row, radius [px]) fitted to
    the grain map; sigma: the frame's point-spread width [px] (the edge width's starting value)."""
    return 0.5 * (edge_fit_centres(grain, circles, sigma) + np.asarray(circles)[:, :2])


def edge_fit_centres(grain, circles, sigma):
    """(n, 2) centres [px] from the edge fit alone (see the module; `fitted_centres` averages them with
    the ray fit's)."""
    circles = np.ascontiguousarray(circles[:, :3], dtype=np.float64)
    if len(circles) == 0:
        return np.empty((0, 2))
    width = max(float(sigma), 0.7)
    reach = max(REACH * width, MIN_REACH)
    start, neighbours = neighbour_lists(circles, reach)
    return _fit_all(np.ascontiguousarray(grain, dtype=np.float64), circles, start, neighbours, width, reach)


def neighbour_lists(circles, reach):
    """(start, neighbours): CSR lists of the circles whose annuli (radius + reach) overlap each one's."""
    tree = cKDTree(circles[:, :2])
    pairs = tree.query_pairs(2 * (circles[:, 2].max() + reach), output_type="ndarray")
    if len(pairs):
        gap = np.hypot(*(circles[pairs[:, 0], :2] - circles[pairs[:, 1], :2]).T)
        pairs = pairs[gap < circles[pairs[:, 0], 2] + circles[pairs[:, 1], 2] + 2 * reach]
    both = np.concatenate([pairs, pairs[:, ::-1]]) if len(pairs) else np.empty((0, 2), dtype=np.int64)
    both = both[np.argsort(both[:, 0], kind="stable")]
    start = np.searchsorted(both[:, 0], np.arange(len(circles) + 1)).astype(np.int64)
    return start, both[:, 1].astype(np.int64)


@numba.njit(cache=True)
def _fit_all(grain, circles, start, neighbours, width, reach):
    """Fitted centres of every circle (`_fit_one`), the ray fit's where the fit fails."""
    out = np.empty((circles.shape[0], 2))
    for k in range(circles.shape[0]):
        cx, cy = _fit_one(grain, circles, k, neighbours[start[k] : start[k + 1]], width, reach)
        out[k, 0], out[k, 1] = cx, cy
    return out


@numba.njit(cache=True)
def _owned_pixels(grain, circles, k, others, reach):
    """(x, y, value) of the pixels within reach of circle k's edge and farther than reach from any
    neighbour's edge (others: indices of the neighbours)."""
    rows, cols = grain.shape
    cx, cy, radius = circles[k, 0], circles[k, 1], circles[k, 2]
    outer = radius + reach
    inner = max(radius - reach, 0.3 * radius)
    n_max = (2 * int(outer) + 3) ** 2
    xs, ys, vs = np.empty(n_max), np.empty(n_max), np.empty(n_max)
    n = 0
    for i in range(max(int(cy - outer), 0), min(int(cy + outer) + 2, rows)):
        for j in range(max(int(cx - outer), 0), min(int(cx + outer) + 2, cols)):
            rho = math.sqrt((j - cx) ** 2 + (i - cy) ** 2)
            if rho < inner or rho > outer:
                continue
            owned = True
            for o in others:  # the blur of a neighbour's edge is not this grain's fluid
                if math.sqrt((j - circles[o, 0]) ** 2 + (i - circles[o, 1]) ** 2) - circles[o, 2] < reach:
                    owned = False
                    break
            if owned:
                xs[n], ys[n], vs[n] = j, i, grain[i, j]
                n += 1
    return xs[:n], ys[:n], vs[:n]


N_OUT, N_IN = 3, 3  # level terms used outside and inside: 1, u, v (a plane; u, v: offsets / R)
N_PARAMS = 4 + N_OUT + N_IN  # cx, cy, R, w, then the levels


@numba.njit(cache=True)
def _basis(u, v, scale, phi, d_cx, d_cy):
    """Level terms 1, u, v, u^2, u v, v^2 at offsets (u, v) = (dx, dy) / scale, and their derivatives
    with respect to the centre (d u / d cx = -1 / scale)."""
    phi[0], phi[1], phi[2], phi[3], phi[4], phi[5] = 1.0, u, v, u * u, u * v, v * v
    k = -1.0 / scale
    d_cx[0], d_cx[1], d_cx[2], d_cx[3], d_cx[4], d_cx[5] = 0.0, k, 0.0, 2 * u * k, v * k, 0.0
    d_cy[0], d_cy[1], d_cy[2], d_cy[3], d_cy[4], d_cy[5] = 0.0, 0.0, k, 0.0, u * k, 2 * v * k


@numba.njit(cache=True)
def _fit_one(grain, circles, k, others, width, reach):
    """Gauss-Newton fit of the erf edge (see the module) to circle k's owned pixels: (cx, cy). The
    outside and inside levels are each a plane in the offsets from the centre, so that what the
    background estimate leaves across a grain (a stripe's residue) is not read as a shift (a quadratic
    outside level, or inside, gave larger centre errors on the index-matched look: 0.397 and 0.408
    px against 0.389, docs/imaging.md)."""
    x0, y0 = circles[k, 0], circles[k, 1]
    xs, ys, vs = _owned_pixels(grain, circles, k, others, reach)
    if xs.size < 3 * N_PARAMS:
        return x0, y0
    scale = max(circles[k, 2], 1.0)
    p = np.zeros(N_PARAMS)
    p[0], p[1], p[2], p[3] = x0, y0, circles[k, 2], width
    p[4 + N_OUT] = 1.0  # inside level 1, outside 0
    jac = np.empty(N_PARAMS)
    phi, d_cx, d_cy = np.empty(6), np.empty(6), np.empty(6)
    for _ in range(ITERATIONS):
        A = np.zeros((N_PARAMS, N_PARAMS))
        b = np.zeros(N_PARAMS)
        for m in range(xs.size):
            dx, dy = xs[m] - p[0], ys[m] - p[1]
            rho = max(math.sqrt(dx * dx + dy * dy), 1e-9)
            _basis(dx / scale, dy / scale, scale, phi, d_cx, d_cy)
            outside = inside = 0.0
            out_cx = out_cy = in_cx = in_cy = 0.0
            for a in range(N_OUT):
                outside += p[4 + a] * phi[a]
                out_cx += p[4 + a] * d_cx[a]
                out_cy += p[4 + a] * d_cy[a]
            for a in range(N_IN):
                inside += p[4 + N_OUT + a] * phi[a]
                in_cx += p[4 + N_OUT + a] * d_cx[a]
                in_cy += p[4 + N_OUT + a] * d_cy[a]
            s = (rho - p[2]) / (math.sqrt(2.0) * p[3])
            step = 0.5 * math.erfc(s)
            ds = 1.0 / (math.sqrt(2.0) * p[3])
            bump = (inside - outside) * math.exp(-s * s) / math.sqrt(math.pi)  # -(in - out) dE/ds
            jac[0] = bump * ds * dx / rho + out_cx * (1 - step) + in_cx * step
            jac[1] = bump * ds * dy / rho + out_cy * (1 - step) + in_cy * step
            jac[2] = bump * ds
            jac[3] = bump * s / p[3]
            for a in range(N_OUT):
                jac[4 + a] = phi[a] * (1 - step)
            for a in range(N_IN):
                jac[4 + N_OUT + a] = phi[a] * step
            residual = vs[m] - (outside * (1 - step) + inside * step)
            for a in range(N_PARAMS):
                b[a] += jac[a] * residual
                for c in range(a, N_PARAMS):
                    A[a, c] += jac[a] * jac[c]
        for a in range(N_PARAMS):
            for c in range(a):
                A[a, c] = A[c, a]
            if A[a, a] <= 0.0:
                return x0, y0
            A[a, a] *= 1.0 + 1e-3
        p += np.linalg.solve(A, b)
        if not (np.isfinite(p).all() and p[3] > 0.2 and p[4 + N_OUT] > p[4]):
            return x0, y0
    if (p[0] - x0) ** 2 + (p[1] - y0) ** 2 > MAX_SHIFT**2:
        return x0, y0
    return p[0], p[1]
