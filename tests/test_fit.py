"""model fit: recover a known D_r from a noisy model run."""

from dataclasses import replace

import numpy as np
import pytest

from bedarmor.continuum.fit import fit_diffusivity, model_series
from bedarmor.continuum.settings import ModelParams, RunConfig, Scales, SolverParams
from bedarmor.errors import InputError


def test_recovers_a_known_diffusivity_from_a_noisy_interface_series():
    truth = RunConfig(
        ModelParams(beta_hat=13.0, S_r=0.35, D_r=0.35 * 13 / 318, z_c_hat=0.58, phi0=1 / 3),
        SolverParams(t_end=1.0, n_cells=80),
        Scales(H=0.02325, L=1.068, u_mean=3.3e-3),
    )
    t_obs = np.geomspace(300.0, 3e4, 25)
    clean = model_series(truth, truth.model.D_r, t_obs, "z_i")
    noise = 2e-5  # m, 1.3 % of d_s
    start = replace(truth, model=replace(truth.model, D_r=truth.model.D_r * 2.5))
    estimates = []
    for seed in (7, 8, 9):
        observed = clean + np.random.default_rng(seed).normal(0, noise, t_obs.size)
        result = fit_diffusivity(start, t_obs, observed, quantity="z_i")
        assert result.D_r_stderr < 0.05 * result.D_r
        assert abs(result.D_r - truth.model.D_r) < 3 * result.D_r_stderr
        assert result.rms_residual == pytest.approx(noise, rel=0.5)
        estimates.append(result.ratio)
    assert np.mean(estimates) == pytest.approx(318, rel=0.03)


def test_a_series_written_by_analyze_armor_is_fitted_as_it_is(tmp_path):
    """t from 0 and NaN z_i before the armor forms, as `analyze armor` writes it: NaN rows are skipped."""
    truth = RunConfig(
        ModelParams(beta_hat=13.0, S_r=0.35, D_r=0.35 * 13 / 318, z_c_hat=0.58, phi0=1 / 3),
        SolverParams(t_end=1.0, n_cells=80),
        Scales(H=0.02325, L=1.068, u_mean=3.3e-3),
    )
    t_obs = np.concatenate([[0.0], np.geomspace(300.0, 3e4, 20)])
    observed = model_series(truth, truth.model.D_r, t_obs, "z_i")
    observed[:2] = np.nan  # no armor yet
    result = fit_diffusivity(
        replace(truth, model=replace(truth.model, D_r=truth.model.D_r * 2)), t_obs, observed
    )
    assert result.n_points == 19 and result.ratio == pytest.approx(318, rel=0.01)


def test_the_model_before_its_armor_forms_has_its_interface_at_the_surface():
    config = RunConfig(
        ModelParams(beta_hat=13.0, S_r=0.35, D_r=0.35 * 13 / 318, z_c_hat=0.58, phi0=1 / 3),
        SolverParams(t_end=1.0, n_cells=80),
        Scales(H=0.02325, L=1.068, u_mean=3.3e-3),
    )
    early = model_series(config, config.model.D_r, np.array([0.0, 1e-3]), "z_i")
    assert early == pytest.approx([0.02325, 0.02325])  # not 0 m


@pytest.mark.parametrize("scale, quantity", [(1e3, "z_i"), (1e3, "thickness"), (-1.0, "thickness")])
def test_a_series_outside_the_bed_is_one_sentence_before_any_solve(scale, quantity):
    """A series in mm against a config in m (or a negative thickness) lies outside the bed's depth."""
    config = RunConfig(
        ModelParams(beta_hat=13.0, S_r=0.35, D_r=0.35 * 13 / 318, z_c_hat=0.58, phi0=1 / 3),
        SolverParams(t_end=1.0, n_cells=80),
        Scales(H=0.02325, L=1.068, u_mean=3.3e-3),
    )
    t_obs = np.geomspace(300.0, 3e4, 10)
    observed = scale * np.linspace(0.002, 0.02, t_obs.size)
    with pytest.raises(InputError, match=r"outside the bed's depth 0-0\.02325 m"):
        fit_diffusivity(config, t_obs, observed, quantity=quantity)
