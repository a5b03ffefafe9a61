"""Where a frame's time goes in `images detect` (issue 24): wall time per stage, per frame, on one
process, for the benchmark's rendered looks written as 8-bit PNG (1200 x 600 px at 20 px/mm).

    python benchmarks/imaging_stages.py [--frames 32] [--looks noisy clean]

Stages: reading the frame, the record's optics (edge model and first background, once per record,
`pipeline.record_optics`), the block background and grain map, the radial-symmetry response,
candidate peaks, ray refinement and circle fits, the edge model's measurement where a chunk makes
one, and the detections table. Kernels are compiled and loaded before timing; run it on an
otherwise idle machine.
"""

import argparse
import shutil
import tempfile
import time
from collections import defaultdict

import numpy as np

import imaging as bench
from bedarmor.imaging import detect, frames, pipeline
from bedarmor.imaging.render import Look

STAGES = {
    "record optics (once; its stages are in the rows below)": (pipeline, "record_optics"),
    "read": (frames.FrameSource, "__getitem__"),
    "background + grain map": (detect, "grain_map_and_background"),
    "background around grains (2nd pass)": (detect, "grain_map_around"),
    "radial symmetry": (detect, "radial_symmetry"),
    "candidates": (detect, "candidates"),
    "refine rays + circle fits": (detect, "refine_all"),
    "edge model": (detect, "measure_edge"),
    "detections table": (pipeline, "detections_table"),
}


def timed(totals, name, function):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            totals[name] += time.perf_counter() - start

    return wrapper


def profile(paths, n_frames):
    """{stage: seconds per frame} and the whole per-frame time of detect_record on one process."""
    totals = defaultdict(float)
    originals = {name: getattr(owner, attr) for name, (owner, attr) in STAGES.items()}
    for name, (owner, attr) in STAGES.items():
        setattr(owner, attr, timed(totals, name, originals[name]))
    try:
        calibration = bench.CAL
        times = np.arange(n_frames) / 24
        with tempfile.TemporaryDirectory() as folder:
            warm = paths[:2], calibration, times[:2], f"{folder}/warm.parquet"
            pipeline.detect_record(*warm, workers=1, progress=False)
            totals.clear()
            start = time.perf_counter()
            timed_run = paths, calibration, times, f"{folder}/stages.parquet"
            pipeline.detect_record(*timed_run, workers=1, progress=False)
            whole = time.perf_counter() - start
    finally:
        for name, (owner, attr) in STAGES.items():
            setattr(owner, attr, originals[name])
    return {name: totals[name] / n_frames for name in STAGES}, whole / n_frames


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=32)
    parser.add_argument("--looks", nargs="+", default=["noisy", "clean"])
    args = parser.parse_args()
    config, particles = bench.bed(24)
    for look in args.looks:
        folder = bench.render_set(f"stages-{look}", getattr(Look, look)(), config, particles)
        pngs = bench.write_formats(folder)["8-bit PNG"]
        paths = [pngs[k % len(pngs)] for k in range(args.frames)]
        stages, whole = profile(paths, args.frames)
        shutil.rmtree(folder)
        print(f"\n{look} look, {args.frames} frames of 1200 x 600 (8-bit PNG), one process:")
        for name, seconds in stages.items():
            print(f"  {name:56s} {1e3 * seconds:7.1f} ms/frame")
        print(f"  {'whole detect_record':56s} {1e3 * whole:7.1f} ms/frame ({1 / whole:.1f} frames/s)")


if __name__ == "__main__":
    main()
