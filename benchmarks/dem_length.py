"""Is 1/8 of the paper's length long enough? The column against the full 0.2 m bed (issue 11, part 2).

    mpirun -np 2 python benchmarks/dem_length.py run   [--runs DIR]   # the full-length bed, resumable
    python benchmarks/dem_length.py measure            [--runs DIR]   # frames on disk -> the next leg
    python benchmarks/dem_length.py restore            [--runs DIR]   # a new session: the carry back
    python benchmarks/dem_length.py compare                           # column vs full length, 0-5 s

The full-length run is the `paper` preset's bed (38,812 grains, 0.2 m x 0.027 m) made and sheared
exactly as the column (`column` preset: dt 5e-6 s, grown bed, frames every 0.05 s) for 5 s at u_top
= 0.08 m/s: about 2.4 h on 2 ranks here, so it goes in legs as the 60-s runs do
(`dem_column.measure_leg`, `carry`, `restore`; docs/dem_length/full/). The column's side is the
first 5 s of its 60-s run at 0.08 m/s (docs/dem_column/u_top_0.08/).

The rule (written before the run, docs/parameters.md): the column's length is validated when, over
the first 5 s of shear, its u_x(z) agrees with the full length's within 2 combined standard errors
in every bin where u_x > 1 % of its maximum (the errors of `velocity_profiles`: cluster-robust
over tracks and time blocks), its q within 2 combined Newey-West errors, and its phi_l(z) averaged
over 4.5-5 s within 2 combined errors in every bin below the surface (the error of a bin: the
standard deviation of its 11 frames, taken whole, as the frames are correlated).
Writes compare.csv, summary.csv and length.png under docs/dem_length/.
"""

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.report.agreement import agree, gap_in_stderr, moving_bins
from dem_column import DOCS as COLUMN_DOCS
from dem_column import joined, measure_leg, pooled_profile, restore

HERE = Path(__file__).resolve().parent
DOCS = HERE.parent / "docs" / "dem_length"
RUNS = HERE / "_state" / "length"
SPAN = 5.0  # s of shear compared


def full_length_config():
    """The paper's bed, made and sheared as the column (its dt, deposit and frame interval), for SPAN s."""
    from bedarmor.dem.settings import dem_config

    column = dem_config(preset_name="column")
    values = {
        "u_top": 0.08,
        "dt": column.timestep,
        "shear_time": SPAN,
        "output_interval": column.output_interval,
        "restart_interval": 0.5,
        "settle_speed": column.settle_speed,
        "deposit": column.deposit,
    }
    return dem_config(values, preset_name="paper")


def early(case_dir):
    """(u_x profile of the first block, Z_CM series to SPAN, phi_l mean and error over SPAN - 0.5 to
    SPAN) of one run's legs."""
    field, com, blocks = joined(case_dir)
    first = pooled_profile(blocks[blocks["block"] == 0.0], 0.0)  # a block split between legs, pooled
    late = field["phi_l"].sel(t=slice(SPAN - 0.5 - 1e-9, SPAN + 1e-9))
    phi = pd.DataFrame(
        {"phi_l": late.mean("t").values, "phi_l_se": late.std("t").values}, index=field["z"].values
    )
    return first, com[com.index <= SPAN + 1e-9], phi


def side_by_side(name, column, full, where):
    """Rows (quantity, z, column, column_se, full, full_se) of one profile at the elevations `where`
    that both sides hold."""
    return [
        dict(
            quantity=name,
            z=z,
            column=column.loc[z, name],
            column_se=column.loc[z, f"{name}_se"],
            full=full.loc[z, name],
            full_se=full.loc[z, f"{name}_se"],
        )
        for z in where
        if z in column.index
    ]


def compare():
    """Print and write the column beside the full length, with the gaps in combined errors."""
    from bedarmor.measure import kinematics as kin

    sides = {"column": early(COLUMN_DOCS / "u_top_0.08"), "full": early(DOCS / "full")}
    (u_c, com_c, phi_c), (u_f, com_f, phi_f) = sides["column"], sides["full"]
    z_s = json.loads((DOCS / "full" / "legs.json").read_text())[0]["z_s"]
    moving = u_f.index[moving_bins(u_f["u_x"])]
    below = phi_f.index[phi_f.index < z_s]
    rows = side_by_side("u_x", u_c, u_f, moving) + side_by_side("phi_l", phi_c, phi_f, below)
    q = {
        name: kin.segregation_velocity(com, (0.0, SPAN)) for name, com in (("column", com_c), ("full", com_f))
    }
    rows.append(
        dict(
            quantity="q",
            z=np.nan,
            column=q["column"].value,
            column_se=q["column"].stderr,
            full=q["full"].value,
            full_se=q["full"].stderr,
        )
    )
    table = pd.DataFrame(rows).astype({k: float for k in ("column", "column_se", "full", "full_se")})
    table["gap_se"] = gap_in_stderr(table["column"], table["column_se"], table["full"], table["full_se"])
    DOCS.mkdir(parents=True, exist_ok=True)
    table.to_csv(DOCS / "compare.csv", index=False)
    summary = table.groupby("quantity")["gap_se"].agg(worst="max", bins="count").reset_index()
    summary["agree"] = [agree(part) for _, part in table.groupby("quantity")["gap_se"]]
    summary.to_csv(DOCS / "summary.csv", index=False)
    print(summary.to_string(index=False))
    verdict = agree(table["gap_se"])
    print(
        {
            True: "the column's length is validated",
            False: "the column's length is NOT validated",
            None: "the length cannot be judged (a compared value has no error)",
        }[verdict]
    )
    return table


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("action", choices=["run", "measure", "restore", "compare"])
    parser.add_argument("--runs", type=Path, default=RUNS)
    args = parser.parse_args()
    folder, case_dir = args.runs / "full", DOCS / "full"
    if args.action == "run":
        from bedarmor.dem.run import run_dem

        run_dem(full_length_config(), folder, resume=(folder / "state.json").exists())
    elif args.action == "measure":
        print(json.dumps(measure_leg(folder, case_dir, full_length_config())))
    elif args.action == "restore":
        restore(case_dir / "carry", folder)
    else:
        compare()


if __name__ == "__main__":
    main()
