"""The 60-s column runs of issue 11 (part 3), at both speeds, carried across sessions in legs.

    python benchmarks/dem_column.py run      [--runs DIR]   # start both runs, or resume them (nohup it)
    python benchmarks/dem_column.py measure  [--runs DIR]   # measure the frames on disk as the next leg
    python benchmarks/dem_column.py restore  [--runs DIR]   # rebuild the run folders from the carry
    python benchmarks/dem_column.py report                  # the legs joined: numbers, claims, figures

One run is 60 s of shear of the `column` preset (4,852 grains + the driven layer, dt 5e-6 s) at
u_top = 0.05 or 0.08 m/s: `bedarmor dem run --preset column` with `[dem] u_top`, the settings of
`bedarmor reproduce --scale column`. On this 2-core machine a run takes about 3.9 h on one rank,
longer than a working session, and a session keeps only what is committed, while a run's frames
are ~270 kB each (1,200 per speed). So a run goes in legs:

- `run` shears both runs side by side, one rank each, from their last restart file;
- `measure` stops nothing: it takes the frames on disk up to the newest restart file that follow the
  last measured leg and measures them with the package's own functions (`sheet_field` with the
  z range fixed at the first leg, `center_of_mass`, `velocity_profiles` over 5-s blocks,
  `kinematics.analyze`, and the 100-Hz dense record's `msd_by_depth`); it writes the leg under
  docs/dem_column/CASE/leg-NN/ and copies what `--resume` needs (config, provenance, settle.json,
  state.json, the restart file, thermo.csv) to docs/dem_column/CASE/carry/;
- `restore` puts the carry back into DIR/CASE, so `run` resumes where the last leg ended;
- `report` joins the legs (phi_l(z, t) and Z_CM in time; the u_x(z) blocks of the second half of
  the record, as `analyze_run` takes its profile; MSD, Pe and S_rn/D_rn from the first leg, which
  holds the dense record) into one kinematics folder per case, measures armor, depletion and the
  two-stage fit on the joined field, calibrates and runs the model from it, and judges claims 3-6
  with the reproduction's own rules (`report.dem.claims` at scale `column`): docs/dem_column/
  claims.csv, numbers.json and the figures.

The frames of a leg stay on the machine that ran it; the joined record (docs/dem.md) is built from
the legs' measurements. The leg, carry, restore and join code is the package's
(`bedarmor.report.legs`, shared with `bedarmor dem study`); this script keeps the column's protocol:
its two cases, their folders and its report. New studies: `bedarmor dem study SPEC --out DIR`.
"""

import argparse
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import xarray as xr

from bedarmor.report import dem as report_dem
from bedarmor.report.dem import CASES, FAST, stage_config
from bedarmor.report.kinematics import figure_msd, figure_profiles
from bedarmor.report.legs import case_numbers, measure_leg, restore

HERE = Path(__file__).resolve().parent
DOCS = HERE.parent / "docs" / "dem_column"
RUNS = HERE / "_state" / "column"


def case_config(scale, case, seed=None):
    """The reproduction's settings of one case, with another insertion seed where given."""
    config = stage_config(scale, case)
    return config if seed is None else dataclasses.replace(config, seed=seed)


def run_both(runs, scale="column", seed=None):
    """Shear both cases side by side (one LAMMPS process each), resuming where a restart exists."""
    processes = []
    for case in CASES:
        folder = runs / case.name
        folder.mkdir(parents=True, exist_ok=True)
        config_file = folder.parent / f"{case.name}.toml"
        config_file.write_text(case_config(scale, case, seed).to_toml())
        command = ["bedarmor", "dem", "run", str(config_file), "--preset", scale, "--out", str(folder)]
        if (folder / "state.json").exists():
            command.append("--resume")
        log = open(runs / f"{case.name}.log", "a")
        print(" ".join(command), flush=True)
        processes.append(subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT))
    return max(p.wait() for p in processes)


def report(out, scale="column"):
    """Claims 3-6 at the column scale from the legs of both runs, with the figures (see the module)."""
    numbers, results, model = {}, {}, {}
    for case in CASES:
        config = stage_config(scale, case)
        n, field, metrics, profile, fit = case_numbers(out / case.name, config)
        numbers[case.name], results[case.name] = n, metrics
        model[case.name] = report_dem.model_at_dem_times(case, metrics.index.to_numpy())
        figure_profiles(profile, fit, n["z_s"], out / case.name / "joined" / "profiles.png")
        if case is FAST:
            report_dem.figure_map(field, metrics, out / "phi_l_map.png", "DEM column, u_top = 0.08 m/s")
            dense = out / case.name / "leg-01" / "msd_dense.nc"
            if dense.exists():
                figure_msd(xr.load_dataset(dense), out / "msd_dense.png", report_dem.bedload_depth_of(n))
    report_dem.figure_thickness(results, model, out / "thickness.png")
    report_dem.figure_calibrated(
        {c.name: out / c.name / "joined" for c in CASES}, out / "thickness_calibrated.png"
    )
    claims = report_dem.claims(numbers, model, results, scale, stage_config(scale, FAST))
    claims.to_csv(out / "claims.csv", index=False)
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2, default=float))
    print(claims[["id", "verdict", "why"]].to_string(index=False))
    return claims


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("action", choices=["run", "measure", "restore", "report"])
    parser.add_argument(
        "--runs", type=Path, default=RUNS, help="the run folders (default benchmarks/_state/column)"
    )
    parser.add_argument("--out", type=Path, default=DOCS)
    parser.add_argument("--scale", default="column", help="the reproduction scale's settings (tiny: a trial)")
    parser.add_argument("--seed", type=int, help="insertion seed (default: the preset's 12345)")
    args = parser.parse_args()
    if args.action == "run":
        sys.exit(run_both(args.runs, args.scale, args.seed))
    if args.action == "report":
        report(args.out, args.scale)
        return
    for case in CASES:
        folder, case_dir = args.runs / case.name, args.out / case.name
        if args.action == "restore":
            restore(case_dir / "carry", folder)
            continue
        record = measure_leg(folder, case_dir, case_config(args.scale, case, args.seed))
        if record:
            print(json.dumps(record), flush=True)


if __name__ == "__main__":
    main()
