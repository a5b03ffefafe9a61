"""The DEM run's measurement recipe (issue 33 part 1): what `bedarmor dem measure`, the reproduction
and a study's legs measure on a run's frames, below one top (the driving layer's base).

phi_l from virtual laser sheets (`dem.sheets`), armor metrics smoothed over ARMOR_SMOOTH; kinematics
from the grains' own tracks in d_s/2 bins (`measure.kinematics.analyze`); the MSD-window policy
(MSD_SPAN: every run reads its MSD and bed-load kinematics over its first 12 s, whole or in legs);
claim 5's MSD exponents (frozen and floor bins left out); the armor series' numbers (end
thicknesses, depletion, the two-stage fit and round 4's stage test).
"""

import numpy as np

from bedarmor.dem.sheets import sheet_field
from bedarmor.errors import InputError
from bedarmor.measure import kinematics as kin
from bedarmor.measure.armor import armor_metrics, depletion_below, stage_bic

# s, running mean of z_sa and z_i (the paper: 8.33 s for 24-Hz video; the DEM runs are seconds long)
ARMOR_SMOOTH = 0.5


def bedload_depth(kinematics):
    """Depth of the bed-load/creep boundary below the top [m] (None without an accepted fit)."""
    fit = kinematics.accepted_fit
    return kinematics.z_s - fit.z_c if fit else None


STAGE_KEYS = (
    "t_break",
    "rapid_rate",
    "rapid_se",
    "slow_rate",
    "slow_se",
    "stage_ratio",
    "stage_ratio_se",
    "bic_margin",
)


def two_stage_numbers(metrics, column="thickness", prefix=""):
    """The two-stage fit of an armor thickness series [m, m/s] against the one-stage forms
    (`armor.stage_bic`), as flat numbers (NaN without enough samples); bic_margin = the least
    one-stage BIC minus the two lines'."""
    try:
        fit, bic = stage_bic(metrics.index.to_numpy(), metrics[column].to_numpy())
    except InputError:
        return {prefix + k: np.nan for k in STAGE_KEYS}
    margin = min(v for k, v in bic.items() if k != "two stages") - bic["two stages"]
    values = (fit.t_break, fit.rapid, fit.rapid_se, fit.slow, fit.slow_se, fit.ratio, fit.ratio_se, margin)
    return {prefix + k: float(v) for k, v in zip(STAGE_KEYS, values)}


def end_mean(series, share=0.05):
    """Mean of a time-indexed series over the last `share` of its span (at least its last sample)."""
    t = series.index.to_numpy(float)
    late = t >= t[-1] - share * (t[-1] - t[0])
    return float(series.to_numpy(float)[late].mean())


def stage_numbers(series, d_small, prefix="stage_"):
    """Round 4's stage test (`measure.stages.stage_test`, without the seeds-to-decide search) of a
    thickness series [m] as flat numbers: verdict, why, p, power, onset [s], rapid/slow."""
    from bedarmor.measure.stages import stage_test

    try:
        result = stage_test(series.index.to_numpy(float), series.to_numpy(float) / d_small, decide=False)
    except InputError as err:
        return {f"{prefix}verdict": "not judged", f"{prefix}why": str(err)}
    return {
        f"{prefix}verdict": result.verdict,
        f"{prefix}why": result.why,
        f"{prefix}p": result.p_value,
        f"{prefix}power": result.power,
        f"{prefix}onset": result.onset,
        f"{prefix}rapid_slow": result.ratio,
    }


def armor_numbers(field, metrics, config):
    """The armor numbers of one source: end thicknesses (phi_l and solid-equivalent, mean of the last
    5 % of the span), the depletion below the armor, the two-stage fit of the phi_l thickness (round
    3's numbers) and round 4's stage test of it."""
    return {
        "thickness_end": end_mean(metrics["thickness"]),
        "thickness_solid_end": end_mean(metrics["thickness_solid"]),
        **depletion_below(field, metrics, 2 * config.d_small),
        **two_stage_numbers(metrics),
        **stage_numbers(metrics["thickness"], config.d_small),
    }


def dem_armor(frames, config):
    """(phi_l field of the virtual laser sheets, its armor metrics) of a run's frames, below the bed's
    top (the driving layer's base); z_sa and z_i smoothed over ARMOR_SMOOTH [s]."""
    field = sheet_field(frames, config)
    return field, armor_metrics(field, z_s=field.attrs["z_s"], smooth=ARMOR_SMOOTH)


def dense_msd(dense, z_s, config, max_lag=100):
    """MSD by depth (d_s bins below z_s [m]) of the bed grains of a dense record (a ParticleTable of
    particles_dense/), up to max_lag of its frames."""
    bed = dense[~dense["driven"]]
    edges = np.arange(0.0, z_s + config.d_small, config.d_small)
    return kin.msd_by_depth(bed, edges, max_lag=min(max_lag, bed["frame"].nunique() - 1), z_s=z_s)


MOVING = 0.01  # d_s: a depth bin whose grains move less than this by the longest lag is frozen


def msd_record_numbers(msd, dense, config, top=None):
    """The MSD exponents claim 5 is judged on: the short lags from the densest record (the dense one
    where the run has one; else the frames), the long lags from the frames, read at the short
    record's deepest populated bin (`long_exponent_at`). Round 4: with the top [m], bins whose centre
    lies within d_l of the floor (the layer lying on it) are left out, and so are bins whose grains
    move less than MOVING d_s by the longest lag. With the rate [Hz] and depths [m] of each, and the
    frames' own shortest-lag exponents beside (frames_alpha_shallow_short and _deep_short)."""
    limits = {"max_depth": None if top is None else top - config.d_large, "min_rms": MOVING * config.d_small}
    frames = msd_exponents_or_nan(msd, **limits)
    short = frames if dense is None else msd_exponents_or_nan(dense, **limits)
    return {
        **short,
        "alpha_deep_long": long_exponent_at(msd, short["depth_deep"]),
        "depth_deep_long": short["depth_deep"],
        "frames_alpha_shallow_short": frames["alpha_shallow_short"],
        "frames_alpha_deep_short": frames["alpha_deep_short"],
        "msd_hz": 1 / (config.output_interval if dense is None else config.dense_interval),
    }


def long_exponent_at(msd, depth, min_tracks=5):
    """The long-lag exponent (`kinematics.long_lag_exponent`) of the depth bin nearest `depth` [m]
    (NaN where that bin holds fewer than min_tracks tracks, or depth is NaN)."""
    if not np.isfinite(depth):
        return np.nan
    k = int(np.argmin(np.abs(msd["depth"].values - depth)))
    if msd["n_tracks"].values[k] < min_tracks:
        return np.nan
    return kin.long_lag_exponent(msd, k)


def msd_exponents_or_nan(msd, **limits):
    """`kinematics.msd_exponents`, NaN where no depth bin holds enough tracks (claim 5: not judged)."""
    try:
        return kin.msd_exponents(msd, **limits)
    except InputError:
        return dict.fromkeys(kin.EXPONENT_KEYS, np.nan)


MSD_SPAN = 12.0  # s of shear: a DEM run's MSD and bed-load kinematics window, its first 12 s


def msd_window_of(bed):
    """(t0, t0 + MSD_SPAN) of a DEM record longer than MSD_SPAN [s], else None (all of it): every run,
    measured whole or in legs (whose first leg ends at MSD_SPAN), reads its MSD over the same span."""
    t0, t1 = float(bed["t"].min()), float(bed["t"].max())
    return (t0, t0 + MSD_SPAN) if t1 - t0 > MSD_SPAN else None


def dem_kinematics(bed, z_s, config, profile_start=None, q_window=None, msd_window=None):
    """`kinematics.analyze` of DEM bed grains: profiles in d_s/2 bins from the floor, MSD in d_s depth
    bins up to a third of the MSD window's frames, the profile from profile_start [s] on, Pe with the
    run's d_l."""
    early = bed if msd_window is None else bed[bed["t"].between(*msd_window)]
    return kin.analyze(
        bed,
        z_s,
        dz=config.d_small / 2,
        depth_step=config.d_small,
        max_lag=max(early["frame"].nunique() // 3, 2),
        z_bottom=0.0,
        profile_start=profile_start,
        q_window=q_window,
        d_large=config.d_large,
        msd_window=msd_window,
    )
