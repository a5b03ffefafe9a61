"""Is a larger DEM time step safe? Profiles of one sheared state at several dt (issue 11, part 2).

    python benchmarks/dem_timestep_profiles.py [--preset column] [--dt 2e-6 5e-6 1e-5] [--seconds 1.0]
                                               [--blocks 10] [--copies 1] [--out docs/dem_timestep]

1. One sheared state (cached in benchmarks/_state/profiles-PRESET/): the preset inserted, settled,
   driven and sheared for --warmup s at the preset's dt.
2. From that same state, --seconds of shear at each dt, sampled every 0.01 s: per z bin (d_s/2) the
   streamwise velocity u_x, the packing fraction (exact sphere-slab volumes) and the granular
   temperature T = <|v - <v>(z)|^2> / 3 of the bed grains (driven layer excluded).
3. Each profile is averaged over --blocks consecutive blocks; its standard error is the scatter
   of the block means / sqrt(blocks).
4. A dt is accepted when, in every bin where u_x > 1 % of its maximum, all three profiles agree
   with the smallest dt's within 2 combined standard errors. The largest accepted dt is printed.
Writes profiles.csv, verdict.csv and profiles.png under --out.

With --copies K > 1 (the ensemble study): copy 0 is the sheared state itself; copy k >= 1 is that
state with every bed grain's velocity kicked by seeded Gaussian noise (1 % of u_top per
component, seed k) and then sheared --decorrelate s more at the smallest dt, so each copy has its
own history. Every dt is run from every copy; a copy's profile is its --seconds time average,
and the standard error of a dt's profile is the scatter between copies / sqrt(K), so it contains
the difference between realisations that the block errors of one run miss. Finished (copy, dt)
runs are cached in benchmarks/_state/profiles-PRESET/ensemble/, so the study resumes.
"""

import argparse
import ctypes
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.measure.agreement import agree, gap_in_stderr, mean_and_stderr, moving_bins

HERE = Path(__file__).resolve().parent
SAMPLE = 0.01  # s between samples


def sheared_state(preset, warmup):
    """Folder with state.restart of a sheared bed (prepared once)."""
    from bedarmor.dem.run import run_dem
    from bedarmor.dem.settings import dem_config

    folder = HERE / "_state" / f"profiles-{preset}"
    config = dem_config(
        {"shear_time": warmup, "output_interval": warmup, "restart_interval": warmup}, preset_name=preset
    )
    if not (folder / "run" / "performance.json").exists():
        run_dem(config, folder / "run", resume=(folder / "run" / "state.json").exists(), progress=True)
    saved = json.loads((folder / "run" / "state.json").read_text())
    return config, folder / "run" / "restart" / saved["file"]


def sample(lmp):
    """(type, z, radius, v (n, 3)) of every atom now."""
    x = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(-1, 3)
    v = np.ctypeslib.as_array(lmp.gather_atoms("v", 1, 3)).reshape(-1, 3).copy()
    r = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1)).copy()
    types = np.ctypeslib.as_array(lmp.gather_atoms("type", 0, 1)).copy()
    return types, x[:, 2].copy(), r, v


def block_profiles(config, restart, dt, seconds, blocks, edges):
    """Per block and z bin: u_x, packing, T (arrays (blocks, n_bins)); and the wall time [s]."""
    from bedarmor.dem import deck
    from bedarmor.dem.engine import new_lammps
    from bedarmor.measure.concentration import _bin_amounts

    run_config = replace(config, dt=dt, dt_fraction=None)
    lmp = new_lammps()
    lmp.commands_list([*deck.restart_commands(run_config, restart), "thermo 100000", "run 0 post no"])
    steps = run_config.steps(SAMPLE)
    per_block = int(round(seconds / SAMPLE / blocks))
    n_bins = edges.size - 1
    dz = edges[1] - edges[0]
    area = config.length_x * config.width_y
    out = {name: np.zeros((blocks, n_bins)) for name in ("u_x", "packing", "T")}
    started = time.perf_counter()
    for b in range(blocks):
        sums = {k: np.zeros(n_bins) for k in ("n", "vx", "vy", "vz", "v2x", "v2y", "v2z")}
        volume = np.zeros(n_bins)
        for _ in range(per_block):
            lmp.command(f"run {steps} pre no post no")
            types, z, r, v = sample(lmp)
            bed = types != deck.DRIVEN
            which = np.clip(((z[bed] - edges[0]) / dz).astype(int), 0, n_bins - 1)
            sums["n"] += np.bincount(which, minlength=n_bins)
            for k, axis in zip("xyz", range(3)):
                sums[f"v{k}"] += np.bincount(which, v[bed, axis], n_bins)
                sums[f"v2{k}"] += np.bincount(which, v[bed, axis] ** 2, n_bins)
            amounts = _bin_amounts(
                np.zeros(bed.sum(), np.int64),
                z[bed],
                r[bed],
                np.zeros(bed.sum(), np.int64),
                edges[0],
                dz,
                n_bins,
                1,
                True,
            )
            volume += amounts.sum(axis=1)[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            n = sums["n"]
            mean = {k: sums[f"v{k}"] / n for k in "xyz"}
            out["u_x"][b] = mean["x"]
            out["T"][b] = sum(sums[f"v2{k}"] / n - mean[k] ** 2 for k in "xyz") / 3
            out["packing"][b] = volume / per_block / (area * dz)
    lmp.close()
    return out, time.perf_counter() - started


def perturbed_copy(config, restart, copy, decorrelate, dt):
    """Restart file of copy `copy`: velocities kicked (seed = copy), then `decorrelate` s of shear at dt."""
    from bedarmor.dem import deck
    from bedarmor.dem.engine import new_lammps

    folder = restart.parent.parent.parent / "ensemble"
    folder.mkdir(exist_ok=True)
    path = folder / f"copy-{copy}.restart"
    if copy == 0 or path.exists():
        return restart if copy == 0 else path
    run_config = replace(config, dt=dt, dt_fraction=None)
    lmp = new_lammps()
    lmp.commands_list([*deck.restart_commands(run_config, restart), "thermo 100000", "run 0 post no"])
    types, _, _, v = sample(lmp)
    rng = np.random.default_rng(copy)
    kick = rng.normal(0.0, 0.01 * config.u_top, v.shape)
    v[types != deck.DRIVEN] += kick[types != deck.DRIVEN]
    flat = np.ascontiguousarray(v.ravel())
    lmp.scatter_atoms("v", 1, 3, flat.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    lmp.command(f"run {run_config.steps(decorrelate)} pre yes post no")
    lmp.command(f"write_restart {path}")
    lmp.close()
    return path


def ensemble_profiles(config, restart, args, edges):
    """Per dt: {quantity: (copies, n_bins)} time-averaged profiles, one row per copy (cached)."""
    cache = restart.parent.parent.parent / "ensemble"
    cache.mkdir(exist_ok=True)
    reference = min(args.dt)
    out = {}
    for copy in range(args.copies):
        state = perturbed_copy(config, restart, copy, args.decorrelate, reference)
        for dt in sorted(args.dt):
            path = cache / f"copy-{copy}-dt-{dt:.0e}-{args.seconds:g}s.npz"
            if not path.exists():
                blocks, wall = block_profiles(config, state, dt, args.seconds, args.blocks, edges)
                np.savez(path, wall=wall, **{k: np.nanmean(v, axis=0) for k, v in blocks.items()})
                print(f"copy {copy}, dt {dt:.0e} s: {args.seconds:g} s of shear in {wall:.0f} s", flush=True)
            saved = np.load(path)
            for name in ("u_x", "packing", "T"):
                out.setdefault(dt, {}).setdefault(name, []).append(saved[name])
    return {dt: {k: np.array(v) for k, v in by.items()} for dt, by in out.items()}


def profile_rows(edges, dt, name, mean, se):
    """Rows of profiles.csv for one dt and quantity."""
    return [
        dict(dt=dt, quantity=name, z=z, mean=m, se=s)
        for z, m, s in zip(edges[:-1] + np.diff(edges) / 2, mean, se)
    ]


def main():
    import warnings

    warnings.simplefilter("ignore", RuntimeWarning)  # empty bins above the bed
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--preset", default="column")
    parser.add_argument("--dt", type=float, nargs="+", default=[2e-6, 5e-6, 1e-5])
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--blocks", type=int, default=10)
    parser.add_argument("--warmup", type=float, default=0.5, help="shear before the comparison [s]")
    parser.add_argument("--copies", type=int, default=1, help="perturbed copies of the state (ensemble)")
    parser.add_argument(
        "--decorrelate", type=float, default=0.1, help="shear of each copy after its kick [s]"
    )
    parser.add_argument("--out", type=Path, default=HERE.parent / "docs" / "dem_timestep")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    config, restart = sheared_state(args.preset, args.warmup)
    edges = np.arange(0.0, 0.045, config.d_small / 2)
    rows = []
    if args.copies > 1:
        samples = ensemble_profiles(config, restart, args, edges)  # per copy: one time average
    else:
        samples = {}
        for dt in sorted(args.dt):
            samples[dt], wall = block_profiles(config, restart, dt, args.seconds, args.blocks, edges)
            print(f"dt {dt:.0e} s: {args.seconds:g} s of shear in {wall:.0f} s", flush=True)
    for dt, by_quantity in samples.items():
        for name, values in by_quantity.items():
            rows += profile_rows(edges, dt, name, *mean_and_stderr(values))
    table = pd.DataFrame(rows)
    table.to_csv(args.out / "profiles.csv", index=False)
    reference = min(args.dt)
    ref = table[table["dt"] == reference].set_index(["quantity", "z"])
    u_ref = ref.loc["u_x"]["mean"]
    moving = u_ref.index[moving_bins(u_ref)]
    verdicts = []
    for dt in sorted(args.dt):
        if dt == reference:
            continue
        other = table[table["dt"] == dt].set_index(["quantity", "z"])
        worst = {}
        for name in ("u_x", "packing", "T"):
            a, b = ref.loc[name].loc[moving], other.loc[name].loc[moving]
            worst[name] = float(np.nanmax(gap_in_stderr(a["mean"], a["se"], b["mean"], b["se"])))
        accepted = agree(list(worst.values()))
        verdicts.append(
            dict(
                dt=dt,
                reference=reference,
                bins=len(moving),
                **{f"worst_{k}_se": v for k, v in worst.items()},
                accepted=accepted,
            )
        )
        print(
            f"dt {dt:.0e} s vs {reference:.0e} s over {len(moving)} moving bins: largest gap "
            + ", ".join(f"{k} {v:.1f}" for k, v in worst.items())
            + " standard errors -> "
            + {True: "accepted", False: "NOT accepted", None: "not judged (no errors)"}[accepted],
            flush=True,
        )
    pd.DataFrame(verdicts).to_csv(args.out / "verdict.csv", index=False)
    accepted = [v["dt"] for v in verdicts if v["accepted"]]
    print(f"largest accepted dt: {max(accepted) if accepted else reference:.0e} s")
    figure(table, args.out / "profiles.png")


def figure(table, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 4), sharey=True, constrained_layout=True)
    for ax, name, label in zip(axes, ("u_x", "packing", "T"), ("u_x [m/s]", "packing", "T [m^2/s^2]")):
        for dt, group in table[table["quantity"] == name].groupby("dt"):
            ax.errorbar(
                group["mean"], group["z"] * 1e3, xerr=2 * group["se"], fmt="o-", ms=2, label=f"dt {dt:.0e} s"
            )
        ax.set_xlabel(label)
        if name != "packing":
            ax.set_xscale("symlog", linthresh=1e-6 if name == "T" else 1e-4)
    axes[0].set_ylabel("z [mm]")
    axes[0].legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
