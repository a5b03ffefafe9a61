"""Continuum model: the modified Gray–Thornton advection–diffusion equation (paper Eqs. 1–4)."""

from bedarmor.continuum.exact import exact_cell_averages, exact_profile
from bedarmor.continuum.profiles import diffusivity_profile, normalized_velocity, segregation_profile
from bedarmor.continuum.solver import solve

__all__ = [
    "diffusivity_profile",
    "normalized_velocity",
    "segregation_profile",
    "solve",
    "exact_cell_averages",
    "exact_profile",
]
