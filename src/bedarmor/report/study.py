"""Long DEM studies in legs (issue 22, part 2): `bedarmor dem study SPEC.toml --out DIR`.

A study is a set of runs (one preset; speeds x seeds; [dem] overrides), sheared in legs under a
wall-time budget. Each call: every unfinished run is restored from what DIR keeps (if its scratch
folder is gone, e.g. on another machine), the runs are sheared side by side (one process each; or
one after another on all ranks of mpirun) until they end or the budget's deadline passes (a run
stops at its first restart file after it), the new frames of each run are measured as its next
leg (`report.legs.measure_leg`), and what `--resume` needs is carried; a call goes on leg after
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
a seed is sheared once and counted in every ensemble it belongs to.

For a cluster job array, give each task one run: `bedarmor dem study SPEC --out DIR --only NAME`
(the names are printed by `--list`), then `bedarmor dem study SPEC --out DIR --join` once all end.
Under mpirun every rank shears each run in turn and rank 0 measures; a budget is refused there
(the ranks could not agree when to stop), and a call runs one leg.
"""

import itertools
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from bedarmor.dem.batch import finished, run_many
from bedarmor.dem.measurement import MSD_SPAN
from bedarmor.dem.settings import PRESETS, dem_config
from bedarmor.errors import InputError
from bedarmor.fileio import write_csv_atomic, write_text_atomic
from bedarmor.measure import kinematics as kin
from bedarmor.report.dem import paper_case, paper_model_series
from bedarmor.report.legs import case_numbers, legs_of, measure_leg, profile_fit, restore
from bedarmor.report.reproduce import mpi_rank
from bedarmor.settings import read_toml

ENSEMBLE_KEYS = (
    "q",
    "thickness_end",
    "thickness_solid_end",
    "calibrated_rms",
    "calibrated_end_gap",
    "z_c",
    "beta_hat",
    "stage_ratio",
    "bic_margin",
)
# judged at each speed (4 compares the speeds); 4b-out: each seed predicted from the others' kinematics
ENSEMBLE_CLAIMS = ("3a", "3b", "3c", "3d", "4b", "4b-out", "5", "6")
PER_SEED = {  # claim: the numbers.csv column shown per seed beside its verdict, its factor and unit
    "3a": ("q", 1e3, "mm/s"),
    "3b": ("z_c", 1e3, "mm"),
    "3c": ("phi_below_end", 1.0, ""),
    "3d": ("stage_ratio", 1.0, ""),
    "4b": ("calibrated_rms", 1.0, "d_s"),
    "4b-out": ("calibrated_rms", 1.0, "d_s"),
    "5": ("alpha_deep_rise", 1.0, ""),
    "6": ("ratio", 1.0, ""),
    "4": ("thickness_end", 1e3, "mm"),
}


@dataclass(frozen=True)
class StudySpec:
    """preset: a DEM preset; speeds [m/s] and seeds: the runs are their product; overrides: [dem]
    keys for every run."""

    preset: str
    speeds: tuple
    seeds: tuple
    overrides: dict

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
    extra = sorted(set(study) - {"preset", "speeds", "seeds"})
    if extra:
        raise InputError(f"{where} unknown [study] key {extra[0]!r}; the keys are preset, speeds, seeds.")
    preset = study.get("preset", "column")
    if preset not in PRESETS:
        raise InputError(f"{where} [study] preset {preset!r} must be one of {', '.join(PRESETS)}.")
    if not isinstance(overrides, dict) or {"u_top", "seed"} & set(overrides):
        raise InputError(f"{where} [dem] may not set u_top or seed: [study] speeds and seeds do.")
    speeds = _numbers(study.get("speeds"), "speeds", float, where)
    seeds = _numbers(study.get("seeds", [12345]), "seeds", int, where)
    spec = StudySpec(preset, speeds, seeds, dict(overrides))
    spec.runs()  # every run's settings are checked now, not hours later
    return spec


def parse_budget(text):
    """A wall-time budget [s] from '90m', '2h', '3600s' or '3600'."""
    units = {"s": 1.0, "m": 60.0, "h": 3600.0}
    value = str(text).strip().lower()
    factor = units.get(value[-1:], None)
    try:
        seconds = float(value[:-1] if factor else value) * (factor or 1.0)
    except ValueError:
        seconds = float("nan")
    if not seconds > 0:
        raise InputError(f"budget {text!r} must be a positive time such as 90m, 2h or 3600s.")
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

    Returns
    -------
    dict
        {run name: its legs so far (legs.json records)}.
    """
    runs = spec.runs()
    ranks = mpi_size()
    if ranks > 1 and budget:
        raise InputError(
            "under mpirun a study takes no --budget (the ranks could not agree when to stop); let each "
            "call run its legs to the end, or give the job's wall time to the scheduler and rerun."
        )
    if only is not None:
        if only not in runs:
            raise InputError(f"run {only!r} is not in the study; its runs are {', '.join(runs)}.")
        runs = {only: runs[only]}
    deadline = time.time() + budget if budget else None
    while True:
        todo = unfinished(runs, out)
        if not todo:
            break
        measured = shear_leg(todo, out, len(runs), deadline, progress, parallel and ranks == 1)
        if mpi_rank() > 0:  # the other ranks only shear; rank 0 measures and writes
            return {}
        if not measured or ranks > 1 or (deadline is not None and time.time() >= deadline):
            break  # under mpirun one leg a call (the ranks could not agree to go on)
    status = {name: legs_of(Path(out) / "runs" / name) for name in spec.runs()}
    if all(ended(Path(out) / "runs" / name, config) for name, config in spec.runs().items()):
        join_study(spec, out)
    return status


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
    started = time.time()
    run_many(jobs, progress and mpi_rank() == 0, side_by_side, deadline, stops)
    wall = time.time() - started  # side by side (or alone), each run had the whole of it
    leg_wall = wall if side_by_side or len(todo) == 1 else None
    if mpi_rank() > 0:
        return 0
    measured = 0
    for name, (config, kept, scratch) in todo.items():
        record = measure_leg(scratch, kept, config, wall_s=leg_wall)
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
        shutil.copytree(folder, target, dirs_exist_ok=True, ignore=shutil.ignore_patterns("joined"))
        adopted[name] = folder
    return adopted


def measure_study(spec, out):
    """Measure what each run wrote since its last leg as its next leg and carry it, without shearing
    (before the scratch folders are lost: the end of a job or a session). Returns {name: leg record
    or None}."""
    records = {}
    for name, config in spec.runs().items():
        kept, scratch = prepare(name, out)
        records[name] = measure_leg(scratch, kept, config) if (scratch / "state.json").exists() else None
    return records


def mpi_size():
    """The number of MPI ranks from the launcher's environment (1 when not under mpirun)."""
    for name in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE"):
        if name in os.environ:
            return int(os.environ[name])
    return 1


def join_study(spec, out):
    """numbers.csv (one row per run, `case_numbers` of its legs) and ensemble.csv (per speed: mean,
    standard error over seeds and count of each ENSEMBLE_KEYS number)."""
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
    write_csv_atomic(ensemble_claims(table, out, spec.preset, config), Path(out) / "claims.csv", index=False)
    figure_seeds(table, out, config.d_small, Path(out) / "thickness_seeds.png")
    return table, ensemble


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


def ensemble_table(numbers):
    """Per speed: mean, standard error (SD / sqrt(n), NaN for one seed) and n of each ENSEMBLE_KEYS."""
    rows = []
    for speed, group in numbers.groupby("u_top"):
        row = {"u_top": speed, "seeds": len(group)}
        for key in ENSEMBLE_KEYS:
            values = (
                pd.to_numeric(group.get(key), errors="coerce").dropna() if key in group else pd.Series([])
            )
            row[key] = float(values.mean()) if len(values) else np.nan
            row[f"{key}_se"] = float(values.std(ddof=1) / np.sqrt(len(values))) if len(values) > 1 else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def mean_se(values):
    """(mean, standard error SD / sqrt(n), n) of the finite values."""
    values = pd.to_numeric(pd.Series(values), errors="coerce").to_numpy(float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return np.nan, np.nan, 0
    se = values.std(ddof=1) / np.sqrt(values.size) if values.size > 1 else np.nan
    return float(values.mean()), float(se), int(values.size)


def mean_series(folders, name, column):
    """The seeds' mean of a time series (CSV `name` in each folder, indexed by t) on the first's times."""
    tables = [pd.read_csv(Path(f) / name, index_col="t")[column] for f in folders]
    t = tables[0].index.to_numpy(float)
    return pd.Series(
        np.mean([np.interp(t, s.index.to_numpy(float), s.to_numpy(float)) for s in tables], axis=0),
        index=pd.Index(t, name="t"),
    )


def mean_profile(folders):
    """The seeds' mean u_x profile [m/s] on the heights z [m] every seed has (each joined run's
    kinematics/profiles.csv), with u_x_se the standard error across the seeds (SD / sqrt(n))."""
    columns = []
    for folder in folders:
        profile = pd.read_csv(Path(folder) / "kinematics" / "profiles.csv", index_col="z")["u_x"]
        profile.index = np.round(profile.index.to_numpy(float), 9)  # one bin grid, whatever the last bits
        columns.append(profile)
    table = pd.concat(columns, axis=1).dropna()
    spread = table.std(axis=1, ddof=1) / np.sqrt(table.shape[1])
    return pd.DataFrame({"u_x": table.mean(axis=1), "u_x_se": spread}).rename_axis("z")


def mean_profile_fit(rows, folders):
    """3b over seeds: the two-zone fit of the seeds' mean u_x profile (errors: their scatter) below
    their mean top, with creep's mean u_x below its z_c, as the dict `verdicts.exponential_then_creep`
    takes (None with too few moving bins), and that top [m]."""
    profile = mean_profile(folders)
    top = float(np.mean(rows["z_s"]))
    fit = profile_fit(profile, top)
    if fit is None:
        return None, top
    creep = kin.creep_velocity(profile, fit.z_c) if fit.accepted else (np.nan, np.nan)
    return {
        **fit.as_dict(),
        "fit_accepted": fit.accepted,
        "fit_why": fit.why,
        "u_creep": creep[0],
        "u_creep_se": creep[1],
    }, top


def fit_text(fit):
    """The mean profile's fit (form, beta H, z_c, creep u_x) as text."""
    if fit is None:
        return "no velocity fit of the seeds' mean profile (too few moving bins)"
    return (
        f"the seeds' mean profile: {fit['form']} fit, beta H {fit['beta_hat']:.1f}, "
        f"z_c {fit['z_c'] * 1e3:.1f} +- {fit['z_c_stderr'] * 1e3:.1f} mm, "
        f"creep u_x {fit['u_creep'] * 1e3:.4f} +- {fit['u_creep_se'] * 1e3:.4f} mm/s"
    )


def deep_rise(rows):
    """Each run's deep MSD exponent rise, alpha_deep_long - alpha_deep_short (NaN where absent)."""
    column = lambda name: pd.to_numeric(rows.get(name, np.nan), errors="coerce")
    return column("alpha_deep_long") - column("alpha_deep_short")


def armor_source(folders):
    """(armor CSV name, what it measures) that every seed's joined folder has: armor_volume.csv (every
    bed grain over the whole cell, round 4's least noisy signal) where all have it, else armor.csv
    (the virtual sheets, all that the seeds sheared before 2026-12-21 kept)."""
    if all((Path(f) / "armor_volume.csv").exists() for f in folders):
        return "armor_volume.csv", "phi_l_volume.nc", "every bed grain over the cell"
    return "armor.csv", "phi_l.nc", "the virtual sheets"


def seed_scores(folders, armor_name, speed, d_small):
    """Each seed's `score_prediction` of the model calibrated from its own kinematics against its
    solid-equivalent armor (references: no armor, straight growth and the paper's model at the drive)."""
    from bedarmor.measure.score import score_prediction

    scores = []
    for k, folder in enumerate(folders):
        source = pd.read_csv(Path(folder) / armor_name, index_col="t")["thickness_solid"]
        model = pd.read_csv(Path(folder) / "model_calibrated_armor.csv", index_col="t")["thickness_solid"]
        paper = paper_model_series(speed, source.index)
        references = {} if paper is None else {"the paper's model": paper["thickness_solid"]}
        scores.append(score_prediction(model, source, references, scale=d_small, seed=k))
    return scores


def out_of_sample_scores(folders, armor_name, speed, d_small):
    """Leave one seed out (issue 31 part 2): each seed's armor predicted by the model calibrated from
    the other seeds' kinematics (`continuum.calibrate.pooled_calibration`: their means, with this
    seed's own top, first profile and span), run and scored as `seed_scores`; the predicted series
    is written beside the seed's (joined/model_left_out_armor.csv)."""
    from bedarmor.continuum.calibrate import pooled_calibration
    from bedarmor.continuum.model import run as run_model
    from bedarmor.continuum.settings import load_config
    from bedarmor.measure.armor import armor_metrics
    from bedarmor.measure.score import score_prediction

    if not all((Path(f) / "model_calibrated.toml").exists() for f in folders):
        return []  # a seed without a calibration (no accepted velocity fit): not judged
    configs = [load_config(Path(f) / "model_calibrated.toml") for f in folders]
    scores = []
    for k, folder in enumerate(folders):
        source = pd.read_csv(Path(folder) / armor_name, index_col="t")["thickness_solid"]
        model = run_model(pooled_calibration(configs[:k] + configs[k + 1 :], configs[k]))
        metrics = armor_metrics(model, z_s=model.attrs.get("z_s", float(model["z"].max())))
        metrics.index = metrics.index + float(source.index[0])
        metrics.to_csv(Path(folder) / "model_left_out_armor.csv")
        paper = paper_model_series(speed, source.index)
        references = {} if paper is None else {"the paper's model": paper["thickness_solid"]}
        scores.append(score_prediction(metrics["thickness_solid"], source, references, scale=d_small, seed=k))
    return scores


def speed_verdicts(rows, folders, scale, config, fit, top, speed):
    """({claim: Verdict}, {claim: what the ensemble measured, as text}) at one speed over its seeds,
    by the round-4 rules (docs/parameters.md); fit, top: `mean_profile_fit` of the seeds."""
    from bedarmor.continuum.paper import estimates
    from bedarmor.measure.armor import depletion_zones
    from bedarmor.measure.score import ensemble_skill
    from bedarmor.measure.stages import stage_test
    from bedarmor.report import verdicts as v

    short = v.enough_seeds(len(rows))
    if short is not None:
        return dict.fromkeys(ENSEMBLE_CLAIMS, short), {}
    column = lambda key: pd.to_numeric(rows[key], errors="coerce") if key in rows else rows["seed"] * np.nan
    armor_name, field_name, signal = armor_source(folders)
    out = {"3a": v.rise_round4(column("q"), column("separation_end"))}
    out["3b"] = v.exponential_then_creep([fit], [top])
    zones = pd.DataFrame(
        [
            depletion_zones(
                xr.load_dataset(Path(f) / field_name),
                pd.read_csv(Path(f) / armor_name, index_col="t"),
                2 * config.d_small,
                config.d_large,
            )
            for f in folders
        ]
    )
    out["3c"] = v.depletion_round4(zones["zone_retained"], zones["deep_retained"] - zones["zone_retained"])
    thickness = mean_series(folders, armor_name, "thickness")
    stages = stage_test(thickness.index, thickness.to_numpy() / config.d_small, seeds=len(folders))
    out["3d"] = (
        v.stage_verdict(stages)
        if scale in v.JUDGING_SCALES
        else v.Verdict(None, f"a slow stage cannot show in the {scale} scale's few seconds")
    )
    skill = ensemble_skill(seed_scores(folders, armor_name, speed, config.d_small))
    out["4b"] = v.skill_verdict(skill)
    left_out = ensemble_skill(out_of_sample_scores(folders, armor_name, speed, config.d_small))
    out["4b-out"] = v.skill_verdict(left_out)
    out["5"] = v.msd_round4(
        column("alpha_shallow_short"),
        column("alpha_deep_short"),
        column("alpha_deep_long"),
        column("depth_deep"),
        column("z_s"),
        config.d_large,
    )
    out["6"] = v.ratio_round4(column("u_z_bedload"), column("ratio"), estimates()["ratio"])
    measured = {
        "3b": fit_text(fit),
        "3c": f"retained share below the armor {v.interval_text(v.mean_interval(zones['zone_retained']))}, "
        f"in the bed beneath {v.interval_text(v.mean_interval(zones['deep_retained']))} ({signal})",
        "3d": f"the seeds' mean phi_l thickness ({signal}): onset {stages.onset:.3g} s, rapid/slow "
        f"{stages.ratio:.3g}, p = {stages.p_value:.3f}, power {stages.power:.2f}, noise SD "
        f"{stages.noise_sd:.2f} d_s (lag-1 {stages.noise_rho:.2f})",
        "4b": f"skill of each seed's calibrated model ({signal}, solid-equivalent), power "
        f"{skill['power']:.2f}: "
        + "; ".join(f"against {k} {v.interval_text(i)}" for k, i in skill["skill"].items()),
        "4b-out": f"skill of the model calibrated from the other seeds' kinematics, each seed left out "
        f"({signal}, solid-equivalent), power {left_out['power']:.2f}: "
        + "; ".join(f"against {k} {v.interval_text(i)}" for k, i in left_out["skill"].items()),
    }
    return out, measured


def ensemble_claims(numbers, out, scale, config):
    """The column claims over seeds (docs/parameters.md, "Ensemble rules"), one row per claim with
    the verdict at each speed and overall; `numbers` is numbers.csv (one row per run)."""
    from bedarmor.report import verdicts as v

    per_speed, measured, ends = {}, {}, {}
    for speed, rows in numbers.groupby("u_top"):
        folders = [Path(out) / "runs" / name / "joined" for name in rows["run"]]
        label = f"u_top {speed:g}"
        per_speed[label], measured[label] = speed_verdicts(
            rows, folders, scale, config, *mean_profile_fit(rows, folders), speed
        )
        ends[speed] = (rows, folders)
    table = []
    for claim in ENSEMBLE_CLAIMS:
        verdict = v.each_speed({k: verdicts[claim] for k, verdicts in per_speed.items()})
        table.append(
            {
                "id": claim,
                "verdict": verdict.text,
                "why": verdict.why,
                "seeds": ", ".join(f"u_top {speed:g}: {len(end[0])}" for speed, end in ends.items()),
                "measured": " | ".join(
                    f"{k}: {texts[claim]}" for k, texts in measured.items() if claim in texts
                ),
                "per_seed": seed_values(numbers, claim),
            }
        )
    if len(ends) == 2:
        verdict, text = claim_4(*(ends[speed] for speed in sorted(ends)), sorted(ends), config)
        table.append(
            {
                "id": "4",
                "verdict": verdict.text,
                "why": verdict.why,
                "seeds": " / ".join(str(len(ends[speed][0])) for speed in sorted(ends)),
                "measured": text,
                "per_seed": seed_values(numbers, "4"),
            }
        )
    return pd.DataFrame(table)


def paper_model_skill(rows, folders, speed, config):
    """(Verdict, text) of the paper's model (the Table S1 run at this drive) as a prediction of each
    seed's phi_l armor at matched surface displacement (`paper_model_series` with the seed's U_s;
    docs/parameters.md, "4 at matched surface displacement"), by `ensemble_skill`; not judged where
    the paper has no run at this drive, fewer than MIN_SEEDS seeds have an accepted velocity fit, or
    the model has no armor over the matched span."""
    from bedarmor.continuum.predict import surface_velocity
    from bedarmor.measure.intervals import MIN_SEEDS
    from bedarmor.measure.score import ensemble_skill, score_prediction
    from bedarmor.report import verdicts as v

    armor_name = armor_source(folders)[0]
    label = f"u_top {speed:g}"
    if paper_case(speed) is None:
        return v.Verdict(
            None, f"{label}: the paper has no model run at this drive"
        ), f"{label}: no Table S1 run"
    pairs = [
        (pd.read_csv(Path(f) / armor_name, index_col="t")["thickness"], surface_velocity(f)) for f in folders
    ]
    pairs = [(series, U_s) for series, U_s in pairs if U_s is not None]
    if len(pairs) < MIN_SEEDS:
        why = f"{label}: {len(pairs)} seeds have an accepted velocity fit (U_s), under {MIN_SEEDS}"
        return v.Verdict(None, why + " (not judged)"), why
    papers = [paper_model_series(speed, series.index, U_s) for series, U_s in pairs]
    reach = ", ".join(f"{p['t_model'].iloc[-1]:.0f}" for p in papers)
    if not max(p["thickness"].max() for p in papers) > 0:
        return (
            v.Verdict(None, f"{label}: the paper's model has no armor over the matched span (not judged)"),
            f"{label}: the Table S1 model has no armor by its matched times {reach} s",
        )  # fmt: skip
    skill = ensemble_skill(
        [
            score_prediction(paper["thickness"], series, scale=config.d_small, seed=k)
            for k, (paper, (series, _)) in enumerate(zip(papers, pairs))
        ]
    )
    ends = ", ".join(f"{p['thickness'].iloc[-1] * 1e3:.2f}" for p in papers)
    text = (
        f"{label}: at matched surface displacement (model times to {reach} s) the Table S1 model ends at "
        f"{ends} mm; skill "
        + "; ".join(f"against {k} {v.interval_text(i)}" for k, i in skill["skill"].items())
    )
    return v.Verdict(v.skill_verdict(skill).holds, f"{label}: {skill['why']}"), text


def claim_4(slow, fast, speeds, config):
    """4 over seeds (round 4): the DEM against the model reconstructed from Table S1 (the paper's
    experiments' series are not published): thicker at the higher drive (`thicker_round4`), and the
    Table S1 model's skill as a prediction of the seeds' armor at each drive; (Verdict, text)."""
    from bedarmor.report import verdicts as v

    ordering = v.thicker_round4(slow[0]["thickness_end"], fast[0]["thickness_end"])
    parts = [
        paper_model_skill(rows, folders, speed, config)
        for (rows, folders), speed in zip((slow, fast), speeds)
    ]
    verdict = ordering if ordering.holds is False else v.all_of([ordering, *(p[0] for p in parts)])
    text = " | ".join([ordering.why, *(p[1] for p in parts)])
    return verdict, "the DEM against the model reconstructed from Table S1: " + text


def seed_values(numbers, claim):
    """The claim's number (PER_SEED) for each seed and its mean +- standard error, per speed, as text;
    numbers: numbers.csv (one row per run)."""
    column, factor, unit = PER_SEED[claim]
    numbers = numbers.assign(alpha_deep_rise=deep_rise(numbers))
    parts = []
    for speed, rows in numbers.groupby("u_top"):
        values = (
            pd.to_numeric(rows[column], errors="coerce") * factor if column in rows else rows["seed"] * np.nan
        )
        mean, se, _ = mean_se(values)
        each = ", ".join(f"seed {seed} {value:.3g}" for seed, value in zip(rows["seed"], values))
        spread = f"+- {se:.2g}" if np.isfinite(se) else "(no scatter from one seed)"
        parts.append(f"u_top {speed:g}: {column} {each}; mean {mean:.3g} {spread} {unit}".rstrip())
    return " | ".join(parts)


def figure_seeds(numbers, out, d_small, path):
    """Every seed's armor thickness (phi_l, from the one top) with the seeds' mean, one panel per speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = sorted(numbers["u_top"].unique())
    fig, axes = plt.subplots(1, len(speeds), figsize=(5 * len(speeds), 3.6), sharey=True, squeeze=False)
    for ax, speed in zip(axes[0], speeds):
        rows = numbers[numbers["u_top"] == speed]
        folders = [Path(out) / "runs" / name / "joined" for name in rows["run"]]
        for folder, seed in zip(folders, rows["seed"]):
            series = pd.read_csv(folder / "armor.csv", index_col="t")["thickness"]
            ax.plot(series.index, series / d_small, lw=0.8, alpha=0.6, label=f"seed {seed}")
        mean = mean_series(folders, "armor.csv", "thickness")
        ax.plot(mean.index, mean / d_small, color="k", lw=1.8, label="mean")
        ax.set(title=f"u_top = {speed:g} m/s ({len(rows)} seeds)", xlabel="t [s]")
    axes[0][0].set_ylabel("armor thickness / d_s")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def study_status(spec, out):
    """One line per run: legs measured, simulated time reached, ended or not."""
    lines = []
    for name, config in spec.runs().items():
        legs = legs_of(Path(out) / "runs" / name)
        reached = legs[-1]["t1"] if legs else 0.0
        lines.append(f"{name}: {len(legs)} legs, t = {reached:.2f} of {config.shear_time:g} s")
    return lines


def interpolation_peer(study, u_top, column="thickness_solid"):
    """The trivial peer of a prediction at u_top: at each time, the linear interpolation in u_top of
    the study's two nearest speeds' mean armor series [m] (each speed's seeds' mean)."""
    numbers = pd.read_csv(Path(study) / "numbers.csv")
    speeds = sorted(numbers["u_top"].unique())
    low = max([s for s in speeds if s <= u_top], default=speeds[0])
    high = min([s for s in speeds if s >= u_top], default=speeds[-1])
    means = {}
    for speed in {low, high}:
        folders = [
            Path(study) / "runs" / name / "joined" for name in numbers.loc[numbers["u_top"] == speed, "run"]
        ]
        means[speed] = mean_series(folders, armor_source(folders)[0], column)
    if low == high:
        return means[low]
    w = (u_top - low) / (high - low)
    t = means[low].index.to_numpy(float)
    upper = np.interp(t, means[high].index.to_numpy(float), means[high].to_numpy(float))
    return pd.Series((1 - w) * means[low].to_numpy(float) + w * upper, index=means[low].index)


def figure_prediction(study, prediction, u_top, path, d_small, column="thickness_solid"):
    """The armor predicted at a drive (prediction/armor.csv with its band.csv), the interpolation peer
    and the study's speeds' mean series, against time, in d_s."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    armor = pd.read_csv(Path(prediction) / "armor.csv", index_col="t")[column]
    band = pd.read_csv(Path(prediction) / "band.csv", index_col="t")
    fig, ax = plt.subplots(figsize=(6, 3.8), constrained_layout=True)
    ax.fill_between(band.index, band[f"{column}_low"] / d_small, band[f"{column}_high"] / d_small,
                    color="C3", alpha=0.3, label="the laws' band (16-84 %)")  # fmt: skip
    ax.plot(armor.index, armor / d_small, color="C3", lw=2, label=f"predicted, u_top = {u_top:g} m/s")
    peer = interpolation_peer(study, u_top, column)
    ax.plot(peer.index, peer / d_small, color="k", ls="--", label="interpolation of the seeds' means")
    numbers = pd.read_csv(Path(study) / "numbers.csv")
    for k, (speed, group) in enumerate(numbers.groupby("u_top")):
        folders = [Path(study) / "runs" / name / "joined" for name in group["run"]]
        mean = mean_series(folders, armor_source(folders)[0], column)
        ax.plot(
            mean.index,
            mean / d_small,
            color=f"C{k}",
            lw=1,
            label=f"u_top {speed:g} m/s, mean of {len(group)} seeds",
        )
    ax.set(xlabel="t [s]", ylabel="solid-equivalent armor / d_s", title="armor at a drive never run")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
