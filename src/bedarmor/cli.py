"""The `bedarmor` command: model, analyze, reproduce, scale.

Any wrong input is reported as one sentence on stderr with exit status 2, never a traceback.
"""

import argparse
import math
import os
import sys
from pathlib import Path

from bedarmor.dem.settings import PRESETS
from bedarmor.errors import InputError, brief
from bedarmor.fileio import one_writer
from bedarmor.physics import D_LARGE, D_SMALL


def _keys_help(sections=None):
    """The config keys of `model run` (or of `sections`: {name: keys}), for --help."""
    if sections is None:
        from bedarmor.continuum.keys import SECTIONS as sections
    lines = ["config keys (TOML):"]
    for section, keys in sections.items():
        lines.append(
            f"  [{section}]" + ("  (optional: gives t in s and z in m)" if section == "scales" else "")
        )
        for name, key in keys.items():
            default = "" if key.default is None else f" (default {key.default})"
            lines.append(f"    {name}: {key.help}{default}{' [required]' if key.required else ''}")
    return "\n".join(lines)


def _dem_keys_help():
    """The [dem] keys of `dem run` and `dem deck` (a preset gives the required ones), for --help."""
    from bedarmor.dem.settings import DEM_KEYS

    return _keys_help({"dem": DEM_KEYS})


def cmd_model_run(args):
    from bedarmor.continuum.model import write_run
    from bedarmor.continuum.settings import load_config

    sizes = write_run(load_config(args.config), args.output)
    print(f"wrote {args.output}: phi_l on {sizes['t']} times x {sizes['z']} cells")


def cmd_model_fit(args):
    from bedarmor.continuum.fit import fit_diffusivity, read_series
    from bedarmor.continuum.settings import load_config

    config = load_config(args.config)
    t, values = read_series(args.series, args.quantity)
    result = fit_diffusivity(config, t, values, quantity=args.quantity)
    print(
        f"D_r = {result.D_r:.6g} +- {result.D_r_stderr:.2g}   S_rn/D_rn = {result.ratio:.6g} +- "
        f"{result.ratio_stderr:.2g}   "
        f"(rms residual {result.rms_residual:.3g}, {result.n_points} points)"
    )
    if args.output:
        import pandas as pd

        pd.DataFrame([result.as_dict()]).to_csv(args.output, index=False)


def cmd_model_calibrate(args):
    from bedarmor.continuum.calibrate import calibrate, write_calibrated
    from bedarmor.report.kinematics import read_kinematics

    config = calibrate(
        read_kinematics(args.kinematics),
        field=args.field,
        diffusivity=args.diffusivity,
        ratio=args.ratio,
        length=args.length,
        duration=args.duration,
    )
    write_calibrated(config, args.output)
    m = config.model
    print(
        f"wrote {args.output}: beta_hat = {m.beta_hat:.3g}, z_c_hat = {m.z_c_hat:.3g}, S_r = {m.S_r:.3g}, "
        f"D_r = {m.D_r:.3g} ({config.notes['diffusivity']}); run it with: bedarmor model run {args.output}"
    )


def cmd_analyze_armor(args):
    from bedarmor.measure.armor import armor_metrics
    from bedarmor.measure.field import read_field

    field = read_field(args.field)
    t_adv = args.t_adv if args.t_adv is not None else field.attrs.get("t_adv")
    metrics = armor_metrics(field, z_s=args.z_s, smooth=args.smooth, t_adv=t_adv)
    metrics.to_csv(args.output)
    print(f"wrote {args.output}: {len(metrics)} times; final thickness {metrics['thickness'].iloc[-1]:.4g}")


def write_json(result, path):
    """A command's result as JSON (NaN and inf as null), written whole or not at all."""
    import json

    from bedarmor.fileio import write_text_atomic

    def plain(value):
        if isinstance(value, dict):
            return {str(k): plain(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        if isinstance(value, float) or hasattr(value, "item"):
            value = float(value)
            return value if math.isfinite(value) else None
        return value

    write_text_atomic(path, json.dumps(plain(result), indent=2) + "\n")


def cmd_analyze_stages(args):
    from bedarmor.measure.stages import read_armor_series, stage_test

    series = read_armor_series(args.armor, args.column)
    result = stage_test(series.index, series.to_numpy(), seed=args.seed, n_sim=args.simulations)
    print(
        f"two stages: {result.verdict}{' (' + result.why + ')' if result.why else ''}; "
        f"onset {result.onset:.4g}, "
        f"rapid {result.rapid:.4g}, slow {result.slow:.4g} per unit of t, p = {result.p_value:.3f}, "
        f"power {result.power:.2f}"
    )
    if args.output:
        write_json(result.to_dict(), args.output)
        print(f"wrote {args.output}")


def cmd_model_score(args):
    from bedarmor.measure.score import score_prediction
    from bedarmor.measure.stages import read_armor_series

    predicted = read_armor_series(args.predicted, args.column)
    measured = read_armor_series(args.measured, args.column)
    references = {str(path): read_armor_series(path, args.column) for path in args.reference or []}
    score = score_prediction(predicted, measured, references, scale=args.unit, seed=args.seed)
    skills = ", ".join(
        f"{name} {s['skill']:.2f} ({s['lower']:.2f} to {s['upper']:.2f})"
        for name, s in score["skill"].items()
    )
    print(
        f"score: {score['verdict']}{' (' + score['why'] + ')' if score['why'] else ''}; "
        f"RMS {score['rms']:.3g}, "
        f"end gap {score['end_gap']:+.3g} (units of {args.unit:g}); skill against {skills}"
    )
    if args.output:
        write_json({k: v for k, v in score.items() if k != "simulated"}, args.output)
        print(f"wrote {args.output}")


def cmd_model_predict(args):
    from bedarmor.continuum.calibrate import write_calibrated
    from bedarmor.continuum.predict import drive_for_shields, predict_model, study_laws

    config, metrics, band = predict_model(
        args.study, args.u_top, shields=args.shields, extrapolate=args.extrapolate, seed=args.seed
    )
    u_top = args.u_top if args.shields is None else drive_for_shields(study_laws(args.study), args.shields)[0]
    write_calibrated(config, args.output)
    armor, band_path = args.output.with_suffix(".armor.csv"), args.output.with_suffix(".band.csv")
    metrics.to_csv(armor)
    band.to_csv(band_path)
    note = " (extrapolated beyond the study's speeds)" if "extrapolated" in config.notes else ""
    print(
        f"wrote {args.output}, {armor.name} and {band_path.name}: u_top = {u_top:.4g} m/s{note}; armor "
        f"{metrics['thickness'].iloc[-1] * 1e3:.3g} mm at {metrics.index[-1]:.0f} s (band "
        f"{band['thickness_low'].iloc[-1] * 1e3:.3g}-{band['thickness_high'].iloc[-1] * 1e3:.3g} mm)"
    )


def cmd_analyze_concentration(args):
    from bedarmor.measure.concentration import concentration_field
    from bedarmor.measure.particles import read_particles
    from bedarmor.measure.stereology import applicable_cut_threshold

    table = read_particles(args.particles, threshold=args.threshold)
    z_range = tuple(args.z_range) if args.z_range else None
    cut_threshold, why = (
        applicable_cut_threshold(table.attrs, args.threshold) if args.cut_correction else (None, "")
    )
    if args.cut_correction and "species_threshold" in table.attrs and cut_threshold is None:
        print(f"note: {why}.", file=sys.stderr)
    field = concentration_field(
        table,
        args.dz,
        z_range=z_range,
        width=args.width,
        volumetric=args.volumetric,
        slice_y=args.slice_y,
        cut_threshold=cut_threshold,
    )
    if args.time_bin:
        from bedarmor.measure.concentration import bin_time

        field = bin_time(field, args.time_bin).assign_attrs(field.attrs)
    field.to_netcdf(args.output)
    z_s = field.attrs.get("z_s", float("nan"))
    print(
        f"wrote {args.output}: phi_l on {field.sizes['t']} times x {field.sizes['z']} bins "
        f"({field.attrs['mode']}); the bed's top z_s = {z_s:.4g} m "
        f"({field.attrs.get('top_method', 'not found')})"
    )


def cmd_analyze_kinematics(args):
    from bedarmor.errors import check_grain_diameters
    from bedarmor.measure import kinematics
    from bedarmor.measure.particles import read_particles
    from bedarmor.report.kinematics import write_kinematics

    check_grain_diameters(args.d_small, args.d_large)
    dz = args.dz or args.d_small / 2
    tracks = read_particles(args.tracks, threshold=args.threshold)
    result = kinematics.analyze(
        tracks,
        args.z_s,
        dz=dz,
        depth_step=args.depth_step or args.d_small,
        max_lag=args.max_lag,
        q_window=tuple(args.q_window) if args.q_window else None,
        profile_start=args.profile_start,
        d_large=args.d_large,
        msd_window=tuple(args.msd_window) if args.msd_window else None,
    )
    write_kinematics(result, args.output)
    summary = result.summary()
    fit = (
        f"beta H = {summary['beta_hat']:.3g}, z_c = {summary['z_c']:.4g} m"
        if summary["fit_accepted"]
        else f"no accepted velocity fit ({summary['fit_why']})"
    )
    print(
        f"wrote {args.output}: top z_s = {summary['z_s']:.4g} m ({result.top_method}), "
        f"q = {summary['q']:.3g} +- "
        f"{summary['q_stderr']:.2g} m/s, {fit}, MSD at {summary['n_depths']} depths"
    )


def dem_settings(args):
    from bedarmor.dem.settings import load_dem_config

    config = load_dem_config(args.config, args.preset)
    print(
        f"Rayleigh time of the small grains {config.rayleigh_time:.3g} s; dt = {config.timestep:.3g} s "
        f"= {config.timestep / config.rayleigh_time:.3f} of it",
        file=sys.stderr,
    )
    return config


def cmd_dem_run(args):
    from bedarmor.dem.run import run_dem

    out = run_dem(dem_settings(args), args.out, resume=args.resume, progress=not args.quiet)
    print(f"wrote {out}: particles/, thermo.csv, settle.json, restart/")


def cmd_dem_study(args):
    from bedarmor.report.study import check_spec_file, load_study, study_status

    spec = load_study(args.spec)
    if args.list:
        print("\n".join(spec.runs()))
        return
    check_spec_file(args.spec, args.out)
    with one_writer(args.out):
        study_call(args, spec)
    print("\n".join(study_status(spec, args.out)))


def study_call(args, spec):
    """What one `dem study` call does to its folder (adopt, measure, join or a leg), under its lock."""
    from bedarmor.report.study import adopt_runs, join_study, measure_study, parse_budget, run_study

    if args.adopt:
        for name, folder in adopt_runs(spec, args.out, args.adopt).items():
            print(f"adopted {folder} as the study's run {name}")
    elif args.measure:
        measure_study(spec, args.out)
    elif args.join:
        join_study(spec, args.out)
    else:
        budget = parse_budget(args.budget) if args.budget else None
        run_study(
            spec, args.out, budget=budget, only=args.only, progress=not args.quiet, parallel=not args.serial
        )


def cmd_dem_measure(args):
    from bedarmor.dem.settings import load_dem_config
    from bedarmor.report.dem import analyze_run

    config_file = args.run / "config.toml"
    if not config_file.exists():
        raise InputError(
            f"{str(args.run)!r} holds no DEM run (no config.toml); give a `bedarmor dem run` folder."
        )
    numbers = analyze_run(args.run, load_dem_config(config_file))[0]
    print(
        f"wrote {args.run}/measurements.json, phi_l.nc, armor.csv, kinematics/: top {numbers['z_s']:.4g} m, "
        f"armor {numbers['thickness_end'] * 1e3:.2f} mm at the end, calibrated-model RMS "
        f"{numbers['calibrated_rms']:.2f} d_s"
    )


def cmd_dem_deck(args):
    from bedarmor.dem.deck import write_deck

    path = write_deck(dem_settings(args), args.output)
    print(
        f"wrote {path} and {path.parent / 'bed.data'}; run it with: lmp -in {path.name} (from {path.parent})"
    )


def cmd_dem_read_dumps(args):
    from bedarmor.dem.run import read_dumps

    table = read_dumps(args.deck_dir)
    table.to_parquet(args.output, index=False)
    print(f"wrote {args.output}: {len(table)} rows, {table['frame'].nunique()} frames")


def calibration_of(args, rows):
    """The calibration of the command line; --bottom-row defaults to the image's bottom edge."""
    from bedarmor.imaging.calibration import Calibration

    bottom = args.bottom_row if args.bottom_row is not None else rows - 0.5
    return Calibration(args.px_per_mm, bottom, args.x0)


def cmd_images_render(args):
    from bedarmor.imaging.frames_io import write_rendering
    from bedarmor.measure.particles import read_particles

    particles = read_particles(args.particles)
    out = write_rendering(
        particles,
        args.output,
        args.y0,
        calibration_of(args, args.shape[0]),
        tuple(args.shape),
        args.look,
        thickness=args.thickness,
        x_period=args.x_period,
        seed=args.seed,
    )
    print(f"wrote {out}: frames/*.tif (16-bit), truth.parquet, times.csv, calibration.json")


def cmd_images_detect(args):
    from bedarmor.imaging.frames import FrameSource, frame_times
    from bedarmor.imaging.pipeline import detect_record

    source = FrameSource(args.frames)
    times = frame_times(len(source), args.fps, args.times)
    table = detect_record(
        source,
        calibration_of(args, source.first().shape[0]),
        times,
        args.output,
        threshold=args.threshold,
        workers=args.workers,
        chunk=args.chunk,
        scheduler=args.scheduler,
        progress=not args.quiet,
        d_small=args.d_small,
        d_large=args.d_large,
    )
    print(f"wrote {args.output}: {len(table)} grains in {table['frame'].nunique()} frames")


def cmd_images_track(args):
    from bedarmor.imaging.motion import read_profile, track_detections
    from bedarmor.measure.particles import read_particles

    detections = read_particles(args.detections)
    profile = read_profile(args.profile) if args.profile else None
    tracks = track_detections(detections, args.search_range, profile, memory=args.memory)
    tracks.to_parquet(args.output, index=False)
    lengths = tracks.groupby("particle").size()
    print(f"wrote {args.output}: {lengths.size} tracks, median length {lengths.median():.0f} frames")


def cmd_images_velocity(args):
    from bedarmor.imaging.frames import FrameSource, frame_times
    from bedarmor.imaging.motion import record_velocity_profile

    source = FrameSource(args.frames)
    times = frame_times(len(source), args.fps, args.times)
    profile = record_velocity_profile(
        source,
        times,
        calibration_of(args, source.first().shape[0]),
        detections=args.detections,
        max_shift=args.max_shift,
        d_large=args.d_large,
        estimator=args.estimator,
    )
    profile.to_csv(args.output)
    print(
        f"wrote {args.output}: u_x at {profile['u_x'].notna().sum()} rows; max {profile['u_x'].max():.3g} m/s"
    )


def cmd_images_overlay(args):
    from bedarmor.imaging.frames import FrameSource
    from bedarmor.imaging.overlay import write_overlays
    from bedarmor.measure.particles import read_particles

    written = write_overlays(
        FrameSource(args.frames),
        read_particles(args.detections),
        args.output,
        video=args.video,
        fps=args.fps,
        progress=not args.quiet,
    )
    print(f"wrote {len(written)} files to {args.output}")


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


def cmd_experiment(args):
    from bedarmor.report.experiment import ExperimentSettings, run_experiment

    settings = ExperimentSettings(
        px_per_mm=args.px_per_mm,
        bottom_row=args.bottom_row,
        x0=args.x0,
        fps=args.fps,
        threshold=args.threshold,
        search_range=args.search_range,
        dz=args.dz,
        d_small=args.d_small,
        d_large=args.d_large,
        time_bin=args.time_bin,
        diffusivity=args.diffusivity,
        ratio=args.ratio,
        workers=args.workers,
    )
    with one_writer(args.output):
        summary = run_experiment(args.frames, args.output, settings, fresh=args.fresh, quiet=args.quiet)
    print(
        f"wrote {args.output}/report.html: q = {summary['q'] * 1e3:.3g} mm/s, beta H = "
        f"{summary['beta_hat']:.3g}, Pe = {summary['Pe']:.3g}; model thickness RMS "
        f"{summary['thickness_rms'] * 1e3:.3g} mm"
    )


def cmd_reproduce(args):
    from bedarmor.report.reproduce import markdown_table, reproduce

    with one_writer(args.out):
        table = reproduce(args.out, scale=args.scale, progress=not args.quiet, fresh=args.fresh)
    if table is not None:
        print(markdown_table(table))
        print(f"report: {Path(args.out) / 'report.html'} and report.md")


def cmd_scale(args):
    from bedarmor import physics

    for n in args.h_bl:
        t = physics.advection_time(n * args.d, args.u_sf, args.a)
        print(f"h_bl = {n:g} d = {n * args.d:.3g} m: t_adv = {t:.4g} s = {t / 3600:.3g} h")


def positive_int(text):
    """A whole number of at least 1 (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} must be a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


def non_negative(text):
    """A finite number >= 0 (argparse type)."""
    value = float(text)
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a number at least 0")
    return value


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
        epilog=_keys_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", type=Path)
    p.add_argument("-o", "--output", type=Path, required=True, help="NetCDF file for phi_l(t, z)")
    p.set_defaults(func=cmd_model_run)
    p = model.add_parser("fit", help="fit D_r (and S_rn/D_rn) to a measured armor series")
    p.add_argument("config", type=Path, help="TOML config; its D_r (or ratio) is the starting guess")
    p.add_argument("series", type=Path, help="CSV with columns t and the quantity (s and m with [scales])")
    p.add_argument("--quantity", choices=("z_i", "thickness"), default="z_i")
    p.add_argument("-o", "--output", type=Path, help="CSV for the estimate")
    p.set_defaults(func=cmd_model_fit)

    p = model.add_parser("calibrate", help="a model config from a source's measured kinematics (and field)")
    p.add_argument("kinematics", type=Path, help="output folder of `bedarmor analyze kinematics`")
    p.add_argument(
        "--field",
        type=Path,
        help="the source's ConcentrationField: phi0 from its first time, t_end from its span",
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="model config (TOML) to write")
    add_model_diffusivity(p)
    p.add_argument(
        "--length", type=positive, default=1.068, help="L [m]: only sets the time unit (default 1.068)"
    )
    p.add_argument("--duration", type=positive, help="t_end [s] (default: the field's span, else 60)")
    p.set_defaults(func=cmd_model_calibrate)

    p = model.add_parser(
        "score",
        help="a predicted armor series against the measured one: RMS, skill against trivial references",
        description="skill = 1 - MSE(prediction) / MSE(reference) against no armor, straight growth to the "
        "measured end and every --reference, with one-sided 95 %% bounds (Diebold-Mariano, Newey-West); "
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
    p.add_argument("-o", "--output", type=Path, help="JSON of the score and its verdict")
    p.set_defaults(func=cmd_model_score)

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
        "-o", "--output", type=Path, required=True, help="model TOML (armor and band CSV beside it)"
    )
    p.add_argument("--extrapolate", action="store_true", help="allow a drive outside the study's speeds")
    p.add_argument("--seed", type=int, default=0, help="seed of the band's parameter draws (default 0)")
    p.set_defaults(func=cmd_model_predict)

    analyze = sub.add_parser(
        "analyze", help="measurements on any source: concentration, armor, kinematics"
    ).add_subparsers(dest="action", required=True)
    p = analyze.add_parser("armor", help="armor top, interface, thickness, J/A and J/J(0) of a field")
    p.add_argument("field", type=Path, help="NetCDF ConcentrationField with phi_l(t, z)")
    p.add_argument("-o", "--output", type=Path, required=True, help="CSV of the metrics")
    p.add_argument("--z-s", type=positive, help="surface elevation (units of z); default: the field's z_s")
    p.add_argument("--smooth", type=positive, help="running-mean window on z_sa and z_i (units of t)")
    p.add_argument("--t-adv", type=positive, help="advection time h_bl/(a U_sf) for t/t_adv (units of t)")
    p.set_defaults(func=cmd_analyze_armor)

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
    p.add_argument("-o", "--output", type=Path, help="JSON of the result (verdict, rates, p-value, power)")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulations (default 0)")
    p.add_argument("--simulations", type=positive_int, default=200, help="simulations each for p and power")
    p.set_defaults(func=cmd_analyze_stages)
    p = analyze.add_parser("concentration", help="phi_l(t, z) and packing C(t, z) of a ParticleTable")
    p.add_argument("particles", type=Path, help="ParticleTable (Parquet or CSV)")
    p.add_argument("-o", "--output", type=Path, required=True, help="NetCDF ConcentrationField")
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
    p.set_defaults(func=cmd_analyze_concentration)
    p = analyze.add_parser(
        "kinematics", help="velocity profiles, Z_CM separation and q, MSD by depth, beta and z_c"
    )
    p.add_argument("tracks", type=Path, help="ParticleTable with 'particle' track ids (Parquet or CSV)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output folder")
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
    p.set_defaults(func=cmd_analyze_kinematics)

    dem = sub.add_parser("dem", help="the DEM of a sheared bidisperse bed, on LAMMPS").add_subparsers(
        dest="action", required=True
    )
    p = dem.add_parser(
        "run",
        help="insert, settle and shear a bed in-process (mpirun -np N for N ranks)",
        epilog=_dem_keys_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", type=Path, nargs="?", help="TOML file with a [dem] table (over the preset)")
    p.add_argument("--preset", choices=PRESETS, help="start from a preset (default: small without a config)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--resume", action="store_true", help="continue a killed run from its last restart file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_dem_run)
    p = dem.add_parser("deck", help="write a standalone LAMMPS input + data file (lmp -in in.bedarmor)")
    p.add_argument("config", type=Path, nargs="?", help="TOML file with a [dem] table (over the preset)")
    p.add_argument("--preset", choices=PRESETS)
    p.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    p.set_defaults(func=cmd_dem_deck)
    p = dem.add_parser(
        "measure",
        help="measure a DEM run folder exactly as the reproduction does (sheets, one top, kinematics, model)",
    )
    p.add_argument("run", type=Path, help="a `bedarmor dem run` output folder")
    p.set_defaults(func=cmd_dem_measure)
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
    p.add_argument("--out", type=Path, required=True, help="the study folder")
    p.add_argument("--budget", help="wall time for this call, e.g. 90m or 2h (default: run to the end)")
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
    p.set_defaults(func=cmd_dem_study)
    p = dem.add_parser("read-dumps", help="a deck's text dumps as a ParticleTable (Parquet)")
    p.add_argument("deck_dir", type=Path)
    p.add_argument("-o", "--output", type=Path, required=True)
    p.set_defaults(func=cmd_dem_read_dumps)

    images = sub.add_parser("images", help="the laser-sheet image pipeline").add_subparsers(
        dest="action", required=True
    )
    p = images.add_parser("render", help="synthetic laser-sheet frames of 3-D particles, with ground truth")
    p.add_argument("particles", type=Path, help="3-D ParticleTable (with y), e.g. a DEM run's frames")
    p.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    p.add_argument("--y0", type=float, required=True, help="sheet position [m]")
    p.add_argument("--thickness", type=non_negative, default=0.0, help="sheet thickness [m] (default 0)")
    p.add_argument("--shape", type=int, nargs=2, default=[600, 1200], metavar=("ROWS", "COLS"))
    p.add_argument("--look", choices=("clean", "realistic", "hard"), default="realistic")
    p.add_argument("--x-period", type=positive, help="periodic cell length [m] to tile in x")
    p.add_argument("--seed", type=int, default=0)
    add_calibration(p)
    p.set_defaults(func=cmd_images_render)
    p = images.add_parser("detect", help="detect and classify grains in frames")
    p.add_argument("frames", type=Path, nargs="+", help="a TIFF stack, a video, or image files")
    p.add_argument("-o", "--output", type=Path, required=True, help="Parquet ParticleTable of detections")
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
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_images_detect)
    p = images.add_parser("track", help="link detections into tracks (trackpy, channel-flow predictor)")
    p.add_argument("detections", type=Path)
    p.add_argument("-o", "--output", type=Path, required=True)
    p.add_argument("--search-range", type=positive, default=8.0, help="search radius after prediction [px]")
    p.add_argument("--profile", type=Path, help="u_x(z) CSV from `images velocity` for the first prediction")
    p.add_argument("--memory", type=int, default=0, help="frames a grain may vanish and keep its id")
    p.set_defaults(func=cmd_images_track)
    p = images.add_parser("overlay", help="draw every detection on its frame (PNG, and MP4 with --video)")
    p.add_argument("frames", type=Path, nargs="+", help="the frames the detections came from")
    p.add_argument("--detections", type=Path, required=True, help="detections or tracks (Parquet)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output folder")
    p.add_argument("--video", action="store_true", help="also write overlay.mp4 (PyAV)")
    p.add_argument("--fps", type=positive, default=24.0, help="video frame rate (default 24)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_images_overlay)
    p = images.add_parser("velocity", help="u_x(z) by row-wise cross-correlation of successive frames")
    p.add_argument("frames", type=Path, nargs="+")
    p.add_argument("-o", "--output", type=Path, required=True, help="CSV with z [m], u_x [m/s]")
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
    p.set_defaults(func=cmd_images_velocity)

    p = sub.add_parser(
        "experiment",
        help="frames -> detect, velocity, track, concentration, armor, kinematics, calibrated model, report",
    )
    p.add_argument("frames", type=Path, nargs="+", help="a TIFF stack, a video, or image files (time order)")
    p.add_argument("-o", "--output", type=Path, required=True, help="experiment folder (resumable)")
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
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser("reproduce", help="reproduce the paper's findings into a report")
    p.add_argument("--out", type=Path, default=Path("results"))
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
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("scale", help="field-scale armoring time t_adv = h_bl / (a U_sf)")
    p.add_argument("--d", type=positive, default=0.01, help="grain diameter [m] (default 0.01)")
    p.add_argument("--u-sf", type=positive, default=0.01, help="surface grain velocity [m/s] (default 0.01)")
    p.add_argument("--a", type=positive, default=1e-3, help="<u_z,l>/U_sf (default 1e-3)")
    p.add_argument(
        "--h-bl", type=positive, nargs="+", default=[3.0, 5.0], help="bed-load thickness in grain diameters"
    )
    p.set_defaults(func=cmd_scale)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except InputError as err:
        print(f"bedarmor: error: {err}", file=sys.stderr)
        return 2
    except (
        OSError
    ) as err:  # a path the system refuses: a folder for a file, a file for a folder, no permission
        where = f" {str(err.filename)!r}" if err.filename else ""
        print(f"bedarmor: error: cannot use{where}: {err.strerror or brief(err)}.", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "bedarmor: interrupted; what was finished is kept: run the same command again (with --resume for "
            "`dem run`) to continue.",
            file=sys.stderr,
        )
        return 130
    return 0


ENGINES_WITH_EXIT_WORK = ("lammps", "mpi4py")  # MPI_Finalize runs at exit: such commands exit normally


def run():
    """The `bedarmor` command: `main`, then an exit that skips the interpreter's teardown (0.2-0.7 s of
    freeing modules here) once everything is flushed; every file a command writes is closed when it
    returns (a dask.distributed client too). A command that loaded LAMMPS or MPI exits normally
    (MPI is finalized at exit)."""
    code = main()
    if any(name in sys.modules for name in ENGINES_WITH_EXIT_WORK):
        sys.exit(code)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    run()
