"""The DEM of a sheared bidisperse bed on LAMMPS: settings, deck, in-process/MPI run, output."""

from bedarmor.dem.settings import DemConfig, dem_config, load_dem_config

__all__ = ["DemConfig", "dem_config", "load_dem_config"]
