"""Conservative finite-volume method of lines for phi_t + (S(z) phi (1 - phi))_z = (D(z) phi_z)_z.

Space: uniform cells on z_hat in [0, 1]; MUSCL reconstruction with the van Leer limiter; the
exact Godunov flux of the concave flux S phi (1 - phi) (S >= 0); central diffusive flux; zero
total flux through the bottom and surface faces, so the large-grain content is conserved to
round-off. Time: LSODA (scipy ``odeint``) with a banded (5-diagonal) Jacobian.
"""

import numpy as np
from scipy.integrate import odeint

JACOBIAN_HALF_BANDWIDTH = 2  # a cell's rate depends on two neighbours each side


def cell_faces(n_cells):
    """Face positions of n_cells uniform cells on [0, 1] (dimensionless)."""
    return np.linspace(0.0, 1.0, n_cells + 1)


def cell_centres(n_cells):
    """Centre positions of n_cells uniform cells on [0, 1] (dimensionless)."""
    faces = cell_faces(n_cells)
    return 0.5 * (faces[1:] + faces[:-1])


def van_leer_slopes(phi):
    """Limited slopes per cell (one cell width of change); zero in the two boundary cells."""
    left = np.diff(phi)[:-1]
    right = np.diff(phi)[1:]
    product = left * right
    slopes = np.zeros_like(phi)
    with np.errstate(invalid="ignore", divide="ignore"):
        inner = np.where(product > 0, 2.0 * product / (left + right), 0.0)
    slopes[1:-1] = inner
    return slopes


def godunov_flux(left, right, S):
    """Exact Riemann (Godunov) flux of f(phi) = S phi (1 - phi), S >= 0, concave with peak at 1/2."""
    f_left = S * left * (1.0 - left)
    f_right = S * right * (1.0 - right)
    rarefaction = np.minimum(f_left, f_right)
    spans_peak = (right < 0.5) & (left > 0.5)
    shock = np.where(spans_peak, 0.25 * S, np.maximum(f_left, f_right))
    return np.where(left <= right, rarefaction, shock)


def interior_flux(phi, S_inner, D_inner, dz):
    """Net upward flux of large grains through each interior face (advective minus diffusive)."""
    slopes = van_leer_slopes(phi)
    left = phi[:-1] + 0.5 * slopes[:-1]
    right = phi[1:] - 0.5 * slopes[1:]
    return godunov_flux(left, right, S_inner) - D_inner * np.diff(phi) / dz


def rate_of_change(phi, S_inner, D_inner, dz):
    """d phi / d t_hat for every cell, with no flux through the bottom and top faces."""
    flux = np.zeros(phi.size + 1)
    flux[1:-1] = interior_flux(phi, S_inner, D_inner, dz)
    return -np.diff(flux) / dz


def solve(phi0, S_faces, D_faces, t_out, rtol=1e-9, atol=1e-11):
    """Integrate the cell averages phi0 (n cells) to the dimensionless times t_out.

    S_faces, D_faces: S_rn and D_rn on the n + 1 faces (the two boundary values are unused).
    Returns an array (len(t_out), n) of cell averages; t_out must start at the initial time.
    """
    phi0 = np.asarray(phi0, dtype=float)
    dz = 1.0 / phi0.size
    S_inner = np.asarray(S_faces, dtype=float)[1:-1]
    D_inner = np.asarray(D_faces, dtype=float)[1:-1]
    solution = odeint(
        lambda phi, _t: rate_of_change(phi, S_inner, D_inner, dz),
        phi0,
        np.asarray(t_out, dtype=float),
        ml=JACOBIAN_HALF_BANDWIDTH,
        mu=JACOBIAN_HALF_BANDWIDTH,
        rtol=rtol,
        atol=atol,
        mxstep=200_000,
    )
    return solution
