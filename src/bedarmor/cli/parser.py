"""The `bedarmor` command line: its subcommands, options and their checks (`build_parser`)."""

import argparse
import math
from pathlib import Path

from bedarmor.cli import commands
from bedarmor.dem.settings import PRESETS
from bedarmor.physics import D_LARGE, D_SMALL


def add_calibration(p):
    p.add_argument("--px-per-mm", type=positive, required=True, help="image scale [px/mm]")
    p.add_argument(
        "--bottom-row",
        type=float,
        help="image row of the channel bottom z = 0 [px] (default: the image's bottom edge)",
    )
    p.add_argument("--x0", type=float, default=0.0, help="streamwise position of column 0 [m]")


def add_grain_diameters(p, small=True):
    """--d-small and --d-large: the grains' true diameters [m], the paper's by default."""
    if small:
        p.add_argument(
            "--d-small",
            type=positive,
            default=D_SMALL,
            help=f"the small grains' true diameter [m] (default {D_SMALL:g}, the paper's)",
        )
    p.add_argument(
        "--d-large",
        type=positive,
        default=D_LARGE,
        help=f"the large grains' true diameter [m] (default {D_LARGE:g}, the paper's)",
    )


def add_model_diffusivity(p):
    """--diffusivity and --ratio of a calibrated model (`model calibrate`, `experiment`)."""
    p.add_argument(
        "--diffusivity",
        choices=("ratio", "msd"),
        default="ratio",
        help="the model's D_r from the bed-load ratio S_rn/D_rn (default, the paper's 318) or from the "
        "measured MSD",
    )
    p.add_argument("--ratio", type=positive, help="S_rn/D_rn for --diffusivity ratio (default 318)")


def add_times(p):
    p.add_argument(
        "--fps", type=positive, default=24.0, help="frame rate [1/s] (default 24, the paper's camera)"
    )
    p.add_argument("--times", type=Path, help="text/CSV file with one time [s] per frame")


def whole_number(text, least):
    """int(text), refused by argparse unless a whole number of at least `least`."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} must be a whole number") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least {least}")
    return value


def positive_int(text):
    """A whole number of at least 1 (argparse type)."""
    return whole_number(text, 1)


def non_negative_int(text):
    """A whole number of at least 0 (argparse type)."""
    return whole_number(text, 0)


def non_negative(text):
    """A finite number >= 0 (argparse type)."""
    value = float(text)
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a number at least 0")
    return value


def output_folder(text):
    """A folder to write (argparse type): an empty name is refused (Path("") is the working folder, so an
    unset shell variable wrote a whole reproduction there)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty name; give the folder to write")
    return Path(text)


def output_file(text):
    """A file to write, in a folder that exists (argparse type): outputs never create folders
    (`fileio.writable`)."""
    from bedarmor.errors import InputError
    from bedarmor.fileio import writable

    if Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; give a file name")
    try:
        return writable(text)
    except InputError as err:
        raise argparse.ArgumentTypeError(str(err).rstrip(".")) from None


def positive(text):
    value = float(text)
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def build_parser():
    parser = argparse.ArgumentParser(
        prog="bedarmor", description="River-bed armoring as granular segregation."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    model = sub.add_parser("model", help="the continuum segregation model").add_subparsers(
        dest="action", required=True
    )
    p = model.add_parser(
        "run",
        help="solve Eq. 1 for a TOML config",
        epilog=commands._keys_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", type=Path)
    p.add_argument("-o", "--output", type=output_file, required=True, help="NetCDF file for phi_l(t, z)")
    p.set_defaults(func=commands.cmd_model_run)
    p = model.add_parser("fit", help="fit D_r (and S_rn/D_rn) to a measured armor series")
    p.add_argument("config", type=Path, help="TOML config; its D_r (or ratio) is the starting guess")
    p.add_argument("series", type=Path, help="CSV with columns t and the quantity (s and m with [scales])")
    p.add_argument("--quantity", choices=("z_i", "thickness"), default="z_i")
    p.add_argument("-o", "--output", type=output_file, help="CSV for the estimate")
    p.set_defaults(func=commands.cmd_model_fit)

    p = model.add_parser("calibrate", help="a model config from a source's measured kinematics (and field)")
    p.add_argument("kinematics", type=Path, help="output folder of `bedarmor analyze kinematics`")
    p.add_argument(
        "--field",
        type=Path,
        help="the source's ConcentrationField: phi0 from its first time, t_end from its span",
    )
    p.add_argument("-o", "--output", type=output_file, required=True, help="model config (TOML) to write")
    add_model_diffusivity(p)
    p.add_argument(
        "--length", type=positive, default=1.068, help="L [m]: only sets the time unit (default 1.068)"
    )
    p.add_argument("--duration", type=positive, help="t_end [s] (default: the field's span, else 60)")
    p.set_defaults(func=commands.cmd_model_calibrate)

    p = model.add_parser(
        "score",
        help="a predicted armor series against the measured one: RMS, skill against trivial references",
        description="skill = 1 - MSE(prediction) / MSE(reference) against no armor, straight growth to the "
        "measured end and every --reference, with one-sided 95 % bounds (Diebold-Mariano, Newey-West); "
        "the verdict (docs/parameters.md, round 4) is yes, NO or not judged.",
    )
    p.add_argument("predicted", type=Path, help="CSV with columns t and the thickness (the prediction)")
    p.add_argument("measured", type=Path, help="CSV with columns t and the thickness (the source)")
    p.add_argument("--column", default="thickness", help="the thickness column of both (default thickness)")
    p.add_argument("--reference", type=Path, action="append", help="another prediction to beat (repeatable)")
    p.add_argument(
        "--unit", type=positive, default=D_SMALL, help="unit of RMS and end gap (default d_s in m)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the power's simulations (default 0)")
    p.add_argument("-o", "--output", type=output_file, help="JSON of the score and its verdict")
    p.set_defaults(func=commands.cmd_model_score)

    p = model.add_parser(
        "predict",
        help="the model at a drive never run, from laws fitted to a study's kinematics",
        description="Laws across a joined `bedarmor dem study` (q and <u_x> in proportion to u_top; beta and "
        "z_c straight lines in u_top; creep diffusivity independent of the drive; the seeds' scatter their "
        "error) give the model config at --u-top, its armor series (MODEL.armor.csv) and the band of the "
        "laws' errors (MODEL.band.csv).",
    )
    p.add_argument("study", type=Path, help="a joined study folder (numbers.csv, runs/*/joined/)")
    drive = p.add_mutually_exclusive_group(required=True)
    drive.add_argument("--u-top", type=float, help="the drive: the top layer's speed [m/s]")
    drive.add_argument(
        "--shields",
        type=float,
        help="the drive as tau*_s / tau*_cs (2.7-4.7): the u_top whose bed surface moves at Table S1's U_sf",
    )
    p.add_argument(
        "-o", "--output", type=output_file, required=True, help="model TOML (armor and band CSV beside it)"
    )
    p.add_argument("--extrapolate", action="store_true", help="allow a drive outside the study's speeds")
    p.add_argument("--seed", type=int, default=0, help="seed of the band's parameter draws (default 0)")
    p.set_defaults(func=commands.cmd_model_predict)

    analyze = sub.add_parser(
        "analyze", help="measurements on any source: concentration, armor, kinematics"
    ).add_subparsers(dest="action", required=True)
    p = analyze.add_parser("armor", help="armor top, interface, thickness, J/A and J/J(0) of a field")
    p.add_argument(
        "field", type=Path, help="NetCDF ConcentrationField phi_l(t, z), or a CSV with columns t, z, phi_l"
    )
    p.add_argument("-o", "--output", type=output_file, required=True, help="CSV of the metrics")
    p.add_argument("--z-s", type=positive, help="surface elevation (units of z); default: the field's z_s")
    p.add_argument("--smooth", type=positive, help="running-mean window on z_sa and z_i (units of t)")
    p.add_argument("--t-adv", type=positive, help="advection time h_bl/(a U_sf) for t/t_adv (units of t)")
    p.set_defaults(func=commands.cmd_analyze_armor)

    p = analyze.add_parser(
        "stages",
        help="does an armor series grow in two stages? (onset-aware test with its p-value and power)",
        description="The two-stage rule of docs/parameters.md (round 4) on any armor series: two joined "
        "lines after an onset against a relaxation, a power law and a line (each with an onset), its "
        "p-value simulated at the series' own noise, and its power on the paper's shape; the verdict is "
        "yes, NO or not judged (with the seeds or run length that would decide it).",
    )
    p.add_argument(
        "armor", type=Path, help="CSV with columns t and the thickness (as `analyze armor` writes)"
    )
    p.add_argument("--column", default="thickness", help="the column to test (default thickness)")
    p.add_argument(
        "-o", "--output", type=output_file, help="JSON of the result (verdict, rates, p-value, power)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the simulations (default 0)")
    p.add_argument("--simulations", type=positive_int, default=200, help="simulations each for p and power")
    p.set_defaults(func=commands.cmd_analyze_stages)
    p = analyze.add_parser("concentration", help="phi_l(t, z) and packing C(t, z) of a ParticleTable")
    p.add_argument("particles", type=Path, help="ParticleTable (Parquet or CSV)")
    p.add_argument("-o", "--output", type=output_file, required=True, help="NetCDF ConcentrationField")
    p.add_argument("--dz", type=positive, default=2.5e-4, help="bin height [m] (default 2.5e-4)")
    p.add_argument("--slice-y", type=float, help="cut 3-D particles by a virtual laser sheet at y [m]")
    p.add_argument(
        "--volumetric", action="store_true", help="3-D sphere volumes per slab instead of disk areas"
    )
    p.add_argument(
        "--width", type=positive, help="streamwise width averaged over [m] (default: the particles' extent)"
    )
    p.add_argument("--z-range", type=float, nargs=2, metavar=("Z_MIN", "Z_MAX"), help="binned span [m]")
    p.add_argument("--time-bin", type=positive, help="average over consecutive time bins of this width [s]")
    p.add_argument(
        "--threshold", type=positive, help="assign species by diameter: large above this [m] (paper: 1.38e-3)"
    )
    p.add_argument(
        "--no-cut-correction",
        dest="cut_correction",
        action="store_false",
        help="image detections: do not correct phi_l for large cuts classified small (applied by default "
        "when the threshold is at or above d_s)",
    )
    p.set_defaults(func=commands.cmd_analyze_concentration)
    p = analyze.add_parser(
        "kinematics", help="velocity profiles, Z_CM separation and q, MSD by depth, beta and z_c"
    )
    p.add_argument("tracks", type=Path, help="ParticleTable with 'particle' track ids (Parquet or CSV)")
    p.add_argument("-o", "--output", type=output_folder, required=True, help="output folder")
    p.add_argument(
        "--dz", type=positive, help="profile bin height [m] (default d_s/2: 7.5e-4 for the paper's)"
    )
    p.add_argument(
        "--depth-step", type=positive, help="MSD depth-bin height [m] (default d_s: 1.5e-3 for the paper's)"
    )
    p.add_argument(
        "--max-lag", type=positive_int, default=100, help="largest MSD lag in frames (default 100)"
    )
    p.add_argument(
        "--q-window",
        type=float,
        nargs=2,
        metavar=("T0", "T1"),
        help="time window of the q fit [s] (default: first quarter)",
    )
    p.add_argument(
        "--z-s",
        type=positive,
        help="the bed's top [m] (default: a driving layer's base where the table has `driven` grains, "
        "else where the packing crosses half its saturated value)",
    )
    p.add_argument(
        "--profile-start",
        type=float,
        help="velocity profiles from this time on [s] (default: the whole record; the reproduction "
        "takes a DEM run's second half)",
    )
    p.add_argument(
        "--msd-window",
        type=float,
        nargs=2,
        metavar=("T0", "T1"),
        help="time window of the MSD by depth and the bed-load Pe [s] (default: the whole record; the "
        "reproduction takes a DEM run's first 12 s)",
    )
    p.add_argument("--threshold", type=positive, help="assign species by diameter: large above this [m]")
    add_grain_diameters(p)
    p.set_defaults(func=commands.cmd_analyze_kinematics)

    dem = sub.add_parser("dem", help="the DEM of a sheared bidisperse bed, on LAMMPS").add_subparsers(
        dest="action", required=True
    )
    p = dem.add_parser(
        "run",
        help="insert, settle and shear a bed in-process (mpirun -np N for N ranks)",
        epilog=commands._dem_keys_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", type=Path, nargs="?", help="TOML file with a [dem] table (over the preset)")
    p.add_argument("--preset", choices=PRESETS, help="start from a preset (default: small without a config)")
    p.add_argument("--out", type=output_folder, required=True, help="output folder")
    p.add_argument("--resume", action="store_true", help="continue a killed run from its last restart file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=commands.cmd_dem_run)
    p = dem.add_parser("deck", help="write a standalone LAMMPS input + data file (lmp -in in.bedarmor)")
    p.add_argument("config", type=Path, nargs="?", help="TOML file with a [dem] table (over the preset)")
    p.add_argument("--preset", choices=PRESETS)
    p.add_argument("-o", "--output", type=output_folder, required=True, help="output folder")
    p.set_defaults(func=commands.cmd_dem_deck)
    p = dem.add_parser(
        "measure",
        help="measure a DEM run folder exactly as the reproduction does (sheets, one top, kinematics, model)",
    )
    p.add_argument("run", type=Path, help="a `bedarmor dem run` output folder")
    p.set_defaults(func=commands.cmd_dem_measure)
    p = dem.add_parser(
        "study",
        help="a set of runs (speeds x seeds) in legs under a wall-time budget, measured, carried, joined",
        description=(
            "Shear a study's unfinished runs for one leg, measure each leg with the package's "
            "functions, keep what --resume needs in OUT/runs/NAME/carry (commit OUT/runs to move the "
            "study to another machine), and join and judge when all have ended. SPEC.toml: [study] "
            "preset, speeds = [...], seeds = [...]; [dem] overrides."
        ),
    )
    p.add_argument("spec", type=Path, help="the study spec (TOML)")
    p.add_argument("--out", type=output_folder, required=True, help="the study folder")
    p.add_argument("--budget", help="wall time for this call, e.g. 90m or 2h (default: run to the end)")
    p.add_argument(
        "--leg",
        help="longest leg, e.g. 45m: within the budget each leg ends, is measured and carried after this "
        "(a machine that goes down loses at most one leg; default: one leg a budget)",
    )
    p.add_argument("--only", help="one run of the study (a cluster job array: one run per task)")
    p.add_argument("--list", action="store_true", help="print the study's run names and stop")
    p.add_argument("--join", action="store_true", help="join and judge the measured legs now")
    p.add_argument(
        "--measure",
        action="store_true",
        help="measure and carry what the runs wrote since their last leg, without shearing (before the "
        "scratch folders are lost)",
    )
    p.add_argument(
        "--adopt",
        nargs="+",
        type=Path,
        metavar="FOLDER",
        help="take runs sheared elsewhere into the study (a run's kept folder: legs.json and carry/, e.g. "
        "another study's runs/NAME), as the study's run of the same speed and seed; then stop",
    )
    p.add_argument("--serial", action="store_true", help="one run after another (default: side by side)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=commands.cmd_dem_study)
    p = dem.add_parser("read-dumps", help="a deck's text dumps as a ParticleTable (Parquet)")
    p.add_argument("deck_dir", type=Path)
    p.add_argument("-o", "--output", type=output_file, required=True)
    p.set_defaults(func=commands.cmd_dem_read_dumps)

    images = sub.add_parser("images", help="the laser-sheet image pipeline").add_subparsers(
        dest="action", required=True
    )
    p = images.add_parser("render", help="synthetic laser-sheet frames of 3-D particles, with ground truth")
    p.add_argument("particles", type=Path, help="3-D ParticleTable (with y), e.g. a DEM run's frames")
    p.add_argument("-o", "--output", type=output_folder, required=True, help="output folder")
    p.add_argument("--y0", type=float, required=True, help="sheet position [m]")
    p.add_argument(
        "--thickness",
        type=non_negative,
        help="sheet thickness [m] (default 0; for the index-matched look the paper's d/10, 1.5e-4)",
    )
    p.add_argument(
        "--shape",
        type=positive_int,
        nargs=2,
        default=[600, 1200],
        metavar=("ROWS", "COLS"),
        help="frame size [px]",
    )
    p.add_argument(
        "--look",
        choices=("clean", "realistic", "hard", "noisy", "index-matched"),
        default="realistic",
        help="the camera's optics and noise (index-matched: a real index-matched bed's, with partial cuts)",
    )
    p.add_argument("--x-period", type=positive, help="periodic cell length [m] to tile in x")
    p.add_argument("--seed", type=int, default=0)
    add_calibration(p)
    p.set_defaults(func=commands.cmd_images_render)
    p = images.add_parser("detect", help="detect and classify grains in frames")
    p.add_argument("frames", type=Path, nargs="+", help="a TIFF stack, a video, or image files")
    p.add_argument(
        "-o", "--output", type=output_file, required=True, help="Parquet ParticleTable of detections"
    )
    add_calibration(p)
    add_times(p)
    p.add_argument(
        "--threshold",
        type=positive,
        help="species threshold on apparent diameter [m] (default d_s + 3 x 0.4 px; the paper: 1.38e-3)",
    )
    p.add_argument("--workers", type=positive_int, default=2, help="local processes (default 2)")
    p.add_argument("--chunk", type=positive_int, default=32, help="frames per resumable chunk (default 32)")
    p.add_argument("--scheduler", help="dask.distributed scheduler address (e.g. tcp://host:8786)")
    add_grain_diameters(p)
    p.add_argument(
        "--centre-fit",
        action="store_true",
        help="also fit each centre to the grain's whole edge: smaller centre errors on noisy, "
        "low-contrast frames (index-matched beds), about three times the time",
    )
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=commands.cmd_images_detect)
    p = images.add_parser("track", help="link detections into tracks (trackpy, channel-flow predictor)")
    p.add_argument("detections", type=Path)
    p.add_argument("-o", "--output", type=output_file, required=True)
    p.add_argument("--search-range", type=positive, default=8.0, help="search radius after prediction [px]")
    p.add_argument("--profile", type=Path, help="u_x(z) CSV from `images velocity` for the first prediction")
    p.add_argument(
        "--memory", type=non_negative_int, default=0, help="frames a grain may vanish and keep its id"
    )
    p.set_defaults(func=commands.cmd_images_track)
    p = images.add_parser("overlay", help="draw every detection on its frame (PNG, and MP4 with --video)")
    p.add_argument("frames", type=Path, nargs="+", help="the frames the detections came from")
    p.add_argument("--detections", type=Path, required=True, help="detections or tracks (Parquet)")
    p.add_argument("-o", "--output", type=output_folder, required=True, help="output folder")
    p.add_argument("--video", action="store_true", help="also write overlay.mp4 (PyAV)")
    p.add_argument("--fps", type=positive, default=24.0, help="video frame rate (default 24)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=commands.cmd_images_overlay)
    p = images.add_parser("velocity", help="u_x(z) by row-wise cross-correlation of successive frames")
    p.add_argument("frames", type=Path, nargs="+")
    p.add_argument("-o", "--output", type=output_file, required=True, help="CSV with z [m], u_x [m/s]")
    add_calibration(p)
    add_times(p)
    p.add_argument(
        "--detections",
        type=Path,
        help="correlate binary images of these detections (the paper's way) instead of grain maps",
    )
    p.add_argument("--max-shift", type=int, help="largest displacement searched [px]")
    p.add_argument(
        "--estimator",
        choices=("centroid", "peak"),
        default="centroid",
        help="the correlation peak's centroid above a quarter of its height (default: the mean "
        "displacement) or its sub-pixel maximum (the mode; less pulled towards zero by a static "
        "pattern in grain maps, e.g. fixed stripes, at a few px/mm)",
    )
    add_grain_diameters(p, small=False)
    p.set_defaults(func=commands.cmd_images_velocity)

    p = sub.add_parser(
        "experiment",
        help="frames -> detect, velocity, track, concentration, armor, kinematics, calibrated model, report",
    )
    p.add_argument("frames", type=Path, nargs="+", help="a TIFF stack, a video, or image files (time order)")
    p.add_argument("-o", "--output", type=output_folder, required=True, help="experiment folder (resumable)")
    add_calibration(p)
    p.add_argument(
        "--fps", type=positive, default=24.0, help="frame rate [1/s] (default 24, the paper's camera)"
    )
    p.add_argument(
        "--threshold",
        type=positive,
        help="species threshold on apparent diameter [m] (default d_s + 3 x 0.4 px)",
    )
    p.add_argument("--search-range", type=positive, default=8.0, help="tracking radius after prediction [px]")
    p.add_argument("--dz", type=positive, help="concentration and profile bins [m] (default d_s/2)")
    add_grain_diameters(p)
    p.add_argument("--time-bin", type=positive, help="phi_l(z, t) averaging window [s] (default 10 frames)")
    add_model_diffusivity(p)
    p.add_argument("--workers", type=positive_int, default=2, help="detection processes (default 2)")
    p.add_argument(
        "--fresh", action="store_true", help="first remove an earlier experiment's outputs from -o"
    )
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=commands.cmd_experiment)

    p = sub.add_parser("reproduce", help="reproduce the paper's findings into a report")
    p.add_argument(
        "--out", type=output_folder, default=Path("results"), help="output folder (default results/)"
    )
    p.add_argument(
        "--scale",
        choices=("small", "column", "paper", "tiny"),
        default="small",
        help="small: minutes on 2 cores (default); column: the paper's depth and width, 1/8 of its length, "
        "60 s (hours; resumable); paper: the paper's sizes (days; resumable); tiny: a smoke test",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument(
        "--fresh",
        action="store_true",
        help="first remove what an earlier reproduction wrote into --out (needed when its inputs differ)",
    )
    p.set_defaults(func=commands.cmd_reproduce)

    p = sub.add_parser("scale", help="field-scale armoring time t_adv = h_bl / (a U_sf)")
    p.add_argument("--d", type=positive, default=0.01, help="grain diameter [m] (default 0.01)")
    p.add_argument("--u-sf", type=positive, default=0.01, help="surface grain velocity [m/s] (default 0.01)")
    p.add_argument("--a", type=positive, default=1e-3, help="<u_z,l>/U_sf (default 1e-3)")
    p.add_argument(
        "--h-bl", type=positive, nargs="+", default=[3.0, 5.0], help="bed-load thickness in grain diameters"
    )
    p.set_defaults(func=commands.cmd_scale)
    return parser
