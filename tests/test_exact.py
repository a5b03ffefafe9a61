"""The exact Cole–Hopf solution against independent truths: closed-form steady state, a plain
double-precision series where that is still accurate, conservation, and refusal when unconverged."""

import numpy as np
import pytest
from scipy.optimize import brentq

from bedarmor.continuum.exact import exact_cell_averages, exact_profile, initial_cell_averages
from bedarmor.errors import InputError


def logistic_steady_state(Pe, mass, z):
    """S phi (1 - phi) = D phi_z with integral = mass: phi = 1 / (1 + exp(-Pe (z - z0)))."""
    content = lambda z0: (np.logaddexp(0, Pe * (1 - z0)) - np.logaddexp(0, -Pe * z0)) / Pe - mass
    z0 = brentq(content, -2, 3)
    return 1 / (1 + np.exp(-Pe * (z - z0)))


def plain_double_series(S, D, phi0, t, z, n_terms=400):
    """The same Cole–Hopf series in float64, written independently (fine only at low Pe)."""
    Pe, k, c = S / D, S / (2 * D), S / D * (phi0 - 0.5)
    A = (np.exp(c) - np.exp(-k)) / (np.exp(k) - np.exp(-k))
    B = 1 - A
    psi = A * np.exp(k * z) + B * np.exp(-k * z)
    dpsi = k * (A * np.exp(k * z) - B * np.exp(-k * z))
    quad_z = np.linspace(0, 1, 20001)
    diff = np.exp(c * quad_z) - (A * np.exp(k * quad_z) + B * np.exp(-k * quad_z))
    for n in range(1, n_terms + 1):
        w = n * np.pi
        b = 2 * np.trapezoid(diff * np.sin(w * quad_z), quad_z)
        weight = b * np.exp(-(D * w * w + S * S / (4 * D)) * t)
        psi = psi + weight * np.sin(w * z)
        dpsi = dpsi + weight * w * np.cos(w * z)
    return 0.5 + dpsi / (Pe * psi)


@pytest.mark.parametrize("Pe", [20.0, 318.0])
def test_long_time_limit_is_the_logistic_steady_state(Pe):
    z = np.linspace(0.01, 0.99, 25)
    exact = exact_profile(1.0, 1.0 / Pe, 1 / 3, 50.0, z)
    np.testing.assert_allclose(exact, logistic_steady_state(Pe, 1 / 3, z), atol=1e-10)


def test_agrees_with_an_independent_double_precision_series_at_low_peclet():
    z = np.linspace(0.05, 0.95, 10)
    exact = exact_profile(1.0, 0.2, 0.3, 0.05, z)
    np.testing.assert_allclose(exact, plain_double_series(1.0, 0.2, 0.3, 0.05, z), atol=1e-7)


@pytest.mark.parametrize("initial", [1 / 3, ([0.0, 0.6, 1.0], [0.0, 0.8])])
def test_cell_averages_conserve_the_large_grain_content_at_the_papers_peclet(initial):
    faces = np.linspace(0, 1, 41)
    start = initial_cell_averages(initial, faces)
    later = exact_cell_averages(1.0, 1 / 318, initial, 0.2, faces)
    assert abs(later.mean() - start.mean()) < 1e-12
    assert np.all((later >= 0) & (later <= 1))


def test_layered_start_relaxes_to_the_same_state_as_a_uniform_start_of_equal_content():
    faces = np.linspace(0, 1, 21)
    layered = exact_cell_averages(1.0, 0.05, ([0.0, 0.5, 1.0], [0.2, 0.6]), 30.0, faces)
    uniform = exact_cell_averages(1.0, 0.05, 0.4, 30.0, faces)
    np.testing.assert_allclose(layered, uniform, atol=1e-10)


def test_refuses_rather_than_returning_an_unconverged_series():
    with pytest.raises(InputError, match="too early"):
        exact_cell_averages(1.0, 1 / 318, 1 / 3, 1e-9, np.linspace(0, 1, 11))
