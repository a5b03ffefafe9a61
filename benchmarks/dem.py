"""DEM throughput: particle-timesteps per second of the sheared bed, LAMMPS (bedarmor) vs LIGGGHTS 3.8.

    python benchmarks/dem.py [--grains 5000 38812] [--ranks 1 2] [--steps 2000] [--dt 2e-6]
    python benchmarks/dem.py --grains 4852 --dt 5e-6 --pairs 5     (issue 22's figure)

For each bed size it prepares (once, cached under benchmarks/_state/) a dense sheared state with the
paper's cell footprint per grain: insertion, settling, driven layer, 0.05 s of shear. From that state
it times STEPS steps on each rank count:
  - bedarmor's deck (pair granular, skin 1.5e-4 m = 0.1 d_s), the setting every run uses;
  - the same deck with LAMMPS's default skin for SI units (1e-3 m), to show what the tuning buys;
  - LIGGGHTS 3.8 (Debian's `liggghts`, where installed) on the same atoms, at e_n = 0.06, the
    lowest it accepts, with its Hertz-Mindlin (model hertz tangential history).
It prints particle-steps/s, the ratio to LIGGGHTS, and the wall time the paper's run
(20 s settling + 60 s shearing of 38,812 grains) would take at that rate and time step.

With --pairs K it times instead, on one rank each, K pairs of runs side by side (one core each, so
that both see the same machine): LIGGGHTS beside each of bedarmor's styles in turn (pair granular;
the lean plugin style with LAMMPS's law; the lean style with LIGGGHTS's law, the same physics as
LIGGGHTS), every run at e = 0.06, and prints each pair's ratio with the median and range.
"""

import argparse
import json
import re
import shutil
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
STATE = HERE / "_state"
PAPER_STEPS_SECONDS = 80.0  # 20 s settling + 60 s shearing


def footprint_length(n_grains):
    """Cell length [m] giving the paper's grains per footprint (38,812 on 0.2 m x 0.027 m)."""
    return 0.2 * n_grains / 38812


def prepare(n_grains):
    """A dense sheared state of n_grains (cached): returns the folder holding state.restart and state.data."""
    from bedarmor.dem.run import run_dem
    from bedarmor.dem.settings import dem_config

    folder = STATE / f"bed-{n_grains}"
    if (folder / "state.data").exists():
        return folder
    shutil.rmtree(folder, ignore_errors=True)
    config = dem_config(
        {
            "n_grains": n_grains,
            "length_x": footprint_length(n_grains),
            "width_y": 0.027,
            "dt": 1e-5,
            "settle_time": 1.0,
            "settle_speed": 2e-3,
            "shear_time": 0.05,
            "output_interval": 0.05,
            "restart_interval": 0.05,
        }
    )
    run = folder / "run"
    print(f"preparing a sheared bed of {n_grains} grains (cached in {folder}) ...", flush=True)
    run_dem(config, run, progress=True)
    restart = sorted((run / "restart").glob("*.restart"))[-1]
    shutil.copy(restart, folder / "state.restart")
    (folder / "config.toml").write_text(config.to_toml())
    lammps_script(folder, config, "write_data state.data nocoeff", steps=0)
    subprocess.run(lammps_command(1, folder / "in.write"), cwd=folder, check=True, capture_output=True)
    return folder


def lammps_command(ranks, script):
    python = sys.executable
    code = (
        "from bedarmor.dem.engine import new_lammps; "
        f"l = new_lammps('{script.with_suffix('.log')}'); l.file('{script}'); l.close()"
    )
    return ([str(Path(python).parent / "mpirun"), "-np", str(ranks)] if ranks > 1 else []) + [
        python,
        "-c",
        code,
    ]


def lammps_script(folder, config, tail, steps, skin=None):
    """An input that restores the state and runs `steps` steps at config's time step."""
    from bedarmor.dem import deck

    if skin is not None:
        config = replace(config, skin=skin)
    lines = [
        *deck.restart_commands(replace(config, neigh_every=1), "state.restart"),
        "thermo 1000",
        f"run {steps}",
        tail,
    ]
    law = "" if config.contact_engine == "granular" else f"-lean-{config.tangential_law.replace('/', '_')}"
    name = "in.write" if steps == 0 else f"in.bench-{skin or config.skin}{law}"
    (folder / name).write_text("\n".join(lines) + "\n")
    return folder / name


def liggghts_script(folder, config, steps):
    """The same bed in LIGGGHTS 3.8 syntax (atom_style granular reads the LAMMPS sphere data file)."""
    e = max(config.restitution, 0.06)
    pairs = " ".join([repr(e)] * 9)
    friction = " ".join([repr(config.friction)] * 9)
    lines = [
        "atom_style granular",
        "atom_modify map array",
        "boundary p f fm",
        "newton off",
        "communicate single vel yes",
        "units si",
        "processors * 1 1",
        "read_data state.data",
        f"neighbor {config.skin!r} bin",
        "neigh_modify delay 0",
        f"fix m1 all property/global youngsModulus peratomtype {config.youngs_modulus!r} "
        f"{config.youngs_modulus!r} {config.youngs_modulus!r}",
        f"fix m2 all property/global poissonsRatio peratomtype {config.poisson_ratio!r} "
        f"{config.poisson_ratio!r} {config.poisson_ratio!r}",
        f"fix m3 all property/global coefficientRestitution peratomtypepair 3 {pairs}",
        f"fix m4 all property/global coefficientFriction peratomtypepair 3 {friction}",
        "pair_style gran model hertz tangential history",
        "pair_coeff * *",
        f"timestep {config.timestep!r}",
        f"fix gravity all gravity {config.gravity!r} vector 0.0 0.0 -1.0",
        "fix wall_y0 all wall/gran model hertz tangential history primitive type 1 yplane 0.0",
        "fix wall_y1 all wall/gran model hertz tangential history primitive type 1 yplane "
        f"{config.width_y!r}",
        "fix wall_z0 all wall/gran model hertz tangential history primitive type 1 zplane 0.0",
        "group bed type 1 2",
        "group top type 3",
        "fix integrate bed nve/sphere",
        "fix drive top setforce 0.0 0.0 NULL",
        "fix integrate_top top nve",
        f"velocity top set {config.u_top!r} 0.0 0.0",
        "thermo 1000",
        f"run {steps}",
    ]
    (folder / "in.liggghts").write_text("\n".join(lines) + "\n")
    return folder / "in.liggghts"


def loop_rate(log_text):
    """particle-steps/s from a LAMMPS/LIGGGHTS 'Loop time of T on P procs for N steps with M atoms' line."""
    match = re.findall(
        r"Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", log_text
    )[-1]
    seconds, _, steps, atoms = float(match[0]), int(match[1]), int(match[2]), int(match[3])
    return steps * atoms / seconds


def time_lammps(folder, config, ranks, steps, skin=None):
    script = lammps_script(folder, config, "", steps, skin)
    subprocess.run(lammps_command(ranks, script), cwd=folder, check=True, capture_output=True)
    return loop_rate(script.with_suffix(".log").read_text())


def time_liggghts(folder, config, ranks, steps):
    binary = shutil.which("liggghts")
    if binary is None:
        return None
    script = liggghts_script(folder, config, steps)
    launcher = [
        "mpirun.openmpi",
        "--allow-run-as-root",
        "--oversubscribe",
        "-np",
        str(ranks),
    ]  # Debian's liggghts links Open MPI
    command = (launcher if ranks > 1 else []) + [binary, "-in", script.name, "-log", "log.liggghts"]
    result = subprocess.run(command, cwd=folder, capture_output=True, text=True)
    if result.returncode != 0:
        print(f"  LIGGGHTS failed: {result.stdout[-300:]} {result.stderr[-300:]}")
        return None
    return loop_rate((folder / "log.liggghts").read_text())


STYLES = {
    "pair granular": {"contact_engine": "granular"},
    "lean, LAMMPS's law": {"contact_engine": "lean"},
    "lean, LIGGGHTS's law": {"contact_engine": "lean", "tangential_law": "history"},
}


def side_by_side(folder, config, steps):
    """(bedarmor, LIGGGHTS) particle-steps/s of one pair of runs started together, one rank each."""
    script = lammps_script(folder, config, "", steps)
    liggghts = liggghts_script(folder, config, steps)
    runs = [
        subprocess.Popen(lammps_command(1, script), cwd=folder, stdout=subprocess.DEVNULL),
        subprocess.Popen(
            [shutil.which("liggghts"), "-in", liggghts.name, "-log", "log.liggghts"],
            cwd=folder,
            stdout=subprocess.DEVNULL,
        ),
    ]
    if any(run.wait() != 0 for run in runs):
        raise SystemExit("a timed run failed")
    return loop_rate(script.with_suffix(".log").read_text()), loop_rate((folder / "log.liggghts").read_text())


def paired(folder, prepared, dt, steps, pairs):
    """Each style beside LIGGGHTS in `pairs` pairs of runs; prints and returns the rows."""
    rows = []
    for name, values in STYLES.items():
        config = replace(prepared, dt=dt, restitution=0.06, **values)
        for k in range(pairs):
            ours, theirs = side_by_side(folder, config, steps)
            rows.append({"style": name, "pair": k + 1, "bedarmor": ours, "liggghts": theirs})
            print(
                f"  {name}, pair {k + 1}: {ours:.3g} vs LIGGGHTS {theirs:.3g}: x{ours / theirs:.2f}",
                flush=True,
            )
        ratios = [row["bedarmor"] / row["liggghts"] for row in rows if row["style"] == name]
        print(
            f"{name}: x{np.median(ratios):.2f} of LIGGGHTS per core (median of {pairs} pairs; "
            f"{min(ratios):.2f}-{max(ratios):.2f})",
            flush=True,
        )
    return rows


def paper_hours(rate, dt):
    """Wall hours of the paper's run (38,812 grains, 80 s simulated) at `rate` particle-steps/s and step
    dt."""
    return 38812 * PAPER_STEPS_SECONDS / dt / rate / 3600


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--grains", type=int, nargs="+", default=[5000, 38812])
    parser.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument(
        "--dt", type=float, nargs="+", default=[2e-6, 1e-5], help="time steps of the timed runs [s]"
    )
    parser.add_argument("--pairs", type=int, help="time styles beside LIGGGHTS in this many pairs of runs")
    args = parser.parse_args()
    from bedarmor.dem.settings import load_dem_config

    results = []
    for n in args.grains:
        folder = prepare(n)
        prepared = load_dem_config(folder / "config.toml")
        if args.pairs:
            if shutil.which("liggghts") is None:
                raise SystemExit("LIGGGHTS is not installed (Debian: apt-get install liggghts)")
            for dt in args.dt:
                print(f"{n} grains, dt {dt:.0e} s, {args.steps} steps, one rank each, side by side:")
                results += [
                    {"grains": n, "dt": dt, **row}
                    for row in paired(folder, prepared, dt, args.steps, args.pairs)
                ]
            continue
        for dt in args.dt:
            config = type(prepared)(**{**prepared.__dict__, "dt": dt})
            for ranks in args.ranks:
                row = {
                    "grains": n,
                    "ranks": ranks,
                    "dt": dt,
                    "bedarmor": time_lammps(folder, config, ranks, args.steps),
                    "lammps_default_skin": time_lammps(folder, config, ranks, args.steps, skin=1e-3),
                    "liggghts": time_liggghts(folder, config, ranks, args.steps),
                }
                results.append(row)
                ratio = (
                    f"x{row['bedarmor'] / row['liggghts']:.2f} of LIGGGHTS ({row['liggghts']:.3g})"
                    if row["liggghts"]
                    else "LIGGGHTS not installed"
                )
                print(
                    f"{n} grains, dt {dt:.0e} s, {ranks} rank(s): bedarmor {row['bedarmor']:.3g} "
                    "particle-steps/s "
                    f"(LAMMPS default skin {row['lammps_default_skin']:.3g}); {ratio}",
                    flush=True,
                )
    print("\nThe paper's run (38,812 grains, 20 s + 60 s) at the full bed's measured rates:")
    for row in results:
        if row["grains"] == max(args.grains) and "ranks" in row:
            print(
                f"  {row['ranks']} rank(s), dt = {row['dt']:.0e} s: bedarmor "
                f"{paper_hours(row['bedarmor'], row['dt']):.1f} h"
                + (f"; LIGGGHTS {paper_hours(row['liggghts'], row['dt']):.1f} h" if row["liggghts"] else "")
            )
    (STATE / "results.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    started = time.time()
    main()
    print(f"(benchmark wall time {time.time() - started:.0f} s)")
