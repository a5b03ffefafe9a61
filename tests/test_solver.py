"""The finite-volume solver: order of convergence against the exact solution, conservation,
bounds, and the steady state, over random parameters (hypothesis)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bedarmor.continuum.exact import exact_cell_averages
from bedarmor.continuum.profiles import diffusivity_from_ratio, diffusivity_profile, segregation_profile
from bedarmor.continuum.solver import cell_faces, godunov_flux, solve


def l1_error(S, D, n, t, phi0=1 / 3):
    faces = cell_faces(n)
    numeric = solve(np.full(n, phi0), np.full(n + 1, S), np.full(n + 1, D), [0, t], rtol=1e-10, atol=1e-12)[
        -1
    ]
    return np.mean(np.abs(numeric - exact_cell_averages(S, D, phi0, t, faces)))


@pytest.mark.parametrize("Pe, t, sizes", [(50.0, 0.4714743, (50, 100, 200)), (318.0, 0.3, (100, 200))])
def test_second_order_convergence_to_the_exact_solution(Pe, t, sizes):
    errors = [l1_error(1.0, 1 / Pe, n, t) for n in sizes]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.7), orders
    assert errors[-1] < (5e-5 if Pe == 50 else 5e-4)


@given(left=st.floats(0, 1), right=st.floats(0, 1), S=st.floats(0, 10))
def test_godunov_flux_is_the_min_or_max_of_the_flux_over_the_riemann_fan(left, right, S):
    states = np.linspace(min(left, right), max(left, right), 2001)
    states = np.append(states, 0.5) if min(left, right) <= 0.5 <= max(left, right) else states
    f = S * states * (1 - states)
    expected = f.min() if left <= right else f.max()
    assert godunov_flux(left, right, S) == pytest.approx(expected, abs=1e-6 * max(S, 1))


@settings(max_examples=25, deadline=None)
@given(
    beta=st.one_of(st.just(0.0), st.floats(1e-6, 25)),
    S_r=st.floats(0.05, 2),
    ratio=st.floats(5, 400),
    z_c=st.floats(0, 0.9),
    phi0=st.floats(0.05, 0.95),
)
def test_conservation_and_bounds_over_random_parameters(beta, S_r, ratio, z_c, phi0):
    n = 80
    faces = cell_faces(n)
    D_r = diffusivity_from_ratio(S_r, beta, ratio)
    S = segregation_profile(faces, beta, S_r, z_c)
    D = diffusivity_profile(faces, beta, D_r, z_c)
    phi = solve(np.full(n, phi0), S, D, np.linspace(0, 2.0, 5))
    assert np.max(np.abs(phi.mean(axis=1) - phi0)) < 1e-12
    assert phi.min() > -1e-7 and phi.max() < 1 + 1e-7


def test_long_runs_reach_the_closed_form_steady_state():
    """At steady state S phi (1 - phi) = D phi_z: a logistic profile holding the initial content."""
    from test_exact import logistic_steady_state

    n, S, D = 100, 1.0, 0.05
    phi = solve(np.full(n, 0.4), np.full(n + 1, S), np.full(n + 1, D), [0, 40.0], rtol=1e-11, atol=1e-13)[-1]
    fine = np.linspace(0, 1, 100 * n + 1)
    steady = logistic_steady_state(S / D, 0.4, fine)
    cell_means = np.add.reduceat(steady[:-1], np.arange(0, 100 * n, 100)) / 100
    np.testing.assert_allclose(phi, cell_means, atol=5e-4)


def test_a_failed_integration_is_one_sentence_not_a_field_of_zeros():
    """Tolerances the integrator cannot meet (issue 34: a field of zeros, exit 0, before)."""
    from bedarmor.continuum.solver import solve
    from bedarmor.errors import InputError

    n = 50
    phi0 = np.full(n, 1 / 3)
    faces = np.linspace(0, 1, n + 1)
    with pytest.raises(InputError, match="integrator failed"):
        solve(phi0, 5.0 * np.exp(faces), np.full(n + 1, 0.01), np.linspace(0, 1, 5), rtol=1e-14, atol=1e-14)


def test_a_solve_that_loses_large_grains_is_refused():
    from bedarmor.continuum.solver import check_solution
    from bedarmor.errors import InputError

    phi0 = np.full(10, 0.3)
    with pytest.raises(InputError, match="lost its large grains"):
        check_solution(np.vstack([phi0, phi0 * 0.99]), phi0, "Integration successful.", 1e-8, 1e-10)
    with pytest.raises(InputError, match=r"left \[0, 1\]"):
        check_solution(
            np.vstack([phi0, phi0 + np.r_[0.9, -0.9, [0] * 8]]), phi0, "Integration successful.", 1e-8, 1e-10
        )
    check_solution(np.vstack([phi0, phi0]), phi0, "Integration successful.", 1e-8, 1e-10)  # conserved: fine


def nonuniform_steady_state(S, D, content, z):
    """The zero-flux steady state of phi_t + (S(z) phi (1 - phi))_z = (D(z) phi_z)_z: logit(phi) grows
    by S/D (trapezoid integral on the fine grid z), shifted so that its mean is `content`."""
    from scipy import integrate, optimize

    G = integrate.cumulative_trapezoid(S(z) / D(z), z, initial=0.0)
    mean = lambda c: np.mean(1 / (1 + np.exp(-(G + c)))) - content
    c = optimize.brentq(mean, -G.max() - 50, 50)
    return 1 / (1 + np.exp(-(G + c)))


def test_a_depth_dependent_segregation_and_diffusivity_reach_their_own_steady_state():
    """Issue 34 part 9: an advective flux taken from the wrong face was never caught (every steady state
    tested had uniform S and D). S rises tenfold across z = 0.5 and D varies 3x: the solver's steady
    state is the independent closed form to 2e-3, and the same solve with S read one face off is not
    (by more than 10x that)."""
    n = 100
    S = lambda z: 0.2 + 1.8 / (1 + np.exp(-(z - 0.5) / 0.03))
    D = lambda z: 0.04 * (1 + 2 * z**2)
    faces = cell_faces(n)
    fine = np.linspace(0, 1, 100 * n + 1)
    steady = nonuniform_steady_state(S, D, 0.4, fine)
    cell_means = np.add.reduceat(steady[:-1], np.arange(0, 100 * n, 100)) / 100
    solve_with = lambda S_faces: solve(np.full(n, 0.4), S_faces, D(faces), [0, 60.0], rtol=1e-10, atol=1e-12)[
        -1
    ]
    error = np.max(np.abs(solve_with(S(faces)) - cell_means))
    shifted = np.max(np.abs(solve_with(np.roll(S(faces), 1)) - cell_means))
    assert error < 2e-3 and shifted > 10 * error, (error, shifted)
