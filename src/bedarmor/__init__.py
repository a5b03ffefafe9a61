"""bedarmor: river-bed armoring as granular segregation — model, DEM, images, one measurement path.

The main verbs, loaded on first use (PEP 562), so ``import bedarmor`` stays light::

    import bedarmor as ba
    field = ba.run_model(ba.load_config("run.toml"))      # phi_l(t, z), an xarray Dataset
    metrics = ba.armor_metrics(field)                      # z_sa, z_i, thickness, J/A, ... (pandas)

Sources: `run_model`, `exact_profile`, `fit_diffusivity` (continuum); `run_dem`, `read_frames`,
`dem_config` (DEM on LAMMPS); `render`, `detect_record`, `track`, `velocity_profile` (images).
Measurements on any of them: `particle_table`, `concentration_field`, `armor_metrics`,
`analyze_kinematics`. End to end: `reproduce` (the paper), `run_experiment` with `ExperimentSettings`
(an experiment's frames to its calibrated model). The types they return or take: `RunConfig`,
`FitResult`, `DemConfig`, `StudySpec`, `Look`, `KinematicsResult`, `VelocityFit`, `StageResult`
(phi_l fields are xarray Datasets, tables pandas DataFrames).

Verbs take their data positionally and their options by keyword (``*`` in their signatures).
"""

from importlib import import_module

from bedarmor._version import __version__

_API = {
    # continuum model
    "load_config": ("bedarmor.continuum.settings", "load_config"),
    "config_from_dict": ("bedarmor.continuum.settings", "config_from_dict"),
    "run_model": ("bedarmor.continuum.model", "run"),
    "exact_profile": ("bedarmor.continuum.exact", "exact_profile"),
    "fit_diffusivity": ("bedarmor.continuum.fit", "fit_diffusivity"),
    "calibrate_model": ("bedarmor.continuum.calibrate", "calibrate"),
    "predict_model": ("bedarmor.continuum.predict", "predict_model"),
    "stage_test": ("bedarmor.measure.stages", "stage_test"),
    "score_prediction": ("bedarmor.measure.score", "score_prediction"),
    # DEM
    "dem_config": ("bedarmor.dem.settings", "dem_config"),
    "load_dem_config": ("bedarmor.dem.settings", "load_dem_config"),
    "run_dem": ("bedarmor.dem.run", "run_dem"),
    "read_frames": ("bedarmor.dem.run", "read_frames"),
    "write_deck": ("bedarmor.dem.deck", "write_deck"),
    "dem_study": ("bedarmor.report.study", "run_study"),
    "load_study": ("bedarmor.report.study", "load_study"),
    # images
    "Calibration": ("bedarmor.imaging.calibration", "Calibration"),
    "render": ("bedarmor.imaging.render", "render"),
    "detect_record": ("bedarmor.imaging.pipeline", "detect_record"),
    "track": ("bedarmor.imaging.motion", "track_detections"),
    "velocity_profile": ("bedarmor.imaging.motion", "record_velocity_profile"),
    # measurements
    "particle_table": ("bedarmor.measure.particles", "particle_table"),
    "read_particles": ("bedarmor.measure.particles", "read_particles"),
    "concentration_field": ("bedarmor.measure.concentration", "concentration_field"),
    "read_field": ("bedarmor.measure.field", "read_field"),
    "armor_metrics": ("bedarmor.measure.armor", "armor_metrics"),
    "analyze_kinematics": ("bedarmor.measure.kinematics", "analyze"),
    # end to end
    "reproduce": ("bedarmor.report.reproduce", "reproduce"),
    "run_experiment": ("bedarmor.report.experiment", "run_experiment"),
    "ExperimentSettings": ("bedarmor.report.experiment", "ExperimentSettings"),
    # result and settings types (what the verbs return or take)
    "RunConfig": ("bedarmor.continuum.settings", "RunConfig"),
    "FitResult": ("bedarmor.continuum.fit", "FitResult"),
    "DemConfig": ("bedarmor.dem.settings", "DemConfig"),
    "StudySpec": ("bedarmor.report.study", "StudySpec"),
    "Look": ("bedarmor.imaging.render", "Look"),
    "KinematicsResult": ("bedarmor.measure.kinematics", "KinematicsResult"),
    "VelocityFit": ("bedarmor.measure.kinematics", "VelocityFit"),
    "StageResult": ("bedarmor.measure.stages", "StageResult"),
}

__all__ = ["__version__", *_API]


def __getattr__(name):
    if name in _API:
        module, attribute = _API[name]
        value = getattr(import_module(module), attribute)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'bedarmor' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
