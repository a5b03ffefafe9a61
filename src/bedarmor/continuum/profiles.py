"""Depth profiles of the dimensionless segregation velocity S_rn and diffusivity D_rn (paper Eqs. 2–4).

All functions take the dimensionless elevation z_hat = z / H in [0, 1] (0 = channel bottom,
1 = bed surface) and return dimensionless values.
"""

import numpy as np

from bedarmor.errors import InputError

BETA_MIN = (
    1e-6  # below this (but above 0) D_rn = D_r exp(beta_hat z)/(exp(beta_hat) - 1) is numerically meaningless
)


def check_beta(beta_hat, name="beta_hat"):
    """beta_hat must be 0 (uniform coefficients) or at least BETA_MIN."""
    if beta_hat < 0 or 0 < beta_hat < BETA_MIN:
        raise InputError(f"{name} = {beta_hat!r} must be 0 (uniform coefficients) or at least {BETA_MIN:g}.")


def normalized_velocity(z_hat, beta_hat):
    """u_x(z_hat) / <u_x> = beta_hat exp(beta_hat z_hat) / (exp(beta_hat) - 1) (Eq. 4); 1 when beta_hat = 0.

    Written as beta_hat exp(beta_hat (z_hat - 1)) / (1 - exp(-beta_hat)) so that large beta_hat does not
    overflow.
    """
    z_hat = np.asarray(z_hat, dtype=float)
    check_beta(beta_hat)
    if beta_hat == 0:
        return np.ones_like(z_hat)
    return beta_hat * np.exp(beta_hat * (z_hat - 1.0)) / -np.expm1(-beta_hat)


def bedload_shape(z_hat, beta_hat):
    """exp(beta_hat z_hat) / (exp(beta_hat) - 1), the factor that Eq. 3 puts on D_r (no factor beta_hat)."""
    return normalized_velocity(z_hat, beta_hat) / beta_hat


def segregation_profile(z_hat, beta_hat, S_r, z_c_hat):
    """S_rn(z_hat) (Eq. 2): S_r times the normalized velocity above z_c_hat, zero in the creep zone."""
    z_hat = np.asarray(z_hat, dtype=float)
    return np.where(z_hat >= z_c_hat, S_r * normalized_velocity(z_hat, beta_hat), 0.0)


def creep_diffusivity(beta_hat, D_r, z_c_hat):
    """The creep-zone diffusivity that makes D_rn continuous at z_c_hat (the default of Eq. 3)."""
    if beta_hat == 0:
        return float(D_r)
    return float(D_r * bedload_shape(z_c_hat, beta_hat))


def diffusivity_profile(z_hat, beta_hat, D_r, z_c_hat, D_creep=None):
    """D_rn(z_hat) (Eq. 3): D_r exp(beta_hat z_hat)/(exp(beta_hat) - 1) above z_c_hat, a constant below.

    beta_hat = 0 means a uniform D_r (Eq. 3 has no finite beta_hat -> 0 limit). D_creep, the constant
    below z_c_hat, defaults to the value that makes D_rn continuous at z_c_hat.
    """
    z_hat = np.asarray(z_hat, dtype=float)
    if D_creep is None:
        D_creep = creep_diffusivity(beta_hat, D_r, z_c_hat)
    bedload = D_r * np.ones_like(z_hat) if beta_hat == 0 else D_r * bedload_shape(z_hat, beta_hat)
    return np.where(z_hat >= z_c_hat, bedload, D_creep)


def _bedload_numerator(S_r, beta_hat):
    """S_r beta_hat (S_r when beta_hat = 0): S_rn / D_rn times D_r in the bed-load zone."""
    return S_r * (beta_hat if beta_hat > 0 else 1.0)


def bedload_ratio(S_r, beta_hat, D_r):
    """S_rn / D_rn in the bed-load zone = S_r beta_hat / D_r (S_r / D_r when beta_hat = 0): the paper's
    318."""
    return _bedload_numerator(S_r, beta_hat) / D_r


def diffusivity_from_ratio(S_r, beta_hat, ratio):
    """D_r that gives the bed-load ratio S_rn/D_rn = ratio (the inverse of bedload_ratio)."""
    return _bedload_numerator(S_r, beta_hat) / ratio
