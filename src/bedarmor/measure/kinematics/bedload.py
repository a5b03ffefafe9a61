"""The bed-load layer's u_z,l, D_z and Peclet number Pe = u_z d_l / D_z (SI 6)."""

from dataclasses import dataclass

import numpy as np

from bedarmor.measure.kinematics.msd import fit_msd, peclet
from bedarmor.measure.kinematics.profiles import velocity_profiles
from bedarmor.physics import D_LARGE


def bedload_ratio(pe, beta_hat, H, d=D_LARGE):
    """S_rn/D_rn = Pe (H/d) beta (the paper's particle-to-bulk link; beta_hat dimensionless, H [m])."""
    return pe * H / d * beta_hat


@dataclass
class BedloadKinematics:
    """The bed-load zone (z_c < z < z_s) as one population: mean large-grain rise u_z [m/s], D_z
    [m^2/s] of the pooled MSD of its depth bins, Pe = u_z d_l / D_z (negative if they sink) and S_rn/D_rn =
    Pe (H/d) beta_hat."""

    u_z: float
    D_z: float
    Pe: float
    ratio: float


def bedload_kinematics(tracks, msd, fit, z_s, lag_range=None, d_large=D_LARGE):
    """BedloadKinematics above the fitted creep-zone top fit.z_c [m] up to the surface z_s [m]; Pe with
    the large grains' diameter d_large [m]."""
    bedload = tracks[tracks["z"] > fit.z_c]
    mean_rise = velocity_profiles(bedload, z_s - fit.z_c, (fit.z_c, z_s))["u_z_l"].iloc[0]
    return bedload_of(float(mean_rise), bedload_diffusivity(msd, fit.z_c, z_s, lag_range), fit, z_s, d_large)


def bedload_diffusivity(msd, z_c, z_s, lag_range=None):
    """D_z [m^2/s] of the MSD averaged over the populated depth bins above z_c [m] (below z_s [m])."""
    in_bedload = msd["depth"].values < z_s - z_c
    pooled = msd["msd"].where(msd["n_tracks"] > 0).isel(depth=np.flatnonzero(in_bedload)).mean("depth")
    return fit_msd(msd["lag"].values, pooled.values, lag_range).D_z


def bedload_of(u_z, D_z, fit, z_s, d_large=D_LARGE):
    """BedloadKinematics from the zone's mean large-grain rise u_z [m/s] and D_z [m^2/s]."""
    pe = peclet(u_z, D_z, d_large)
    return BedloadKinematics(u_z, D_z, pe, bedload_ratio(pe, fit.beta_hat, z_s, d_large))
