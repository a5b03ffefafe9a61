"""A small granular scene for comparing contact styles: grains of two sizes thrown into a cell with
frictional side walls and a floor (x periodic), under gravity; they collide, slide, roll, pile up
and cross the x boundary (and the processors' boundary on two ranks).

    python tests/dem_scene.py ENGINE LAW STEPS OUT.npz [--restart-at N [--then ENGINE]]

Writes x, v, omega by atom ID after STEPS steps (under mpirun or not). With --restart-at N it writes
a restart file at step N, and a second LAMMPS instance reads it and runs the remaining steps (a
restart mid-contact), with the same engine or with the one --then names.
"""

import sys
from pathlib import Path

import numpy as np

from bedarmor.dem.contact import pair_commands, wall_fixes
from bedarmor.dem.engine import new_lammps
from bedarmor.dem.settings import dem_config

N_GRAINS = 160
LENGTH, WIDTH = 0.02, 0.01
DT = 5e-6


def scene_config(engine, law="mindlin/force"):
    return dem_config({"contact_engine": engine, "tangential_law": law}, preset_name="tiny")


def walls():
    return [("side_walls", "yplane", "0.0", repr(WIDTH)), ("bottom_wall", "zplane", "0.0", "NULL")]


def system(config):
    """Contacts, walls, gravity and integrator (also after a restart)."""
    return [
        "comm_modify vel yes",
        "neighbor 0.0004 bin",
        "neigh_modify delay 0 every 1 check yes",
        *pair_commands(config, walls()),
        *wall_fixes(config, walls()),
        "fix gravity all gravity 9.81 vector 0 0 -1",
        "fix integrate all nve/sphere",
        f"timestep {DT!r}",
    ]


def build(config):
    rng = np.random.default_rng(3)
    commands = [
        "units si",
        "atom_style sphere",
        "atom_modify map array",
        "boundary p f fm",
        "newton off",
        "processors * 1 1",
        f"region box block 0 {LENGTH!r} 0 {WIDTH!r} 0 0.06",
        "create_box 1 box",
    ]
    nx, ny = 6, 3
    for k in range(N_GRAINS):
        i, j, level = k % nx, (k // nx) % ny, k // (nx * ny)
        x = (i + 0.5) * LENGTH / nx + rng.uniform(-3e-4, 3e-4)
        y = (j + 0.5) * WIDTH / ny
        z = 0.002 + level * 0.0045 + rng.uniform(0, 5e-4)
        commands.append(f"create_atoms 1 single {x!r} {y!r} {z!r} units box")
    commands += ["set group all diameter 0.002"]
    commands += [f"set atom {k + 1} diameter 0.003" for k in range(0, N_GRAINS, 3)]
    commands += ["set group all density 2500"]
    commands += system(config)
    for k, (vx, vy, vz) in enumerate(rng.normal(0.0, 0.1, (N_GRAINS, 3)).tolist()):
        commands.append(f"set atom {k + 1} vx {vx!r} vy {vy!r} vz {vz - 0.2!r}")
    return commands


def state(lmp):
    return {
        name: np.ctypeslib.as_array(lmp.gather_atoms(name, 1, 3)).reshape(-1, 3).copy()
        for name in ("x", "v", "omega")
    }


def main(engine, law, steps, out, restart_at=None, then=None):
    config = scene_config(engine, law)
    lmp = new_lammps()
    lmp.commands_list(build(config))
    if restart_at is None:
        lmp.command(f"run {steps}")
    else:
        restart = Path(out).with_suffix(".restart")
        lmp.commands_list([f"run {restart_at}", f"write_restart {restart}"])
        lmp.close()
        lmp = new_lammps()
        lmp.commands_list(
            [
                "atom_modify map array",
                "processors * 1 1",
                f"read_restart {restart}",
                *system(scene_config(then or engine, law)),
            ]
        )
        lmp.command(f"run {steps - restart_at}")
    result = state(lmp)
    me = lmp.extract_setting("world_rank")
    lmp.close()
    if me == 0:
        np.savez(out, **result)


if __name__ == "__main__":
    args = sys.argv[1:]
    restart_at = int(args[args.index("--restart-at") + 1]) if "--restart-at" in args else None
    then = args[args.index("--then") + 1] if "--then" in args else None
    main(args[0], args[1], int(args[2]), args[3], restart_at, then)
