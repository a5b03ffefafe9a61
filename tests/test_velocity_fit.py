"""The velocity fit that follows the paper's two zones (docs/parameters.md, "The velocity fit";
issue 21, part 2): synthetic profiles with a known z_c, with and without a linear top under a
driving boundary, at the DEM's and the experiment's noise, and the column's measured profiles."""

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bedarmor.measure import kinematics as kin

Z = np.arange(0.375e-3, 30.4e-3, 0.75e-3)  # the column's profile bins [m]
TOP, Z_C, Z_L = 30.3e-3, 22.0e-3, 27.0e-3  # m
BETA, GAMMA, U_C = 1200.0, 150.0, 5e-5  # 1/m, 1/m, m/s
COLUMN = Path(__file__).resolve().parents[1] / "docs" / "dem_column"


def profile(linear_top=True, z=Z):
    """Creep below Z_C, bed load above; with linear_top, u linear in z above Z_L with the bed load's
    shear rate there (the near-linear flow under a driving layer)."""
    u = U_C * np.exp(np.where(z >= Z_C, BETA, GAMMA) * (z - Z_C))
    if linear_top:
        u_l = U_C * np.exp(BETA * (Z_L - Z_C))
        u = np.where(z >= Z_L, u_l * (1 + BETA * (z - Z_L)), u)
    return u


def noisy(u, relative, floor, seed):
    """u with Gaussian errors sigma = hypot(relative u, floor), and that sigma."""
    sigma = np.hypot(relative * u, floor)
    return u + np.random.default_rng(seed).normal(0, sigma), sigma


NOISE = {"DEM": (0.015, 1.5e-5), "experiment": (0.003, 1e-8)}  # column profile: 1.5 %, 15 um/s; paper: 0.3 %


@pytest.mark.parametrize("linear_top", [True, False])
@pytest.mark.parametrize("noise", ["DEM", "experiment"])
@pytest.mark.parametrize("seed", [1, 2])
def test_the_fit_finds_the_known_creep_top_and_decay(linear_top, noise, seed):
    u, sigma = noisy(profile(linear_top), *NOISE[noise], seed)
    fit = kin.fit_velocity_profile(Z, u, TOP, sigma)
    assert fit.accepted, fit.why
    assert fit.gamma < fit.beta if np.isfinite(fit.gamma) else True
    tolerance = max(3 * fit.z_c_stderr, 0.75e-3)  # three of its own errors, at least one bin
    assert abs(fit.z_c - Z_C) < tolerance
    assert abs(fit.beta - BETA) < max(3 * fit.beta_stderr, 0.1 * BETA)
    if linear_top:
        assert fit.form == "linear top" and abs(fit.z_bedload_top - Z_L) < 1.5e-3
    if noise == "experiment":  # creep resolved at 0.3 %: its slower decay is measured
        assert fit.gamma == pytest.approx(GAMMA, rel=0.2)


def test_a_profile_whose_deep_branch_decays_faster_is_reported_as_failed():
    """The look-alike of the issue: gamma > beta with the deep flow resolved: no two zones."""
    u = U_C * np.exp(np.where(Z >= Z_C, 150.0, 400.0) * (Z - Z_C))
    u, sigma = noisy(u, 0.003, 1e-12, 3)
    fit = kin.fit_velocity_profile(Z, u, TOP, sigma)
    assert not fit.accepted and "two zones" in fit.why
    assert kin.zones_found(150.0, 1200.0, Z_C, 0.0, TOP, 10) != ""
    assert kin.zones_found(1200.0, 150.0, Z_C, 0.0, TOP, 10) == ""


def test_creep_within_noise_gives_the_bed_load_alone_with_z_c_at_the_lowest_moving_bin():
    u = np.where(Z >= Z_C, profile(), 0.0)
    u, sigma = noisy(u, 0.015, 1.5e-5, 4)
    fit = kin.fit_velocity_profile(Z, u, TOP, sigma)
    assert fit.accepted and fit.form.endswith(kin.UNRESOLVED) and np.isnan(fit.gamma)
    assert Z_C - 0.75e-3 <= fit.z_c <= Z_C + 3e-3  # where the flow is resolved (u > 2 sigma)
    just_below = np.argmin(np.where(Z < fit.z_c, fit.z_c - Z, np.inf))
    assert u[just_below] <= 2 * sigma[just_below]


@pytest.mark.parametrize("case", ["u_top_0.05", "u_top_0.08"])
def test_the_columns_measured_profiles_get_two_zones_below_all_the_fast_flow(case):
    """The committed 60-s column profiles (30-60 s): the fit's z_c lies beneath the flow that carries
    the armor's grains (u_x > 0.2 mm/s), and the bed-load decay beats the creep's."""
    top = json.loads((COLUMN / case / "legs.json").read_text())[0]["z_top"]
    measured = pd.read_csv(COLUMN / case / "joined" / "kinematics" / "profiles.csv", index_col="z")
    z, u, se = measured.index.to_numpy(), measured["u_x"].to_numpy(), measured["u_x_se"].to_numpy()
    fit = kin.fit_velocity_profile(z, u, top, se)
    assert fit.accepted, fit.why
    assert np.all(u[z < fit.z_c] < 2e-4)
    assert fit.rms_log_residual < 0.5
    assert not np.isfinite(fit.gamma) or fit.gamma < fit.beta


@pytest.mark.parametrize("seed", range(4))
def test_z_c_at_a_random_height_between_bins_is_found_within_a_twentieth_of_a_bin(seed):
    """Issue 34 part 9: a z_c one bin low passed the one-bin tolerance above. At the experiment's noise
    (0.3 %) the creep top, anywhere between two bin centres, is found to 0.05 of a bin (measured:
    0.003 of a bin; 0.75 mm bins)."""
    rng = np.random.default_rng(seed)
    z_c = rng.uniform(18e-3, 24e-3)
    u = U_C * np.exp(np.where(Z >= z_c, BETA, GAMMA) * (Z - z_c))
    u_l = U_C * np.exp(BETA * (Z_L - z_c))
    u = np.where(Z >= Z_L, u_l * (1 + BETA * (Z - Z_L)), u)
    u, sigma = noisy(u, *NOISE["experiment"], seed)
    fit = kin.fit_velocity_profile(Z, u, TOP, sigma)
    assert fit.accepted and abs(fit.z_c - z_c) < 0.05 * 0.75e-3


def test_a_profile_of_thousands_of_bins_is_fitted_as_well_and_in_seconds():
    """The starting grid spreads MAX_BREAKS breakpoints over the samples (it tried every pair: a
    profile binned 50x finer than the column's hung for minutes)."""
    fine = np.arange(0.0075e-3, 30.4e-3, 0.015e-3)  # 2,026 bins
    u, sigma = noisy(profile(True, fine), *NOISE["DEM"], 3)
    started = time.process_time()
    fit = kin.fit_velocity_profile(fine, u, TOP, sigma)
    assert time.process_time() - started < 60
    assert fit.accepted, fit.why
    assert abs(fit.z_c - Z_C) < 0.75e-3 and abs(fit.beta - BETA) < 0.1 * BETA


def test_the_breakpoint_grid_keeps_every_sample_of_a_short_profile():
    assert list(kin.velocity_fit.break_indices(40)) == list(range(2, 38))
    many = kin.velocity_fit.break_indices(5000)
    assert many.size == kin.velocity_fit.MAX_BREAKS and many[0] == 2 and many[-1] == 4997
