"""Depth-binned velocity profiles u_x(z), u_z,l(z), u_z,s(z) from tracks, each track one
independent cluster; the creep zone's mean velocity."""

import numpy as np
import pandas as pd

from bedarmor.errors import InputError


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
