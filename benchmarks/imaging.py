"""Image-pipeline accuracy and speed on rendered laser-sheet frames, bedarmor vs trackpy.locate (issue 5).

    python benchmarks/imaging.py [--frames 24] [--workers 2]

It runs (once, cached under benchmarks/_state/imaging-bed) a short DEM of the `small` preset sheared
at 0.08 m/s with frames at the paper's 24 Hz, renders them at 20 px/mm into 1200 x 600 frames
(clean, and with gradient, stripes and shot noise), and prints for each set: recall, precision,
F1, centre and diameter RMS [px], phi_l(z) RMS against the true species, the share of true
frame-to-frame links recovered, the u_x(z) error of cross-correlation velocimetry, and frames/s
(bedarmor on `--workers` processes, including reading the TIFF frames; trackpy.locate on one).
"""

import argparse
import shutil
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import trackpy

from bedarmor.dem.run import read_frames, run_dem
from bedarmor.dem.settings import dem_config
from bedarmor.imaging import classify as cl
from bedarmor.imaging import motion, score
from bedarmor.imaging.calibration import Calibration
from bedarmor.imaging.frames import FrameSource
from bedarmor.imaging.frames_io import write_rendering
from bedarmor.imaging.pipeline import detect_record
from bedarmor.imaging.render import Look

STATE = Path(__file__).resolve().parent / "_state" / "imaging-bed"
SHAPE = (600, 1200)
CAL = Calibration(px_per_mm=20.0, bottom_row=560.0)
R_MIN = 4.0  # px: smaller cuts are not scored (they carry almost no area)


def bed(n_frames):
    """The cached DEM bed: (config, bed grains of every frame)."""
    config = dem_config(
        {
            "shear_time": (n_frames - 1) / 24,
            "output_interval": 1 / 24,
            "restart_interval": 1 / 24 * (n_frames - 1),
        },
        preset_name="small",
    )
    if not (STATE / "performance.json").exists():
        shutil.rmtree(STATE, ignore_errors=True)
        print("running the DEM bed for the image benchmark (cached) ...", flush=True)
        run_dem(config, STATE, progress=False)
    frames = read_frames(STATE)
    return config, frames[~frames["driven"]]


SUSTAINED_COPIES = 8


def sustained_rate(paths, times, workers, folder):
    """frames/s of `images detect` over the record repeated SUSTAINED_COPIES times (start-up amortized)."""
    copies = folder / "copies"
    copies.mkdir()
    many = []
    for k in range(SUSTAINED_COPIES):
        for path in paths:
            target = copies / f"{k:02d}-{path.name}"
            target.symlink_to(path)
            many.append(target)
    all_times = np.arange(len(many)) * float(np.median(np.diff(times)))
    start = time.perf_counter()
    detect_record(many, CAL, all_times, folder / "many.parquet", workers=workers, chunk=24, progress=False)
    return len(many) / (time.perf_counter() - start)


def tracks_vs_velocimetry(tracks, profile, dz=5e-4):
    """Median relative difference of u_x(z) from tracks (0.5 mm bins) and from cross-correlation, where u >
    0.1 max."""
    from bedarmor.measure.kinematics import velocity_profiles

    from_tracks = velocity_profiles(tracks, dz, (float(profile.index.min()), float(profile.index.max())))
    edges = np.append(from_tracks.index.to_numpy() - dz / 2, from_tracks.index.to_numpy()[-1] + dz / 2)
    binned = profile["u_x"].groupby(pd.cut(profile.index, edges), observed=False).mean().to_numpy()
    u = from_tracks["u_x"].to_numpy()
    fast = (
        np.isfinite(u)
        & np.isfinite(binned)
        & (from_tracks["n_u_x"].to_numpy() > 20)
        & (u > 0.1 * np.nanmax(u))
    )
    return float(np.median(np.abs(binned[fast] - u[fast]) / u[fast]))


def trackpy_scores(frames, truth):
    """trackpy.locate (dark features, diameter of a small grain) on the same frames: scores and frames/s."""
    diameter = int(1.5 * CAL.px_per_mm) | 1
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        found = pd.concat(
            [
                trackpy.locate(image, diameter, invert=True).assign(frame=n)
                for n, image in zip(sorted(truth["frame"].unique()), frames)
            ],
            ignore_index=True,
        )
    rate = len(frames) / (time.perf_counter() - start)
    found = found.rename(columns={"x": "column", "y": "row"}).assign(
        radius=found["size"] * np.sqrt(2) if "size" in found else diameter / 2
    )
    scores, _, _ = score.detection_scores(truth, found, SHAPE, CAL.px_per_m, R_MIN)
    return scores, rate


def evaluate(name, look, config, particles, workers):
    folder = Path(tempfile.mkdtemp(prefix=f"bedarmor-{name}-"))
    write_rendering(particles, folder, config.width_y / 2, CAL, SHAPE, look, x_period=config.length_x)
    truth = pd.read_parquet(folder / "truth.parquet")
    paths = sorted((folder / "frames").glob("*.tif"))
    times = pd.read_csv(folder / "times.csv")["t"].to_numpy()
    interval = float(np.median(np.diff(times)))
    start = time.perf_counter()
    found = detect_record(
        paths,
        CAL,
        times,
        folder / "detections.parquet",
        workers=workers,
        chunk=max(len(paths) // (2 * workers), 1),
        progress=False,
    )
    rate = len(paths) / (time.perf_counter() - start)
    scores, matches, scored = score.detection_scores(truth, found, SHAPE, CAL.px_per_m, R_MIN)
    phi_rms, _ = score.concentration_rms(found, truth, CAL, SHAPE, 7.5e-4)
    paper = found.assign(species=cl.classify(found["d"], cl.PAPER_THRESHOLD))
    paper.attrs = {}
    paper_rms, _ = score.concentration_rms(paper, truth, CAL, SHAPE, 7.5e-4)
    binary = (motion.binary_image(found[found["frame"] == n], SHAPE) for n in sorted(found["frame"].unique()))
    profile = motion.velocity_profile(binary, interval, CAL)
    tracks = motion.track(found, 8.0, profile, frame_interval=interval, calibration=CAL)
    links, n_links = score.link_recovery(truth, tracks, matches, scored)
    agreement = tracks_vs_velocimetry(tracks, profile)
    u_error, u_p90 = score.velocity_errors(
        profile, score.true_row_velocity(truth, interval, SHAPE, CAL.px_per_m)
    )
    frames = [FrameSource(paths)[k] for k in range(len(paths))]
    tp_scores, tp_rate = trackpy_scores(frames, truth)
    sustained = sustained_rate(paths, times, workers, folder)
    shutil.rmtree(folder)
    print(f"\n{name} ({len(paths)} frames {SHAPE[1]} x {SHAPE[0]}, {scores['n_truth']} scored grains):")
    print(
        f"  bedarmor: recall {scores['recall']:.4f} precision {scores['precision']:.4f} F1 "
        f"{scores['f1']:.4f} "
        f"centre RMS {scores['centre_rms_px']:.3f} px, diameter RMS {scores['diameter_rms_px']:.3f} px, "
        f"{rate:.1f} frames/s on {workers} processes "
        f"({sustained:.1f} frames/s sustained over {SUSTAINED_COPIES * len(paths)} frames, TIFF reading and "
        "start-up included)"
    )
    print(
        f"  trackpy.locate: recall {tp_scores['recall']:.4f} precision {tp_scores['precision']:.4f} F1 "
        f"{tp_scores['f1']:.4f} "
        f"centre RMS {tp_scores['centre_rms_px']:.3f} px, {tp_rate:.1f} frames/s on 1 process"
    )
    print(
        f"  phi_l(z) RMS vs true species: {phi_rms:.4f} (default threshold + cut correction); "
        f"{paper_rms:.4f} with the paper's 1.38 mm"
    )
    print(
        f"  links recovered: {links:.4f} of {n_links}; u_x(z) by cross-correlation: relative error median "
        f"{u_error:.3f}, 90th percentile {u_p90:.3f} (rows with u > 0.1 max); "
        f"cross-correlation vs tracks: median relative difference {agreement:.3f}"
    )


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    config, particles = bed(args.frames)
    for name, look in (("clean", Look.clean()), ("realistic", Look.realistic())):
        evaluate(name, look, config, particles, args.workers)


if __name__ == "__main__":
    main()
