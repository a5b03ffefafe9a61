"""Kinematics from particles and tracks (paper Fig. 2A-B, SI section 6, Fig. S3).

- Z_CM,l - Z_CM,s relative to t = 0, and its initial rate q.
- Depth-binned u_x(z) (all grains), u_z,l(z), u_z,s(z) from tracks, with standard errors that treat
  each track as one independent cluster (samples along one track are correlated).
- Vertical MSD(dt) of large grains per depth bin (FFT estimator, gaps allowed), its local exponent,
  D_z and u_z from MSD = 2 D_z dt + u_z^2 dt^2, and Pe = u_z d_l / D_z.
- The two-exponential velocity-profile fit: bed load (decay beta) above z_c, creep below.

One module a job: `rates` (Z_CM and q), `profiles` (velocity profiles), `msd` (MSD by depth and its
exponents), `velocity_fit` (the two-zone fit), `bedload` (the bed-load layer's u_z, D_z, Pe) and
`result` (KinematicsResult and `analyze`), `files` (its files on disk); every public name is
importable from here.
"""

from bedarmor.measure.kinematics.bedload import (
    BedloadKinematics,
    bedload_diffusivity,
    bedload_kinematics,
    bedload_of,
    bedload_ratio,
)
from bedarmor.measure.kinematics.files import read_kinematics, write_kinematics_files
from bedarmor.measure.kinematics.msd import (
    EXPONENT_KEYS,
    MsdFit,
    fit_msd,
    frame_interval,
    individual_msd,
    local_exponent,
    long_lag_exponent,
    msd_by_depth,
    msd_exponents,
    msd_fits_by_depth,
    peclet,
    squared_displacement_sums,
)
from bedarmor.measure.kinematics.profiles import (
    TIME_BLOCKS,
    clustered_mean,
    creep_velocity,
    time_blocks,
    track_velocities,
    velocity_profiles,
    z_bins,
)
from bedarmor.measure.kinematics.rates import (
    Rate,
    center_of_mass,
    drift_rate,
    long_run_sum_variance,
    newey_west_lags,
    segregation_velocity,
)
from bedarmor.measure.kinematics.result import (
    FIT_KEYS,
    KinematicsResult,
    analyze,
    span,
)
from bedarmor.measure.kinematics.velocity_fit import (
    FORM_PARAMETERS,
    FORMS,
    MIN_BEDLOAD_BINS,
    UNRESOLVED,
    VelocityFit,
    bedload_bins,
    bic,
    fit_velocity_profile,
    log_profile,
    lowest_moving_bin,
    zones_found,
)

__all__ = [
    "BedloadKinematics",
    "EXPONENT_KEYS",
    "FIT_KEYS",
    "FORMS",
    "FORM_PARAMETERS",
    "KinematicsResult",
    "MIN_BEDLOAD_BINS",
    "MsdFit",
    "Rate",
    "TIME_BLOCKS",
    "UNRESOLVED",
    "VelocityFit",
    "analyze",
    "bedload_bins",
    "bedload_diffusivity",
    "bedload_kinematics",
    "bedload_of",
    "bedload_ratio",
    "bic",
    "center_of_mass",
    "clustered_mean",
    "creep_velocity",
    "drift_rate",
    "fit_msd",
    "fit_velocity_profile",
    "frame_interval",
    "individual_msd",
    "local_exponent",
    "log_profile",
    "long_lag_exponent",
    "long_run_sum_variance",
    "lowest_moving_bin",
    "msd_by_depth",
    "msd_exponents",
    "msd_fits_by_depth",
    "newey_west_lags",
    "peclet",
    "read_kinematics",
    "segregation_velocity",
    "span",
    "squared_displacement_sums",
    "time_blocks",
    "track_velocities",
    "velocity_profiles",
    "write_kinematics_files",
    "z_bins",
    "zones_found",
]
