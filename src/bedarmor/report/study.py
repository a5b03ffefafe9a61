"""Long DEM studies in legs (issue 22, part 2): `bedarmor dem study SPEC.toml --out DIR`.

A study is a set of runs (one preset; speeds x seeds; [dem] overrides), sheared in legs under a
wall-time budget. Each call: every unfinished run is restored from what DIR keeps (if its scratch
folder is gone, e.g. on another machine), the runs are sheared side by side (one process each; or
one after another on all ranks of mpirun) until they end or the budget's deadline passes (a run
stops at its first restart file after it), the new frames of each run are measured as its next
leg (`dem.legs.measure_leg`), and what `--resume` needs is carried; a call goes on leg after
leg until its budget is spent. No leg straddles 12 s of shear (`dem.measurement.MSD_SPAN`): a leg that
starts before it ends at it, so the legs whose MSD and bed-load kinematics the join pools cover
0-12 s exactly, as a run measured whole does, whatever the budgets. When every run has ended the
legs are joined and measured (`report.legs.case_numbers`) and the ensemble over seeds is written
(mean and standard error per speed).

DIR/spec.toml             the spec as given (a rerun with another spec is refused)
DIR/runs/NAME/            the legs (leg-NN/, legs.json) and carry/: keep and commit this
DIR/scratch/NAME/         the live run: frames, restart files (large; not needed to resume)
DIR/numbers.csv           one row per run, once all have ended; DIR/ensemble.csv per speed;
DIR/claims.csv            the claims over seeds; DIR/thickness_seeds.png every seed with the mean
DIR/claims_seed_SEED.csv  a seed's pair (both of the paper's speeds) judged alone, with
                          DIR/thickness_calibrated_seed_SEED.png

Runs sheared elsewhere (another study, the committed column) join a study with `--adopt FOLDER...`:
a seed is sheared once and counted in every ensemble it belongs to. Adopted into a study whose
[dem] shear_time is longer, an ended run is carried on from its last restart (its legs so far kept).

For a cluster job array, give each task one run: `bedarmor dem study SPEC --out DIR --only NAME`
(the names are printed by `--list`), then `bedarmor dem study SPEC --out DIR --join` once all end.
Each call locks the runs it shears (runs/NAME/.bedarmor.lock), and a whole-study call (adopt,
measure, join, or a leg of every run) the study too: tasks on different runs go side by side, and
no run is ever sheared by two calls.
Under mpirun every rank shears each run in turn and rank 0 measures; a budget is refused there
(the ranks could not agree when to stop), and a call runs one leg.
"""

import contextlib
import itertools
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.dem.batch import finished, run_many
from bedarmor.dem.legs import legs_of, measure_leg, restore
from bedarmor.dem.measurement import MSD_SPAN
from bedarmor.dem.settings import PRESETS, dem_config
from bedarmor.errors import InputError
from bedarmor.fileio import LOCK_NAME, launcher_size, one_writer, write_csv_atomic, write_text_atomic
from bedarmor.report.ensemble import (
    ensemble_claims,
    ensemble_table,
    figure_prediction,
    figure_seeds,
    prediction_claim,
    runs_joined,
)
from bedarmor.report.kinematics import write_kinematics
from bedarmor.report.legs import case_numbers
from bedarmor.report.reproduce import mpi_rank
from bedarmor.report.runner import StageRunner, digest
from bedarmor.settings import read_toml


@dataclass(frozen=True)
class StudySpec:
    """preset: a DEM preset; speeds [m/s] and seeds: the runs are their product; overrides: [dem]
    keys for every run; prediction and peer: folders (`bedarmor model predict`'s output, another
    study) for a held-out study's `predict` claim."""

    preset: str
    speeds: tuple
    seeds: tuple
    overrides: dict
    prediction: Path | None = None  # a committed prediction (armor.csv, band.csv) the runs judge
    peer: Path | None = None  # the study whose speeds' means, interpolated, are its trivial peer

    def runs(self):
        """{name: DemConfig} of every run, speeds first."""
        out = {}
        for speed, seed in itertools.product(self.speeds, self.seeds):
            values = {**self.overrides, "u_top": speed, "seed": seed}
            out[f"u_top_{speed:g}-seed_{seed}"] = dem_config(values, preset_name=self.preset)
        return out


def _numbers(values, name, kind, where):
    if not isinstance(values, list) or not values:
        raise InputError(f"{where} [study] {name} must be a non-empty list of numbers.")
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
        raise InputError(f"{where} [study] {name} must be a list of numbers (got {values!r}).")
    if kind is int and any(v != int(v) for v in values):
        raise InputError(f"{where} [study] {name} must be whole numbers (got {values!r}).")
    if len(set(values)) != len(values):
        raise InputError(f"{where} [study] {name} lists a value twice.")
    return tuple(kind(v) for v in values)


def load_study(path) -> StudySpec:
    """A study's spec from TOML, every run's settings checked now.

    Parameters
    ----------
    path : path
        TOML with [study] preset (default column), speeds [m/s], seeds (default the preset's
        12345), and an optional [dem] table of overrides (not u_top or seed).

    Returns
    -------
    StudySpec
    """
    document = read_toml(path)
    where = f"study spec {str(path)!r}:"
    unknown = sorted(set(document) - {"study", "dem"})
    if unknown or "study" not in document:
        raise InputError(f"{where} it needs a [study] table (and may have [dem]); found {sorted(document)}.")
    study, overrides = document["study"], document.get("dem", {})
    extra = sorted(set(study) - {"preset", "speeds", "seeds", "prediction", "peer"})
    if extra:
        raise InputError(
            f"{where} unknown [study] key {extra[0]!r}; the keys are preset, speeds, seeds, prediction, peer."
        )
    preset = study.get("preset", "column")
    if preset not in PRESETS:
        raise InputError(f"{where} [study] preset {preset!r} must be one of {', '.join(PRESETS)}.")
    if not isinstance(overrides, dict):
        raise InputError(f"{where} [dem] must be one table of overrides ([dem], not [[dem]]).")
    if {"u_top", "seed"} & set(overrides):
        raise InputError(f"{where} [dem] may not set u_top or seed: [study] speeds and seeds do.")
    speeds = _numbers(study.get("speeds"), "speeds", float, where)
    seeds = _numbers(study.get("seeds", [12345]), "seeds", int, where)
    spec = StudySpec(
        preset, speeds, seeds, dict(overrides), *prediction_folders(study, Path(path).parent, where)
    )
    spec.runs()  # every run's settings are checked now, not hours later
    return spec


def prediction_folders(study, base, where):
    """(prediction, peer) folders of a [study] table (None, None where it has neither): paths relative
    to the spec's folder, read as data; the prediction must hold armor.csv, the peer be a folder."""
    given = [study.get(key) for key in ("prediction", "peer")]
    if given == [None, None]:
        return None, None
    if not all(isinstance(value, str) and value for value in given):
        raise InputError(f"{where} [study] prediction and peer go together, each a folder's path (a string).")
    prediction, peer = ((base / value).resolve() for value in given)
    if not (prediction / "armor.csv").is_file():
        raise InputError(
            f"{where} [study] prediction {given[0]!r} holds no armor.csv (`bedarmor model predict`)."
        )
    if not peer.is_dir():
        raise InputError(
            f"{where} [study] peer {given[1]!r} is not a folder (the study the prediction came from)."
        )
    return prediction, peer


def parse_budget(text, what="budget"):
    """A wall-time budget [s] from '90m', '2h', '3600s' or '3600' (what: its name in the message)."""
    units = {"s": 1.0, "m": 60.0, "h": 3600.0}
    value = str(text).strip().lower()
    factor = units.get(value[-1:], None)
    try:
        seconds = float(value[:-1] if factor else value) * (factor or 1.0)
    except ValueError:
        seconds = float("nan")
    if not seconds > 0:
        raise InputError(f"{what} {text!r} must be a positive time such as 90m, 2h or 3600s.")
    return seconds


def check_spec_file(spec_path, out):
    """Keep the spec beside the study; refuse another spec in the same folder."""
    kept = Path(out) / "spec.toml"
    text = Path(spec_path).read_text()
    if kept.exists() and kept.read_text() != text:
        raise InputError(f"{str(out)!r} holds a study made from another spec; choose another --out.")
    Path(out).mkdir(parents=True, exist_ok=True)
    write_text_atomic(kept, text)


def prepare(name, out):
    """(kept folder, scratch folder) of a run; the scratch is rebuilt from the carry where missing."""
    kept, scratch = Path(out) / "runs" / name, Path(out) / "scratch" / name
    kept.mkdir(parents=True, exist_ok=True)
    if not (scratch / "state.json").exists() and (kept / "carry" / "state.json").exists():
        restore(kept / "carry", scratch)
    return kept, scratch


def ended(kept, config):
    """Whether a run's measured legs reach its end of shear."""
    legs = legs_of(kept)
    return bool(legs) and legs[-1]["step"] >= config.steps(config.shear_time)


def run_study(
    spec: StudySpec,
    out,
    *,
    budget: float | None = None,
    only: str | None = None,
    progress: bool = True,
    parallel: bool = True,
    leg: float | None = None,
) -> dict:
    """One leg of a study: shear its unfinished runs, measure and carry each; join when all end.

    Parameters
    ----------
    spec : StudySpec
        The study (`load_study`).
    out : path
        The study folder (runs/ is kept; scratch/ holds the live runs).
    budget : float, optional
        Wall time [s] for this leg (default: run to the end); each run stops at its first restart
        file after it.
    only : str, optional
        One run of the study by name (a cluster job-array task).
    progress : bool
        Show the runs' progress.
    parallel : bool
        Shear the runs side by side in local processes.
    leg : float, optional
        Longest leg [s of wall time]: within the budget a leg ends (and is measured and carried) at
        the first restart after this, so a machine that goes down loses at most one leg.

    Returns
    -------
    dict
        {run name: its legs so far (legs.json records)}.
    """
    runs = spec.runs()
    ranks = launcher_size()
    if leg is not None and not leg > 0:
        raise InputError(f"--leg must be a positive wall time (got {leg!r} s).")
    if ranks > 1 and (budget or leg):
        raise InputError(
            "under mpirun a study takes no --budget or --leg (the ranks could not agree when to stop); "
            "let each call run its legs to the end, or give the job's wall time to the scheduler and rerun."
        )
    if only is not None:
        if only not in runs:
            raise InputError(f"run {only!r} is not in the study; its runs are {', '.join(runs)}.")
        runs = {only: runs[only]}
    deadline = time.time() + budget if budget else None
    with run_locks(out, runs):
        while True:
            todo = unfinished(runs, out)
            if not todo:
                break
            ends = [t for t in (deadline, time.time() + leg if leg else None) if t is not None]
            measured = shear_leg(
                todo, out, len(runs), min(ends, default=None), progress, parallel and ranks == 1
            )
            if mpi_rank() > 0:  # the other ranks only shear; rank 0 measures and writes
                return {}
            if not measured or ranks > 1 or (deadline is not None and time.time() >= deadline):
                break  # under mpirun one leg a call (the ranks could not agree to go on)
    status = {name: legs_of(Path(out) / "runs" / name) for name in spec.runs()}
    if all(ended(Path(out) / "runs" / name, config) for name, config in spec.runs().items()):
        join_when_free(spec, out, only)
    return status


@contextlib.contextmanager
def run_locks(out, names):
    """Each run's own lock (runs/NAME/.bedarmor.lock) for as long as a call shears or measures it: two
    calls may shear different runs of one study side by side (`--only`, a job array), never one
    run twice."""
    with contextlib.ExitStack() as stack:
        for name in names:
            stack.enter_context(one_writer(Path(out) / "runs" / name))
        yield


def join_when_free(spec, out, only):
    """Join the study once every run has ended: at once for a whole-study call (it holds the study's
    lock), and for an `--only` call under the study's lock, left (with a note) where another call
    holds it."""
    if only is None:
        join_study(spec, out)
        return
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(one_writer(out))
        except InputError:
            note = f"note: every run of {str(out)!r} has ended, but another call holds the study"
            print(f"{note}; join it with --join.")
            return
        join_study(spec, out)


def unfinished(runs, out):
    """{name: (config, kept folder, scratch folder)} of the runs whose legs do not reach their end."""
    todo = {}
    for name, config in runs.items():
        kept, scratch = prepare(name, out)
        if not ended(kept, config):
            todo[name] = (config, kept, scratch)
    return todo


def msd_span_stop(kept, config):
    """Where a run's next leg ends [s of shear]: at MSD_SPAN while its legs have not reached it, so
    that no leg straddles it and the legs of the first 12 s (whose MSD and bed-load kinematics the join
    pools) cover 0-12 s exactly, whatever the budgets; after it: no stop."""
    legs = legs_of(kept)
    reached = legs[-1]["t1"] if legs else 0.0
    short = reached < MSD_SPAN - 0.5 * config.output_interval
    return MSD_SPAN if short and config.shear_time > MSD_SPAN else None


def shear_leg(todo, out, n_runs, deadline, progress, side_by_side):
    """Shear one leg of the runs in todo (`unfinished`), then measure and carry each (rank 0); returns
    how many legs were measured."""
    print(f"study {out}: {len(todo)} of {n_runs} runs to shear ({', '.join(todo)})", flush=True)
    jobs = [(config, scratch) for config, _, scratch in todo.values()]
    stops = [msd_span_stop(kept, config) for config, kept, _ in todo.values()]
    walls = run_many(jobs, progress and mpi_rank() == 0, side_by_side, deadline, stops)
    if mpi_rank() > 0:
        return 0
    measured = 0
    for name, (config, kept, scratch) in todo.items():
        wall = walls.get(scratch)
        record = measure_leg(scratch, kept, config, wall_s=wall, write_kinematics=write_kinematics)
        measured += bool(record)
        done = ended(kept, config)
        if done and finished(scratch):
            shutil.rmtree(scratch / "particles_dense", ignore_errors=True)
        if record:
            print(
                f"  {name}: leg {record['leg']} to t = {record['t1']:.2f} of {config.shear_time:g} s"
                + (" (ended)" if done else ""),
                flush=True,
            )
    return measured


def adopt_runs(spec: StudySpec, out, folders) -> dict:
    """Take runs made elsewhere into the study: each folder is a run's kept folder (legs.json and
    carry/, e.g. another study's runs/NAME or docs/dem_column/u_top_0.05) and becomes the study's run
    of the same speed and seed, copied with its legs and carry (not its joined/ outputs), so that a
    seed is sheared once and counted in every ensemble it belongs to.

    Parameters
    ----------
    spec : StudySpec
        The study (`load_study`).
    out : path
        The study folder.
    folders : sequence of paths
        Kept run folders.

    Returns
    -------
    dict
        {study run name: the folder it came from}.
    """
    from bedarmor.dem.run import check_same_config
    from bedarmor.dem.settings import load_dem_config

    runs, adopted = spec.runs(), {}
    for folder in map(Path, folders):
        if not (folder / "legs.json").exists() or not (folder / "carry" / "config.toml").exists():
            raise InputError(
                f"{str(folder)!r} is not a run's kept folder (it needs legs.json and carry/config.toml)."
            )
        saved = load_dem_config(folder / "carry" / "config.toml")
        name = next((n for n, c in runs.items() if (c.u_top, c.seed) == (saved.u_top, saved.seed)), None)
        if name is None:
            raise InputError(
                f"{str(folder)!r} holds the run u_top = {saved.u_top:g} m/s, seed {saved.seed}, which is "
                f"not in the study (its runs are {', '.join(runs)})."
            )
        check_same_config(folder / "carry", runs[name])  # one sentence if any other setting differs
        target = Path(out) / "runs" / name
        if legs_of(target):
            raise InputError(
                f"the study's run {name} already has legs in {str(target)!r}; it is not replaced."
            )
        skip = shutil.ignore_patterns("joined", LOCK_NAME)  # the other study's outputs and lock
        shutil.copytree(folder, target, dirs_exist_ok=True, ignore=skip)
        adopted[name] = folder
    return adopted


def measure_study(spec, out):
    """Measure what each run wrote since its last leg as its next leg and carry it, without shearing
    (before the scratch folders are lost: the end of a job or a session). Returns {name: leg record
    or None}."""
    records = {}
    with run_locks(out, spec.runs()):
        for name, config in spec.runs().items():
            kept, scratch = prepare(name, out)
            records[name] = (
                measure_leg(scratch, kept, config, write_kinematics=write_kinematics)
                if (scratch / "state.json").exists()
                else None
            )
    return records


JOINED = ("numbers.csv", "ensemble.csv", "claims.csv")


def join_study(spec, out, *, force=False):
    """numbers.csv (one row per run, `case_numbers` of its legs), ensemble.csv (per speed: mean,
    standard error over seeds and count of each ENSEMBLE_KEYS number), claims.csv and the figures:
    the `join` stage of the study folder (`runner.StageRunner`), whose inputs are the spec, every
    run's legs.json and bedarmor's version. Joined already from the same inputs, the tables are read
    back (force: join again). Returns (numbers, ensemble)."""
    out = Path(out)
    runner = StageRunner(out, "a study", "join it with --join", changed="recompute")
    runner.run("join", join_inputs(spec, out), JOINED, lambda: _join(spec, out), force=force)
    return pd.read_csv(out / "numbers.csv"), pd.read_csv(out / "ensemble.csv")


def join_inputs(spec, out):
    """What a study's join is computed from: its spec, each run's leg records (their text's hash) and
    bedarmor's version."""
    from bedarmor._version import __version__

    legs = {}
    for name in spec.runs():
        path = Path(out) / "runs" / name / "legs.json"
        legs[name] = digest(path.read_text()) if path.exists() else None
    described = {"preset": spec.preset, "speeds": list(spec.speeds), "seeds": list(spec.seeds)}
    if spec.prediction is not None:
        described.update(
            prediction=digest((spec.prediction / "armor.csv").read_text()),
            peer=digest(_read_or_none(spec.peer / "numbers.csv")),
        )
    return {"spec": {**described, "overrides": spec.overrides}, "legs": legs, "version": __version__}


def _read_or_none(path):
    """A file's text, or None where it is not there."""
    return path.read_text() if path.exists() else None


def _join(spec, out):
    """The join itself (see join_study)."""
    rows, measured = [], {}
    for name, config in spec.runs().items():
        measured[name] = case_numbers(Path(out) / "runs" / name, config)
        rows.append({"run": name, "u_top": config.u_top, "seed": config.seed, **measured[name][0]})
    table = pd.DataFrame(rows)
    pair_claims(spec, out, measured)
    table.to_csv(Path(out) / "numbers.csv", index=False)
    ensemble = ensemble_table(table)
    ensemble.to_csv(Path(out) / "ensemble.csv", index=False)
    config = next(iter(spec.runs().values()))
    claims = ensemble_claims(table, out, spec.preset, config)
    if spec.prediction is not None:  # a held-out study: its runs judge a committed prediction
        claims = pd.concat([claims, pd.DataFrame([prediction_claim(table, out, spec, config.d_small)])])
        figure = Path(out) / "prediction.png"
        seeds = runs_joined(table, out)
        figure_prediction(spec.peer, spec.prediction, spec.speeds[0], figure, config.d_small, seeds=seeds)
    write_csv_atomic(claims, Path(out) / "claims.csv", index=False)
    figure_seeds(table, out, config.d_small, Path(out) / "thickness_seeds.png")


def pair_claims(spec, out, measured):
    """Each seed's pair judged alone: where a seed has runs at both of the paper's speeds (0.05 and
    0.08 m/s), the reproduction's claims on that pair (`report.dem.claims`, the rules for one
    realisation per speed), DIR/claims_seed_SEED.csv, and its thickness beside the model calibrated
    from its kinematics, DIR/thickness_calibrated_seed_SEED.png. measured: {run: case_numbers}.
    Returns {seed: claims}."""
    from bedarmor.report import dem as report_dem

    runs, judged = spec.runs(), {}
    for seed in spec.seeds:
        pair = {
            case: name
            for case in report_dem.CASES
            for name, config in runs.items()
            if config.seed == seed and np.isclose(config.u_top, case.u_top)
        }
        if len(pair) < len(report_dem.CASES):
            continue
        numbers = {case.name: measured[name][0] for case, name in pair.items()}
        metrics = {case.name: measured[name][2] for case, name in pair.items()}
        model = {
            case.name: report_dem.model_at_dem_times(case, metrics[case.name].index.to_numpy())
            for case in pair
        }
        config = runs[pair[report_dem.FAST]]
        judged[seed] = report_dem.claims(numbers, model, metrics, spec.preset, config)
        write_csv_atomic(judged[seed], Path(out) / f"claims_seed_{seed}.csv", index=False)
        report_dem.figure_calibrated(
            {case.name: Path(out) / "runs" / name / "joined" for case, name in pair.items()},
            Path(out) / f"thickness_calibrated_seed_{seed}.png",
        )
    return judged


def study_status(spec, out):
    """One line per run: legs measured, simulated time reached, ended or not."""
    lines = []
    for name, config in spec.runs().items():
        legs = legs_of(Path(out) / "runs" / name)
        reached = legs[-1]["t1"] if legs else 0.0
        lines.append(f"{name}: {len(legs)} legs, t = {reached:.2f} of {config.shear_time:g} s")
    return lines
