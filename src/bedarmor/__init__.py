"""bedarmor: river-bed armoring as granular segregation — model, DEM, images, one measurement path."""

__version__ = "0.1.0"
