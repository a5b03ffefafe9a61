"""Measurements shared by the model, DEM and images: they all work on a ConcentrationField.

The armor metrics are loaded on first use (PEP 562), so that importing a light submodule such as
`bedarmor.measure.particles` does not import xarray and scipy.optimize.
"""

__all__ = ["armor_interface", "armor_metrics", "armor_top"]


def __getattr__(name):
    if name in __all__:
        from bedarmor.measure import armor

        return getattr(armor, name)
    raise AttributeError(f"module 'bedarmor.measure' has no attribute {name!r}")
