"""Do two engines shear the same bed alike? bedarmor's deck on pair granular, on its lean plugin
style (LAMMPS's law, or LIGGGHTS's with --side lean-history), and LIGGGHTS 3.8 (issues 11 and 22)

    python benchmarks/dem_engines.py [--preset small] [--runs 4] [--seconds 2.0] [--dt 5e-6]
                                     [--out docs/dem_engines] [--tangential mindlin/force]
                                     [--side lammps|lean|lean-history|liggghts ...] [--seeds K ...]
                                     [--compare A B]

Sides: `lammps` (the deck on pair granular; --tangential swaps its law), `lean` (the deck on
pair_style bedarmor/granular, LAMMPS's mindlin/force), `lean-repeat` (the same, kept apart: a second
ensemble of one engine, the rule's control), `lean-history` (the lean style with LIGGGHTS's
`tangential history`), `liggghts`. --seeds names the realisations a call runs (default 1..RUNS);
runs of a side are kept in OUT/runs-PRESET-SECONDSs-BED-SIDE.json, so sides can run in parallel
processes. --compare A B judges two sides (default lammps liggghts) by the rule below.

1. One settled bed of the preset at e_n = 0.06 (LIGGGHTS 3.8 refuses e < 0.05) with its driven
   layer, written as a LAMMPS data file (cached under benchmarks/_state/engines-PRESET/).
2. --runs realisations of it: run k has every bed grain's velocity kicked by seeded Gaussian noise
   (1 % of u_top per component, seed k), so the runs differ as independent experiments do. Each
   realisation is sheared --seconds in both engines from the same data file (neither engine starts
   with contact history): LAMMPS with bedarmor's deck (`pair granular`, `tangential
   mindlin/force`), LIGGGHTS with `model hertz tangential history`; the driven layer moves at u_top.
3. From dumps every 0.02 s: per d_s/2 bin the time-averaged u_x of the bed grains, their packing
   (exact sphere-slab volumes) and granular temperature (the bin's velocity variance per component,
   averaged over frames by grain count; measured since issue 22, not in the first runs); the bed's
   translational kinetic energy (time average); and the rise rate q of Z_CM,l - Z_CM,s (least
   squares over the run).
4. Per engine the mean over runs and its standard error (scatter / sqrt(runs)); the gap between the
   engines in combined standard errors. The rule (written before the runs): the engines agree when
   every gap is below 2 standard errors, for the profiles in every bin where u_x > 1 % of its
   maximum.
Writes profiles.csv, summary.csv and engines.png under --out; each run's measurements go to
OUT/runs-PRESET-SECONDSs-DECK.json as soon as it ends, so the study resumes across sessions (the settled
bed is made again, deterministically, from the preset's seed).
"""

import argparse
import json
import shutil
import subprocess
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.dem.contact import TANGENTIAL_LAW
from bedarmor.measure.agreement import agree, gap_in_stderr, mean_and_stderr, moving_bins
from dem import lammps_command, liggghts_script

HERE = Path(__file__).resolve().parent
SAMPLE = 0.02  # s between dumps
DUMP_COLUMNS = ["id", "type", "radius", "x", "y", "z", "vx", "vy", "vz"]


def settled_bed(preset, dt):
    """(config, folder with state.data): the preset's bed at e = 0.06, settled, with its driven layer."""
    from bedarmor.dem.run import run_dem
    from bedarmor.dem.settings import dem_config

    config = dem_config(
        {
            "restitution": 0.06,
            "dt": dt,
            "shear_time": 0.01,
            "output_interval": 0.01,
            "restart_interval": 0.01,
        },
        preset_name=preset,
    )
    folder = HERE / "_state" / f"engines-{preset}"
    if not (folder / "state.data").exists():
        shutil.rmtree(folder, ignore_errors=True)
        run_dem(config, folder / "run", progress=True)
        from bedarmor.dem import deck

        restart = sorted((folder / "run" / "restart").glob("*.restart"))[0]  # t = 0 of shear
        script = folder / "in.write"
        script.write_text(
            "\n".join([*deck.restart_commands(config, restart), "write_data state.data nocoeff"])
        )
        subprocess.run(lammps_command(1, script), cwd=folder, check=True, capture_output=True)
    return config, folder


def realisation(folder, k, u_top):
    """Data file of realisation k: the bed grains' velocities kicked by seeded noise."""
    path = folder / f"run-{k}.data"
    if path.exists():
        return path
    lines = (folder / "state.data").read_text().splitlines()
    types = {}
    section = None
    rng = np.random.default_rng(k)
    for i, line in enumerate(lines):
        words = line.split()
        if words and words[0] in ("Atoms", "Velocities"):
            section = words[0]
            continue
        if len(words) < 7 or not words[0].isdigit():
            continue
        if section == "Atoms":
            types[int(words[0])] = int(words[1])
        elif section == "Velocities" and types.get(int(words[0])) != 3:
            v = np.array(words[1:4], float) + rng.normal(0.0, 0.01 * u_top, 3)
            lines[i] = " ".join([words[0], *map(repr, v.tolist()), *words[4:]])
    path.write_text("\n".join(lines) + "\n")
    return path


def lammps_run(folder, config, data, steps, dumps, tangential=TANGENTIAL_LAW):
    """bedarmor's deck from a data file (no contact history), dumping every SAMPLE s; `tangential`
    replaces the deck's tangential law (a LAMMPS `pair granular` keyword) in pairs and walls."""
    from bedarmor.dem import deck

    every = config.steps(SAMPLE)
    commands = [
        *deck.setup_commands(config, data.name),
        *deck.drive_commands(config),
        "thermo 10000",
        f"dump d all custom {every} {dumps.name}/frame.*.dump {' '.join(DUMP_COLUMNS)}",
        "dump_modify d sort id",
        f"run {steps}",
    ]
    commands = [c.replace(f"tangential {TANGENTIAL_LAW} ", f"tangential {tangential} ") for c in commands]
    script = folder / f"in.lammps{law_tag(tangential)}-{data.stem}"
    script.write_text("\n".join(commands) + "\n")
    subprocess.run(lammps_command(1, script), cwd=folder, check=True, capture_output=True)


def law_tag(tangential):
    """'' for the deck's tangential law, else '-LAW' (slashes as underscores) for file names."""
    return "" if tangential == TANGENTIAL_LAW else "-" + tangential.replace("/", "_")


def liggghts_run(folder, config, data, steps, dumps):
    """LIGGGHTS 3.8's Hertz-Mindlin on the same data file, dumping every SAMPLE s."""
    script = liggghts_script(folder, config, steps)
    text = script.read_text().replace("read_data state.data", f"read_data {data.name}")
    every = config.steps(SAMPLE)
    text = text.replace(
        f"run {steps}",
        f"dump d all custom {every} {dumps.name}/frame.*.dump {' '.join(DUMP_COLUMNS)}\n"
        f"dump_modify d sort id\nrun {steps}",
    )
    script = folder / f"in.liggghts-{data.stem}"
    script.write_text(text)
    subprocess.run(
        [shutil.which("liggghts"), "-in", script.name, "-log", f"log.{script.name}"],
        cwd=folder,
        check=True,
        capture_output=True,
    )


def read_dump(path):
    """One dump file as a DataFrame (DUMP_COLUMNS), with its timestep."""
    lines = path.read_text().splitlines()
    step = int(lines[1])
    start = next(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS")) + 1
    table = pd.DataFrame([line.split() for line in lines[start:]], columns=DUMP_COLUMNS).astype(float)
    return step, table


def measure(dumps, config, edges):
    """u_x(z) and packing(z) (time averages over the bins), mean bed kinetic energy [J] and rise
    rate [m/s] of Z_CM,l - Z_CM,s, from one run's dumps."""
    from bedarmor.measure.concentration import _bin_amounts

    n_bins = edges.size - 1
    dz = edges[1] - edges[0]
    vx_sum, count, volume, energy, t, separation = (
        np.zeros(n_bins),
        np.zeros(n_bins),
        np.zeros(n_bins),
        [],
        [],
        [],
    )
    heat = np.zeros(n_bins)  # sum over frames of (grains in bin) x (their velocity variance per component)
    for path in sorted(dumps.glob("frame.*.dump"), key=lambda p: int(p.suffixes[0][1:])):
        step, table = read_dump(path)
        bed = table[table["type"] < 3]
        z, r = bed["z"].to_numpy(), bed["radius"].to_numpy()
        which = np.clip(((z - edges[0]) / dz).astype(int), 0, n_bins - 1)
        vx_sum += np.bincount(which, bed["vx"].to_numpy(), n_bins)
        here = np.bincount(which, minlength=n_bins)
        count += here
        for component in ("vx", "vy", "vz"):
            v = bed[component].to_numpy()
            sum_v, sum_v2 = np.bincount(which, v, n_bins), np.bincount(which, v * v, n_bins)
            with np.errstate(invalid="ignore", divide="ignore"):
                heat += np.where(here > 1, sum_v2 - sum_v**2 / np.maximum(here, 1), 0.0) / 3
        zeros = np.zeros(z.size, np.int64)
        volume += _bin_amounts(zeros, z, r, zeros, edges[0], dz, n_bins, 1, True).sum(axis=1)[0]
        mass = config.density * 4 / 3 * np.pi * r**3
        energy.append(0.5 * (mass * (bed["vx"] ** 2 + bed["vy"] ** 2 + bed["vz"] ** 2)).sum())
        large = bed["type"].to_numpy() == 2
        t.append(step * config.timestep)
        separation.append(z[large].mean() - z[~large].mean())
    frames = len(t)
    with np.errstate(invalid="ignore", divide="ignore"):
        u_x = vx_sum / count
        temperature = heat / count
    packing = volume / frames / (config.length_x * config.width_y * dz)
    rise = np.polyfit(np.array(t) - t[0], separation, 1)[0]
    return {
        "u_x": u_x,
        "packing": packing,
        "temperature": temperature,
        "ke": float(np.mean(energy)),
        "rise": float(rise),
    }


SIDES = ("lammps", "lean", "lean-repeat", "lean-history", "liggghts")  # lean-repeat: lean, other runs
PROFILES = ("u_x", "packing", "temperature")
SCALARS = ("ke", "rise")


def side_config(config, side):
    """The config a LAMMPS side runs (the deck on pair granular, or on the lean style with a law)."""
    if side in ("lean", "lean-repeat"):
        return replace(config, contact_engine="lean")
    if side == "lean-history":
        return replace(config, contact_engine="lean", tangential_law="history")
    return replace(config, contact_engine="granular")  # lammps (pair granular); LIGGGHTS reads the bed


def main():
    import warnings

    warnings.simplefilter("ignore", RuntimeWarning)  # empty bins above the bed
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--preset", default="small")
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--dt", type=float, default=5e-6)
    parser.add_argument("--out", type=Path, default=HERE.parent / "docs" / "dem_engines")
    parser.add_argument(
        "--tangential",
        default=TANGENTIAL_LAW,
        help=f"LAMMPS's tangential law for the pair granular side (default the deck's, {TANGENTIAL_LAW}); "
        "another law's runs are kept beside the deck's and compared with the same LIGGGHTS runs",
    )
    parser.add_argument("--side", nargs="*", choices=SIDES, default=["lammps", "liggghts"])
    parser.add_argument("--seeds", type=int, nargs="*", help="realisations to run (default 1..RUNS)")
    parser.add_argument("--compare", nargs=2, choices=SIDES, default=["lammps", "liggghts"])
    args = parser.parse_args()
    if "liggghts" in args.side and shutil.which("liggghts") is None:
        raise SystemExit("LIGGGHTS is not installed (Debian: apt-get install liggghts)")
    args.out.mkdir(parents=True, exist_ok=True)
    config, folder = settled_bed(args.preset, args.dt)
    config = replace(config, dt=args.dt, dt_fraction=None)
    steps = config.steps(args.seconds)
    edges = np.arange(0.0, 0.045, config.d_small / 2)
    from bedarmor.dem.deck import deck_fingerprint

    bed = f"runs-{args.preset}-{args.seconds:g}s-{deck_fingerprint(config)}"  # the bed they came from
    for side in args.side:
        saved = args.out / f"{bed}-{side}.json"
        measured = json.loads(saved.read_text()) if saved.exists() else {}
        run = liggghts_run if side == "liggghts" else partial(lammps_run, tangential=args.tangential)
        for k in args.seeds or range(1, args.runs + 1):
            key = run_key(side, k, args.tangential)
            if key in measured:
                continue
            data = realisation(folder, k, config.u_top)
            dumps = folder / f"dumps-{key.replace('/', '_')}-{args.seconds:g}s"
            shutil.rmtree(dumps, ignore_errors=True)
            dumps.mkdir()
            started = time.perf_counter()
            run(folder, side_config(config, side), data, steps, dumps)
            wall = time.perf_counter() - started
            result = measure(dumps, config, edges)
            shutil.rmtree(dumps, ignore_errors=True)
            measured[key] = {k2: np.asarray(v).tolist() for k2, v in result.items()} | {"wall_s": wall}
            saved.write_text(json.dumps(measured))
            print(f"run {k}, {side}: {args.seconds:g} s of shear in {wall:.0f} s", flush=True)
    results = {side: saved_runs(args.out, bed, side, args.tangential) for side in args.compare}
    default = args.compare == ["lammps", "liggghts"]
    tag = law_tag(args.tangential) if default else "-" + "-vs-".join(args.compare)
    report(results, edges, args.out, tag, tuple(args.compare))


def saved_runs(out, bed, side, tangential):
    """Every measured run of a side: its own file, and (for lammps and liggghts) the first study's
    combined file, whose runs lack the temperature profile."""
    runs = {}
    for path in (out / f"{bed}.json", out / f"{bed}-{side}.json"):
        if path.exists():
            prefix = run_key(side, 0, tangential)[:-1]
            kept = json.loads(path.read_text())
            runs |= {key: value for key, value in kept.items() if key.startswith(prefix)}
    return [runs[key] for key in sorted(runs)]


def run_key(engine, k, tangential):
    """The saved run's name: side-k, with the pair granular side's law when it is not the deck's."""
    if engine == "lammps" and tangential != TANGENTIAL_LAW:
        return f"lammps[{tangential}]-{k}"
    return f"{engine}-{k}"


def report(results, edges, out, tag="", sides=("lammps", "liggghts")):
    """Print and write two sides side by side, with the gaps in standard errors and the verdict
    (files named with `tag`, see law_tag)."""
    a_side, b_side = sides
    z = edges[:-1] + np.diff(edges) / 2
    rows, summary = [], []
    measured = [name for name in PROFILES if all(name in r for e in sides for r in results[e])]
    for name in measured:
        (a, sa), (b, sb) = (mean_and_stderr([r[name] for r in results[e]]) for e in sides)
        rows += [
            {"quantity": name, "z": zi, a_side: ai, f"{a_side}_se": si, b_side: bi, f"{b_side}_se": ti}
            for zi, ai, si, bi, ti in zip(z, a, sa, b, sb)
        ]
    table = pd.DataFrame(rows)
    u = table[table["quantity"] == "u_x"].set_index("z")
    moving = u.index[moving_bins(u[b_side])]
    table["gap_se"] = gap_in_stderr(
        table[a_side], table[f"{a_side}_se"], table[b_side], table[f"{b_side}_se"]
    )
    table.to_csv(out / f"profiles{tag}.csv", index=False)
    for name in SCALARS:
        (a, sa), (b, sb) = (mean_and_stderr([r[name] for r in results[e]]) for e in sides)
        summary.append(
            {
                "quantity": name,
                a_side: a,
                f"{a_side}_se": sa,
                b_side: b,
                f"{b_side}_se": sb,
                "gap_se": float(gap_in_stderr(a, sa, b, sb)),
            }
        )
    for name in measured:
        part = table[(table["quantity"] == name) & table["z"].isin(moving)]
        gaps = part["gap_se"] if part["gap_se"].notna().any() else (part[a_side] - part[b_side]).abs()
        worst = part.loc[gaps.idxmax()]  # without errors (one run a side): the largest difference
        ratio = (part[a_side] / part[b_side]).mean()
        summary.append(
            {
                "quantity": f"{name} (worst of {len(part)} moving bins)",
                a_side: worst[a_side],
                f"{a_side}_se": worst[f"{a_side}_se"],
                b_side: worst[b_side],
                f"{b_side}_se": worst[f"{b_side}_se"],
                "gap_se": worst["gap_se"],
                "mean_ratio": ratio,
            }
        )
    summary = pd.DataFrame(summary)
    summary["agree"] = [agree(gap) for gap in summary["gap_se"]]
    summary.to_csv(out / f"summary{tag}.csv", index=False)
    print(f"{a_side}: {len(results[a_side])} runs, {b_side}: {len(results[b_side])} runs")
    print(summary.to_string(index=False))
    print(
        {
            True: f"{a_side} and {b_side} agree",
            False: f"{a_side} and {b_side} do NOT agree by the rule",
            None: "they cannot be judged (a compared value has no error)",
        }[agree(summary["gap_se"])]
    )
    figure(table, moving, out / f"engines{tag}.png", sides, measured)


def figure(table, moving, path, sides=("lammps", "liggghts"), measured=("u_x", "packing")):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {"u_x": "u_x [m/s]", "packing": "packing", "temperature": "T_g [m^2/s^2]"}
    fig, axes = plt.subplots(
        1, len(measured), figsize=(4 * len(measured), 4), sharey=True, constrained_layout=True
    )
    for ax, name in zip(axes, measured):
        label = labels[name]
        part = table[table["quantity"] == name]
        for engine, style in zip(sides, ("o-", "s--")):
            ax.errorbar(
                part[engine], part["z"] * 1e3, xerr=2 * part[f"{engine}_se"], fmt=style, ms=3, label=engine
            )
        ax.set_xlabel(label)
    axes[0].set_xscale("symlog", linthresh=1e-4)
    if "temperature" in measured:
        axes[list(measured).index("temperature")].set_xscale("log")
    axes[0].set_ylabel("z [mm]")
    axes[0].legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
