"""Dimensionless groups against the paper's own numbers."""

import pytest

from bedarmor import physics as P


def test_strongest_run_has_reynolds_number_about_four():
    """SI section 1: Re <= 4 at the largest Omega; h_f ~ 3 d_s (Eq. S1)."""
    h_f = 3 * P.D_SMALL
    tau = P.stress_for_shields(4.7 * P.TAU_CRITICAL_SMALL)
    U_f = tau * h_f / P.ETA_FLUID
    assert P.shields_number(P.boundary_stress(U_f, h_f)) == pytest.approx(0.47)
    assert 3.5 < P.reynolds_number(U_f, h_f) <= 4.0


def test_large_grain_shields_number_is_half_the_small():
    assert P.shields_large(0.4) == pytest.approx(0.2)


def test_collisions_are_viscously_damped_at_every_run_speed():
    for U_sf in (7.0e-3, 1.5e-2, 6.0e-2, 8.5e-2, 9.0e-2):  # Table S1
        assert P.stokes_number(U_sf) < 1


def test_rayleigh_time_of_small_grains():
    """6.5e-5 s for the DEM's small grains; the paper's dt = 2e-6 s is 3 % of it."""
    t_r = P.rayleigh_time(P.D_SMALL)
    assert t_r == pytest.approx(6.5e-5, rel=0.01)
    assert 2e-6 / t_r == pytest.approx(0.03, abs=0.002)


def test_field_scale_armoring_time_is_of_order_hours():
    low, high = P.field_advection_times()
    assert low == pytest.approx(3000.0) and high == pytest.approx(5000.0)
