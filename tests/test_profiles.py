"""S_rn and D_rn (Eqs. 2–4) against their defining properties."""

import numpy as np
import pytest
from scipy.integrate import quad

from bedarmor.continuum.profiles import (
    diffusivity_from_ratio,
    diffusivity_profile,
    normalized_velocity,
    segregation_profile,
)


@pytest.mark.parametrize("beta", [0.0, 1e-6, 1.0, 13.0, 300.0])
def test_normalized_velocity_has_unit_depth_average(beta):
    mean, _ = quad(lambda z: float(normalized_velocity(z, beta)), 0, 1, points=[0.99, 0.999])
    assert mean == pytest.approx(1.0, rel=1e-8)


def test_bedload_ratio_is_constant_and_creep_has_no_advection():
    z = np.linspace(0, 1, 101)
    beta, S_r, z_c = 13.0, 0.8, 0.6
    D_r = diffusivity_from_ratio(S_r, beta, 318.0)
    S, D = segregation_profile(z, beta, S_r, z_c), diffusivity_profile(z, beta, D_r, z_c)
    np.testing.assert_allclose(S[z >= z_c] / D[z >= z_c], 318.0)
    assert np.all(S[z < z_c] == 0)
    creep = D[z < z_c]
    assert np.all(creep == creep[0])
    assert creep[0] == pytest.approx(float(diffusivity_profile(z_c, beta, D_r, z_c)))  # continuous at z_c


def test_beta_zero_and_no_creep_zone_mean_uniform_coefficients():
    z = np.linspace(0, 1, 11)
    np.testing.assert_array_equal(segregation_profile(z, 0.0, 2.0, 0.0), 2.0)
    np.testing.assert_array_equal(diffusivity_profile(z, 0.0, 0.1, 0.0), 0.1)


def test_a_user_creep_diffusivity_replaces_the_continuous_default():
    z = np.array([0.1, 0.9])
    np.testing.assert_allclose(diffusivity_profile(z, 10.0, 1.0, 0.5, D_creep=7e-4)[0], 7e-4)
