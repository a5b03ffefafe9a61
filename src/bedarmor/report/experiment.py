"""One command from an experiment's laser-sheet frames to its calibrated model (issue 12, part 5).

`bedarmor experiment FRAMES... --px-per-mm K -o DIR` runs, as resumable stages, the same path the
paper takes for its experiments: detect -> velocity profile -> track -> concentration -> armor ->
kinematics -> model calibrate -> model run, and writes DIR/report.html. Each stage records what it
was computed from (the frames, the settings, bedarmor's version, the stages before it) in
DIR/stages/NAME.json; a rerun skips finished stages and refuses, in one sentence, a folder whose
stages came from other inputs (--fresh starts over).
"""

import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from bedarmor import physics
from bedarmor._version import __version__
from bedarmor.errors import InputError
from bedarmor.report.page import figure_html, table_rows, write_page
from bedarmor.report.reproduce import remove_outputs
from bedarmor.report.runner import StageRunner

OUTPUTS = (
    "stages",
    "detections.parquet",
    "detections.parts",
    "velocity.csv",
    "tracks.parquet",
    "phi_l.nc",
    "armor.csv",
    "kinematics",
    "model.toml",
    "model.phi0.csv",
    "model.creep.csv",
    "model.nc",
    "model_armor.csv",
    "figures",
    "report.html",
)


@dataclass
class ExperimentSettings:
    """Everything an experiment's numbers depend on besides its frames. Lengths in m, times in s."""

    px_per_mm: float
    bottom_row: float | None = None  # image row of z = 0 [px]; None: the image's bottom edge
    x0: float = 0.0
    fps: float = 24.0  # the paper's camera
    threshold: float | None = None  # species threshold on apparent diameter; None: d_s + 3 x 0.4 px
    search_range: float = 8.0  # tracking radius after the velocity prediction [px]
    dz: float | None = None  # concentration and profile bins; None: d_small / 2
    d_small: float = physics.D_SMALL  # the grains' true diameters (the paper's by default)
    d_large: float = physics.D_LARGE
    time_bin: float | None = None  # averaging window of phi_l(z, t); None: 10 frames
    diffusivity: str = "ratio"  # D_r of the calibrated model: from S_rn/D_rn ("ratio") or the MSD ("msd")
    ratio: float | None = None  # S_rn/D_rn for diffusivity "ratio" (None: the paper's 318)
    workers: int = 2


class ExperimentStages(StageRunner):
    """The stages of one experiment folder (`runner.StageRunner`): stages/NAME.json holds their inputs
    (the frames' names, the settings, the hashes of the stages they follow) and its hash."""

    def __init__(self, out, frames, settings):
        base = {
            "bedarmor": __version__,
            "frames": [Path(p).name for p in frames],
            "settings": {k: v for k, v in asdict(settings).items() if k != "workers"},
        }
        super().__init__(out, "an experiment", "rerun with --fresh or choose another -o", base)

    def run(self, name, outputs, compute, after=()):
        """Run compute() unless the stage finished from the same inputs (outputs present); return its
        inputs' hash. Raises InputError when the folder's stage came from other inputs."""
        inputs = self.inputs_of(after=after)
        super().run(name, inputs, outputs, compute)
        return self.hashes[name]


def clear(out_dir):
    """Remove what `experiment` wrote into out_dir (--fresh), and nothing else."""
    remove_outputs(out_dir, OUTPUTS)


def say(message, quiet):
    if not quiet:
        print(message, file=sys.stderr, flush=True)


def run_experiment(
    frames, out_dir, settings: ExperimentSettings, *, fresh: bool = False, quiet: bool = False
) -> dict:
    """Run every stage not yet done and write the report; returns the summary dict (also summary.json).

    Parameters
    ----------
    frames : sequence of paths
        The record: a TIFF stack, a video, or image files, in time order.
    out_dir : path
        The experiment folder.
    settings : ExperimentSettings
        Calibration, frame rate and the measurement settings.
    fresh : bool
        Remove an earlier experiment's outputs from out_dir first.
    quiet : bool
        No progress messages or bars.

    Returns
    -------
    dict
        z_s, q, beta_hat, z_c, Pe, the calibrated S_rn/D_rn and the model-vs-measured thickness RMS.
    """
    from bedarmor.imaging.frames import FrameSource, frame_times

    out = Path(out_dir)
    if fresh:
        clear(out)
    out.mkdir(parents=True, exist_ok=True)
    source = FrameSource(frames)
    if len(source) < 3:
        raise InputError(f"an experiment needs at least 3 frames to track grains; got {len(source)}.")
    times = frame_times(len(source), settings.fps, None)
    calibration = calibration_for(settings, source.first().shape[0])
    stages = ExperimentStages(out, source.paths, settings)
    steps = experiment_steps(source, times, calibration, settings, out, quiet)
    for number, (name, outputs, compute, after) in enumerate(steps, start=1):
        say(f"[{number}/{len(steps)}] {name}", quiet)
        stages.run(name, outputs, compute, after)
    summary = summarize(out)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    write_figures(out, source, settings)
    write_report(out, summary, settings, len(source))
    say(f"wrote {out / 'report.html'}", quiet)
    return summary


def calibration_for(settings, rows):
    from bedarmor.imaging.calibration import Calibration

    bottom = settings.bottom_row if settings.bottom_row is not None else rows - 0.5
    return Calibration(settings.px_per_mm, bottom, settings.x0)


def experiment_steps(source, times, calibration, settings, out, quiet):
    """(name, outputs, compute, stages it depends on) of each stage, in order. A stage hands its
    result to the next as an object (`kept`); its files are the cache a resumed call reads instead."""
    from bedarmor.continuum.calibrate import calibrate, write_calibrated
    from bedarmor.continuum.model import run as run_model
    from bedarmor.continuum.settings import load_config
    from bedarmor.imaging.motion import read_profile, record_velocity_profile, track_detections
    from bedarmor.imaging.pipeline import detect_record
    from bedarmor.measure import kinematics as kin
    from bedarmor.measure.armor import armor_metrics
    from bedarmor.measure.concentration import bin_time, concentration_field
    from bedarmor.measure.field import read_field
    from bedarmor.measure.kinematics import read_kinematics
    from bedarmor.measure.particles import read_particles
    from bedarmor.measure.stereology import applicable_cut_threshold
    from bedarmor.report.kinematics import write_kinematics

    interval = float(np.median(np.diff(times)))
    window = settings.time_bin or 10 * interval
    dz = settings.dz or settings.d_small / 2
    kept = {}

    def kept_or(name, read):
        """This call's object of stage `name`, or its file read back (a resumed call)."""
        if name not in kept:
            kept[name] = read()
        return kept[name]

    def detect():
        found = detect_record(
            source,
            calibration,
            times,
            out / "detections.parquet",
            threshold=settings.threshold,
            workers=settings.workers,
            progress=not quiet,
            d_small=settings.d_small,
            d_large=settings.d_large,
        )
        if found.empty:  # not left as a finished stage: a rerun on other frames or a scale detects again
            (out / "detections.parquet").unlink()
            raise InputError(
                f"no grains were found in any of the {len(source)} frames at "
                f"{calibration.px_per_mm:g} px/mm; check the frames (lit, in focus) and --px-per-mm."
            )

    def velocity():
        profile = record_velocity_profile(source, times, calibration, detections=out / "detections.parquet")
        profile.to_csv(out / "velocity.csv")

    def track():
        detections = read_particles(out / "detections.parquet")
        tracks = track_detections(detections, settings.search_range, read_profile(out / "velocity.csv"))
        tracks.to_parquet(out / "tracks.parquet", index=False)

    def concentration():
        detections = read_particles(out / "detections.parquet")
        cut, _ = applicable_cut_threshold(detections.attrs, settings.threshold)
        top = calibration.bottom_row / calibration.px_per_m
        width = source.first().shape[1] / calibration.px_per_m
        field = concentration_field(detections, dz, z_range=(0.0, top), width=width, cut_threshold=cut)
        if field.sizes["t"] >= 2 * max(int(round(window / interval)), 1):
            field = bin_time(field, window).assign_attrs(field.attrs)
        field.to_netcdf(out / "phi_l.nc")

    def armor():
        field = read_field(out / "phi_l.nc")
        armor_metrics(field, z_s=field.attrs["z_s"]).to_csv(out / "armor.csv")

    def kinematics():
        tracks = read_particles(out / "tracks.parquet")
        z_s = read_field(out / "phi_l.nc").attrs["z_s"]
        n_frames = tracks["frame"].nunique()
        kept["kinematics"] = kin.analyze(
            tracks,
            z_s,
            dz=dz,
            depth_step=settings.d_small,
            max_lag=max(n_frames // 3, 2),
            d_large=settings.d_large,
        )
        write_kinematics(kept["kinematics"], out / "kinematics")

    def model_calibrate():
        kept["config"] = calibrate(
            kept_or("kinematics", lambda: read_kinematics(out / "kinematics")),
            field=out / "phi_l.nc",
            diffusivity=settings.diffusivity,
            ratio=settings.ratio,
        )
        write_calibrated(kept["config"], out / "model.toml")

    def model_run():
        field = run_model(kept_or("config", lambda: load_config(out / "model.toml")))
        start = float(read_field(out / "phi_l.nc")["t"].values[0])  # the model starts from this profile
        field = field.assign_coords(t=field["t"].values + start).assign_attrs(field.attrs, t_start=start)
        field.to_netcdf(out / "model.nc")
        z_s = field.attrs.get("z_s", float(field["z"].max()))
        armor_metrics(field, z_s=z_s).to_csv(out / "model_armor.csv")

    return [
        ("detect", ["detections.parquet"], detect, ()),
        ("velocity", ["velocity.csv"], velocity, ("detect",)),
        ("track", ["tracks.parquet"], track, ("velocity",)),
        ("concentration", ["phi_l.nc"], concentration, ("detect",)),
        ("armor", ["armor.csv"], armor, ("concentration",)),
        ("kinematics", ["kinematics/summary.json"], kinematics, ("track", "concentration")),
        ("calibrate", ["model.toml"], model_calibrate, ("kinematics", "concentration")),
        ("model", ["model.nc", "model_armor.csv"], model_run, ("calibrate",)),
    ]


def thickness_rms(measured, model):
    """RMS [m] of the model's armor thickness minus the measured one, at the measured times."""
    predicted = np.interp(measured.index.to_numpy(), model.index.to_numpy(), model["thickness"].to_numpy())
    return float(np.sqrt(np.mean((predicted - measured["thickness"].to_numpy()) ** 2)))


def summarize(out):
    """The experiment's numbers: kinematics summary, the calibrated model, thickness RMS."""
    from bedarmor.continuum.settings import load_config

    kinematics = json.loads((out / "kinematics" / "summary.json").read_text())
    measured = pd.read_csv(out / "armor.csv", index_col="t")
    model = pd.read_csv(out / "model_armor.csv", index_col="t")
    config = load_config(out / "model.toml")
    return {
        **{k: kinematics[k] for k in ("z_s", "q", "q_stderr", "beta_hat", "z_c", "Pe", "ratio")},
        "model_ratio": float(config.model.ratio),
        "model_D_r": float(config.model.D_r),
        "thickness_end": float(measured["thickness"].iloc[-1]),
        "model_thickness_end": float(
            np.interp(measured.index[-1], model.index.to_numpy(), model["thickness"].to_numpy())
        ),
        "thickness_rms": thickness_rms(measured, model),
    }


def write_figures(out, source, settings):
    """figures/: phi_l map with z_sa and z_i, thickness (measured and model) and J/A, the first
    frame's overlay; the kinematics folder already holds profiles.png and msd.png."""
    from bedarmor.imaging.overlay import draw_detections
    from bedarmor.measure.field import read_field
    from bedarmor.report.dem import figure_map

    folder = out / "figures"
    folder.mkdir(exist_ok=True)
    measured = pd.read_csv(out / "armor.csv", index_col="t")
    model = pd.read_csv(out / "model_armor.csv", index_col="t")
    figure_map(
        read_field(out / "phi_l.nc"),
        measured,
        folder / "phi_l.png",
        "phi_l(z, t) from the frames",
        settings.d_small,
    )
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6, 5.6), sharex=True, constrained_layout=True)
    top.plot(measured.index, measured["thickness"] / settings.d_small, "k-", label="measured")
    late = model[model.index <= measured.index.max()]
    top.plot(late.index, late["thickness"] / settings.d_small, "r--", label="calibrated model")
    top.set(ylabel="armor thickness / d_s")
    top.legend(fontsize=8)
    bottom.plot(measured.index, measured["J_per_A"] * 1e3, "k-", label="measured")
    bottom.plot(late.index, late["J_per_A"] * 1e3, "r--", label="calibrated model")
    bottom.set(xlabel="t [s]", ylabel="J/A [mm/s]")
    fig.savefig(folder / "thickness.png", dpi=110)
    plt.close(fig)
    detections = pd.read_parquet(out / "tracks.parquet")
    first = int(detections["frame"].min())
    overlay = draw_detections(source.read(first), detections[detections["frame"] == first])
    import imageio.v3 as iio

    iio.imwrite(folder / "overlay.png", overlay)


FIGURES = (
    ("figures/phi_l.png", "phi_l(z, t) with the armor top z_sa and interface z_i"),
    ("figures/thickness.png", "armor thickness and J/A, measured and the calibrated model's"),
    ("kinematics/profiles.png", "u_z by species, and u_x(z) with its two-exponential fit"),
    ("kinematics/msd.png", "MSD of z by depth"),
    ("figures/overlay.png", "the first frame's detections (red large, cyan small) and track ids"),
)


def write_report(out, summary, settings, n_frames):
    """report.html: the numbers and the figures, self-contained."""
    rows = [
        ("bed surface z_s", f"{summary['z_s'] * 1e3:.2f} mm"),
        (
            "segregation velocity q (Z_CM,l - Z_CM,s)",
            f"{summary['q'] * 1e3:.3g} +- {summary['q_stderr'] * 1e3:.2g} mm/s",
        ),
        ("velocity profile beta H, z_c", f"{summary['beta_hat']:.3g}, {summary['z_c'] * 1e3:.2f} mm"),
        ("bed-load Peclet number Pe", f"{summary['Pe']:.3g}"),
        ("measured S_rn/D_rn (bed load)", f"{summary['ratio']:.3g}"),
        (
            "calibrated model S_rn/D_rn, D_r",
            f"{summary['model_ratio']:.3g} ({settings.diffusivity}), {summary['model_D_r']:.3g}",
        ),
        (
            "armor thickness at the end: measured, model",
            f"{summary['thickness_end'] / settings.d_small:.2f}, "
            f"{summary['model_thickness_end'] / settings.d_small:.2f} d_s",
        ),
        ("RMS of model - measured thickness", f"{summary['thickness_rms'] / settings.d_small:.2f} d_s"),
    ]
    shown = [(name, caption) for name, caption in FIGURES if (out / name).exists()]
    figures = "\n".join(figure_html(out / name, caption) for name, caption in shown)
    body = f"""<h1>bedarmor experiment report</h1>
<p>bedarmor {__version__}; {n_frames} frames at {settings.fps:g} Hz, {settings.px_per_mm:g} px/mm.
The model is calibrated from this experiment's own kinematics (`bedarmor model calibrate`) and run
from its first measured profile.</p>
<table id="numbers">{table_rows(rows)}</table>
<h2>Figures</h2>
{figures}"""
    write_page(out / "report.html", "bedarmor experiment report", body)
