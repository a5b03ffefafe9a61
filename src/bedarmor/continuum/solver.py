"""Conservative finite-volume method of lines for phi_t + (S(z) phi (1 - phi))_z = (D(z) phi_z)_z.

Space: uniform cells on z_hat in [0, 1]; MUSCL reconstruction with the van Leer limiter; the
exact Godunov flux of the concave flux S phi (1 - phi) (S >= 0); central diffusive flux; zero
total flux through the bottom and surface faces, so the large-grain content is conserved to
round-off. Time: LSODA (scipy ``odeint``) with a banded (5-diagonal) Jacobian.
"""

import warnings

import numpy as np
from numba import njit
from scipy.integrate import ODEintWarning, odeint

from bedarmor.errors import InputError

JACOBIAN_HALF_BANDWIDTH = 2  # a cell's rate depends on two neighbours each side


def cell_faces(n_cells):
    """Face positions of n_cells uniform cells on [0, 1] (dimensionless)."""
    return np.linspace(0.0, 1.0, n_cells + 1)


def cell_centres(n_cells):
    """Centre positions of n_cells uniform cells on [0, 1] (dimensionless)."""
    faces = cell_faces(n_cells)
    return 0.5 * (faces[1:] + faces[:-1])


@njit(cache=True)
def van_leer_slope(left, right):
    """Van Leer-limited slope (change per cell) from the differences to the left and right neighbours."""
    product = left * right
    return 2.0 * product / (left + right) if product > 0.0 else 0.0


@njit(cache=True)
def godunov_flux(left, right, S):
    """Exact Riemann (Godunov) flux of f(phi) = S phi (1 - phi), S >= 0, concave with peak at 1/2."""
    f_left = S * left * (1.0 - left)
    f_right = S * right * (1.0 - right)
    if left <= right:
        return min(f_left, f_right)
    if right < 0.5 < left:
        return 0.25 * S
    return max(f_left, f_right)


@njit(cache=True)
def rate_of_change(phi, S_inner, D_inner, dz):
    """d phi / d t_hat for every cell, with no flux through the bottom and top faces.

    Interior face k (between cells k and k+1) carries the Godunov flux of the MUSCL states
    minus the central diffusive flux; boundary cells use zero slope.
    """
    n = phi.size
    slopes = np.zeros(n)
    for i in range(1, n - 1):
        slopes[i] = van_leer_slope(phi[i] - phi[i - 1], phi[i + 1] - phi[i])
    rate = np.zeros(n)
    for k in range(n - 1):
        left = phi[k] + 0.5 * slopes[k]
        right = phi[k + 1] - 0.5 * slopes[k + 1]
        flux = godunov_flux(left, right, S_inner[k]) - D_inner[k] * (phi[k + 1] - phi[k]) / dz
        rate[k] -= flux / dz
        rate[k + 1] += flux / dz
    return rate


def solve(phi0, S_faces, D_faces, t_out, rtol=1e-8, atol=1e-10):
    """Integrate the cell averages phi0 (n cells) to the dimensionless times t_out.

    S_faces, D_faces: S_rn and D_rn on the n + 1 faces (the two boundary values are unused).
    Returns an array (len(t_out), n) of cell averages; t_out must start at the initial time.
    """
    phi0 = np.asarray(phi0, dtype=float)
    dz = 1.0 / phi0.size
    S_inner = np.asarray(S_faces, dtype=float)[1:-1]
    D_inner = np.asarray(D_faces, dtype=float)[1:-1]
    with warnings.catch_warnings():  # a failure is raised below in one sentence, not warned about
        warnings.simplefilter("ignore", ODEintWarning)
        solution, info = odeint(
            lambda phi, _t: rate_of_change(phi, S_inner, D_inner, dz),
            phi0,
            np.asarray(t_out, dtype=float),
            ml=JACOBIAN_HALF_BANDWIDTH,
            mu=JACOBIAN_HALF_BANDWIDTH,
            rtol=rtol,
            atol=atol,
            mxstep=200_000,
            full_output=True,
        )
    check_solution(solution, phi0, info.get("message", ""), rtol, atol)
    return solution


CONSERVATION = 1e-6  # relative drift of the large-grain content a solve may show (round-off: ~1e-12)


def check_solution(solution, phi0, message, rtol, atol):
    """InputError in one sentence where the integrator failed, the large-grain content drifted by
    more than CONSERVATION of itself, or phi left [0, 1] by more than the tolerances allow."""
    if message != "Integration successful.":
        advice = "loosen" if "Excess accuracy" in message else "change"
        raise InputError(
            f"the model's integrator failed ({message.strip().rstrip('.') or 'no message'}); {advice} "
            f"[solver] rtol ({rtol:g}) and atol ({atol:g})."
        )
    content = solution.sum(axis=1)
    start = float(np.sum(phi0))
    drift = float(np.max(np.abs(content - start)))
    if not np.all(np.isfinite(solution)) or drift > CONSERVATION * max(abs(start), 1e-12):
        raise InputError(
            f"the model's solve lost its large grains (content drift {drift / max(abs(start), 1e-12):.2g} "
            f"of {start / phi0.size:.3g}); tighten [solver] rtol ({rtol:g}) and atol ({atol:g})."
        )
    slack = 1e-3 + 100 * atol
    if solution.min() < -slack or solution.max() > 1 + slack:
        raise InputError(
            f"the model's phi_l left [0, 1] ({solution.min():.3g} to {solution.max():.3g}); tighten "
            f"[solver] rtol ({rtol:g}) and atol ({atol:g}) or give more cells."
        )
