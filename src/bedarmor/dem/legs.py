"""A DEM run measured in legs and joined (issues 11, 21 and 22): the package's own protocol for runs
longer than a session.

A leg is the frames a run wrote since the last leg, up to its newest restart file, measured with the
package's functions (`sheet_field` with the z range fixed at the first leg, `center_of_mass`,
`velocity_profiles` over BLOCK-s spans, `kinematics.analyze`, and the dense record's
`msd_by_depth`) into CASE/leg-NN/; what `--resume` needs (config, provenance, settle.json,
state.json, the newest restart file, thermo.csv) is copied to CASE/carry/, so the run continues
on another machine from the kept folder alone (`restore`). `joined` and `joined_kinematics` join the
legs (phi_l and Z_CM in time; the u_x blocks of the second half; the MSD of the legs of the first
MSD_SPAN s, the window of `dem.measurement`), below one top; `report.legs.case_numbers` measures
and judges them as `report.dem.analyze_run` does a run.
"""

import json
import re
import shutil
import time

import numpy as np
import pandas as pd
import xarray as xr

from bedarmor.dem.measurement import (
    MSD_SPAN,
    dem_kinematics,
    dense_msd,
    msd_exponents_or_nan,
)
from bedarmor.dem.run import Outputs, read_frames
from bedarmor.dem.sheets import sheet_field, volume_field
from bedarmor.errors import InputError
from bedarmor.fileio import read_json, write_text_atomic
from bedarmor.measure import kinematics as kin
from bedarmor.measure.kinematics.files import write_kinematics_files
from bedarmor.measure.top import DRIVING_BASE

BLOCK = 5.0  # s, the span of one velocity-profile block
VOLUME_FIELD = "phi_l_volume.nc"  # every bed grain's volume over the cell (legs measured since 2026-12-21)
CARRIED = ("config.toml", "provenance.json", "settle.json", "state.json", "thermo.csv")


def legs_of(case_dir):
    """The legs measured so far (legs.json): a list of dicts, first leg first."""
    path = case_dir / "legs.json"
    return read_json(path, kind=list, what="a study run's leg record") if path.exists() else []


def frames_to_measure(folder, config, after_frame):
    """(frames, dense frames or None, restart step): the frames after `after_frame` up to the newest
    restart file, and the dense frames of the same span (none where the run has no restart yet, or
    has not begun: one after another, a run may wait for the next leg)."""
    latest = Outputs(folder, rank=1).latest_restart()
    if latest is None:
        return pd.DataFrame(columns=["frame"]), None, 0
    step, _ = latest
    per_frame = config.steps(config.output_interval)
    if step // per_frame <= after_frame:  # nothing written since the last leg
        return pd.DataFrame(columns=["frame"]), None, step
    frames = read_frames(folder, frames=range(after_frame + 1, step // per_frame + 1))
    if not config.dense_interval:
        return frames, None, step
    per_dense = config.steps(config.dense_interval)
    first = (after_frame * per_frame) // per_dense + 1 if after_frame >= 0 else 0
    try:
        dense = read_frames(folder, frames=range(first, step // per_dense + 1), dense=True)
    except InputError:  # past the dense window
        dense = None
    return frames, dense, step


def block_profiles(bed, config, z_s):
    """u_x, u_z,l, u_z,s profiles [m/s] in BLOCK-s spans of the leg (column `block` = its start)."""
    starts = np.floor(bed["t"].to_numpy() / BLOCK) * BLOCK
    out = []
    for start in np.unique(starts):
        part = bed[starts == start]
        if part["frame"].nunique() >= 3:
            profile = kin.velocity_profiles(part, config.d_small / 2, (0.0, z_s))
            out.append(profile.assign(block=start, frames=part["frame"].nunique()))
    return pd.concat(out)


def measure_leg(folder, case_dir, config, wall_s=None, *, write_kinematics=write_kinematics_files):
    """Measure the new frames of one run as its next leg; returns the leg's record (or None).
    wall_s: the leg's wall time [s], for its rate where the run's own log gives none;
    write_kinematics: writes the leg's KinematicsResult (`report.kinematics.write_kinematics` adds
    its figures)."""
    legs = legs_of(case_dir)
    after = legs[-1]["last_frame"] if legs else -1
    frames, dense, step = frames_to_measure(folder, config, after)
    if frames.empty or frames["frame"].nunique() < 3:
        print(f"{folder}: fewer than 3 new frames up to step {step}; nothing measured", flush=True)
        return None
    first = legs[0] if legs else None
    ceiling = first["z_range"][1] if first else float(frames["z"].max()) + 3 * config.d_large
    if frames["z"].max() > ceiling - config.d_large / 2:
        raise InputError(f"{folder}: a grain rose above the leg's fixed z range ({ceiling} m).")
    field = sheet_field(frames, config, z_range=(0.0, ceiling))
    z_s = first["z_s"] if first else float(field.attrs["z_s"])
    z_top = first["z_top"] if first else float(field.attrs["z_s"])  # the driving layer's base
    leg_dir = case_dir / f"leg-{len(legs) + 1:02d}"
    leg_dir.mkdir(parents=True, exist_ok=True)
    field.attrs["z_s"] = z_s
    field.to_netcdf(leg_dir / "phi_l.nc")
    volume = volume_field(frames, config, z_range=(0.0, ceiling))
    volume.attrs["z_s"] = z_s
    volume.to_netcdf(leg_dir / VOLUME_FIELD)
    bed = frames[~frames["driven"]]
    kin.center_of_mass(bed).to_csv(leg_dir / "com.csv")
    block_profiles(bed, config, z_top).to_csv(leg_dir / "profiles_blocks.csv")
    span = (
        float(bed["t"].min()),
        float(bed["t"].max()),
    )  # a leg's own q: its whole span (unused in the join)
    write_kinematics(dem_kinematics(bed, z_top, config, q_window=span), leg_dir / "kinematics")
    if dense is not None and dense["frame"].nunique() > 10:
        dense_msd(dense, z_top, config).to_netcdf(leg_dir / "msd_dense.nc")
    thermo = pd.read_csv(folder / "thermo.csv")
    thermo = thermo[(thermo["step"] > (legs[-1]["step"] if legs else -1)) & (thermo["step"] <= step)]
    thermo.to_csv(leg_dir / "thermo.csv", index=False)
    times = frames.groupby("frame")["t"].first()
    record = {
        "leg": len(legs) + 1,
        "first_frame": int(times.index.min()),
        "last_frame": int(times.index.max()),
        "t0": float(times.min()),
        "t1": float(times.max()),
        "step": int(step),
        "z_range": [0.0, ceiling],
        "z_s": z_s,
        "z_top": z_top,
        "frames": int(times.size),
        "dense_frames": 0 if dense is None else int(dense["frame"].nunique()),
        "measured": time.strftime("%Y-%m-%d %H:%M"),
        **(performance(folder) or leg_rate(frames, step - (legs[-1]["step"] if legs else 0), wall_s)),
    }
    write_text_atomic(case_dir / "legs.json", json.dumps(legs + [record], indent=2))
    carry(folder, case_dir / "carry")
    return record


def performance(folder):
    """The run's last reported speed (its progress bar's log) in particle-steps/s, when known: a log
    not written since the run's newest restart says nothing of this leg."""
    log, state = folder.parent / f"{folder.name}.log", folder / "state.json"
    stale = not log.exists() or (state.exists() and log.stat().st_mtime < state.stat().st_mtime - 60)
    rates = [] if stale else re.findall(r"([0-9.e+]+) particle-steps/s", log.read_text(errors="replace"))
    return {"particle_steps_per_s": float(rates[-1])} if rates else {}


def leg_rate(frames, steps, wall_s):
    """{"particle_steps_per_s", "wall_s"} of a leg from its steps, the particles of its last frame and
    its wall time [s] (empty without one)."""
    if not wall_s or wall_s <= 0 or steps <= 0:
        return {}
    particles = int(frames.groupby("frame").size().iloc[-1])
    return {"particle_steps_per_s": float(particles * steps / wall_s), "wall_s": float(wall_s)}


def carry(folder, carry_dir):
    """Copy what `bedarmor dem run --resume` needs, the newest restart file only."""
    if carry_dir.exists():
        shutil.rmtree(carry_dir)
    (carry_dir / "restart").mkdir(parents=True)
    for name in CARRIED:
        if (folder / name).exists():
            shutil.copy2(folder / name, carry_dir / name)
    _, restart = Outputs(folder, rank=1).latest_restart()
    shutil.copy2(restart, carry_dir / "restart" / restart.name)


def restore(carry_dir, folder):
    """Rebuild a run folder from its carry, so that `--resume` continues it."""
    if (folder / "state.json").exists():
        print(f"{folder} already holds a run; not restored", flush=True)
        return
    shutil.copytree(carry_dir, folder, dirs_exist_ok=True)
    print(f"restored {folder} from {carry_dir}", flush=True)


def joined(case_dir):
    """(field, centre of mass, u_x blocks) of all legs, in time order; separation from the first time."""
    legs = [case_dir / f"leg-{leg['leg']:02d}" for leg in legs_of(case_dir)]
    fields = [xr.load_dataset(leg / "phi_l.nc") for leg in legs]
    field = xr.concat(fields, "t", join="exact", combine_attrs="override")
    com = pd.concat([pd.read_csv(leg / "com.csv", index_col="t") for leg in legs])
    gap = com["z_cm_large"] - com["z_cm_small"]
    com["separation"] = gap - gap.iloc[0]
    blocks = pd.concat([pd.read_csv(leg / "profiles_blocks.csv", index_col="z") for leg in legs])
    return field, com, blocks


def joined_volume(case_dir):
    """The legs' every-grain fields (VOLUME_FIELD) joined in time order, or None where a leg has none
    (legs measured before 2026-12-21)."""
    legs = [case_dir / f"leg-{leg['leg']:02d}" / VOLUME_FIELD for leg in legs_of(case_dir)]
    if not legs or not all(path.exists() for path in legs):
        return None
    fields = [xr.load_dataset(path) for path in legs]
    return xr.concat(fields, "t", join="exact", combine_attrs="override")


def pooled_profile(blocks, t_start):
    """The u_x, u_z,l, u_z,s profiles [m/s] of the blocks from t_start on, sample-weighted, with errors
    combined as independent blocks."""
    part = blocks[blocks["block"] >= t_start]
    if part.empty:  # a record shorter than two blocks: its last block
        part = blocks[blocks["block"] == blocks["block"].max()]
    out = {}
    for name in ("u_x", "u_z_l", "u_z_s"):
        n = part[f"n_{name}"].fillna(0)
        groups = pd.DataFrame(
            {"nu": n * part[name].fillna(0), "nse2": (n * part[f"{name}_se"].fillna(0)) ** 2, "n": n}
        )
        sums = groups.groupby(level="z").sum()
        out[name] = sums["nu"] / sums["n"].where(sums["n"] > 0)
        out[f"{name}_se"] = np.sqrt(sums["nse2"]) / sums["n"].where(sums["n"] > 0)
        out[f"n_{name}"] = sums["n"]
    return pd.DataFrame(out)


DRIFT_WINDOW = 10.0  # s: the span over which the drift of z_c and q is shown


def profile_fit(profile, top):
    """The velocity fit of a pooled profile below the top [m], or None with too few moving bins."""
    try:
        return kin.fit_velocity_profile(
            profile.index.to_numpy(), profile["u_x"].to_numpy(), top, profile["u_x_se"].to_numpy()
        )
    except InputError:
        return None


def drift(blocks, com, top, window=DRIFT_WINDOW):
    """How z_c, beta and q drift over the run: per `window`-s span, the velocity fit of the pooled
    u_x blocks and the Z_CM rate (one row per span)."""
    rows = []
    for start in np.arange(0.0, float(com.index.max()), window):
        part = blocks[(blocks["block"] >= start) & (blocks["block"] < start + window)]
        inside = com[(com.index >= start) & (com.index <= start + window)]
        if part.empty or len(inside) < 3:
            continue
        fit = profile_fit(pooled_profile(part, start), top)
        if fit is None:
            continue
        q = kin.segregation_velocity(inside, (start, start + window))
        rows.append(
            dict(
                t0=start,
                t1=start + window,
                form=fit.form,
                accepted=fit.accepted,
                z_c=fit.z_c,
                z_c_stderr=fit.z_c_stderr,
                beta=fit.beta,
                gamma=fit.gamma,
                q=q.value,
                q_stderr=q.stderr,
            )
        )
    return pd.DataFrame(rows)


LAG_TOLERANCE = 1e-9  # s: lags of two legs that differ by less are the same lag


def pooled_msd(datasets):
    """One MSD by depth from the legs' own (each leg's pairs within the leg): msd weighted by pair
    counts per depth and lag, pairs and track counts summed (a grain seen in two legs counts twice),
    the local exponent recomputed. A run measured in one leg gives that leg's MSD unchanged. Lags
    are matched to LAG_TOLERANCE: each leg's lag axis is its frame interval (a median of its frame
    times) times 1, 2, ..., and two legs' intervals differ in their last bits."""
    if len(datasets) == 1:
        return datasets[0]
    snapped = [
        d.assign_coords(lag=np.round(d["lag"].values / LAG_TOLERANCE) * LAG_TOLERANCE) for d in datasets
    ]
    aligned = xr.align(*snapped, join="outer")
    pairs = sum(d["pairs"].fillna(0) for d in aligned)
    weighted = sum((d["msd"] * d["pairs"]).fillna(0) for d in aligned)
    msd = (weighted / pairs.where(pairs > 0)).transpose("depth", "lag")
    out = xr.Dataset(
        {"msd": msd, "pairs": pairs, "n_tracks": sum(d["n_tracks"].fillna(0) for d in aligned)},
        attrs=datasets[0].attrs,
    )
    out["local_exponent"] = (("depth", "lag"), kin.local_exponent(out["lag"].values, out["msd"].values))
    return out


def leg_msds(case_dir, name):
    """The MSD datasets (name: kinematics/msd.nc or msd_dense.nc) of the legs that start within
    MSD_SPAN, so that a run measured in short legs is read over the same span as one long first leg."""
    early = [f"leg-{leg['leg']:02d}" for leg in legs_of(case_dir) if leg["t0"] < MSD_SPAN]
    return [xr.load_dataset(case_dir / leg / name) for leg in early if (case_dir / leg / name).exists()]


def joined_bedload(msd, early_legs, fit, top, config):
    """The bed-load kinematics over the MSD window (the legs in early_legs, those of the first
    MSD_SPAN s), in the zone above the run's z_c (its velocity fit): u_z the large grains'
    sample-weighted mean rise in those legs' profile blocks above z_c, D_z of the pooled MSD's bins
    above it. None without an accepted fit or an MSD bin there."""
    if fit is None:
        return None
    blocks = pd.concat([pd.read_csv(leg / "profiles_blocks.csv", index_col="z") for leg in early_legs])
    above = blocks[blocks.index > fit.z_c]
    n = above["n_u_z_l"].fillna(0)
    u_z = float((n * above["u_z_l"].fillna(0)).sum() / n.sum())
    try:
        D_z = kin.bedload_diffusivity(msd, fit.z_c, top)
    except InputError:
        return None
    return kin.bedload_of(u_z, D_z, fit, top, config.d_large)


def joined_kinematics(case_dir, com, profile, top, config):
    """The run's KinematicsResult from its legs: the MSD pooled over the legs of the first MSD_SPAN s
    (`pooled_msd`) and the bed-load kinematics over them (`joined_bedload`), the centre of mass of
    all legs with q over the first quarter, the u_x profile of the second half (as `analyze_run`
    takes it) with its velocity fit (None with too few moving bins), each window recorded."""
    msds = leg_msds(case_dir, "kinematics/msd.nc")
    msd = pooled_msd(msds)
    legs = legs_of(case_dir)[: len(msds)]
    early = [case_dir / f"leg-{leg['leg']:02d}" for leg in legs]
    q = kin.segregation_velocity(com)
    fit = profile_fit(profile, top)
    msd_window = (float(legs[0]["t0"]), float(legs[-1]["t1"]))
    msd_fits = kin.msd_fits_by_depth(msd, profile, top, d_large=config.d_large)
    accepted = fit if fit is not None and fit.accepted else None
    bedload = joined_bedload(msd, early, accepted, top, config)
    t_end = float(com.index.max())
    windows = {"q": (q.t_start, q.t_end), "profile": (0.5 * t_end, t_end), "msd": msd_window}
    exponents = msd_exponents_or_nan(msd)
    return kin.KinematicsResult(
        top, profile, com, q, fit, msd, msd_fits, exponents, bedload, windows, DRIVING_BASE
    )
