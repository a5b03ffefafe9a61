"""Is a larger DEM time step safe? Segregation at several dt and seeds (issues 4 and 11).

    python benchmarks/dem_timestep.py [--dt 2e-6 5e-6] [--seeds 1 2 3 4 5] [--shear-time 2.0]
                                      [--preset small] [--out docs/dem_timestep_q] [--remeasure]

Each (dt, seed) run goes to benchmarks/_state/timestep/<preset>-dt-<dt>-seed-<seed>/ and, once
measured, becomes a row of OUT/results.csv; rows already there are not run again, so the study
resumes across sessions (seeds first: after any stop every dt has about as many seeds). Two
processes may share the study, one per --dt (one core each); each adds its rows to the same table.
For each run it prints q, the rate of Z_CM,l - Z_CM,s over the whole shear, and the separation and
armor thickness at the end; then, per dt, the mean and standard deviation over seeds, and the rule
(written before the runs): a dt is consistent when its mean q is within 2 combined standard errors
of the mean q at the smallest dt.
"""

import argparse
import fcntl
import json
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor._version import __version__
from bedarmor.dem.measurement import dem_armor
from bedarmor.dem.run import read_frames, run_dem
from bedarmor.dem.settings import dem_config
from bedarmor.measure import kinematics as kin
from bedarmor.measure.agreement import means_agree

STUDY = Path(__file__).resolve().parent / "_state" / "timestep"


def measure(out, config):
    """q [m/s] (the drift rate over the whole shear, `kinematics.drift_rate`), final separation [m]
    and final armor thickness [m] of a run, the thickness measured as `report.dem.analyze_run`
    measures it (virtual laser sheets, the surface from the packing with the driven layer, z_sa and
    z_i smoothed)."""
    frames = read_frames(out)
    bed = frames[~frames["driven"]]
    com = kin.center_of_mass(bed)
    q = kin.segregation_velocity(com, (0.0, com.index.max()))
    _, metrics = dem_armor(frames, config)
    return {
        "q": q.value,
        "q_stderr": q.stderr,
        "separation": float(com["separation"].iloc[-1]),
        "thickness": float(metrics["thickness"].iloc[-5:].mean()),
    }


def same_run(row, dt, seed):
    """Whether a table row is the run at time step dt [s] and this seed."""
    return bool(np.isclose(row["dt"], dt)) and row["seed"] == seed


def read_rows(saved):
    """The study's rows saved so far (a list of dicts; empty before the first run)."""
    return pd.read_csv(saved).to_dict("records") if saved.exists() else []


def save_row(saved, row):
    """Add one run's row to the saved table, keeping the rows that another process of this study
    (e.g. one per --dt) wrote meanwhile."""
    STUDY.mkdir(parents=True, exist_ok=True)
    with open(STUDY / "results.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        rows = [r for r in read_rows(saved) if not same_run(r, row["dt"], row["seed"])] + [row]
        pd.DataFrame(rows).to_csv(saved, index=False)


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dt", type=float, nargs="+", default=[2e-6, 5e-6])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--shear-time", type=float, default=2.0)
    parser.add_argument("--preset", default="small")
    parser.add_argument(
        "--remeasure",
        action="store_true",
        help="measure again the saved rows whose runs are on disk (benchmarks/_state/timestep/)",
    )
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).resolve().parent.parent / "docs" / "dem_timestep_q"
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    saved = args.out / "results.csv"
    for seed in args.seeds:
        for dt in args.dt:
            out = STUDY / f"{args.preset}-dt-{dt:.0e}-seed-{seed}"
            saved_row = any(same_run(r, dt, seed) for r in read_rows(saved))
            if saved_row and not (args.remeasure and (out / "performance.json").exists()):
                continue
            config = dem_config(
                {"dt": dt, "seed": seed, "shear_time": args.shear_time}, preset_name=args.preset
            )
            if not (out / "performance.json").exists():
                if out.exists():
                    run_dem(config, out, resume=(out / "state.json").exists(), progress=False)
                else:
                    run_dem(config, out, progress=False)
            result = {
                "dt": dt,
                "seed": seed,
                "preset": args.preset,
                "bedarmor": json.loads((out / "provenance.json").read_text())["bedarmor"],  # the run's
                "measured_by": __version__,
                **measure(out, config),
                **json.loads((out / "performance.json").read_text()),
            }
            save_row(saved, result)
            print(
                f"dt {dt:.0e} s seed {seed}: q = {result['q'] * 1e3:.3f} mm/s, separation "
                f"{result['separation'] * 1e3:.3f} mm, "
                f"armor {result['thickness'] * 1e3:.2f} mm ({result['steps_per_second']:.0f} steps/s)",
                flush=True,
            )
    table = pd.DataFrame(read_rows(saved))
    table = table[table["dt"].isin(args.dt) & table["seed"].isin(args.seeds)]
    summary = table.groupby("dt")[["q", "separation", "thickness"]].agg(["mean", "std", "count"])
    print(summary.to_string())
    reference = table[table["dt"] == min(args.dt)]["q"]
    for dt, group in table.groupby("dt"):
        if dt == min(args.dt):
            continue
        gap, consistent = means_agree(reference, group["q"])
        print(
            f"dt {dt:.0e} s: mean q differs from dt {min(args.dt):.0e} s by "
            f"{abs(group['q'].mean() - reference.mean()) * 1e3:.3f} mm/s ({gap:.1f} standard errors): "
            + {True: "consistent", False: "NOT consistent", None: "not judged (too few seeds)"}[consistent]
        )


if __name__ == "__main__":
    main()
