"""Scores of detections and tracks against rendered ground truth (used by tests and benchmarks/imaging.py).

A truth disk is scored when it lies wholly inside the frame and its apparent radius is at least
r_min px (smaller cuts carry almost no area); a detection is scored under the same rule.
"""

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from bedarmor.measure.concentration import concentration_field


def scored_region(table, shape, radius, r_min):
    """Rows whose disk lies wholly inside the frame and whose radius [px] is at least r_min."""
    return (
        (table["column"] >= radius)
        & (table["column"] <= shape[1] - 1 - radius)
        & (table["row"] >= radius)
        & (table["row"] <= shape[0] - 1 - radius)
        & (radius >= r_min)
    )


def match_frame(truth, found, max_distance):
    """One-to-one matches (truth index, found index) closer than max_distance [px] (Hungarian on a k-d
    tree)."""
    if truth.empty or found.empty:
        return np.empty((0, 2), dtype=int)
    pairs = (
        cKDTree(found[["column", "row"]].to_numpy())
        .sparse_distance_matrix(cKDTree(truth[["column", "row"]].to_numpy()), max_distance)
        .tocoo()
    )
    if pairs.nnz == 0:
        return np.empty((0, 2), dtype=int)
    cost = np.full((len(truth), len(found)), 1e9)
    cost[pairs.col, pairs.row] = pairs.data
    t, f = linear_sum_assignment(cost)
    keep = cost[t, f] < 1e9
    return np.column_stack([truth.index.to_numpy()[t[keep]], found.index.to_numpy()[f[keep]]])


def detection_scores(truth, found, shape, px_per_m, r_min):
    """(scores dict, matches DataFrame, scored truth index) over all frames.

    truth: column, row [px], d [m], frame; found: column, row, radius [px], frame. Scores: recall,
    precision, f1, centre_rms_px, diameter_rms_px, diameter_bias_px (mean measured - true),
    small_centre_rms_px (grains whose true species is small), n_truth. matches: truth, found, dx, dy, dd [px].
    """
    truth = truth.assign(radius=0.5 * truth["d"] * px_per_m)
    n_truth = n_found = hits_truth = hits_found = 0
    matches, scored = [], []
    for frame, part in truth.groupby("frame"):
        mine = found[found["frame"] == frame]
        pairs = match_frame(part, mine, max(r_min, 3.0))
        in_truth = scored_region(part, shape, part["radius"], r_min)
        in_found = scored_region(mine, shape, mine["radius"], r_min)
        n_truth, n_found = n_truth + int(in_truth.sum()), n_found + int(in_found.sum())
        scored.append(part.index[in_truth.to_numpy()])
        good = in_truth.loc[pairs[:, 0]].to_numpy()
        hits_truth += int(good.sum())
        hits_found += int(in_found.loc[pairs[:, 1]].to_numpy().sum())
        t, f = part.loc[pairs[good, 0]], mine.loc[pairs[good, 1]]
        matches.append(
            pd.DataFrame(
                {
                    "truth": t.index,
                    "found": f.index,
                    "dx": f["column"].to_numpy() - t["column"].to_numpy(),
                    "dy": f["row"].to_numpy() - t["row"].to_numpy(),
                    "dd": 2 * (f["radius"].to_numpy() - t["radius"].to_numpy()),
                }
            )
        )
    matches = pd.concat(matches, ignore_index=True)
    small = (truth.loc[matches["truth"], "species"] == "small").to_numpy() if "species" in truth else None
    recall, precision = hits_truth / max(n_truth, 1), hits_found / max(n_found, 1)
    scores = {
        "recall": recall,
        "precision": precision,
        "f1": 2 * recall * precision / max(recall + precision, 1e-12),
        "centre_rms_px": float(np.sqrt(np.mean(matches["dx"] ** 2 + matches["dy"] ** 2))),
        "diameter_rms_px": float(np.sqrt(np.mean(matches["dd"] ** 2))),
        "diameter_bias_px": float(np.mean(matches["dd"])),
        "small_centre_rms_px": (
            float(np.sqrt(np.mean(matches["dx"][small] ** 2 + matches["dy"][small] ** 2)))
            if small is not None and small.any()
            else float("nan")
        ),
        "n_truth": n_truth,
    }
    return scores, matches, np.concatenate(scored)


def link_recovery(truth, tracks, matches, scored):
    """Fraction of true links (one grain scored in frames k and k+1) whose matched detections share a track
    id."""
    inside = truth.loc[scored]
    present = set(zip(inside["particle"], inside["frame"]))
    n_true = sum((p, f + 1) in present for p, f in present)
    track_of = pd.Series(
        tracks.loc[matches["found"], "particle"].to_numpy(),
        index=pd.MultiIndex.from_arrays(
            [
                truth.loc[matches["truth"], "particle"].to_numpy(),
                truth.loc[matches["truth"], "frame"].to_numpy(),
            ]
        ),
    )
    track_of = track_of[~track_of.index.duplicated()]
    recovered = sum(
        1 for (p, f), owner in track_of.items() if (p, f + 1) in present and track_of.get((p, f + 1)) == owner
    )
    return recovered / max(n_true, 1), n_true


def true_row_velocity(truth, interval, shape, px_per_m):
    """Per image row, the chord-weighted mean of the drawn grains' true displacement to the next frame /
    interval [m/s]."""
    following = truth.assign(frame=truth["frame"] - 1).set_index(["particle", "frame"])["x"]
    step = (
        following.reindex(pd.MultiIndex.from_arrays([truth["particle"], truth["frame"]])).to_numpy()
        - truth["x"].to_numpy()
    )
    ok = np.isfinite(step)
    numerator, weight = np.zeros(shape[0]), np.zeros(shape[0])
    radius = 0.5 * truth["d"].to_numpy()[ok] * px_per_m
    for r, row, u in zip(radius, truth["row"].to_numpy()[ok], step[ok] / interval):
        rows = np.arange(max(int(row - r), 0), min(int(row + r) + 1, shape[0]))
        chord = 2 * np.sqrt(np.clip(r * r - (rows - row) ** 2, 0, None))
        numerator[rows] += chord * u
        weight[rows] += chord
    with np.errstate(invalid="ignore", divide="ignore"):
        return numerator / weight


def velocity_errors(profile, truth_by_row, fraction=0.1):
    """(median, 90th percentile) relative error of a velocity_profile against true per-row speeds, where u >
    fraction x max."""
    u_true = truth_by_row[::-1]  # image rows run down, the profile's z up
    u = profile["u_x"].to_numpy()
    fast = np.isfinite(u_true) & np.isfinite(u) & (u_true > fraction * np.nanmax(u_true))
    relative = np.abs(u[fast] - u_true[fast]) / u_true[fast]
    return float(np.median(relative)), float(np.percentile(relative, 90))


def concentration_rms(found, truth, calibration, shape, dz, min_packing=0.2, cut_threshold=None):
    """(RMS of phi_l(z, t) of the detections against the truth's true species over bins packed above
    min_packing, the detections' ConcentrationField); both binned over the whole frame.

    cut_threshold [m]: correct the detections' phi_l for the threshold they were classified with.
    """
    width, z_range = shape[1] / calibration.px_per_m, (0.0, calibration.bottom_row / calibration.px_per_m)
    true_field = concentration_field(
        truth[["frame", "t", "x", "z", "d", "species"]], dz, z_range=z_range, width=width
    )
    field = concentration_field(found, dz, z_range=z_range, width=width, cut_threshold=cut_threshold)
    dense = true_field["packing"].values > min_packing
    return float(np.sqrt(np.nanmean((field["phi_l"].values - true_field["phi_l"].values)[dense] ** 2))), field


def centre_crb(look, radius, size=None):
    """Cramér–Rao bound [px] on the 2-D centre RMS of one isolated disk of apparent radius `radius` [px]
    seen with `look` (render.Look): sqrt(2 / I), I the Fisher information of its centre's x from every
    pixel, with shot noise (mean / photons) and read noise added in variance, the fluid level known.

    The image model is the renderer's: 1 - contrast x P + halo x ring, P the disk blurred by the
    point-spread function (its exact profile, edges.blurred_disk, with the pixel's own width added
    in variance). A bound for one grain alone: neighbours and an unknown background only raise it.
    """
    from bedarmor.imaging.edges import blurred_disk

    sigma = np.sqrt(look.blur**2 + 1 / 12)
    half = int(radius + 6 * sigma + 6 * look.halo_width + 3) if size is None else size
    y, x = np.mgrid[-half : half + 1, -half : half + 1].astype(float)
    rho = np.hypot(x, y).ravel()
    grid = np.linspace(0.0, rho.max() + 1, 4000)
    halo = look.halo / look.contrast if look.contrast > 0 else 0.0
    profile = blurred_disk(grid, radius, sigma, halo, max(look.halo_width, 0.3))
    slope = np.gradient(profile, grid)
    mean = 1 - look.contrast * np.interp(rho, grid, profile)
    d_mean = -look.contrast * np.interp(rho, grid, slope) * (-x.ravel() / np.maximum(rho, 1e-9))
    variance = (np.clip(mean, 1e-6, None) / look.photons if look.photons > 0 else 0.0) + look.read_noise**2
    if np.all(variance == 0):
        return 0.0
    information = np.sum(d_mean**2 / np.maximum(variance, 1e-12))
    return float(np.sqrt(2 / information))
