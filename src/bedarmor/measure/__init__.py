"""Measurements shared by the model, DEM and images: they all work on a ConcentrationField."""

from bedarmor.measure.armor import armor_interface, armor_metrics, armor_top

__all__ = ["armor_interface", "armor_metrics", "armor_top"]
