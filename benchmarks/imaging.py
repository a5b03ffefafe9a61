"""Image-pipeline accuracy and speed on rendered laser-sheet frames, bedarmor vs trackpy.locate (issues 5, 12)


    python benchmarks/imaging.py [--frames 24] [--workers 2] [--steady 100]
                                  [--skip-sweep] [--only-speed] [--skip-speed]

It runs (once, cached under benchmarks/_state/imaging-bed) a short DEM of the `small` preset sheared
at 0.08 m/s with frames at the paper's 24 Hz and renders them at 20 px/mm into 1200 x 600 frames.
1. For the clean, realistic, hard, noisy and index-matched looks (the last with the paper's sheet
   of d_s / 10, so that grains cut near their poles are faint): recall, precision, F1, centre and
   diameter RMS and the diameter bias [px], the small grains' centre RMS beside its Cramer-Rao
   bound, phi_l(z) RMS against the true species, the share of true frame-to-frame links
   recovered, the u_x(z) error of cross-correlation velocimetry, and trackpy.locate on the same
   frames.
2. The sweep: diameter bias and RMS and the small grains' centre RMS on every look of
   render.look_grid() (PSF sigma 0.5-2 px, halo, contrast 0.45, noise) and on the corner beyond it
   (sigma 2 px with contrast 0.45), on 6 frames each.
3. Speed: `images detect` on --workers processes over --steady frames (the record repeated),
   written as 8-bit PNG and as 16-bit TIFF, reading included and start-up excluded (the time of a
   24-frame run is subtracted from that of a 24 + steady-frame run); and the command `bedarmor images
   detect` itself on the 24 + steady PNG frames, end to end and after its first frame.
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
from bedarmor.imaging.frames_io import FULL_SCALE, write_rendering
from bedarmor.imaging.pipeline import detect_record
from bedarmor.imaging.render import SHEET_INDEX_MATCHED, Look, look_grid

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


def repeated(paths, n, folder):
    """n paths cycling through `paths` (symlinks in folder), so a short record stands for a long one."""
    folder.mkdir(parents=True, exist_ok=True)
    many = []
    for k in range(n):
        source = paths[k % len(paths)]
        target = folder / f"{k:06d}{source.suffix}"
        if not target.exists():
            target.symlink_to(source)
        many.append(target)
    return many


def steady_rate(paths, interval, workers, folder, steady):
    """(frames/s of wall time, frames/s of the workers' CPU time x workers, frames/s end to end) of
    `images detect` on `steady` more frames than a 24-frame run (start-up excluded); the third is the
    24 + steady frames' run over its whole wall time, start-up included (the library call: the
    command adds its imports, ~1 s). The second figure is what the cores give when nothing else
    takes them (this virtual machine's wall rate swings by +-20 %)."""
    import resource

    walls, cpus = [], []
    for n in (24, 24 + steady):
        many = repeated(paths, n, folder / f"frames-{n}")
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        detect_record(
            many, CAL, np.arange(n) * interval, folder / f"many-{n}.parquet", workers=workers, progress=False
        )
        walls.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return steady / (walls[1] - walls[0]), steady * workers / (cpus[1] - cpus[0]), (24 + steady) / walls[1]


def command_rate(paths, workers, folder):
    """(frames/s end to end, frames/s after the first frame) of the `bedarmor images detect` command on
    `paths`, start-up and imports included: the command timed on the first frame alone and on all."""
    import subprocess
    import sys

    command = [str(Path(sys.executable).parent / "bedarmor"), "images", "detect", "--quiet"]
    command += ["--px-per-mm", str(CAL.px_per_mm), "--bottom-row", str(CAL.bottom_row)]
    command += ["--workers", str(workers)]
    walls = []
    for some in (paths[:1], paths):
        output = folder / f"command-{len(some)}.parquet"
        output.unlink(missing_ok=True)
        start = time.perf_counter()
        subprocess.run([*command, *map(str, some), "-o", str(output)], check=True)
        walls.append(time.perf_counter() - start)
    return len(paths) / walls[1], (len(paths) - 1) / (walls[1] - walls[0])


def write_formats(folder):
    """The 16-bit TIFF frames of a rendering also as 8-bit PNGs (the first frame's brightest 0.01 % at
    250 of 255, so that no look saturates; before 2026-12-22 the fluid sat at 200, which clipped the
    index-matched look's bright stripes): {format: paths}."""
    import imageio.v3 as iio

    tiffs = sorted((folder / "frames").glob("*.tif"))
    (folder / "png8").mkdir()
    pngs = []
    scale = 250.0 / max(float(np.percentile(FrameSource([tiffs[0]])[0] / FULL_SCALE, 99.99)), 1e-6)
    for path in tiffs:
        image = FrameSource([path])[0] / FULL_SCALE
        target = folder / "png8" / (path.stem + ".png")
        iio.imwrite(target, np.clip(image * scale, 0, 255).astype(np.uint8))
        pngs.append(target)
    return {"8-bit PNG": pngs, "16-bit TIFF": tiffs}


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


def render_set(name, look, config, particles, n_frames=None):
    """A temporary folder with the rendered frames (16-bit TIFF), truth and times of `look`."""
    folder = Path(tempfile.mkdtemp(prefix=f"bedarmor-{name.replace(' ', '').replace(',', '-')}-"))
    if n_frames:
        particles = particles[particles["frame"].isin(sorted(particles["frame"].unique())[:n_frames])]
    thickness = SHEET_INDEX_MATCHED if look.partial_cuts else 0.0  # partial cuts need the paper's sheet
    write_rendering(
        particles, folder, config.width_y / 2, CAL, SHAPE, look, thickness=thickness, x_period=config.length_x
    )
    return folder


def size_scores(look, folder, workers, centre_fit=False):
    """Detection scores of a rendered set, the detections and the small grains' centre Cramer-Rao bound."""
    truth = pd.read_parquet(folder / "truth.parquet")
    paths = sorted((folder / "frames").glob("*.tif"))
    times = pd.read_csv(folder / "times.csv")["t"].to_numpy()
    found = detect_record(
        paths,
        CAL,
        times,
        folder / "detections.parquet",
        workers=workers,
        progress=False,
        centre_fit=centre_fit,
    )
    scores, matches, scored = score.detection_scores(truth, found, SHAPE, CAL.px_per_m, R_MIN)
    small = truth[(truth["species"] == "small") & (0.5 * truth["d"] * CAL.px_per_m >= R_MIN)]
    bound = score.centre_crb(look, float(np.median(0.5 * small["d"] * CAL.px_per_m)))
    return scores, matches, scored, truth, found, bound


def evaluate(name, look, config, particles, workers, centre_fit=False):
    folder = render_set(name, look, config, particles)
    scores, matches, scored, truth, found, bound = size_scores(look, folder, workers, centre_fit)
    paths = sorted((folder / "frames").glob("*.tif"))
    interval = float(np.median(np.diff(pd.read_csv(folder / "times.csv")["t"].to_numpy())))
    phi_rms, _ = score.concentration_rms(
        found, truth, CAL, SHAPE, 7.5e-4, cut_threshold=found.attrs["species_threshold"]
    )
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
    shutil.rmtree(folder)
    print(f"\n{name} ({len(paths)} frames {SHAPE[1]} x {SHAPE[0]}, {scores['n_truth']} scored grains):")
    print(
        f"  bedarmor: recall {scores['recall']:.4f} precision {scores['precision']:.4f} F1 "
        f"{scores['f1']:.4f}, centre RMS {scores['centre_rms_px']:.3f} px (small grains "
        f"{scores['small_centre_rms_px']:.3f} px; Cramer-Rao bound {bound:.3f} px), diameter bias "
        f"{scores['diameter_bias_px']:+.3f} px, RMS {scores['diameter_rms_px']:.3f} px"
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


def sweep(config, particles, workers):
    """Diameter bias / RMS and small-grain centre RMS on every look of the grid (6 frames each)."""
    print(
        "\nsweep of looks (6 frames each): diameter bias, RMS [px]; small-grain centre RMS, bound [px]; phi_l"
    )
    for name, look in look_grid().items():
        folder = render_set(name, look, config, particles, n_frames=6)
        scores, _, _, truth, found, bound = size_scores(look, folder, workers)
        phi_rms, _ = score.concentration_rms(
            found, truth, CAL, SHAPE, 7.5e-4, cut_threshold=found.attrs["species_threshold"]
        )
        shutil.rmtree(folder)
        print(
            f"  {name:48s} F1 {scores['f1']:.3f}  bias {scores['diameter_bias_px']:+.3f}  RMS "
            f"{scores['diameter_rms_px']:.3f}  centre {scores['small_centre_rms_px']:.3f} (bound {bound:.3f})"
            f"  phi_l RMS {phi_rms:.3f}",
            flush=True,
        )


PRESET_LOOKS = {
    "clean": Look.clean,
    "realistic": Look.realistic,
    "hard": Look.hard,
    "noisy": Look.noisy,
    "index-matched": Look.index_matched,  # issue 34 part 7: the optics of a real bed, all together
}


def speed(config, particles, workers, steady, looks=None):
    """Steady frames/s of `images detect` on 8-bit PNG and 16-bit TIFF frames of every preset look."""
    print(f"\nspeed ({SHAPE[1]} x {SHAPE[0]}, {workers} processes, {steady} frames after a 24-frame start):")
    for name, make in PRESET_LOOKS.items():
        if looks is not None and name not in looks:
            continue
        folder = render_set(f"speed-{name}", make(), config, particles)
        interval = float(np.median(np.diff(pd.read_csv(folder / "times.csv")["t"].to_numpy())))
        for label, paths in write_formats(folder).items():
            rate, cpu_rate, whole = steady_rate(
                paths, interval, workers, folder / label.replace(" ", "-"), steady
            )
            print(
                f"  {name:10s} {label}: {rate:.1f} frames/s of wall time ({cpu_rate:.1f} frames/s by the "
                f"workers' CPU time on {workers} cores; reading included, start-up excluded); "
                f"{whole:.1f} frames/s over the {24 + steady}-frame run, start-up included",
                flush=True,
            )
            if "PNG" in label:
                many = repeated(paths, 24 + steady, folder / "command-frames")
                whole, after_first = command_rate(many, workers, folder)
                print(
                    f"  {name:10s} {label}, the command `bedarmor images detect` on {24 + steady} frames: "
                    f"{whole:.1f} frames/s end to end (imports and start-up included), {after_first:.1f} "
                    "frames/s after its first frame",
                    flush=True,
                )
        shutil.rmtree(folder)


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--steady", type=int, default=100, help="frames timed after the start-up run")
    parser.add_argument("--skip-sweep", action="store_true")
    parser.add_argument("--only-speed", action="store_true")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument(
        "--looks", nargs="+", choices=list(PRESET_LOOKS), help="the looks scored (default all)"
    )
    parser.add_argument("--centre-fit", action="store_true", help="detect with `images detect --centre-fit`")
    args = parser.parse_args()
    config, particles = bed(args.frames)
    if not args.only_speed:
        for name, make in PRESET_LOOKS.items():
            if args.looks is None or name in args.looks:
                evaluate(name, make(), config, particles, args.workers, args.centre_fit)
        if not args.skip_sweep:
            sweep(config, particles, args.workers)
    if not args.skip_speed:
        speed(config, particles, args.workers, args.steady, args.looks)


if __name__ == "__main__":
    main()
