"""KinematicsResult and `analyze`: every kinematic measurement of a ParticleTable."""

from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd
import xarray as xr

from bedarmor.errors import InputError
from bedarmor.measure.kinematics.bedload import BedloadKinematics, bedload_kinematics
from bedarmor.measure.kinematics.msd import EXPONENT_KEYS, msd_by_depth, msd_exponents, msd_fits_by_depth
from bedarmor.measure.kinematics.profiles import creep_velocity, velocity_profiles
from bedarmor.measure.kinematics.rates import Rate, center_of_mass, segregation_velocity
from bedarmor.measure.kinematics.velocity_fit import VelocityFit, fit_velocity_profile
from bedarmor.measure.top import bed_grains, bed_top
from bedarmor.physics import D_LARGE, D_SMALL


@dataclass
class KinematicsResult:
    """Everything `analyze` measures on a set of tracks (SI units).

    z_s: the bed's top [m] (`measure.top`); profiles: `velocity_profiles`; com: `center_of_mass`;
    q: its initial rate; fit: the velocity fit (None when u_x has too few positive samples; not
    accepted when it did not find the two zones); msd: `msd_by_depth`; msd_fits:
    `msd_fits_by_depth`; exponents: `msd_exponents` (None without a populated bin); bedload:
    `bedload_kinematics` (None without an accepted fit); windows: the time span [s] each part was
    measured over ({"q": (t0, t1), "profile": ..., "msd": ...}); top_method: how z_s was found.
    """

    z_s: float
    profiles: pd.DataFrame
    com: pd.DataFrame
    q: Rate
    fit: VelocityFit | None
    msd: xr.Dataset
    msd_fits: pd.DataFrame
    exponents: dict | None
    bedload: BedloadKinematics | None
    windows: dict = field(default_factory=dict)
    top_method: str = ""

    @property
    def accepted_fit(self):
        """The velocity fit where it found the two zones, else None."""
        return self.fit if self.fit is not None and self.fit.accepted else None

    def summary(self):
        """The scalar results as one flat dict (NaN where not measured)."""
        out = {
            "z_s": self.z_s,
            "top_method": self.top_method,
            "q": self.q.value,
            "q_stderr": self.q.stderr,
            "separation_end": float(self.com["separation"].iloc[-1]),
            "n_depths": len(self.msd_fits),
        }
        names = FIT_KEYS
        fit = self.fit.as_dict() if self.fit else dict.fromkeys(names, np.nan)
        out.update({k: fit[k] for k in names})
        out["fit_accepted"] = bool(self.fit.accepted) if self.fit else False
        out["fit_why"] = self.fit.why if self.fit else "too few moving samples for a velocity fit"
        accepted = self.accepted_fit
        out["u_creep"], out["u_creep_se"] = (
            creep_velocity(self.profiles, accepted.z_c) if accepted else (np.nan, np.nan)
        )
        bedload = (
            asdict(self.bedload) if self.bedload else dict.fromkeys(("u_z", "D_z", "Pe", "ratio"), np.nan)
        )
        out.update(
            u_z_bedload=bedload["u_z"], D_z_bedload=bedload["D_z"], Pe=bedload["Pe"], ratio=bedload["ratio"]
        )
        out.update(self.exponents or dict.fromkeys(EXPONENT_KEYS, np.nan))
        for part, (t0, t1) in self.windows.items():
            out[f"{part}_t0"], out[f"{part}_t1"] = float(t0), float(t1)
        return {k: float(v) if isinstance(v, (float, np.floating)) else v for k, v in out.items()}


FIT_KEYS = (
    "beta",
    "beta_stderr",
    "beta_hat",
    "gamma",
    "z_c",
    "z_c_stderr",
    "form",
    "z_bedload_top",
    "rms_log_residual",
)


def span(table):
    """(first, last) time [s] of a table."""
    return float(table["t"].min()), float(table["t"].max())


def analyze(
    tracks: pd.DataFrame,
    z_s: float | None = None,
    *,
    dz: float = D_SMALL / 2,
    depth_step: float = D_SMALL,
    max_lag: int = 100,
    q_window: tuple[float, float] | None = None,
    lag_range: tuple[float, float] | None = None,
    z_bottom: float | None = None,
    profile_start: float | None = None,
    d_large: float = D_LARGE,
    msd_window: tuple[float, float] | None = None,
) -> KinematicsResult:
    """All kinematics of a set of tracks (paper Fig. 2A-B, SI 6, Fig. S3), below the bed's top.

    Parameters
    ----------
    tracks : DataFrame
        A ParticleTable with `particle` track ids (or with vx and vz). Rows of a driving layer
        (`driven`) are not bed and are left out.
    z_s : float, optional
        The bed's top [m] (default `measure.top.bed_top`: a driving layer's base, else the
        half-saturated packing surface).
    dz : float
        Profile bin height [m] (default d_s / 2).
    depth_step : float
        MSD depth-bin height [m] (default d_s).
    max_lag : int
        Largest MSD lag [frames].
    q_window : (t0, t1), optional
        Time window of the q fit [s] (default: the first quarter of the record).
    lag_range : (low, high), optional
        Lags of the MSD fits [s] (default: the last decade).
    z_bottom : float, optional
        Lowest profile elevation [m] (default: the lowest grain).
    profile_start : float, optional
        Profiles from this time on [s] (default: all times).
    d_large : float
        The large grains' true diameter [m] of Pe = u_z d_l / D_z (default the paper's 3 mm).
    msd_window : (t0, t1), optional
        Time window [s] of the MSD by depth and the bed-load kinematics (default: all times).

    Returns
    -------
    KinematicsResult
        Profiles, centre-of-mass separation and q, the velocity fit (beta, z_c), MSD by depth with
        its fits, exponents, the bed-load Pe and S_rn/D_rn, and the time window of each.
    """
    if not max_lag >= 1:
        raise InputError(f"the largest MSD lag must be at least 1 frame (got {max_lag}).")
    top_method = "given"
    if z_s is None:
        z_s, top_method = bed_top(tracks, dz)
    tracks = bed_grains(tracks)
    if msd_window is not None and not msd_window[0] < msd_window[1]:
        raise InputError(f"the MSD window {tuple(msd_window)} s must run from an earlier to a later time.")
    early = tracks if msd_window is None else tracks[tracks["t"].between(*msd_window)]
    if early.empty:
        raise InputError(f"no track sample lies in the MSD window {tuple(msd_window)} s.")
    z_bottom = float(tracks["z"].min()) if z_bottom is None else z_bottom
    later = tracks if profile_start is None else tracks[tracks["t"] >= profile_start]
    if later.empty:
        raise InputError(f"no track sample lies at or after the profile start {profile_start} s.")
    profiles = velocity_profiles(later, dz, (z_bottom, z_s))
    com = center_of_mass(tracks)
    q = segregation_velocity(com, q_window)
    try:
        fit = fit_velocity_profile(
            profiles.index.to_numpy(), profiles["u_x"].to_numpy(), z_s, profiles["u_x_se"].to_numpy()
        )
    except InputError:
        fit = None
    edges = np.arange(0.0, z_s - z_bottom + depth_step, depth_step)
    msd = msd_by_depth(early, edges, max_lag=max_lag, z_s=z_s)
    msd.attrs["depth_edges"] = list(edges)
    msd_fits = msd_fits_by_depth(msd, profiles, z_s, lag_range, d_large)
    try:
        exponents = msd_exponents(msd)
    except InputError:
        exponents = None
    accepted = fit if fit is not None and fit.accepted else None
    try:
        bedload = bedload_kinematics(early, msd, accepted, z_s, lag_range, d_large) if accepted else None
    except InputError:  # no populated MSD bin in the bed-load zone: not measured
        bedload = None
    windows = {"q": (q.t_start, q.t_end), "profile": span(later), "msd": span(early)}
    return KinematicsResult(
        z_s, profiles, com, q, fit, msd, msd_fits, exponents, bedload, windows, top_method
    )
