"""What each `bedarmor` subcommand does (`cmd_*`, called with the parsed arguments)."""

import contextlib
import math
import sys
from pathlib import Path

from bedarmor.errors import InputError
from bedarmor.fileio import one_writer
from bedarmor.physics import D_SMALL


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
    from bedarmor.measure.kinematics import read_kinematics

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


def partial_span(score):
    """'; scored over t = a-b s of the measured c-d s' where the prediction covers only part of the
    measured series, else ''."""
    (a, b), (c, d) = score["span"], score["measured_span"]
    return "" if (a, b) == (c, d) else f"; scored over t = {a:g}-{b:g} s of the measured {c:g}-{d:g} s"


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
        f"end gap {score['end_gap']:+.3g} (in units of {args.unit:g}"
        f"{', d_s in m' if args.unit == D_SMALL else ''}); skill against {skills}{partial_span(score)}"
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
    from bedarmor.measure.particles import check_table_sizes, read_particles
    from bedarmor.report.kinematics import write_kinematics

    check_grain_diameters(args.d_small, args.d_large)
    dz = args.dz or args.d_small / 2
    tracks = read_particles(args.tracks, threshold=args.threshold)
    check_table_sizes(tracks, args.d_small, args.d_large, f"particle file {str(args.tracks)!r}")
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
    one_run = args.only and not (args.adopt or args.measure or args.join)
    # one run's leg locks that run alone (report.study.run_locks), so job-array tasks go side by side
    with contextlib.nullcontext() if one_run else one_writer(args.out):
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
        join_study(spec, args.out, force=True)
    else:
        budget = parse_budget(args.budget) if args.budget else None
        leg = parse_budget(args.leg, "--leg") if args.leg else None
        run_study(
            spec,
            args.out,
            budget=budget,
            only=args.only,
            progress=not args.quiet,
            parallel=not args.serial,
            leg=leg,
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
    return Calibration(args.px_per_mm, bottom, args.x0).check_bottom_row()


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
        centre_fit=args.centre_fit,
    )
    print(f"wrote {args.output}: {len(table)} grains in {len(source)} frames")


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
    measured = int(profile["u_x"].notna().sum())
    if measured == 0:
        raise InputError(
            f"no row of the {len(source)} frames could be correlated from frame to frame (no texture: "
            "blank or saturated frames?); nothing was written."
        )
    profile.to_csv(args.output)
    print(f"wrote {args.output}: u_x at {measured} rows; max {profile['u_x'].max():.3g} m/s")


def cmd_images_overlay(args):
    from bedarmor.imaging.frames import FrameSource
    from bedarmor.imaging.overlay import write_overlays
    from bedarmor.measure.particles import read_particles

    source, detections = FrameSource(args.frames), read_particles(args.detections)
    written = write_overlays(
        source, detections, args.output, video=args.video, fps=args.fps, progress=not args.quiet
    )
    print(f"wrote {len(written)} files to {args.output}")
    beyond = int((detections["frame"].drop_duplicates() >= len(source)).sum())
    if beyond:
        print(
            f"note: {beyond} of the detections' frames lie beyond the {len(source)} frames given; not drawn."
        )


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
