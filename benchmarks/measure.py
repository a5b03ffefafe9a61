"""Speed and memory of the measurement layer; MSD side by side with trackpy (issue 3).

    python benchmarks/measure.py [--rows 10000000] [--tracks 10000] [--frames 1000]

Prints: the concentration map of ROWS particle rows (time, peak traced memory), and the vertical
MSD of TRACKS tracks x FRAMES frames by bedarmor and by trackpy.imsd/emsd on the same tracks, with
the largest relative difference and the speed ratio.
"""

import argparse
import time
import tracemalloc
import warnings

import numpy as np
import pandas as pd
import trackpy

from bedarmor.measure.concentration import concentration_field
from bedarmor.measure.kinematics import individual_msd, msd_by_depth
from bedarmor.measure.synthetic import random_walk_tracks


def measured(function, *args, **kwargs):
    """(result, seconds, peak traced memory in MB): timed in one call, memory traced in a second."""
    start = time.perf_counter()
    result = function(*args, **kwargs)
    seconds = time.perf_counter() - start
    tracemalloc.start()
    function(*args, **kwargs)
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    return result, seconds, peak


def dense_bed(rows, frames=100, seed=0):
    """A bidisperse bed of `rows` particle rows over `frames` frames (3-D, uniform random)."""
    rng = np.random.default_rng(seed)
    per_frame = rows // frames
    large = rng.random(rows) < 1 / 3
    return pd.DataFrame(
        {
            "frame": np.repeat(np.arange(frames), per_frame),
            "t": np.repeat(np.arange(frames) * 15.0, per_frame),
            "x": rng.uniform(0, 0.2, rows),
            "y": rng.uniform(0, 0.027, rows),
            "z": rng.uniform(0, 0.033, rows),
            "d": np.where(large, 3e-3, 1.5e-3),
            "species": pd.Categorical(np.where(large, "large", "small")),
        }
    )


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--rows", type=int, default=10_000_000)
    parser.add_argument("--tracks", type=int, default=10_000)
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--max-lag", type=int, default=100)
    args = parser.parse_args()

    concentration_field(dense_bed(10_000, 2), 2.5e-4)  # compile the numba kernel outside the timing
    bed = dense_bed(args.rows)
    for label, options in (
        ("2-D disk areas", {}),
        ("3-D volumes", {"volumetric": True}),
        ("laser sheet", {"slice_y": 0.0135}),
    ):
        field, seconds, peak = measured(concentration_field, bed, 2.5e-4, **options)
        print(
            f"concentration ({label}), {args.rows:.3g} rows -> {field.sizes['t']} x {field.sizes['z']}: "
            f"{seconds:.2f} s ({args.rows / seconds:.3g} rows/s), peak {peak:.0f} MB (input table "
            f"{bed.memory_usage().sum() / 1e6:.0f} MB)"
        )
    del bed

    tracks = random_walk_tracks(args.tracks, args.frames, 1 / 24, D=3.38e-6, u_z=1.51e-3, seed=1)
    ours, seconds_i, peak_i = measured(individual_msd, tracks, args.max_lag)
    pooled, seconds_e, peak_e = measured(msd_by_depth, tracks, [-1.0, 1.0], args.max_lag)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # trackpy 0.7's pandas deprecation warnings
        start = time.perf_counter()
        theirs = trackpy.imsd(tracks, mpp=1.0, fps=24, max_lagtime=args.max_lag, pos_columns=["z"])
        trackpy_imsd = time.perf_counter() - start
        start = time.perf_counter()
        theirs_e = trackpy.emsd(tracks, mpp=1.0, fps=24, max_lagtime=args.max_lag, pos_columns=["z"])
        trackpy_emsd = time.perf_counter() - start
    diff_i = np.nanmax(np.abs(ours.to_numpy() - theirs.to_numpy()) / theirs.to_numpy())
    diff_e = np.max(np.abs(pooled["msd"].values[0] - theirs_e.to_numpy()) / theirs_e.to_numpy())
    print(f"MSD, {args.tracks} tracks x {args.frames} frames, lags 1..{args.max_lag}:")
    print(
        f"  per track: bedarmor {seconds_i:.2f} s (peak {peak_i:.0f} MB), trackpy.imsd {trackpy_imsd:.2f} s; "
        f"speed-up x{trackpy_imsd / seconds_i:.1f}; max relative difference {diff_i:.1e}"
    )
    print(
        f"  ensemble:  bedarmor {seconds_e:.2f} s (peak {peak_e:.0f} MB), trackpy.emsd {trackpy_emsd:.2f} s; "
        f"speed-up x{trackpy_emsd / seconds_e:.1f}; max relative difference {diff_e:.1e}"
    )


if __name__ == "__main__":
    main()
