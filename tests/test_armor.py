"""Armor metrics on fields whose answers are known by construction."""

import numpy as np
import pytest
import xarray as xr

from bedarmor.measure.armor import armor_interface, armor_metrics, armor_top, running_mean


def field(phi, t, z, z_s):
    return xr.Dataset({"phi_l": (("t", "z"), phi)}, coords={"t": t, "z": z}, attrs={"z_s": z_s})


def test_translating_front_gives_its_position_thickness_and_speed():
    """phi = (1 + tanh((z - z_f)/w))/2 with z_f = z0 - v t: z_i = z_f, thickness = z_s - z_f, J = v."""
    z = np.linspace(0.0025, 0.9975, 200)  # cell centres, dz = 0.005
    t = np.linspace(0, 10, 51)
    v, w, z0 = 0.02, 0.03, 0.85
    z_f = z0 - v * t
    phi = 0.5 * (1 + np.tanh((z[None, :] - z_f[:, None]) / w))
    metrics = armor_metrics(field(phi, t, z, 1.0), t_adv=5.0)
    np.testing.assert_allclose(metrics["z_i"], z_f, atol=2e-4)
    np.testing.assert_allclose(metrics["z_sa"], 1.0)
    np.testing.assert_allclose(metrics["thickness"], 1.0 - z_f, atol=2e-4)
    np.testing.assert_allclose(metrics["J_per_A"], v, rtol=0.02)
    np.testing.assert_allclose(metrics["J_over_J0"], 1.0, rtol=0.03)
    np.testing.assert_allclose(metrics["t_over_t_adv"], t / 5.0)


def test_armor_top_is_the_first_crossing_of_0_9_below_the_surface():
    z = np.linspace(0, 1, 101)
    decline = 0.3 + 0.35 * (1 + np.tanh((z - 0.6) / 0.03))  # steepest at z = 0.6
    profile = np.where(z <= 0.8, decline, 1.0 - 2.5 * (z - 0.8))  # dilute top: 1 -> 0.5 over [0.8, 1]
    expected = 0.8 + 0.1 / 2.5
    assert armor_top(profile[None], z, 1.0)[0] == pytest.approx(expected, abs=1e-12)
    assert armor_interface(profile[None], z, [expected])[0] == pytest.approx(0.6, abs=1e-3)


def test_an_armor_that_reaches_the_fields_floor_has_its_interface_there():
    """Large grains only in the lowest sample (phi_l 1, then 0): z_sa is the 0.9 crossing 0.1 of the way
    up to the next sample, no pair of samples lies below it, so z_i is the lowest sample and the
    thickness z_sa - z[0] (a lower bound), finite (it was NaN: found by the fuzzed-field test)."""
    import xarray as xr

    z = np.array([0.0025, 0.0075, 0.0125, 0.0175])
    phi = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    field = xr.Dataset({"phi_l": (("t", "z"), phi)}, coords={"t": [0.0, 1.0], "z": z})
    metrics = armor_metrics(field, z_s=0.02)
    assert metrics["z_sa"].iloc[1] == pytest.approx(0.003)
    assert metrics["z_i"].iloc[1] == pytest.approx(0.0025)
    assert metrics["thickness"].iloc[1] == pytest.approx(0.0005)
    assert metrics["thickness"].iloc[0] == 0.0 and np.isnan(metrics["z_i"].iloc[0])


def test_no_armor_means_zero_thickness_and_undefined_top():
    z = np.linspace(0, 1, 50)
    metrics = armor_metrics(field(np.full((3, 50), 1 / 3), np.arange(3.0), z, 1.0))
    assert metrics["z_sa"].isna().all() and (metrics["thickness"] == 0).all()


def test_smoothing_seeks_no_interface_in_frames_without_armor():
    """A mixed bed (phi 1/3 with a steep deep step) whose top bin reads 1.0 in one frame of five: the
    smoothed z_i is that frame's interface (just below the top bin), not the deep step the armorless
    frames hold (SI 5: z_sa and z_i per frame, then each smoothed)."""
    z = np.arange(0.5, 30.0, 1.0)  # mm
    mixed = np.where(z < 10, 0.2, 0.4)  # phi_l declines steeply with depth at z = 10 mm, deep
    phi = np.tile(mixed, (5, 1))
    phi[2, -1] = 1.0  # one frame: a large grain fills the top bin
    metrics = armor_metrics(field(phi, np.arange(5.0), z, 30.0), smooth=10.0)
    assert metrics["z_i"].to_numpy() == pytest.approx(np.full(5, 29.0), abs=0.5)
    assert metrics["thickness"].max() < 1.5  # one bin, not the 20 mm down to the deep step


def test_running_mean_keeps_linear_trends_in_the_interior():
    t = np.arange(0.0, 100.0, 1.0)
    smoothed = running_mean(3 * t + 1, t, 10.0)
    np.testing.assert_allclose(smoothed[10:-10], (3 * t + 1)[10:-10])


def test_two_stage_fit_recovers_a_rapid_then_slow_growth_with_honest_errors():
    """h(t) = a rapid line then a slow one, plus AR(1) noise: over many series the fitted rates
    scatter about the truth and the reported errors match that scatter within a factor 2."""
    from bedarmor.measure.armor import two_stage_fit

    rng = np.random.default_rng(2)
    t = np.linspace(0, 60, 241)
    truth = np.where(t < 8, 0.4 * t, 3.2 + 0.02 * (t - 8))  # mm: 0.4 mm/s rapid, 0.02 mm/s slow, break at 8 s
    fits = []
    for _ in range(100):
        noise = np.zeros(t.size)
        for i in range(1, t.size):
            noise[i] = 0.8 * noise[i - 1] + rng.normal(0, 0.05)
        fits.append(two_stage_fit(t, truth + noise))
    rapid = np.array([f.rapid for f in fits])
    slow = np.array([f.slow for f in fits])
    assert np.mean(rapid) == pytest.approx(0.4, rel=0.05) and np.mean(slow) == pytest.approx(0.02, abs=0.003)
    assert np.median([f.t_break for f in fits]) == pytest.approx(8.0, abs=0.5)
    for values, errors in ((rapid, [f.rapid_se for f in fits]), (slow, [f.slow_se for f in fits])):
        assert 0.5 < np.mean(errors) / np.std(values, ddof=1) < 2.0
    assert np.median([f.ratio for f in fits]) == pytest.approx(20, rel=0.25)


def test_two_stage_fit_needs_eight_samples():
    from bedarmor.errors import InputError
    from bedarmor.measure.armor import two_stage_fit

    with pytest.raises(InputError, match="at least 8"):
        two_stage_fit(np.arange(7.0), np.arange(7.0))


@pytest.mark.parametrize("seed", range(5))
def test_an_armor_top_between_two_samples_is_interpolated_to_where_phi_crosses_0_9(seed):
    """Issue 34 part 9: the crossing tested before fell on a sample, so a wrong interpolation passed."""
    rng = np.random.default_rng(seed)
    z = np.linspace(0, 1, 41)  # samples every 0.025
    crossing = rng.uniform(0.55, 0.9)  # anywhere between samples
    profile = np.clip(0.9 - 2.0 * (z - crossing), 0.0, 1.0)  # phi falls through 0.9 at `crossing`
    profile[z < 0.3] = 0.2
    assert armor_top(profile[None], z, 1.0)[0] == pytest.approx(crossing, abs=1e-12)


def test_j0_is_the_flux_at_the_first_armored_sample_not_at_t_0():
    """An armor that appears at t = 4 and then advances at v: J/J(0) is 1 from its first sample on
    (J(0) taken at t = 0, where there is no armor, would give NaN or infinity)."""
    z = np.linspace(0.0025, 0.9975, 200)
    t = np.linspace(0, 10, 51)
    v, w = 0.02, 0.03
    z_f = np.where(t < 4, 1.5, 0.9 - v * (t - 4))  # above the surface (no armor) until t = 4
    phi = 0.5 * (1 + np.tanh((z[None, :] - z_f[:, None]) / w))
    metrics = armor_metrics(field(phi, t, z, 1.0))
    ratio = metrics["J_over_J0"].dropna()
    assert ratio.index[0] >= 4.0 and np.isfinite(ratio).all()
    np.testing.assert_allclose(ratio.loc[5.0:], 1.0, rtol=0.05)
