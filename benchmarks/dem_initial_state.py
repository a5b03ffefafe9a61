"""Where does the DEM bed's initial segregation come from? (issue 11, part 2, "Initial state").

    python benchmarks/dem_initial_state.py [--preset column] [--seeds 1 2 3]
                                           [--insert-fraction 0.3 0.15] [--deposit grow fall]
                                           [--out docs/dem_initial_state]

For each protocol (insertion packing fraction x deposit: 'grow' in place without gravity, or
'fall' under gravity) and seed: the bed grains are inserted by random sequential addition (species
shuffled, so uniformly mixed by construction), settled under gravity, and given their driven layer
(`bedarmor dem run` with a 0.01-s shear, cached in benchmarks/_state/initial/). Printed and
written (initial_state.csv, profiles.csv, profiles.png):
- Z_CM,l - Z_CM,s of the inserted bed (the mixed reference) and of the settled bed at t = 0,
  with the standard error of the difference of two means;
- the part the settling adds: settled - compaction x inserted, where compaction is the settled bed's
  height over the filled height of the insertion box (the inserted separation, squeezed);
- phi_l(z, 0): the large grains' share of the solid volume in d_s/2 slabs (exact sphere-slab
  volumes), averaged over seeds.
A separation that grows when the grains fall further (a looser insertion) comes from the settling,
not from geometry (the walls bound a large grain's centre r_l from the floor, which alone moves
Z_CM,l by a fraction of the first layer's share of the grains).
"""

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.dem import deck
from bedarmor.dem.run import read_frames, run_dem, volumetric_field
from bedarmor.dem.settings import dem_config

HERE = Path(__file__).resolve().parent


def separation(z, large):
    """(Z_CM,l - Z_CM,s, its standard error) [m] of centre heights z with the large-grain mask."""
    a, b = z[large], z[~large]
    return a.mean() - b.mean(), np.hypot(a.std(ddof=1) / np.sqrt(a.size), b.std(ddof=1) / np.sqrt(b.size))


def settled(config, folder):
    """The bed grains at the start of shear (t = 0) of a run with a 0.01-s shear (cached)."""
    if not (folder / "performance.json").exists():
        run_dem(config, folder, resume=(folder / "state.json").exists(), progress=False)
    frames = read_frames(folder)
    return frames[(frames["frame"] == 0) & ~frames["driven"]]


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--preset", default="column")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--insert-fraction", type=float, nargs="+", default=[0.3, 0.15])
    parser.add_argument("--deposit", nargs="+", default=["grow", "fall"], choices=["grow", "fall"])
    parser.add_argument("--out", type=Path, default=HERE.parent / "docs" / "dem_initial_state")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows, profiles = [], []
    protocols = [(f, deposit) for f in args.insert_fraction for deposit in args.deposit]
    for fraction, deposit in protocols:
        for seed in args.seeds:
            config = dem_config(
                {
                    "seed": seed,
                    "insert_fraction": fraction,
                    "deposit": deposit,
                    "shear_time": 0.01,
                    "output_interval": 0.01,
                },
                preset_name=args.preset,
            )
            positions, _, types = deck.random_bed(config)
            inserted, inserted_se = separation(positions[:, 2], types == deck.LARGE)
            label = f"{fraction:g}/{deposit}"
            folder = HERE / "_state" / "initial" / f"{args.preset}-{fraction:g}-{deposit}-seed-{seed}"
            bed = settled(config, folder)
            start, start_se = separation(bed["z"].to_numpy(), (bed["species"] == "large").to_numpy())
            height = json.loads((folder / "settle.json").read_text())["bed_height"]
            compaction = height / (deck.insertion_height(config) - config.d_large)
            field = volumetric_field(bed, config)
            profile = field["phi_l"].isel(t=0).to_series()
            profiles.append(profile.rename(f"{label}-{seed}"))
            rows.append(
                dict(
                    insert_fraction=fraction,
                    deposit=deposit,
                    seed=seed,
                    inserted_mm=inserted * 1e3,
                    inserted_se_mm=inserted_se * 1e3,
                    settled_mm=start * 1e3,
                    settled_se_mm=start_se * 1e3,
                    z_top_mm=float(bed["z"].max()) * 1e3,
                    compaction=compaction,
                    offset_mm=(start - compaction * inserted) * 1e3,
                )
            )
            print(
                f"insert fraction {fraction:g}, deposit {deposit}, seed {seed}: "
                f"Z_CM,l - Z_CM,s inserted {inserted * 1e3:+.3f} "
                f"+- {inserted_se * 1e3:.3f} mm, settled {start * 1e3:+.3f} +- {start_se * 1e3:.3f} mm",
                flush=True,
            )
    table = pd.DataFrame(rows)
    table.to_csv(args.out / "initial_state.csv", index=False)
    by = table.groupby(["insert_fraction", "deposit"])[["inserted_mm", "settled_mm", "offset_mm"]].agg(
        ["mean", "std", "count"]
    )
    print(by.round(3))
    pd.concat(profiles, axis=1).to_csv(args.out / "profiles.csv")
    figure(pd.concat(profiles, axis=1), config, args.out / "profiles.png")


def figure(profiles, config, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 4.5), constrained_layout=True)
    for label in dict.fromkeys(c.rsplit("-", 1)[0] for c in profiles.columns):
        mean = profiles[[c for c in profiles.columns if c.rsplit("-", 1)[0] == label]].mean(axis=1)
        fraction, deposit = label.split("/")
        name = f"insertion {fraction}, " + ("grown in place" if deposit == "grow" else "dropped")
        ax.plot(mean, profiles.index / config.d_small, "o-", ms=3, label=name)
    ax.axvline(1 / 3, color="k", ls=":", lw=1, label="mixed: 1/3")
    ax.set(xlabel=r"$\phi_l(z, 0)$ (mean over seeds)", ylabel="z / d_s", xlim=(0, 1))
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
