"""Run the DEM in-process through the LAMMPS Python module, on one rank or under mpirun.

Output folder:
  config.toml          the exact settings used
  provenance.json      the bedarmor and LAMMPS versions, the contact law, the deck's fingerprint
  bed.data             the random insertion (LAMMPS data file)
  settle.json          settling time, rms speed, packing fraction and bed height
  particles/           the ParticleTable, one Parquet file per frame (frame-000123.parquet)
  particles_dense/     with dense_interval: frames every dense_interval over the first dense_window s
  thermo.csv           step, t, atoms, ke, rms speed of the bed, top of the bed
  restart/             LAMMPS restart files every restart_interval (for --resume)
  log.lammps           LAMMPS's own log
t = 0 is the start of shearing. A killed run resumes from its last restart file; frames and thermo
rows written after it are dropped and written again, so none is lost or duplicated.
"""

import json
import os
import re
import time
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from bedarmor._version import __version__
from bedarmor.dem import deck
from bedarmor.dem.contact import contact_model, lean_coefficients
from bedarmor.dem.engine import lammps_errors, lammps_message, lammps_path, new_lammps
from bedarmor.dem.settings import load_dem_config
from bedarmor.errors import InputError, brief
from bedarmor.fileio import one_writer, read_json, write_text_atomic
from bedarmor.measure.concentration import concentration_field
from bedarmor.measure.particles import SPECIES

IMAGE_BITS, IMAGE_MAX = 10, 512  # LAMMPS's default image-flag packing (IMGBITS, IMGMAX)


def _as_array(data, columns=1):
    array = np.ctypeslib.as_array(data)
    return array.reshape(-1, columns) if columns > 1 else array


def snapshot(lmp, config, frame, t):
    """The current particles as a ParticleTable (collective: every rank must call it)."""
    x = _as_array(lmp.gather_atoms("x", 1, 3), 3)
    v = _as_array(lmp.gather_atoms("v", 1, 3), 3)
    radius = _as_array(lmp.gather_atoms("radius", 1, 1))
    types = _as_array(lmp.gather_atoms("type", 0, 1))
    image = _as_array(lmp.gather_atoms("image", 0, 1)).astype(np.int64)
    image_x = (image & ((1 << IMAGE_BITS) - 1)) - IMAGE_MAX
    return frame_table(
        np.arange(1, types.size + 1),
        types,
        2 * radius,
        x[:, 0] + image_x * config.length_x,
        x[:, 1],
        x[:, 2],
        v[:, 0],
        v[:, 2],
        frame,
        t,
    )


def frame_table(ids, types, d, x, y, z, vx, vz, frame, t):
    """One frame of DEM particles as ParticleTable rows (types 2 and 3 are large; 3 is the driven layer)."""
    species = np.where(types == deck.SMALL, "small", "large")
    return pd.DataFrame(
        {
            "frame": np.full(ids.size, frame, dtype=np.int64),
            "t": float(t),
            "x": x,
            "y": y,
            "z": z,
            "d": d,
            "species": pd.Categorical(species, dtype=SPECIES),
            "particle": ids.astype(np.int64),
            "vx": vx,
            "vz": vz,
            "driven": types == deck.DRIVEN,
        }
    )


def volumetric_field(table, config):
    """ConcentrationField of a DEM ParticleTable from exact sphere volumes in slabs of d_s/2 over the cell."""
    return concentration_field(
        table,
        config.d_small / 2,
        z_range=(0.0, float(table["z"].max()) + config.d_large),
        width=config.length_x,
        depth=config.width_y,
        volumetric=True,
    )


def bed_packing(table, config):
    """(packing fraction in the bed's interior, bed surface z_s [m]) from 3-D sphere volumes."""
    field = volumetric_field(table, config)
    z_s = field.attrs.get("z_s", np.nan)
    interior = (field["z"] > config.d_large) & (field["z"] < z_s - config.d_large)
    return float(field["packing"].isel(t=0).where(interior).mean()), float(z_s)


PROVENANCE = "a bedarmor run's provenance record"


class Outputs:
    """Where one run writes; only rank 0 writes files."""

    def __init__(self, out_dir, rank):
        self.root = Path(out_dir)
        self.rank = rank
        self.frames = self.root / "particles"
        self.dense = self.root / "particles_dense"
        self.restarts = self.root / "restart"
        self.thermo = self.root / "thermo.csv"
        if rank == 0:
            for folder in (self.root, self.frames, self.restarts):
                folder.mkdir(parents=True, exist_ok=True)

    def write_frame(self, table, dense=False):
        if self.rank == 0:
            folder = self.dense if dense else self.frames
            folder.mkdir(exist_ok=True)
            frame = int(table["frame"].iloc[0])
            partial = folder / f".frame-{frame:06d}.parquet"
            table.to_parquet(partial, index=False)
            partial.rename(folder / f"frame-{frame:06d}.parquet")  # a frame appears whole or not at all

    def append_thermo(self, rows):
        if self.rank == 0 and rows:
            pd.DataFrame(rows).to_csv(self.thermo, mode="a", header=not self.thermo.exists(), index=False)

    def latest_restart(self):
        """(step, path) of the newest complete restart file, or None.

        state.json is read as data: a whole step >= 0 and the file name that step's restart has
        (`restart_name`), which must exist in restart/; anything else is refused in one sentence."""
        state = self.root / "state.json"
        if not state.exists():
            return None
        where = f"{str(state)!r}"
        saved = read_json(state, what="a bedarmor run's state file")
        step = saved.get("step")
        if isinstance(step, bool) or not isinstance(step, int) or step < 0:
            raise InputError(f"{where} gives no whole step >= 0 (got {step!r}); the run cannot resume.")
        if set(saved) != {"step", "file"} or saved["file"] != restart_name(step):
            raise InputError(
                f"{where} names the restart file {saved.get('file')!r}, not {restart_name(step)!r} "
                "of its step; the run cannot resume from it."
            )
        path = self.restarts / restart_name(step)
        if not path.is_file():
            raise InputError(f"{where} names {str(path)!r}, which is missing; the run cannot resume.")
        return step, path

    def mark_restart(self, step, name):
        if self.rank == 0:
            write_text_atomic(self.root / "state.json", json.dumps({"step": step, "file": name}))
            for old in self.restarts.glob("*.restart"):
                if old.name != name:
                    old.unlink()

    def drop_after(self, step, steps_per_frame, steps_per_dense=None):
        """Remove frames and thermo rows later than `step` (written after the restart we resume from)."""
        if self.rank != 0:
            return
        for folder, per in ((self.frames, steps_per_frame), (self.dense, steps_per_dense)):
            for path in folder.glob("frame-*.parquet") if per else ():
                if int(path.stem.split("-")[1]) * per > step:
                    path.unlink()
        if self.thermo.exists():
            thermo = pd.read_csv(self.thermo, on_bad_lines="skip").dropna()  # a row torn by a kill goes
            partial = self.thermo.with_name(".thermo.csv.partial")
            thermo[thermo["step"] <= step].to_csv(partial, index=False)
            os.replace(partial, self.thermo)


def thermo_row(lmp, config):
    step = int(lmp.get_thermo("step"))
    return {
        "step": step,
        "t": step * config.timestep,
        "atoms": int(lmp.get_natoms()),
        "ke": lmp.get_thermo("ke"),
        "rms_speed": lmp.extract_variable("rms_speed"),
        "z_max": lmp.extract_compute("zmax", 0, 0),
    }


def settle(lmp, config, outputs, progress):
    """Settle under gravity in chunks until the rms speed drops below settle_speed (or settle_time ends)."""
    total = config.steps(config.settle_time)
    chunk = max(min(1000, total // 20), 1)
    done, started = 0, time.perf_counter()
    with tqdm(
        total=config.settle_time,
        unit="s",
        desc="settling",
        disable=not progress,
        mininterval=1.0,
        bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} s [{elapsed}<{remaining}{postfix}]",
    ) as bar:
        while done < total:
            n = min(chunk, total - done)
            lmp.command(f"run {n} post no")
            done += n
            rms = lmp.extract_variable("rms_speed")
            bar.update(n * config.timestep)
            bar.set_postfix_str(f"rms speed {rms:.2g} m/s")
            if rms < config.settle_speed:
                break
    table = snapshot(lmp, config, 0, 0.0)
    packing, z_s = bed_packing(table, config)
    summary = {
        "settle_time": done * config.timestep,
        "steps": done,
        "rms_speed": rms,
        "packing": packing,
        "bed_height": z_s,
        "wall_seconds": time.perf_counter() - started,
    }
    if outputs.rank == 0:
        write_text_atomic(outputs.root / "settle.json", json.dumps(summary, indent=2))
    return summary


def prepare(lmp, config, outputs, progress):
    """Insert, settle, add the driven top layer; t = 0 of shearing."""
    data_file = outputs.root / "bed.data"
    if outputs.rank == 0:
        deck.write_data_file(data_file, config)
    lmp.commands_list(deck.setup_commands(config, data_file))
    lmp.command(f"thermo {config.steps(config.thermo_interval)}")
    lmp.commands_list(deck.grow_commands(config))
    settle(lmp, config, outputs, progress)
    lmp.commands_list(deck.top_layer_commands(config))
    lmp.command("reset_timestep 0")
    lmp.command("run 0 post no")
    first = snapshot(lmp, config, 0, 0.0)
    outputs.write_frame(first)
    if config.dense_interval:
        outputs.write_frame(first, dense=True)
    outputs.append_thermo([thermo_row(lmp, config)])
    write_restart(lmp, outputs, 0)


def restore(lmp, config, restart_file):
    """Rebuild the system from a restart file (atoms, groups, pair coefficients, contact history); one
    sentence where LAMMPS cannot read it (cut short or edited)."""
    commands = deck.restart_commands(config, restart_file)
    try:
        lmp.commands_list(commands[:3])  # up to and with read_restart
    except Exception as err:
        message = lammps_message(err)
        if message is None:
            raise
        raise InputError(
            f"LAMMPS cannot read the restart file {str(restart_file)!r} ({message.rstrip('.')}): it is cut "
            "short or damaged, so the run cannot resume from it; start it again in a new folder."
        ) from None
    lmp.commands_list(
        [
            *commands[3:],
            f"thermo {config.steps(config.thermo_interval)}",
            "run 0 post no",
        ]
    )


def restart_name(step):
    """The name of the restart file written at time step `step`."""
    return f"shear-{step:010d}.restart"


def write_restart(lmp, outputs, step):
    name = restart_name(step)
    lmp.command(f"write_restart {lammps_path(outputs.restarts / name)}")
    outputs.mark_restart(step, name)


def shear(lmp, config, outputs, start_step, progress, deadline=None, stop_step=None):
    """Shear from start_step to the end, writing frames, thermo rows and restart files; stop early at
    the first restart file after the wall-clock deadline or at/after stop_step."""
    per_frame = config.steps(config.output_interval)
    per_thermo = max(min(config.steps(config.thermo_interval), per_frame), 1)
    per_restart = per_frame * int(round(config.restart_interval / config.output_interval))
    end = config.steps(config.shear_time)
    per_dense = config.steps(config.dense_interval) if config.dense_interval else None
    dense_end = config.steps(config.dense_window) if per_dense else -1
    step = start_step
    started, n_atoms = time.perf_counter(), lmp.get_natoms()
    with tqdm(
        total=config.shear_time,
        initial=start_step * config.timestep,
        unit="s",
        desc="shearing",
        disable=not progress,
        bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} s [{elapsed}<{remaining}{postfix}]",
    ) as bar:
        while step < end:
            target = min((step // per_frame + 1) * per_frame, end)
            if per_dense and step < dense_end:
                target = min(target, (step // per_dense + 1) * per_dense)
            rows = []
            while step < target:
                n = min(per_thermo - step % per_thermo, target - step)
                lmp.command(f"run {n} pre no post no")
                step += n
                if step % per_thermo == 0:
                    rows.append(thermo_row(lmp, config))
            if step % per_frame == 0:
                outputs.write_frame(snapshot(lmp, config, step // per_frame, step * config.timestep))
            if per_dense and step % per_dense == 0 and step <= dense_end:
                outputs.write_frame(
                    snapshot(lmp, config, step // per_dense, step * config.timestep), dense=True
                )
            outputs.append_thermo(rows)
            if step % per_restart == 0 or step == end:
                write_restart(lmp, outputs, step)
                late = deadline is not None and time.time() >= deadline
                if (late or (stop_step is not None and step >= stop_step)) and step < end:
                    break  # a leg ends at a restart file, so the next leg resumes with nothing lost
            rate = (step - start_step) / max(time.perf_counter() - started, 1e-9)
            bar.update(step * config.timestep - bar.n)
            bar.set_postfix_str(f"{rate:.0f} steps/s, {rate * n_atoms:.3g} particle-steps/s")
    return (step - start_step) / max(time.perf_counter() - started, 1e-9)


def provenance_of(lmp, config, out, saved):
    """The run's provenance: versions, contact law, the deck's fingerprint, and every resume so far
    (the step it resumed from, when, by which bedarmor): a resumed run is not bit-identical to an
    uninterrupted one, since the granular contact history does not restart exactly (docs/dem.md)."""
    previous = Path(out) / "provenance.json"
    resumes = read_json(previous, what=PROVENANCE).get("resumes", []) if saved and previous.exists() else []
    if saved:
        resumes.append(
            {
                "step": int(saved[0]),
                "at": time.strftime("%Y-%m-%d %H:%M:%S"),
                "bedarmor": __version__,
                "engine": config.contact_engine,
            }
        )
    return {
        "bedarmor": __version__,
        "lammps": lmp.version(),
        "contact": contact_model(config)
        if config.tangential_law == "mindlin/force"
        else f"bedarmor/granular {lean_coefficients(config)}",
        "engine": config.contact_engine,
        "deck": deck.deck_fingerprint(config),
        "resumes": resumes,
    }


def check_same_config(out_dir, config):
    """Refuse to continue or reuse a run in out_dir that was started with other settings, or with
    other LAMMPS commands (another contact law, deposition or drive: provenance.json records the
    deck's fingerprint). A newer bedarmor with the same deck may continue it, and a longer shear_time
    carries the run on past its end (its shear so far is the same)."""
    saved = Path(out_dir) / "config.toml"
    if not saved.exists():
        return
    old, new = load_dem_config(saved).to_dict()["dem"], config.to_dict()["dem"]
    engines = {"contact_engine"}  # which style computes the law; the fingerprint below checks the law
    longer = {"shear_time"} if new["shear_time"] >= old["shear_time"] else set()
    changed = [k for k in sorted((set(old) | set(new)) - engines - longer) if old.get(k) != new.get(k)]
    if changed:
        key = changed[0]
        hint = " (a run may be carried on for longer, never cut shorter)" if key == "shear_time" else ""
        raise InputError(
            f"{str(out_dir)!r} holds a DEM run with other settings ({key}: {old.get(key)!r} -> "
            f"{new.get(key)!r}){hint}; choose another folder or remove it."
        )
    provenance = Path(out_dir) / "provenance.json"
    made = read_json(provenance, what=PROVENANCE) if provenance.exists() else {}
    if made.get("engine") == "lean" and config.contact_engine == "granular":
        raise InputError(
            f"{str(out_dir)!r} holds a DEM run on bedarmor's lean contact style; pair granular cannot take "
            "over its contact history, so keep contact_engine = 'lean' to continue it."
        )
    if made.get("deck") != deck.deck_fingerprint(config):
        version = made.get("bedarmor", "of an unrecorded version")
        raise InputError(
            f"{str(out_dir)!r} holds a DEM run made by bedarmor {version} with other LAMMPS commands "
            f"than bedarmor {__version__} issues (contact law, deposition or drive); choose another "
            "folder or remove it."
        )


def run_dem(
    config,
    out_dir,
    *,
    resume: bool = False,
    progress: bool = True,
    deadline: float | None = None,
    stop_time: float | None = None,
) -> Path:
    """Run (or resume) one DEM simulation on LAMMPS, on one rank or all ranks of mpirun.

    Parameters
    ----------
    config : DemConfig
        Geometry, materials, protocol (`dem_config`).
    out_dir : path
        Output folder (the layout is in this module's docstring).
    resume : bool
        Continue a killed run from its last restart file.
    progress : bool
        Show a progress bar (rank 0).
    deadline : float, optional
        A wall-clock time (`time.time()`, s) after which the run stops at its next restart file
        (a leg of a long study); `--resume` continues it. performance.json is written only when
        the run has ended.
    stop_time : float, optional
        A time of shear [s] at whose restart file (or the first after it) the run stops, as at a
        deadline.

    Returns
    -------
    Path
        The output folder.
    """
    out = Path(out_dir)
    lammps_path(out.absolute())  # a folder LAMMPS cannot be given is refused before anything is made
    with one_writer(out):  # one run writes a folder at a time
        return run_in(config, out, resume, progress, deadline, stop_time)


def simulate(lmp, config, outputs, saved, progress, deadline, stop_time):
    """Settle (or restore the restart `saved`, (step, path)) and shear; the shear's steps/s."""
    if saved is None:
        prepare(lmp, config, outputs, progress)
        start = 0
    else:
        start, restart_file = saved
        per_dense = config.steps(config.dense_interval) if config.dense_interval else None
        outputs.drop_after(start, config.steps(config.output_interval), per_dense)
        restore(lmp, config, restart_file)
    stop_step = config.steps(stop_time) if stop_time is not None else None
    return shear(lmp, config, outputs, start, progress, deadline, stop_step)


def run_in(config, out, resume, progress, deadline, stop_time):
    """`run_dem` once its folder is this process's alone."""
    lmp = new_lammps(out / "log.lammps")
    rank = lmp.extract_setting("world_rank")
    outputs = Outputs(out, rank)
    progress = progress and rank == 0
    saved = outputs.latest_restart() if resume else None
    if resume and saved is None:
        raise InputError(
            f"there is nothing to resume in {str(out)!r} (no restart file); run without --resume."
        )
    if not resume and outputs.latest_restart() is not None:
        raise InputError(
            f"{str(out)!r} already holds a run; use --resume to continue it or choose another --out."
        )
    if resume:
        check_same_config(out, config)
    if rank == 0:
        write_text_atomic(out / "config.toml", config.to_toml())
        write_text_atomic(
            out / "provenance.json", json.dumps(provenance_of(lmp, config, out, saved), indent=2)
        )
    with lammps_errors(lmp, out, outputs.latest_restart):
        rate = simulate(lmp, config, outputs, saved, progress, deadline, stop_time)
    if rank == 0 and outputs.latest_restart()[0] >= config.steps(config.shear_time):
        write_text_atomic(
            out / "performance.json",
            json.dumps(
                {
                    "ranks": lmp.extract_setting("world_size"),
                    "steps_per_second": rate,
                    "atoms": lmp.get_natoms(),
                    "particle_steps_per_second": rate * lmp.get_natoms(),
                }
            ),
        )
    lmp.close()
    return out


def read_frames(out_dir, frames=None, dense: bool = False) -> pd.DataFrame:
    """The ParticleTable of a DEM run.

    Parameters
    ----------
    out_dir : path
        The run's output folder.
    frames : iterable of int, optional
        Frame numbers to read (default: all).
    dense : bool
        Read the dense record (particles_dense/, every dense_interval) instead.

    Returns
    -------
    DataFrame
        frame, t [s], x, y, z, d [m], species, particle, vx, vz [m/s], driven; sorted by frame and
        particle.
    """
    folder = Path(out_dir) / ("particles_dense" if dense else "particles")
    paths = sorted(folder.glob("frame-*.parquet"))
    if frames is not None:
        wanted = set(frames)
        paths = [p for p in paths if int(p.stem.split("-")[1]) in wanted]
    if not paths:
        raise InputError(f"no particle frames in {str(folder)!r}.")
    table = pd.concat([read_frame_file(p) for p in paths], ignore_index=True)
    table["species"] = table["species"].astype(SPECIES)
    return table.sort_values(["frame", "particle"], ignore_index=True)


FRAME_COLUMNS = ("frame", "t", "x", "z", "d", "species", "particle")


def read_frame_file(path):
    """One frame file of a run; one sentence where it is damaged or lacks a ParticleTable's columns."""
    try:
        frame = pd.read_parquet(path)
    except Exception as err:  # pyarrow raises its own kinds for a torn or foreign file
        raise InputError(
            f"frame file {str(path)!r} could not be read ({brief(err)}); run the leg again."
        ) from None
    missing = [c for c in FRAME_COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(f"frame file {str(path)!r} lacks the columns {', '.join(missing)}.")
    return frame


DUMP_COLUMNS = ["id", "type", "radius", "xu", "y", "z", "vx", "vz"]
DUMP_NAME = re.compile(r"frame\.(\d+)\.dump")


def dump_step(path):
    """The time step of a deck's dump file frame.STEP.dump; one sentence for any other name."""
    match = DUMP_NAME.fullmatch(Path(path).name)
    if match is None:
        raise InputError(
            f"dump file {str(path)!r} is not named frame.STEP.dump (STEP a whole number), as the deck "
            "writes them; rename or remove it."
        )
    return int(match.group(1))


def read_dump_file(path):
    """One text dump (`dump custom ... id type radius xu y z vx vz`) as a DataFrame of numbers; one
    sentence where its header names other columns, its atom count disagrees or a value is not a
    finite number."""
    try:
        lines = Path(path).read_text().splitlines()
        count = int(lines[3])
    except (OSError, UnicodeDecodeError, IndexError, ValueError):
        raise InputError(f"dump file {str(path)!r} is not a LAMMPS text dump.") from None
    header = lines[8].split() if len(lines) > 8 else []
    if header[2:] != DUMP_COLUMNS:
        raise InputError(
            f"dump file {str(path)!r} holds columns {' '.join(header[2:]) or 'none'}, not "
            f"{' '.join(DUMP_COLUMNS)} (the deck's dump)."
        )
    rows = [line.split() for line in lines[9:] if line.strip()]
    if len(rows) != count or any(len(row) != len(DUMP_COLUMNS) for row in rows):
        raise InputError(
            f"dump file {str(path)!r} says {count} atoms but holds {len(rows)} rows (or a row of "
            f"another width): it is cut short or edited."
        )
    try:
        values = np.array(rows, dtype=float).reshape(-1, len(DUMP_COLUMNS))
    except ValueError:
        raise InputError(f"dump file {str(path)!r} holds a value that is not a number.") from None
    if not np.isfinite(values).all():
        raise InputError(f"dump file {str(path)!r} holds a value that is not finite (nan or inf).")
    return pd.DataFrame(values, columns=DUMP_COLUMNS).astype({"id": int, "type": int})


def read_dumps(deck_dir):
    """The ParticleTable of a standalone deck's run: its text dumps (dumps/frame.STEP.dump) and
    config.toml."""

    folder = Path(deck_dir)
    config = load_dem_config(folder / "config.toml")
    paths = sorted((folder / "dumps").glob("*.dump"), key=dump_step)
    if not paths:
        raise InputError(f"no LAMMPS dumps in {str(folder / 'dumps')!r}.")
    per_frame = config.steps(config.output_interval)
    tables = []
    for path in paths:
        step = dump_step(path)
        atoms = read_dump_file(path)
        tables.append(
            frame_table(
                atoms["id"].to_numpy(),
                atoms["type"].to_numpy(),
                2 * atoms["radius"].to_numpy(),
                atoms["xu"].to_numpy(),
                atoms["y"].to_numpy(),
                atoms["z"].to_numpy(),
                atoms["vx"].to_numpy(),
                atoms["vz"].to_numpy(),
                step // per_frame,
                step * config.timestep,
            )
        )
    return pd.concat(tables, ignore_index=True)
