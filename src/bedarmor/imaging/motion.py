"""Grain motion from frames: cross-correlation velocimetry and predictive tracking (SI sections 3-4).

- Velocimetry: per image row z, the cross-correlation along x of I(t) and I(t + dt) (FFT, zero
  padded, divided by the overlap so every shift is an unbiased mean), summed over the record; the
  peak (its centroid above a quarter of its height, or a parabolic maximum) is the mean streamwise
  displacement of the grains at that row (all species; large grains weigh more, as the paper notes).
- Tracking: trackpy's linker with its ChannelPredict predictor, which advects each grain by the
  velocity profile of its row before searching for it in the next frame (the paper's predictive
  Lagrangian tracking); the initial profile comes from velocimetry.
"""

import warnings

import numpy as np
import pandas as pd
import trackpy
from scipy import fft
from skimage.draw import disk

from bedarmor.errors import InputError
from bedarmor.fileio import read_csv_table
from bedarmor.imaging.calibration import Calibration
from bedarmor.physics import D_LARGE


def binary_image(detections, shape):
    """Boolean image with every detected disk (column, row, radius [px]) filled."""
    image = np.zeros(shape, dtype=bool)
    for column, row, radius in detections[["column", "row", "radius"]].to_numpy():
        rr, cc = disk((row, column), radius, shape=shape)
        image[rr, cc] = True
    return image


def row_correlation(first, second, max_shift):
    """Per row, the unbiased cross-correlation of (second vs first) at shifts -max_shift..max_shift [px]."""
    width = first.shape[1]
    a = first - first.mean(axis=1, keepdims=True)
    b = second - second.mean(axis=1, keepdims=True)
    n = fft.next_fast_len(2 * width)
    spectrum = np.conj(fft.rfft(a, n, axis=1)) * fft.rfft(b, n, axis=1)
    full = fft.irfft(spectrum, n, axis=1)
    shifts = np.arange(-max_shift, max_shift + 1)
    values = full[:, shifts % n]
    return values / (width - np.abs(shifts))[None, :], shifts


def peak_shift(correlation, shifts):
    """Sub-pixel position of each row's correlation peak (parabola through three samples); NaN if flat."""
    k = np.argmax(correlation, axis=1)
    rows = np.arange(correlation.shape[0])
    inner = (k > 0) & (k < shifts.size - 1)
    left = correlation[rows, np.clip(k - 1, 0, None)]
    centre = correlation[rows, k]
    right = correlation[rows, np.clip(k + 1, None, shifts.size - 1)]
    curvature = left - 2 * centre + right
    with np.errstate(invalid="ignore", divide="ignore"):
        offset = np.where(inner & (curvature < 0), 0.5 * (left - right) / curvature, 0.0)
    shift = shifts[k] + offset
    return np.where(np.ptp(correlation, axis=1) > 0, shift, np.nan)


def centroid_shift(correlation, shifts, level=0.25):
    """Per row, the centroid of the correlation peak above `level` x its maximum (contiguous around it)."""
    out = np.full(correlation.shape[0], np.nan)
    for row, values in enumerate(correlation):
        k = int(np.argmax(values))
        top = values[k]
        if not top > 0:
            continue
        low, high = k, k
        while low > 0 and values[low - 1] > level * top:
            low -= 1
        while high < values.size - 1 and values[high + 1] > level * top:
            high += 1
        weights = values[low : high + 1] - level * top
        out[row] = np.sum(weights * shifts[low : high + 1]) / np.sum(weights) if high > low else shifts[k]
    return out


def velocity_profile(frames, frame_interval, calibration, max_shift=None, estimator="centroid"):
    """u_x per image row [m/s] from successive frames (binary images or grain maps), a DataFrame by z [m].

    frames: an array (n, rows, cols) or any iterable of 2-D frames (read one at a time);
    frame_interval [s]; max_shift [px]: the largest displacement searched (default a third of the
    width). estimator: "centroid" of the correlation peak above a quarter of its height (closer to
    the mean displacement where grains of one row move at different speeds), or "peak"
    (parabolic sub-pixel maximum: the mode).
    """
    total, previous, pairs = 0.0, None, 0
    for frame in frames:
        frame = np.asarray(frame, dtype=np.float32)
        if previous is not None:
            if frame.shape != previous.shape:
                raise InputError(f"frames differ in size ({previous.shape} then {frame.shape}).")
            correlation, shifts = row_correlation(previous, frame, max_shift or frame.shape[1] // 3)
            total, pairs = total + correlation, pairs + 1
        previous = frame
    if pairs == 0:
        raise InputError("velocimetry needs at least two frames.")
    shift = centroid_shift(total, shifts) if estimator == "centroid" else peak_shift(total, shifts)
    rows = np.arange(previous.shape[0], dtype=float)
    _, z = calibration.to_metres(np.zeros_like(rows), rows)
    u = shift / calibration.px_per_m / frame_interval
    return pd.DataFrame({"u_x": u, "shift_px": shift}, index=pd.Index(z, name="z")).sort_index()


def record_velocity_profile(
    source,
    times,
    calibration,
    detections=None,
    *,
    max_shift: int | None = None,
    d_large: float = D_LARGE,
    estimator: str = "centroid",
) -> pd.DataFrame:
    """u_x(z) of a whole record by row-wise cross-correlation of successive frames (SI section 4).

    Parameters
    ----------
    source : FrameSource
        The frames.
    times : array_like
        Time of each frame [s].
    calibration : Calibration
        Image scale and the row of the channel bottom.
    detections : path, optional
        Correlate binary images of these detections (Parquet; the paper's way) instead of grain maps.
    max_shift : int, optional
        Largest displacement searched [px].
    d_large : float
        The large grains' true diameter [m]: the grain maps' scale (without detections; default the
        paper's 3 mm).
    estimator : {"centroid", "peak"}
        How the correlation peak is read (`velocity_profile`).

    Returns
    -------
    DataFrame
        Indexed by z [m]: u_x [m/s] and the correlation diagnostics.
    """
    from bedarmor.imaging.background import grain_map
    from bedarmor.imaging.frames import check_frame_size
    from bedarmor.measure.particles import read_particles

    check_frame_size(source.first().shape, d_large * calibration.px_per_m, str(source.paths[0]))
    if len(source) < 2:
        raise InputError("velocimetry needs at least two frames.")
    interval = float(np.median(np.diff(times)))
    if detections is not None:
        table = read_particles(detections)
        shape = source.first().shape
        frames = (binary_image(table[table["frame"] == k], shape) for k in range(len(source)))
    else:
        frames = (grain_map(source.read(k), d_large * calibration.px_per_m) for k in range(len(source)))
    return velocity_profile(frames, interval, calibration, max_shift, estimator)


def track(
    detections, search_range, profile=None, memory=0, bin_size=None, frame_interval=1.0, calibration=None
):
    """Link detections (frame, column, row [px]) into tracks with trackpy and a channel-flow predictor.

    search_range [px] after prediction; profile: u_x(z) [m/s] (a velocity_profile) for the initial
    prediction (needs frame_interval [s] and calibration). Returns the detections with `particle`.
    """
    physical = [c for c in ("x", "y", "z") if c in detections]
    features = detections.rename(columns={c: f"{c}_m" for c in physical}).rename(
        columns={"column": "x", "row": "y"}
    )
    guess = None
    if profile is not None:
        finite = profile["u_x"].notna()
        _, rows = calibration.to_pixels(0.0, profile.index.to_numpy()[finite])
        guess = np.column_stack(
            [rows, profile["u_x"].to_numpy()[finite] * calibration.px_per_m * frame_interval]
        )
        guess = guess[np.argsort(guess[:, 0])]
    bin_size = bin_size or max(2 * search_range, 10)
    predictor = trackpy.predict.ChannelPredict(
        bin_size, flow_axis="x", minsamples=10, initial_profile_guess=guess
    )
    trackpy.quiet()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        linked = predictor.link_df(features, search_range, memory=memory)
    linked = linked.rename(columns={"x": "column", "y": "row"}).rename(
        columns={f"{c}_m": c for c in physical}
    )
    return linked.reset_index(drop=True)


def read_profile(path):
    """A u_x(z) profile CSV (columns z [m], u_x [m/s], as `images velocity` writes it)."""
    profile = read_csv_table(path, f"velocity profile {str(path)!r}")
    if "z" not in profile or "u_x" not in profile:
        raise InputError(
            f"velocity profile {str(path)!r} needs columns 'z' and 'u_x' (the output of `images velocity`)."
        )
    return profile.set_index("z")


def track_detections(
    detections: pd.DataFrame, search_range: float, profile: pd.DataFrame | None = None, *, memory: int = 0
) -> pd.DataFrame:
    """Link the detections of `images detect` into tracks, with their own calibration and frame interval.

    Parameters
    ----------
    detections : DataFrame
        A ParticleTable with pixel columns column, row (and its calibration in attrs).
    search_range : float
        Search radius after prediction [px].
    profile : DataFrame, optional
        u_x(z) [m/s] indexed by z [m] (`record_velocity_profile`) for the first prediction.
    memory : int
        Frames a grain may vanish and keep its id.

    Returns
    -------
    DataFrame
        The detections with a `particle` track id.
    """
    if not {"column", "row"} <= set(detections):
        raise InputError(
            "the detections have no pixel columns 'column' and 'row'; give the output of `images detect`."
        )
    calibration = Calibration.from_attrs(detections.attrs)
    if profile is not None and calibration is None:
        raise InputError("a velocity profile needs the detections' calibration; these detections carry none.")
    interval = (
        float(np.median(np.diff(np.unique(detections["t"])))) if detections["frame"].nunique() > 1 else 1.0
    )
    tracks = track(
        detections, search_range, profile, memory=memory, frame_interval=interval, calibration=calibration
    )
    tracks.attrs = dict(detections.attrs)
    return tracks
