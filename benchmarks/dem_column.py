"""The 60-s column runs of issue 11 (part 3), at both of the paper's speeds, as a `bedarmor dem study`.

    python benchmarks/dem_column.py [--out DIR] [--seed 12345] [--preset column] [--budget 2h]
                                    [--adopt FOLDER ...]

Writes DIR/spec.toml ([study] preset, speeds = [0.05, 0.08], seeds = [SEED]) and calls
`bedarmor dem study DIR/spec.toml --out DIR [--budget B]`: each call shears both runs side by side
(one rank each) for one leg, measures it with the package's functions and keeps what `--resume`
needs in DIR/runs/NAME/carry/; when both runs have ended the study joins and judges them
(DIR/claims.csv, the figures, docs/parameters.md's rules). One run is 60 s of shear of the
`column` preset (4,852 grains + the driven layer, dt 5e-6 s): about 3-4 h of one core here, so it
goes in legs across sessions (rerun the same command; it resumes).

The first version of this script (its own run / measure / restore / report actions, in git history
before 2026-12-22) sheared seed 12345 into docs/dem_column/u_top_0.05 and u_top_0.08; those runs
were adopted into docs/studies/column-seeds, and `--adopt docs/dem_column/u_top_0.05
docs/dem_column/u_top_0.08` takes them into a study made here. `DOCS` (that folder) is what
benchmarks/dem_length.py compares its full-length bed with.
"""

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
DOCS = HERE.parent / "docs" / "dem_column"
OUT = HERE / "_state" / "column-study"
SPEEDS = (0.05, 0.08)  # m/s, the paper's two drives


def spec_text(preset, seed):
    """The study's spec: the preset at the paper's two speeds, one seed."""
    return (
        "# benchmarks/dem_column.py: the column at the paper's two speeds (issue 11, part 3)\n"
        f'[study]\npreset = "{preset}"\nspeeds = [{", ".join(map(str, SPEEDS))}]\nseeds = [{int(seed)}]\n'
    )


def study_command(spec, out, budget=None, adopt=()):
    """The `bedarmor dem study` command line of one call."""
    command = [sys.executable, "-m", "bedarmor.cli", "dem", "study", str(spec), "--out", str(out)]
    if adopt:
        return command + ["--adopt", *map(str, adopt)]
    return command + (["--budget", budget] if budget else [])


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--out", type=Path, default=OUT, help="the study folder (default benchmarks/_state/column-study)"
    )
    parser.add_argument(
        "--seed", type=int, default=12345, help="insertion seed (default: the preset's 12345)"
    )
    parser.add_argument("--preset", default="column", choices=["tiny", "small", "column", "paper"])
    parser.add_argument("--budget", help="wall time for this call, e.g. 2h (default: run to the end)")
    parser.add_argument("--adopt", type=Path, nargs="+", default=(), help="runs sheared elsewhere, then stop")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    spec = args.out / "spec.toml"
    spec.write_text(spec_text(args.preset, args.seed))
    command = study_command(spec, args.out, args.budget, args.adopt)
    print(" ".join(command), flush=True)
    sys.exit(subprocess.call(command))


if __name__ == "__main__":
    main()
