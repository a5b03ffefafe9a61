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


def centroid_shift(correlation, shifts, level=0.1):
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
        weights = values[low:high + 1] - level * top
        out[row] = np.sum(weights * shifts[low:high + 1]) / np.sum(weights) if high > low else shifts[k]
    return out


def velocity_profile(frames, frame_interval, calibration, max_shift=None, step=1, estimator="centroid"):
    """u_x per image row [m/s] from frames (n, rows, cols) (binary or grain maps), as a DataFrame by z [m].

    step: frames between the correlated pair (dt = step x frame_interval). max_shift [px]: the
    largest displacement searched (default: a third of the width). estimator: "centroid" of the
    correlation peak above a quarter of its height (closer to the mean displacement where grains
    of one row move at different speeds), or "peak" (parabolic sub-pixel maximum: the mode).
    """
    frames = np.asarray(frames, dtype=np.float32)
    if frames.ndim != 3 or frames.shape[0] <= step:
        raise InputError(f"velocimetry needs at least {step + 1} frames of one size.")
    max_shift = max_shift or frames.shape[2] // 3
    total = 0.0
    for k in range(frames.shape[0] - step):
        correlation, shifts = row_correlation(frames[k], frames[k + step], max_shift)
        total = total + correlation
    shift = centroid_shift(total, shifts) if estimator == "centroid" else peak_shift(total, shifts)
    rows = np.arange(frames.shape[1])
    _, z = calibration.to_metres(np.zeros_like(rows, dtype=float), rows.astype(float))
    u = shift / calibration.px_per_m / (step * frame_interval)
    return pd.DataFrame({"u_x": u, "shift_px": shift}, index=pd.Index(z, name="z")).sort_index()


def track(detections, search_range, profile=None, memory=0, bin_size=None, frame_interval=1.0, calibration=None):
    """Link detections (frame, column, row [px]) into tracks with trackpy and a channel-flow predictor.

    search_range [px] after prediction; profile: u_x(z) [m/s] (a velocity_profile) for the initial
    prediction (needs frame_interval [s] and calibration). Returns the detections with `particle`.
    """
    features = detections.rename(columns={"column": "x", "row": "y"})
    guess = None
    if profile is not None:
        finite = profile["u_x"].notna()
        _, rows = calibration.to_pixels(0.0, profile.index.to_numpy()[finite])
        guess = np.column_stack([rows, profile["u_x"].to_numpy()[finite] * calibration.px_per_m * frame_interval])
        guess = guess[np.argsort(guess[:, 0])]
    bin_size = bin_size or max(2 * search_range, 10)
    predictor = trackpy.predict.ChannelPredict(bin_size, flow_axis="x", minsamples=10, initial_profile_guess=guess)
    trackpy.quiet()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        linked = predictor.link_df(features, search_range, memory=memory)
    return linked.rename(columns={"x": "column", "y": "row"})
