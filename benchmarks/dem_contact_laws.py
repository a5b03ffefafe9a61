"""One contact, two engines: does a grain under slow load cycles walk alike in LAMMPS and LIGGGHTS?

    python benchmarks/dem_contact_laws.py [--out docs/dem_engines]     # ~30 s; needs Debian's liggghts

A non-rotating large grain on the bottom wall (the `tiny` preset's material, e = 0.06, which
LIGGGHTS 3.8 accepts) carries a normal force F_n = F_0 (1 + A cos theta) and a tangential force
F_t = c mu F_0 sin theta, theta = 2 pi t / T (F_0 = 1 mN, A = 0.5, T = 0.1 and 0.2 s, 4 cycles after one
cycle of settling; `bedarmor.dem.contact.load_cycle`). Two pulls:
- c = 0.3: the contact never slides. A law that loads the force incrementally (dF_t = k_t dx)
  walks by the loop integral of dF_t / k_t each cycle (`incremental_cycle_drift`, the theory); a
  law that stores the displacement (F_t = k_t x) comes back to where it started.
- c = 1.2: the contact slides each cycle near the peak of F_t; no closed-form theory.
For each, the drift per cycle [m] of every LAMMPS tangential law and of LIGGGHTS's `tangential
history` (the paper's engine): a contact-level difference that may underlie the engines' creep gap
(docs/dem.md, "The two laws, read from their sources"; not shown to be its cause). Writes
contact_laws.csv under --out.
"""

import argparse
import re
import shutil
import subprocess
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.dem import contact
from bedarmor.dem.settings import dem_config

HERE = Path(__file__).resolve().parent
LAWS = ("mindlin/force", "mindlin", "mindlin_rescale/force", "mindlin_rescale")
PULLS = (0.3, 1.2)
PERIODS = (0.1, 0.2)  # s; the drifts at both agree when the cycles are slow enough to be quasi-static
CYCLES = 4


def liggghts_commands(setup):
    """The LAMMPS `load_cycle` commands in LIGGGHTS 3.8 syntax (materials as fixes, the wall a
    primitive, `atom_style granular`)."""
    config_lines = []
    for line in setup:
        if line.startswith(("atom_style", "pair_style", "pair_coeff", "comm_modify")):
            continue
        if line.startswith("fix wall"):
            line = "fix wall all wall/gran model hertz tangential history primitive type 1 zplane 0.0"
        config_lines.append(line)
    return config_lines


def liggghts_drift(config, **load):
    """Drift per cycle [m] of LIGGGHTS's `tangential history` under the same load cycle."""
    setup, steps, _ = contact.load_cycle(replace(config, contact_engine="granular"), **load)  # as a template
    materials = [
        f"fix m1 all property/global youngsModulus peratomtype {config.youngs_modulus!r}",
        f"fix m2 all property/global poissonsRatio peratomtype {config.poisson_ratio!r}",
        f"fix m3 all property/global coefficientRestitution peratomtypepair 1 {config.restitution!r}",
        f"fix m4 all property/global coefficientFriction peratomtypepair 1 {config.friction!r}",
        "pair_style gran model hertz tangential history",
        "pair_coeff * *",
    ]
    body = liggghts_commands(setup)
    create = next(i for i, line in enumerate(body) if line.startswith("create_box")) + 1
    lines = ["atom_style granular", "communicate single vel yes"] + body[:create] + materials + body[create:]
    lines += ["variable xg equal x[1]", 'print "X ${xg}"'] + [f"run {steps}", 'print "X ${xg}"'] * CYCLES
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "in.cycle").write_text("\n".join(lines) + "\n")
        subprocess.run(
            [shutil.which("liggghts"), "-in", "in.cycle", "-log", "log.cycle", "-screen", "none"],
            cwd=folder,
            check=True,
        )
        log = (Path(folder) / "log.cycle").read_text()
    x = np.array([float(v) for v in re.findall(r"^X (\S+)$", log, re.M)])
    return float(np.mean(np.diff(x)))


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=HERE.parent / "docs" / "dem_engines")
    args = parser.parse_args()
    if shutil.which("liggghts") is None:
        raise SystemExit("LIGGGHTS is not installed (Debian: apt-get install liggghts)")
    config = dem_config({"restitution": 0.06, "contact_engine": "granular"}, preset_name="tiny")
    rows = []
    for period in PERIODS:
        for pull in PULLS:
            load = dict(pull=pull, period=period)
            theory = contact.incremental_cycle_drift(config, **load) if pull < 1 else np.nan
            drifts = {law: contact.load_cycle_drift(config, law, cycles=CYCLES, **load) for law in LAWS}
            for law in ("mindlin/force", "history"):  # bedarmor's lean style, with either law
                lean = replace(config, contact_engine="lean", tangential_law=law)
                drifts[f"lean {law}"] = contact.load_cycle_drift(lean, cycles=CYCLES, **load)
            drifts["liggghts history"] = liggghts_drift(config, **load)
            rows += [dict(**load, law=law, drift=d, incremental_theory=theory) for law, d in drifts.items()]
    table = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "contact_laws.csv", index=False)
    wide = table.pivot(index="law", columns=["pull", "period"], values="drift")
    print("drift per cycle [m], by pull c and period T [s]:")
    print(wide.to_string(float_format="{:.3e}".format))
    print("incremental theory (no slip):", f"{table['incremental_theory'].iloc[0]:.3e} m per cycle")
    lean, ligg = (
        table[table["law"] == law].set_index(["pull", "period"])["drift"]
        for law in ("lean history", "liggghts history")
    )
    print("lean history - LIGGGHTS [m per cycle]:", (lean - ligg).abs().max())


if __name__ == "__main__":
    main()
