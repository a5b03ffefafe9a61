"""model fit: recover a known D_r from a noisy model run."""

from dataclasses import replace

import numpy as np
import pytest

from bedarmor.continuum.fit import fit_diffusivity, model_series
from bedarmor.continuum.settings import ModelParams, RunConfig, Scales, SolverParams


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
        result = fit_diffusivity(start, t_obs, observed, "z_i")
        assert result.D_r_stderr < 0.05 * result.D_r
        assert abs(result.D_r - truth.model.D_r) < 3 * result.D_r_stderr
        assert result.rms_residual == pytest.approx(noise, rel=0.5)
        estimates.append(result.ratio)
    assert np.mean(estimates) == pytest.approx(318, rel=0.03)
