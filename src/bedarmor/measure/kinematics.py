"""Kinematics from particles and tracks (paper Fig. 2A-B, SI section 6, Fig. S3).

- Z_CM,l - Z_CM,s relative to t = 0, and its initial rate q.
- Depth-binned u_x(z) (all grains), u_z,l(z), u_z,s(z) from tracks, with standard errors that treat
  each track as one independent cluster (samples along one track are correlated).
- Vertical MSD(dt) of large grains per depth bin (FFT estimator, gaps allowed), its local exponent,
  D_z and u_z from MSD = 2 D_z dt + u_z^2 dt^2, and Pe = u_z d_l / D_z.
- The two-exponential velocity-profile fit: bed load (decay beta) above z_c, creep below.
"""

from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd
import xarray as xr
from scipy import fft, optimize, stats

from bedarmor.errors import InputError
from bedarmor.measure.top import bed_grains, bed_top
from bedarmor.physics import D_LARGE, D_SMALL


def center_of_mass(table):
    """Z_CM of each species per time, and separation = (Z_CM,l - Z_CM,s)(t) - (Z_CM,l - Z_CM,s)(t0) [m].

    Grains of one species have one mass, so Z_CM is the mean z of that species' grains.
    """
    means = table.groupby(["t", "species"], observed=False)["z"].mean().unstack("species")
    if means[["large", "small"]].isna().all().any():
        raise InputError("the centre-of-mass separation needs both small and large grains.")
    com = pd.DataFrame({"z_cm_large": means["large"], "z_cm_small": means["small"]})
    gap = com["z_cm_large"] - com["z_cm_small"]
    com["separation"] = gap - gap.iloc[0]
    return com


@dataclass
class Rate:
    """A rate [m/s] over the window [t_start, t_end] s with its autocorrelation-robust standard
    error, and the plain OLS slope error of the same data (too small for a correlated series; kept
    for comparison)."""

    value: float
    stderr: float
    t_start: float
    t_end: float
    ols_stderr: float = float("nan")


def newey_west_lags(u):
    """Bartlett-kernel truncation lag for the series u: Andrews' (1991) AR(1) plug-in,
    1.1447 (alpha n)^(1/3) with alpha = 4 rho^2 / ((1 - rho)^2 (1 + rho)^2), rho the lag-1
    autocorrelation of u (clipped to +-0.97); at most n - 1."""
    n = u.size
    rho = float(np.clip((u[1:] @ u[:-1]) / max(u[:-1] @ u[:-1], 1e-300), -0.97, 0.97))
    alpha = 4 * rho**2 / ((1 - rho) ** 2 * (1 + rho) ** 2)
    return int(min(np.ceil(1.1447 * (alpha * n) ** (1 / 3)), n - 1))


def long_run_sum_variance(u, lags=None):
    """Newey-West (Bartlett) estimate of Var(sum u) for a stationary, autocorrelated series u."""
    lags = newey_west_lags(u) if lags is None else lags
    total = u @ u + 2 * sum(
        (1 - k / (lags + 1)) * (u[k:] @ u[:-k]) for k in range(1, min(lags, u.size - 1) + 1)
    )
    return max(float(total), 0.0)


def drift_rate(t, y, lags=None):
    """(rate, standard error, OLS slope error) of a series that accumulates, like Z_CM(t).

    A centre-of-mass separation is a random walk with drift (the sum of many grains' steps), so its
    residuals about a line are not stationary and no error of the least-squares slope is right.
    Its increments are: the rate is sum(dy) / sum(dt) over the window, and its error is the
    Newey-West error of that sum of increments (Newey & West 1987; Andrews' bandwidth). For a line
    plus stationary noise the same error is conservative (too large, never too small).
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    dt, dy = np.diff(t), np.diff(y)
    rate = dy.sum() / dt.sum()
    u = dy - rate * dt
    se = np.sqrt(long_run_sum_variance(u, lags)) / dt.sum()
    return float(rate), float(se), float(stats.linregress(t, y).stderr)


def segregation_velocity(com, window=None):
    """q [m/s]: the rate of the Z_CM separation over `window` (t0, t1) s (default: the first quarter
    of the record, and at least its first three times), with its Newey-West standard error
    (`drift_rate`)."""
    t = com.index.to_numpy(float)
    if window is None:  # the first quarter, and at least the first three times
        window = (t[0], max(t[0] + 0.25 * (t[-1] - t[0]), t[min(2, t.size - 1)]))
    t0, t1 = window
    inside = (t >= t0) & (t <= t1)
    if inside.sum() < 3:
        raise InputError(f"the q window [{t0}, {t1}] s holds {inside.sum()} times; it needs at least 3.")
    rate, se, ols = drift_rate(t[inside], com["separation"].to_numpy(float)[inside])
    return Rate(rate, se, float(t0), float(t1), ols)


def track_velocities(tracks):
    """Velocity samples from tracks: the table's vx, vz where given, else finite differences.

    Finite differences between successive detections of one `particle` are placed at the midpoint.
    Returns a DataFrame with particle, species, t, z, vx, vz.
    """
    columns = ["particle", "species", "t", "z", "vx", "vz"]
    if {"vx", "vz"} <= set(tracks):
        samples = tracks.copy()
        if "particle" not in samples:
            samples["particle"] = np.arange(len(samples))
        return samples[columns]
    if "particle" not in tracks:
        raise InputError("velocities need tracks (a 'particle' column) or the columns vx and vz.")
    ordered = tracks.sort_values(["particle", "frame"])
    same = ordered["particle"].to_numpy()[1:] == ordered["particle"].to_numpy()[:-1]
    step = {c: np.diff(ordered[c].to_numpy(float))[same] for c in ("t", "x", "z")}
    middle = {
        c: 0.5 * (ordered[c].to_numpy(float)[1:] + ordered[c].to_numpy(float)[:-1])[same] for c in ("t", "z")
    }
    return pd.DataFrame(
        {
            "particle": ordered["particle"].to_numpy()[1:][same],
            "species": ordered["species"].to_numpy()[1:][same],
            "t": middle["t"],
            "z": middle["z"],
            "vx": step["x"] / step["t"],
            "vz": step["z"] / step["t"],
        }
    )


def clustered_mean(bins, values, clusters, n_bins):
    """Mean, standard error and sample count of values per bin, each cluster (track) one independent unit.

    SE^2 = G/(G-1) sum_g (S_g - n_g mean)^2 / N^2 over the G clusters in the bin (NaN where G < 2).
    """
    frame = pd.DataFrame({"bin": bins, "cluster": clusters, "v": values})
    per_cluster = frame.groupby(["bin", "cluster"])["v"].agg(["sum", "count"])
    totals = per_cluster.groupby(level="bin").sum()
    mean = totals["sum"] / totals["count"]
    residual = per_cluster["sum"] - per_cluster["count"] * mean.reindex(per_cluster.index, level="bin")
    groups = per_cluster.groupby(level="bin").size()
    variance = (residual**2).groupby(level="bin").sum() / totals["count"] ** 2 * groups / (groups - 1)
    index = pd.RangeIndex(n_bins)
    se = np.sqrt(variance.where(groups > 1))
    return (
        mean.reindex(index).to_numpy(),
        se.reindex(index).to_numpy(),
        totals["count"].reindex(index, fill_value=0).to_numpy(),
    )


def z_bins(z, dz, z_range=None):
    """Bin edges of height dz [m] over z_range (default: the data's extent)."""
    if not dz > 0:
        raise InputError(f"bin height dz must be positive (got {dz}).")
    low, high = z_range if z_range is not None else (float(np.min(z)), float(np.max(z)))
    n = max(int(np.ceil((high - low) / dz - 1e-9)), 1)
    return low + dz * np.arange(n + 1)


TIME_BLOCKS = 10  # blocks of the record that the time-clustered errors treat as independent


def time_blocks(t, n_blocks=TIME_BLOCKS):
    """Block number of each sample time t [s]: n_blocks equal spans of the record (one block if it
    has fewer than 2 n_blocks distinct times)."""
    t = np.asarray(t, float)
    if np.unique(t).size < 2 * n_blocks:
        return np.zeros(t.size, dtype=np.int64)
    span = (t.max() - t.min()) or 1.0
    return np.minimum(((t - t.min()) / span * n_blocks).astype(np.int64), n_blocks - 1)


def velocity_profiles(tracks, dz, z_range=None):
    """Depth-binned u_x (all grains), u_z,l and u_z,s [m/s] with standard errors: a DataFrame indexed by z
    [m].

    The error is the larger of two cluster-robust ones: each track as one unit (samples along a
    track are correlated), and each of TIME_BLOCKS spans of the record as one unit (grains that
    move together, as in a creeping bed, are correlated in time across tracks).
    """
    samples = track_velocities(tracks)
    blocks = time_blocks(samples["t"].to_numpy())
    edges = z_bins(samples["z"], dz, z_range)
    n_bins = edges.size - 1
    index = np.clip(np.searchsorted(edges, samples["z"].to_numpy(), side="right") - 1, 0, n_bins - 1)
    inside = (samples["z"].to_numpy() >= edges[0]) & (samples["z"].to_numpy() <= edges[-1])
    out = pd.DataFrame(index=pd.Index(0.5 * (edges[1:] + edges[:-1]), name="z"))
    selections = {
        "u_x": (inside, "vx"),
        "u_z_l": (inside & (samples["species"] == "large").to_numpy(), "vz"),
        "u_z_s": (inside & (samples["species"] == "small").to_numpy(), "vz"),
    }
    for name, (keep, column) in selections.items():
        values = samples[column].to_numpy()[keep]
        mean, se, n = clustered_mean(index[keep], values, samples["particle"].to_numpy()[keep], n_bins)
        if blocks.max() > 0:
            _, se_time, _ = clustered_mean(index[keep], values, blocks[keep], n_bins)
            se = np.fmax(se, se_time)
        out[name], out[f"{name}_se"], out[f"n_{name}"] = mean, se, n
    return out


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


def peclet(u_z, D_z, d=D_LARGE):
    """Pe = u_z d / D_z (d defaults to the large-grain diameter, as in the paper)."""
    return u_z * d / D_z


def bedload_ratio(pe, beta_hat, H, d=D_LARGE):
    """S_rn/D_rn = Pe (H/d) beta (the paper's particle-to-bulk link; beta_hat dimensionless, H [m])."""
    return pe * H / d * beta_hat


@dataclass
class VelocityFit:
    """Piecewise-exponential fit of u_x(z) (docs/parameters.md, "The velocity fit").

    u = U_c exp(gamma (z - z_c)) below z_c (creep, zone II), U_c exp(beta (z - z_c)) above it (bed
    load, zone I) up to z_bedload_top; above it, by `form`, nothing more ("two-part"), a segment of
    log-slope top_slope [1/m] ("log-linear top") or u linear in z with the bed load's shear rate at
    the joint ("linear top"): the near-linear flow under a driving boundary. beta, gamma [1/m] and z_c
    [m] with standard errors; beta_hat = beta H and z_c_hat = z_c / H, H the bed's top [m]; U_s = u
    at the top [m/s]; rms of log residuals; bic of the chosen form. accepted: the fit found the
    paper's two zones (gamma < beta, beta > 0, z_c inside the bed, >= 3 bed-load bins); else why
    says what failed, and z_c and beta must not be used.
    """

    beta: float
    beta_stderr: float
    gamma: float
    z_c: float
    U_c: float
    U_s: float
    H: float
    beta_hat: float
    z_c_hat: float
    rms_log_residual: float
    gamma_stderr: float = float("nan")
    z_c_stderr: float = float("nan")
    form: str = "two-part"
    z_bedload_top: float = float("nan")
    top_slope: float = float("nan")
    bic: float = float("nan")
    accepted: bool = True
    why: str = ""

    def params(self):
        """The profile's parameters in `log_profile`'s order for its form."""
        head = [np.log(self.U_c), self.beta, self.gamma, self.z_c]
        return head + {"two-part": [], "linear top": [self.z_bedload_top]}.get(
            self.form, [self.z_bedload_top, self.top_slope]
        )

    def velocity(self, z):
        """The fitted u_x [m/s] at z [m]."""
        return np.exp(log_profile(self.params(), np.asarray(z, float), self.form))

    def as_dict(self):
        return asdict(self)


MIN_BEDLOAD_BINS = 3


FORMS = ("two-part", "log-linear top", "linear top")
FORM_PARAMETERS = {"two-part": 4, "log-linear top": 6, "linear top": 5}


def log_profile(params, z, form="two-part"):
    """log u of the profile: (log U_c, beta, gamma, z_c) of the two exponentials joined at z_c, then
    for "log-linear top" (z_l, top_slope) and for "linear top" (z_l,): above z_l, log u of slope
    top_slope, or u = U_l (1 + beta (z - z_l)), u and its gradient continuous at z_l."""
    log_u_c, beta, gamma, z_c = params[:4]
    out = log_u_c + np.where(z >= z_c, beta, gamma) * (z - z_c)
    if form == "two-part":
        return out
    z_l = params[4]
    log_u_l = log_u_c + beta * (z_l - z_c)
    if form == "log-linear top":
        top = log_u_l + params[5] * (z - z_l)
    else:
        top = log_u_l + np.log(np.maximum(1.0 + beta * (z - z_l), 1e-12))
    return np.where(z >= z_l, top, out)


def _slope(z, y):
    return np.polyfit(z, y, 1)[0]


def _grid_guess(z, log_u, log_sigma, form):
    """Best starting parameters of a form through log u: its breakpoints at every sample (pair),
    slopes of separate line fits, the cheapest continuous profile kept."""
    n = z.size
    candidates = []
    for k in range(2, n - 2):
        head = [log_u[k], _slope(z[k:], log_u[k:]), _slope(z[: k + 1], log_u[: k + 1]), z[k]]
        if form == "two-part":
            candidates.append(head)
            continue
        for m in range(k + 2, n - 2):
            head[1] = _slope(z[k : m + 1], log_u[k : m + 1])
            tail = [z[m], _slope(z[m:], log_u[m:])] if form == "log-linear top" else [z[m]]
            candidates.append(head + tail)
    if not candidates:
        return None  # too few samples for this form's breakpoints
    costs = [np.sum(((log_profile(c, z, form) - log_u) / log_sigma) ** 2) for c in candidates]
    return np.array(candidates[int(np.argmin(costs))], float)


def _fit_form(z, u, sigma, z_s, form):
    """One form fitted: (params, covariance, residuals), or None with too few samples.

    With errors on >= 5 samples the fit is to u itself (zero and negative samples included,
    weighted by 1/sigma); otherwise to log u of the positive samples. The log-space grid starts it.
    """
    below = (z <= z_s) & np.isfinite(u)
    positive = below & (u > 0)
    order = np.argsort(z[positive])
    zp, log_u = z[positive][order], np.log(u[positive][order])
    if zp.size < FORM_PARAMETERS[form] + 2:
        return None
    has_error = np.isfinite(sigma) & (sigma > 0)
    log_sigma = np.where(has_error[positive], sigma[positive] / u[positive], 1.0)[order]
    start = _grid_guess(zp, log_u, log_sigma, form)
    if start is None:
        return None
    weighted = below & has_error
    if weighted.sum() >= 5:
        zw, uw, sw = z[weighted], u[weighted], sigma[weighted]

        def residual(p):
            return (np.exp(log_profile(p, zw, form)) - uw) / sw

        span = (zw.min(), zw.max())
    else:

        def residual(p):
            return (log_profile(p, zp, form) - log_u) / log_sigma

        span = (zp.min(), zp.max())
    low = np.full(start.size, -np.inf)
    high = np.full(start.size, np.inf)
    for i in (3, 4)[: 1 if form == "two-part" else 2]:
        low[i], high[i] = span
        start[i] = np.clip(start[i], *span)
    solution = optimize.least_squares(residual, start, bounds=(low, high))
    dof = max(solution.fun.size - start.size, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        covariance = np.linalg.pinv(solution.jac.T @ solution.jac) * np.sum(solution.fun**2) / dof
    return solution.x, covariance, solution.fun


def bic(residuals, n_params):
    """Bayesian information criterion n ln(RSS / n) + k ln n of a least-squares fit."""
    n = residuals.size
    return float(n * np.log(max(np.sum(residuals**2), 1e-300) / n) + n_params * np.log(n))


def zones_found(beta, gamma, z_c, z_low, z_s, n_bedload):
    """'' where a fit found the paper's two zones, else the reason it did not (one phrase)."""
    if not beta > 0:
        return "its bed-load branch does not decay with depth (beta <= 0)"
    if not gamma < beta:
        return (
            f"its creep branch decays as fast as its bed-load branch or faster (gamma {gamma:.0f} >= "
            f"beta {beta:.0f} /m): the two zones were not found"
        )
    if not z_low < z_c < z_s:
        return "its bed-load/creep break z_c is not inside the bed"
    if n_bedload < MIN_BEDLOAD_BINS:
        return f"its bed-load segment holds {n_bedload} bins (< {MIN_BEDLOAD_BINS})"
    return ""


def _velocity_fit(form, params, covariance, residuals, z, u, sigma, z_s, H):
    """A VelocityFit of one fitted form, judged by `zones_found`."""
    log_u_c, beta, gamma, z_c = params[:4]
    z_l = z_s if form == "two-part" else params[4]
    below = (z <= z_s) & np.isfinite(u)
    why = "its top segment starts below z_c" if form != "two-part" and not z_l > z_c else ""
    if form == "log-linear top" and not params[5] < beta:
        why = why or "its top segment decays faster than its bed load (it is no flattening under a boundary)"
    why = why or zones_found(beta, gamma, z_c, float(z[below].min()), z_s, bedload_bins(z, u, z_s, z_c, z_l))
    has_error = np.isfinite(sigma) & (sigma > 0)
    significant = below & (u > 0) & ((u > 2 * sigma) | ~has_error)
    log_residual = log_profile(params, z[significant], form) - np.log(u[significant])
    error = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    return VelocityFit(
        beta=float(beta),
        beta_stderr=float(error[1]),
        gamma=float(gamma),
        z_c=float(z_c),
        U_c=float(np.exp(log_u_c)),
        U_s=float(np.exp(log_profile(params, np.array([z_s]), form)[0])),
        H=float(H),
        beta_hat=float(beta * H),
        z_c_hat=float(z_c / H),
        rms_log_residual=float(np.sqrt(np.mean(log_residual**2))) if log_residual.size else float("nan"),
        gamma_stderr=float(error[2]),
        z_c_stderr=float(error[3]),
        form=form,
        z_bedload_top=float(z_l),
        top_slope=float(params[5]) if form == "log-linear top" else float("nan"),
        bic=bic(residuals, params.size),
        accepted=not why,
        why=why,
    )


UNRESOLVED = "creep unresolved"  # the fallback's form suffix: z_c at the lowest moving bin


def _fit_resolved(z, u, sigma, z_s, form):
    """The bed load alone (form "two-part" or "linear top" above it) over the bins that move (u > 2
    sigma), z_c fixed at the lowest of them (`lowest_moving_bin`) and no creep branch: (params,
    covariance with z_c's half bin as its error, residuals), or None without >= 2 bins below z_c.
    For a creep zone whose velocities are within noise of zero."""
    below = (z <= z_s) & np.isfinite(u) & np.isfinite(sigma) & (sigma > 0)
    z_c = lowest_moving_bin(z[below], u[below], sigma[below])
    if z_c is None or np.sum(below & (z >= z_c)) < FORM_PARAMETERS[form] or np.sum(below & (z < z_c)) < 2:
        return None
    used = below & (z >= z_c)
    zu, uu, su = z[used], u[used], sigma[used]
    order = np.argsort(zu)
    start_full = _grid_guess(
        zu[order], np.log(np.maximum(uu[order], 1e-300)), su[order] / np.abs(uu[order]), form
    )
    if start_full is None:
        return None

    def full(p):
        return np.concatenate([[p[0], p[1], 0.0, z_c], p[2:]])

    def residual(p):
        return (np.exp(log_profile(full(p), zu, form)) - uu) / su

    start = np.concatenate(
        [[start_full[0] - start_full[1] * (start_full[3] - z_c), start_full[1]], start_full[4:]]
    )
    low, high = np.full(start.size, -np.inf), np.full(start.size, np.inf)
    if form != "two-part":
        low[2], high[2] = zu.min(), zu.max()
        start[2] = np.clip(start[2], zu.min(), zu.max())
    solution = optimize.least_squares(residual, start, bounds=(low, high))
    dof = max(solution.fun.size - start.size, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        small = np.linalg.pinv(solution.jac.T @ solution.jac) * np.sum(solution.fun**2) / dof
    index = [0, 1] + list(range(4, 4 + start.size - 2))
    covariance = np.full((start.size + 2, start.size + 2), np.nan)
    covariance[np.ix_(index, index)] = small
    spacing = np.diff(np.unique(z[below]))
    covariance[3, 3] = (0.5 * np.median(spacing)) ** 2 if spacing.size else np.nan
    return full(solution.x), covariance, solution.fun


def lowest_moving_bin(z, u, sigma):
    """The lowest z [m] of the unbroken run of moving bins (u > 2 sigma) that reaches the top bin
    (None where the top bin does not move): isolated noisy bins deeper down do not count."""
    order = np.argsort(z)[::-1]
    moving = (u > 2 * sigma)[order]
    if moving.size == 0 or not moving[0]:
        return None
    run = np.argmin(moving) if not moving.all() else moving.size
    return float(z[order][run - 1])


def _resolved_fit(form, fitted, z, u, sigma, z_s, H):
    """The VelocityFit of `_fit_resolved`: gamma unknown (NaN); accepted only where the mean u_x
    below z_c is within 2 standard errors of zero (creep not resolved) and the bed load decays."""
    params, covariance, residuals = fitted
    below = (z <= z_s) & np.isfinite(u) & np.isfinite(sigma) & (sigma > 0)
    deep = below & (z < params[3])
    weight = 1.0 / sigma[deep] ** 2
    mean = float(np.sum(weight * u[deep]) / weight.sum()) if deep.any() else 0.0
    error = float(1.0 / np.sqrt(weight.sum())) if deep.any() else np.inf
    fit = _velocity_fit(form, params, covariance, residuals, z, u, sigma, z_s, H)
    fit.gamma = fit.gamma_stderr = float("nan")
    fit.form = f"{form}, {UNRESOLVED}"
    why = zones_found(
        fit.beta, -np.inf, fit.z_c, -np.inf, z_s, bedload_bins(z, u, z_s, fit.z_c, fit.z_bedload_top)
    )
    if not why and mean > 2 * error:
        why = f"the creep zone moves ({mean:.3g} +- {error:.2g} m/s below z_c) but no two-zone fit was found"
    fit.accepted, fit.why = not why, why
    return fit


def bedload_bins(z, u, z_s, z_c, z_l):
    """Measured bins [m] of the bed-load segment, from z_c up to z_l (a top segment's start; z_l =
    z_s: up to the top, included)."""
    below = (z <= z_s) & np.isfinite(u)
    return int(np.sum(below & (z >= z_c) & ((z < z_l) if z_l < z_s else True)))


def fit_velocity_profile(z, u, z_s, sigma=None, H=None, forms=FORMS):
    """Fit u_x(z) [m/s] for z <= z_s [m]: creep below z_c, bed load above (two exponentials), and,
    under a driving boundary, a top segment of its own (`log_profile`'s forms).

    sigma: standard errors of u (weights); H [m]: the model's bed height (default z_s); forms: the
    forms tried. Of the fits that found the paper's two zones (`zones_found`), the one with the
    lowest BIC is returned. Where none did and the velocities below the moving bins are within
    noise of zero (creep unresolved), the bed load alone is fitted over the moving bins, z_c at the
    lowest of them, gamma NaN (form "..., creep unresolved"). Otherwise the lowest-BIC fit is
    returned with accepted = False and the reason. Raises InputError with fewer than 5 positive
    samples below z_s.
    """
    z, u = np.asarray(z, float), np.asarray(u, float)
    sigma = np.full_like(u, np.nan) if sigma is None else np.asarray(sigma, float)
    positive = (z <= z_s) & np.isfinite(u) & (u > 0)
    if positive.sum() < 5:
        raise InputError(
            f"the velocity fit needs at least 5 positive samples below z_s (got {positive.sum()})."
        )
    H = z_s if H is None else H
    fits = []
    for form in forms:
        fitted = _fit_form(z, u, sigma, z_s, form)
        if fitted is not None:
            fits.append(_velocity_fit(form, *fitted, z, u, sigma, z_s, H))
    accepted = [fit for fit in fits if fit.accepted]
    if not accepted:
        for form in ("two-part", "linear top"):
            fitted = _fit_resolved(z, u, sigma, z_s, form)
            if fitted is not None:
                fallback = _resolved_fit(form, fitted, z, u, sigma, z_s, H)
                accepted += [fallback] if fallback.accepted else []
    return min(accepted or fits, key=lambda fit: fit.bic)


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


def creep_velocity(profiles, z_c):
    """(mean u_x, its standard error) [m/s] of the profile bins below z_c [m], inverse-variance weighted.

    Tells whether creep is resolved at all: a mean within two errors of zero is not.
    """
    below = (profiles.index.to_numpy() < z_c) & np.isfinite(profiles["u_x"]) & (profiles["u_x_se"] > 0)
    if not below.any():
        return np.nan, np.nan
    weight = 1.0 / profiles["u_x_se"].to_numpy()[below] ** 2
    return float(np.sum(weight * profiles["u_x"].to_numpy()[below]) / weight.sum()), float(
        1 / np.sqrt(weight.sum())
    )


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
