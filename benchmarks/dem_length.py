"""Is 1/8 of the paper's length long enough? The column against the full 0.2 m bed (issue 11, part 2).

    mpirun -np 2 python benchmarks/dem_length.py run   [--runs DIR]   # the full-length bed, resumable
    python benchmarks/dem_length.py measure            [--runs DIR]   # frames on disk -> the next leg
    python benchmarks/dem_length.py restore            [--runs DIR]   # a new session: the carry back
    python benchmarks/dem_length.py compare                           # column vs full length, 0-5 s
    python benchmarks/dem_length.py sections                          # post hoc: the full bed's 8 pieces
    python benchmarks/dem_length.py seed --seed K                     # post hoc: one more column bed
    python benchmarks/dem_length.py seeds                             # post hoc: 5 column beds vs full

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
Writes compare.csv and summary.csv under docs/dem_length/ (`sections`: sections.csv, length.png;
`seeds`: seeds.csv, seeds_summary.csv). The post-hoc actions read the runs' frames in --runs.
"""

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from bedarmor.dem.legs import joined, measure_leg, pooled_profile, restore
from bedarmor.measure.agreement import agree, gap_in_stderr, moving_bins
from dem_column import DOCS as COLUMN_DOCS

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


SECTIONS = 8  # column-length pieces of the full bed (0.2 m / 0.025 m)


def late_phi_and_u_x(frames, config, z_range, z_top):
    """(phi_l(z) over SPAN - 0.5 to SPAN from virtual laser sheets, u_x(z) of the bed grains below
    z_top over all frames) of one bed's frames, binned d_s/2 from z = 0."""
    from bedarmor.dem.sheets import sheet_field
    from bedarmor.measure import kinematics as kin

    late = frames[frames["t"] >= SPAN - 0.5 - 1e-9]
    phi = sheet_field(late, config, z_range=z_range)["phi_l"].mean("t").to_series()
    bed = frames[~frames["driven"]]
    return phi, kin.velocity_profiles(bed, config.d_small / 2, (0.0, z_top))["u_x"]


def section_profiles(folder, config, z_range, z_top):
    """Post hoc, after the rule's verdict: the full-length bed cut into SECTIONS column-length pieces
    (x wrapped into the cell, then cut), each measured by `late_phi_and_u_x` (u_x over the frames on
    disk). Returns two DataFrames, z by piece."""
    from dataclasses import replace

    from bedarmor.dem.run import read_frames

    frames = read_frames(folder)
    piece = config.length_x / SECTIONS
    x = np.mod(frames["x"].to_numpy(), config.length_x)
    frames = frames.assign(section=(x // piece).astype(int), x=np.mod(x, piece))
    cut = replace(config, length_x=piece)
    profiles = {k: late_phi_and_u_x(part, cut, z_range, z_top) for k, part in frames.groupby("section")}
    return (pd.DataFrame({k: p[i] for k, p in profiles.items()}) for i in (0, 1))


def sections():
    """Print and write (sections.csv, length.png) how the column sits among the full bed's pieces."""
    legs = json.loads((DOCS / "full" / "legs.json").read_text())
    phi, u_x = section_profiles(
        RUNS / "full", full_length_config(), tuple(legs[0]["z_range"]), legs[0]["z_top"]
    )
    table = pd.read_csv(DOCS / "compare.csv")
    rows = []
    for name, pieces in (("phi_l", phi), ("u_x", u_x)):
        pieces.index = pieces.index.round(7)
        part = table[table["quantity"] == name]
        part = part.set_index(part["z"].round(7))
        spread = pieces.std(axis=1).reindex(part.index)
        rows.append(
            part.assign(
                sections_sd=spread.values,
                gap_sections_sd=((part["column"] - part["full"]).abs() / spread).values,
            )
        )
    out = pd.concat(rows).reset_index(drop=True)
    out.to_csv(DOCS / "sections.csv", index=False)
    for name, part in out.groupby("quantity"):
        within = (part["gap_sections_sd"] < 2).mean()
        print(f"{name}: the column within 2 section SDs of the full bed in {within:.0%} of {len(part)} bins")
    figure(out, phi, u_x, DOCS / "length.png")
    return out


def figure(table, phi, u_x, path):
    """phi_l(z) and u_x(z): the column, the full bed, and the full bed's column-length pieces."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 4.5), sharey=True)
    for ax, name, pieces, unit in ((axes[0], "phi_l", phi, 1.0), (axes[1], "u_x", u_x, 1e3)):
        part = table[table["quantity"] == name]
        ax.plot(pieces * unit, pieces.index * 1e3, color="0.8", lw=0.8)
        for side, style, label in (("full", "s-", "full 0.2 m"), ("column", "o-", "column")):
            error = 2 * part[f"{side}_se"] * unit
            ax.errorbar(part[side] * unit, part["z"] * 1e3, xerr=error, fmt=style, label=label)
        ax.set_xlabel({"phi_l": "phi_l, 4.5-5 s", "u_x": "u_x [mm/s]"}[name])
    axes[1].set_xscale("log")
    axes[0].set_ylabel("z [mm]")
    axes[0].legend(title="grey: the full bed's 8 pieces", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


SEEDS = (1, 2, 3, 4)  # independent column-length beds (the 60-s column's seed is the preset's 12345)


def column_seed_config(seed):
    """A column-length bed of another seed, made and sheared as the 60-s column for SPAN s."""
    from bedarmor.dem.settings import dem_config

    return dem_config({"u_top": 0.08, "shear_time": SPAN, "seed": seed, "restart_interval": 0.5}, "column")


def seed_profiles(folder, config, z_top):
    """(phi_l, u_x over 0 to SPAN, q [m/s]) of one column-length run (`late_phi_and_u_x`;
    `segregation_velocity`)."""
    from bedarmor.dem.run import read_frames
    from bedarmor.measure import kinematics as kin

    frames = read_frames(folder)
    phi, u_x = late_phi_and_u_x(frames, config, (0.0, float(frames["z"].max()) + config.d_large), z_top)
    bed = frames[~frames["driven"]]
    return phi, u_x, kin.segregation_velocity(kin.center_of_mass(bed), (0.0, SPAN)).value


def seeds():
    """Post hoc: the column's and the full bed's profiles against SEEDS independent column-length beds
    (those run so far); writes seeds.csv and seeds_summary.csv."""
    z_top = json.loads((COLUMN_DOCS / "u_top_0.08" / "legs.json").read_text())[0]["z_top"]
    done = [k for k in SEEDS if finished(RUNS / f"seed-{k}")]
    rows = []
    for k in done:
        phi, u_x, q = seed_profiles(RUNS / f"seed-{k}", column_seed_config(k), z_top)
        rows += [dict(seed=k, quantity="phi_l", z=z, value=v) for z, v in phi.items()]
        rows += [dict(seed=k, quantity="u_x", z=z, value=v) for z, v in u_x.items()]
        rows.append(dict(seed=k, quantity="q", z=np.nan, value=q))
    compared = pd.read_csv(DOCS / "compare.csv").assign(z=lambda t: t["z"].round(7))
    # the 60-s column's first 5 s is one more realisation (its preset seed)
    column = compared[["quantity", "z", "column"]].rename(columns={"column": "value"}).assign(seed=12345)
    table = pd.concat([pd.DataFrame(rows).assign(z=lambda t: t["z"].round(7)), column], ignore_index=True)
    table.to_csv(DOCS / "seeds.csv", index=False)
    beds = table.groupby(["quantity", "z"], dropna=False)["value"].agg(
        columns_mean="mean", columns_sd="std", n="count"
    )
    out = compared.merge(beds.reset_index(), on=["quantity", "z"], how="left")
    # the full bed holds 8 column lengths: its realisation SD is taken as the columns' / sqrt(8)
    out["gap_realisations"] = (out["columns_mean"] - out["full"]).abs() / np.sqrt(
        out["columns_sd"] ** 2 / out["n"] + out["columns_sd"] ** 2 / SECTIONS
    )
    out.to_csv(DOCS / "seeds_summary.csv", index=False)
    # the gaps use an SD from len(done) + 1 beds: Student's t with len(done) degrees of freedom
    chance = 2 * stats.t.sf(2.0, len(done))
    for name, part in out.groupby("quantity"):
        within = (part["gap_realisations"] < 2).mean()
        worst = part["gap_realisations"].max()
        print(
            f"{name}: the {len(done) + 1} column-length beds' mean within 2 errors of the full bed in "
            f"{within:.0%} of {len(part)} bins (by chance alone {1 - chance:.0%}); worst {worst:.1f}"
        )
    return out


def finished(folder):
    """Whether a run folder's shear reached SPAN (its last restart's step); False before it starts."""
    if not (folder / "state.json").exists():
        return False
    state = json.loads((folder / "state.json").read_text())
    return state["step"] * column_seed_config(1).timestep >= SPAN - 1e-9


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "action", choices=["run", "measure", "restore", "compare", "sections", "seed", "seeds"]
    )
    parser.add_argument("--runs", type=Path, default=RUNS)
    parser.add_argument("--seed", type=int, help="with `seed`: shear one more column-length bed of this seed")
    args = parser.parse_args()
    folder, case_dir = args.runs / "full", DOCS / "full"
    if args.action == "run":
        from bedarmor.dem.run import run_dem

        run_dem(full_length_config(), folder, resume=(folder / "state.json").exists())
    elif args.action == "measure":
        print(json.dumps(measure_leg(folder, case_dir, full_length_config())))
    elif args.action == "restore":
        restore(case_dir / "carry", folder)
    elif args.action == "compare":
        compare()
    elif args.action == "seed":
        from bedarmor.dem.run import run_dem

        folder = args.runs / f"seed-{args.seed}"
        run_dem(column_seed_config(args.seed), folder, resume=(folder / "state.json").exists())
    elif args.action == "seeds":
        seeds()
    else:
        sections()


if __name__ == "__main__":
    main()
