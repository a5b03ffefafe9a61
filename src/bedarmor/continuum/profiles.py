"""Depth profiles of the dimensionless segregation velocity S_rn and diffusivity D_rn (paper Eqs. 2–4).

All functions take the dimensionless elevation z_hat = z / H in [0, 1] (0 = channel bottom,
1 = bed surface) and return dimensionless values.
"""

import numpy as np

from bedarmor.errors import InputError

BETA_MIN = 1e-6  # below this (but above 0) D_rn = D_r exp(beta z)/(exp(beta) - 1) is numerically meaningless


def check_beta(beta):
    """beta must be 0 (uniform coefficients) or at least BETA_MIN."""
    if beta < 0 or 0 < beta < BETA_MIN:
        raise InputError(f"beta = {beta!r} must be 0 (uniform coefficients) or at least {BETA_MIN:g}.")


def normalized_velocity(z_hat, beta):
    """u_x(z_hat) / <u_x> = beta exp(beta z_hat) / (exp(beta) - 1) (Eq. 4); 1 when beta = 0.

    Written as beta exp(beta (z_hat - 1)) / (1 - exp(-beta)) so that large beta does not overflow.
    """
    z_hat = np.asarray(z_hat, dtype=float)
    check_beta(beta)
    if beta == 0:
        return np.ones_like(z_hat)
    return beta * np.exp(beta * (z_hat - 1.0)) / -np.expm1(-beta)


def bedload_shape(z_hat, beta):
    """exp(beta z_hat) / (exp(beta) - 1), the factor that Eq. 3 puts on D_r (no factor beta)."""
    return normalized_velocity(z_hat, beta) / beta


def segregation_velocity(z_hat, beta, S_r, z_c):
    """S_rn(z_hat) (Eq. 2): S_r times the normalized velocity above z_c, zero in the creep zone."""
    z_hat = np.asarray(z_hat, dtype=float)
    return np.where(z_hat >= z_c, S_r * normalized_velocity(z_hat, beta), 0.0)


def creep_diffusivity(beta, D_r, z_c):
    """The creep-zone diffusivity that makes D_rn continuous at z_c (the default of Eq. 3)."""
    if beta == 0:
        return float(D_r)
    return float(D_r * bedload_shape(z_c, beta))


def diffusivity(z_hat, beta, D_r, z_c, D_creep=None):
    """D_rn(z_hat) (Eq. 3): D_r exp(beta z_hat)/(exp(beta) - 1) above z_c, a constant below.

    beta = 0 means a uniform D_r (Eq. 3 has no finite beta -> 0 limit). D_creep, the constant
    below z_c, defaults to the value that makes D_rn continuous at z_c.
    """
    z_hat = np.asarray(z_hat, dtype=float)
    if D_creep is None:
        D_creep = creep_diffusivity(beta, D_r, z_c)
    bedload = D_r * np.ones_like(z_hat) if beta == 0 else D_r * bedload_shape(z_hat, beta)
    return np.where(z_hat >= z_c, bedload, D_creep)


def bedload_scale(S_r, beta):
    """S_r beta (S_r when beta = 0): the numerator of the bed-load ratio S_rn/D_rn = S_r beta / D_r."""
    return S_r * (beta if beta > 0 else 1.0)


def diffusivity_from_ratio(S_r, beta, ratio):
    """D_r from the bed-load ratio S_rn/D_rn = S_r beta / D_r (S_r / D_r when beta = 0)."""
    return bedload_scale(S_r, beta) / ratio
