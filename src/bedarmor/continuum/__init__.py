"""Continuum model: the modified Gray–Thornton advection–diffusion equation (paper Eqs. 1–4).

Its names load on first use (PEP 562), so that importing a light submodule (`continuum.keys`) does
not load the solver.
"""

from importlib import import_module

_NAMES = {
    "diffusivity_profile": "bedarmor.continuum.profiles",
    "normalized_velocity": "bedarmor.continuum.profiles",
    "segregation_profile": "bedarmor.continuum.profiles",
    "solve": "bedarmor.continuum.solver",
    "exact_cell_averages": "bedarmor.continuum.exact",
    "exact_profile": "bedarmor.continuum.exact",
}

__all__ = list(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        return getattr(import_module(_NAMES[name]), name)
    raise AttributeError(f"module 'bedarmor.continuum' has no attribute {name!r}")
