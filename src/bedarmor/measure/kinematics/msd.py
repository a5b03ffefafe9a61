"""Vertical mean squared displacement of large grains by depth (FFT estimator, gaps allowed), its
local and long-lag exponents, and MSD = 2 D_z dt + u_z^2 dt^2 fits (Fig. 2B, SI 6)."""

from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr
from scipy import fft

from bedarmor.errors import InputError
from bedarmor.physics import D_LARGE


def peclet(u_z, D_z, d=D_LARGE):
    """Pe = u_z d / D_z (d defaults to the large-grain diameter, as in the paper)."""
    return u_z * d / D_z


def _track_rows(tracks, column):
    """Positions as (n_tracks, width) with NaN in gaps (column 0 = each track's first frame), and track
    ids."""
    row, ids = pd.factorize(tracks["particle"].to_numpy(), sort=True)
    frame = tracks["frame"].to_numpy()
    offset = frame - pd.Series(frame).groupby(row).transform("min").to_numpy()
    positions = np.full((ids.size, int(offset.max()) + 1), np.nan)
    positions[row, offset] = tracks[column].to_numpy(float)
    return positions, np.asarray(ids)


def squared_displacement_sums(positions, max_lag, chunk=2048):
    """Per track: sum over pairs of (z(i+m) - z(i))^2 and the pair count, m = 1..max_lag (NaN = gap).

    With w the presence mask and C(a, b)[m] = sum_i a_i b_(i+m), the sum is
    C(w, wz^2) + C(wz^2, w) - 2 C(wz, wz) and the count C(w, w), all from three forward and two
    inverse FFTs; positions are centred per track first to keep round-off small.
    """
    n_tracks, width = positions.shape
    max_lag = min(max_lag, width - 1)
    n_fft = 1 << int(np.ceil(np.log2(2 * width)))
    sums = np.empty((n_tracks, max_lag))
    counts = np.empty((n_tracks, max_lag))
    for start in range(0, n_tracks, chunk):
        block = positions[start : start + chunk]
        present = np.isfinite(block).astype(float)
        centred = np.where(present > 0, block - np.nanmean(block, axis=1, keepdims=True), 0.0)
        W, Q, Z = (fft.rfft(a, n_fft, axis=1, workers=-1) for a in (present, centred**2, centred))
        pairs = np.rint(fft.irfft(np.abs(W) ** 2, n_fft, axis=1, workers=-1)[:, 1 : max_lag + 1])
        cross = 2 * (np.conj(W) * Q).real - 2 * np.abs(Z) ** 2
        total = fft.irfft(cross, n_fft, axis=1, workers=-1)[:, 1 : max_lag + 1]
        sums[start : start + chunk] = np.where(pairs > 0, np.maximum(total, 0.0), 0.0)
        counts[start : start + chunk] = pairs
    return sums, counts


def frame_interval(tracks):
    """Time between successive frames [s] (the median over the record)."""
    per_frame = tracks.groupby("frame")["t"].first()
    steps = np.diff(per_frame.to_numpy()) / np.diff(per_frame.index.to_numpy())
    if steps.size == 0:
        raise InputError("an MSD needs tracks over at least two frames.")
    return float(np.median(steps))


def individual_msd(tracks, max_lag=100, column="z"):
    """MSD of each track [m^2] (NaN where no pair): DataFrame indexed by lag time [s], one column per
    particle.

    The same quantity as trackpy's imsd (vertical component with pos_columns=[column]).
    """
    positions, ids = _track_rows(tracks, column)
    sums, counts = squared_displacement_sums(positions, max_lag)
    with np.errstate(invalid="ignore", divide="ignore"):
        msd = np.where(counts > 0, sums / counts, np.nan)
    lags = np.arange(1, msd.shape[1] + 1) * frame_interval(tracks)
    return pd.DataFrame(msd.T, index=pd.Index(lags, name="lagt"), columns=ids)


def msd_by_depth(tracks, depth_edges, max_lag=100, species="large", z_s=None, column="z"):
    """Vertical MSD per depth bin, averaged over grains and reference times (pooled over all pairs).

    depth_edges [m]: bin edges of each track's mean depth z_s - <z> (or of <z> itself without z_s).
    Returns an xarray Dataset msd(depth, lag) [m^2], pairs(depth, lag), n_tracks(depth),
    local_exponent(depth, lag) = d log MSD / d log lag; lag in s.
    """
    if "particle" not in tracks:
        raise InputError("an MSD needs tracks: a 'particle' column.")
    chosen = tracks[tracks["species"] == species] if species else tracks
    if chosen.empty:
        raise InputError(f"there are no {species} grains in the tracks.")
    positions, ids = _track_rows(chosen, column)
    sums, counts = squared_displacement_sums(positions, max_lag)
    level = np.nanmean(positions, axis=1)
    depth = z_s - level if z_s is not None else level
    edges = np.asarray(depth_edges, dtype=float)
    which = np.searchsorted(edges, depth, side="right") - 1
    inside = (which >= 0) & (which < edges.size - 1)
    n_bins, n_lags = edges.size - 1, sums.shape[1]
    pooled = np.zeros((n_bins, n_lags))
    pairs = np.zeros((n_bins, n_lags))
    np.add.at(pooled, which[inside], sums[inside])
    np.add.at(pairs, which[inside], counts[inside])
    with np.errstate(invalid="ignore", divide="ignore"):
        msd = np.where(pairs > 0, pooled / pairs, np.nan)
    lags = np.arange(1, n_lags + 1) * frame_interval(chosen)
    result = xr.Dataset(
        {
            "msd": (("depth", "lag"), msd, {"units": "m2"}),
            "pairs": (("depth", "lag"), pairs),
            "n_tracks": ("depth", np.bincount(which[inside], minlength=n_bins)),
        },
        coords={
            "depth": (
                "depth",
                0.5 * (edges[1:] + edges[:-1]),
                {"units": "m", "reference": "z_s - z" if z_s is not None else "z"},
            ),
            "lag": ("lag", lags, {"units": "s"}),
        },
        attrs={"species": species or "all", "depth_edges": edges},
    )
    result["local_exponent"] = (("depth", "lag"), local_exponent(lags, msd))
    return result


def local_exponent(lag, msd):
    """d log MSD / d log lag along the last axis."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.gradient(np.log(msd), np.log(lag), axis=-1)


@dataclass
class MsdFit:
    """MSD = 2 D_z dt + u_z^2 dt^2 fitted over [lag_min, lag_max] s: D_z [m^2/s], u_z [m/s] (magnitude)."""

    D_z: float
    u_z: float
    lag_min: float
    lag_max: float


def fit_msd(lag, msd, lag_range=None):
    """D_z and |u_z| from an MSD curve over lag_range (default: the last decade of lags), least squares."""
    lag, msd = np.asarray(lag, float), np.asarray(msd, float)
    low, high = lag_range if lag_range is not None else (lag[-1] / 10, lag[-1])
    keep = (lag >= low) & (lag <= high) & np.isfinite(msd)
    if keep.sum() < 2:
        raise InputError(f"the MSD fit range [{low}, {high}] s holds {keep.sum()} lags; it needs at least 2.")
    basis = np.column_stack([2 * lag[keep], lag[keep] ** 2])
    weights = 1.0 / msd[keep]  # relative residuals: every lag counts alike
    (D, u_squared), *_ = np.linalg.lstsq(basis * weights[:, None], msd[keep] * weights, rcond=None)
    return MsdFit(float(D), float(np.sqrt(max(u_squared, 0.0))), float(low), float(high))


EXPONENT_KEYS = ("alpha_shallow_short", "alpha_deep_short", "alpha_deep_long", "depth_shallow", "depth_deep")


def long_lag_exponent(msd, k):
    """The MSD exponent of depth bin k at its long lags: the least-squares slope of log MSD against
    log lag over the last decade of its finite lags (round 4; the mean local exponent of the last
    three lags amplified their noise many times)."""
    if "msd" not in msd:  # a record of local exponents only: their mean over the last three lags
        return float(np.nanmean(msd["local_exponent"].values[k, -3:]))
    lag, value = msd["lag"].values, msd["msd"].values[k]
    keep = np.isfinite(value) & (value > 0)
    if keep.sum() < 3:
        return np.nan
    lag, value = lag[keep], value[keep]
    last = lag >= lag[-1] / 10
    return float(np.polyfit(np.log(lag[last]), np.log(value[last]), 1)[0]) if last.sum() >= 3 else np.nan


def msd_exponents(msd, min_tracks=5, max_depth=None, min_rms=None):
    """MSD exponents at the shortest lag (local) and the long lags (`long_lag_exponent`) in the
    shallowest and deepest depth bins holding at least min_tracks tracks, with those depths [m].

    max_depth [m] leaves out deeper bins (the layer lying on the floor: `report.dem` gives d_l above
    it); min_rms [m] leaves out bins whose grains move less than that by the longest lag (frozen:
    their exponents would be round-off)."""
    alpha = msd["local_exponent"].where(msd["n_tracks"] >= min_tracks)
    usable = np.isfinite(alpha.values[:, 0])
    if max_depth is not None:
        usable &= msd["depth"].values <= max_depth
    if min_rms is not None and "msd" in msd:
        longest = [v[np.isfinite(v)][-1] if np.isfinite(v).any() else np.nan for v in msd["msd"].values]
        usable &= np.sqrt(np.asarray(longest)) >= min_rms
    populated = np.flatnonzero(usable)
    if populated.size == 0:
        raise InputError(f"no MSD depth bin holds {min_tracks} or more tracks that move.")
    shallow, deep = alpha.isel(depth=populated[0]), alpha.isel(depth=populated[-1])
    return {
        "alpha_shallow_short": float(shallow[0]),
        "alpha_deep_short": float(deep[0]),
        "alpha_deep_long": long_lag_exponent(msd, populated[-1]),
        "depth_shallow": float(msd["depth"][populated[0]]),
        "depth_deep": float(msd["depth"][populated[-1]]),
    }


def msd_fits_by_depth(msd, profiles, z_s, lag_range=None, d_large=D_LARGE):
    """Per depth bin: D_z and |u_z| of the MSD fit, the mean u_z,l of the nearest profile bin, Pe (with
    the large grains' diameter d_large [m]), tracks.

    Bins with fewer than two lags in the fit range are left out.
    """
    rows = []
    for depth in msd["depth"].values:
        try:
            fit = fit_msd(msd["lag"].values, msd["msd"].sel(depth=depth).values, lag_range)
        except InputError:
            continue
        mean_uz = profiles["u_z_l"].iloc[np.argmin(np.abs(profiles.index.to_numpy() - (z_s - depth)))]
        rows.append(
            {
                "depth": depth,
                "D_z": fit.D_z,
                "u_z_fit": fit.u_z,
                "u_z_mean": mean_uz,
                "Pe": peclet(mean_uz, fit.D_z, d_large),
                "n_tracks": int(msd["n_tracks"].sel(depth=depth)),
                "lag_min": fit.lag_min,
                "lag_max": fit.lag_max,
            }
        )
    columns = ["depth", "D_z", "u_z_fit", "u_z_mean", "Pe", "n_tracks", "lag_min", "lag_max"]
    return pd.DataFrame(rows, columns=columns)
