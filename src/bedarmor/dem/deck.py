"""The LAMMPS deck of the sheared bidisperse bed: insertion, data file and input commands.

One list of LAMMPS commands serves both the in-process run (`bedarmor dem run`) and the
standalone deck (`bedarmor dem deck`), so the two cannot drift apart.

Atom types: 1 small bed grain, 2 large bed grain, 3 driven top-layer grain (large).
Contact: `contact.contact_model` (LIGGGHTS's Hertz-Mindlin written for LAMMPS, docs/dem.md).
"""

import hashlib
from dataclasses import replace
from pathlib import Path

import numba
import numpy as np

from bedarmor.dem.contact import contact_model, pair_commands, wall_fixes
from bedarmor.dem.engine import lammps_path
from bedarmor.errors import InputError

SMALL, LARGE, DRIVEN = 1, 2, 3


def grain_counts(config):
    """(n_small, n_large) of the bed (`DemConfig.grain_counts`)."""
    return config.grain_counts()


def _height_at(config, fraction):
    return config.bed_height(fraction) + config.d_large


def insertion_height(config):
    """Height [m] of the insertion box: it holds the grains at insert_fraction ('fall'), or at full
    size at grow_fraction ('grow'), plus d_l of head room."""
    return _height_at(config, config.grow_fraction if config.deposit == "grow" else config.insert_fraction)


def box_height(config):
    """Height [m] of the simulation box at the start: room for the bed at insert_fraction (the box's
    top follows the grains upwards once they rise above it; atoms are only created inside it)."""
    return _height_at(config, config.insert_fraction)


def inserted_scale(config):
    """Diameter of an inserted grain over its final diameter: below 1 when the grains grow in place,
    so that they fill the box at insert_fraction."""
    return (config.insert_fraction / config.grow_fraction) ** (1 / 3) if config.deposit == "grow" else 1.0


@numba.njit(cache=True)
def _random_sequential_addition(radii, lx, ly, lz, cell, seed, max_tries):
    """Place spheres (largest first) at random without overlap; x periodic. Returns (n, 3) or raises."""
    np.random.seed(seed)
    n = radii.size
    nx, ny, nz = max(int(lx / cell), 1), max(int(ly / cell), 1), max(int(lz / cell), 1)
    head = -np.ones(nx * ny * nz, dtype=np.int64)
    link = -np.ones(n, dtype=np.int64)
    pos = np.zeros((n, 3))
    for i in range(n):
        r = radii[i]
        placed = False
        for _ in range(max_tries):
            x = np.random.random() * lx
            y = r + np.random.random() * (ly - 2 * r)
            z = r + np.random.random() * (lz - 2 * r)
            cx, cy, cz = (
                min(int(x / lx * nx), nx - 1),
                min(int(y / ly * ny), ny - 1),
                min(int(z / lz * nz), nz - 1),
            )
            clear = True
            for dx in range(-1, 2):
                for dy in range(max(cy - 1, 0), min(cy + 2, ny)):
                    for dz in range(max(cz - 1, 0), min(cz + 2, nz)):
                        j = head[((cx + dx) % nx) * ny * nz + dy * nz + dz]
                        while j >= 0 and clear:
                            sx = x - pos[j, 0]
                            sx -= lx * np.round(sx / lx)
                            if sx * sx + (y - pos[j, 1]) ** 2 + (z - pos[j, 2]) ** 2 < (r + radii[j]) ** 2:
                                clear = False
                            j = link[j]
            if clear:
                pos[i, 0], pos[i, 1], pos[i, 2] = x, y, z
                k = cx * ny * nz + cy * nz + cz
                link[i] = head[k]
                head[k] = i
                placed = True
                break
        if not placed:
            return pos[:i]
    return pos


def random_bed(config):
    """Random non-overlapping insertion of the bed grains: (positions (n, 3) [m], diameters [m], types).

    The diameters are the inserted ones (`inserted_scale` of the final ones).

    Grains are shuffled so both species are uniformly mixed; large ones are placed first.
    """
    n_small, n_large = grain_counts(config)
    diameters = np.concatenate([np.full(n_large, config.d_large), np.full(n_small, config.d_small)])
    diameters *= inserted_scale(config)
    types = np.concatenate([np.full(n_large, LARGE), np.full(n_small, SMALL)])
    height = insertion_height(config)
    positions = _random_sequential_addition(
        diameters / 2, config.length_x, config.width_y, height, config.d_large, config.seed, 10_000
    )
    if len(positions) < len(diameters):
        raise InputError(
            f"[dem] random insertion placed only {len(positions)} of {len(diameters)} grains; lower "
            "insert_fraction."
        )
    order = np.random.default_rng(config.seed).permutation(
        len(diameters)
    )  # ids in random order, species mixed
    return positions[order], diameters[order], types[order]


def write_data_file(path, config):
    """Write the LAMMPS data file (atom_style sphere) of the random insertion; return the box height [m]."""
    positions, diameters, types = random_bed(config)
    height = box_height(config)
    lines = [
        "bedarmor: random insertion of a bidisperse bed",
        "",
        f"{len(diameters)} atoms",
        "3 atom types",
        "",
        f"0.0 {config.length_x!r} xlo xhi",
        f"0.0 {config.width_y!r} ylo yhi",
        f"0.0 {height!r} zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    lines += [
        f"{i + 1} {t} {d:.17g} {config.density!r} {x:.17g} {y:.17g} {z:.17g}"
        for i, ((x, y, z), d, t) in enumerate(zip(positions, diameters, types))
    ]
    Path(path).write_text("\n".join(lines) + "\n")
    return height


def bed_walls(config):
    """The cell's flat walls: (fix id, plane, lo, hi) of the frictional side walls and the floor."""
    return [("side_walls", "yplane", "0.0", repr(config.width_y)), ("bottom_wall", "zplane", "0.0", "NULL")]


def setup_commands(config, data_file):
    """Commands that build the system from the data file: units, box, contacts, walls, gravity,
    integrators."""
    return [
        "units si",
        "atom_style sphere 1" if config.deposit == "grow" else "atom_style sphere",  # 1: radii may change
        "atom_modify map array",
        "boundary p f fm",
        "newton off",
        "comm_modify vel yes",
        "processors * 1 1",
        f"read_data {lammps_path(data_file)}",
        f"neighbor {config.skin!r} bin",
        f"neigh_modify delay 0 every {config.neigh_every} check yes",
        *pair_commands(config, bed_walls(config)),
        f"timestep {config.timestep!r}",
        *system_fixes(config),
        "thermo_modify lost error",
    ]


def restart_commands(config, restart_file):
    """Commands that rebuild the system from a restart file: atoms, groups, pair coefficients, fixes.

    The same fix IDs as the first run, so the pair and wall contact histories come back.
    """
    return [
        "atom_modify map array",
        "processors * 1 1",
        f"read_restart {lammps_path(restart_file)}",
        "comm_modify vel yes",
        f"neighbor {config.skin!r} bin",
        f"neigh_modify delay 0 every {config.neigh_every} check yes",
        *pair_commands(config, bed_walls(config)),
        f"timestep {config.timestep!r}",
        *system_fixes(config),
        "thermo_modify lost error",
        *drive_commands(config, set_velocity=False),
    ]


def system_fixes(config):
    """Walls (under pair granular), gravity and the bed integrator (the same after a restart)."""
    return [
        *wall_fixes(config, bed_walls(config)),
        f"fix gravity all gravity {config.gravity!r} vector 0 0 -1",
        f"group bed type {SMALL} {LARGE}",
        "fix integrate bed nve/sphere",
        "variable speed2 atom vx*vx+vy*vy+vz*vz",
        "compute speed2 bed reduce ave v_speed2",
        "variable rms_speed equal sqrt(c_speed2)",
        "compute zmax all reduce max z",
        "thermo_style custom step time atoms ke v_rms_speed c_zmax",
    ]


def settle_commands(config, check_every=1000):
    """Settle under gravity until the rms speed falls below settle_speed, or for settle_time at most."""
    every = max(min(check_every, config.steps(config.settle_time) // 10), 1)
    return [
        f"fix settled all halt {every} v_rms_speed < {config.settle_speed!r} error continue",
        f"run {config.steps(config.settle_time)}",
        "unfix settled",
    ]


def grow_commands(config):
    """Grow the inserted grains to full size without gravity, under a lid at the box's top, so they
    pack without kinetic sieving; then the lid and gravity go, and settling follows (none for
    deposit = 'fall')."""
    if config.deposit != "grow":
        return []
    model = contact_model(config)
    start = inserted_scale(config)
    return [
        "unfix gravity",
        f"fix lid all wall/gran granular {model} zplane NULL {insertion_height(config)!r}",
        f"variable grow equal 1.0+{1 / start - 1.0!r}*ramp(0.0,1.0)",
        "fix inflate bed adapt 1 atom diameter v_grow scale yes reset no",
        f"run {config.steps(config.grow_time)} post no",
        "unfix inflate",
        f"set type {SMALL} diameter {config.d_small!r}",
        f"set type {LARGE} diameter {config.d_large!r}",
        f"run {config.steps(config.grow_time / 2)} post no",
        "unfix lid",
        f"fix gravity all gravity {config.gravity!r} vector 0 0 -1",
    ]


def deposit_commands(config):
    """Form the bed: grow it in place ('grow') or not, then settle under gravity."""
    return grow_commands(config) + settle_commands(config)


def top_layer_commands(config):
    """Deposit one square layer of large grains just above the bed and drive it at u_top in x (z free, no
    spin)."""
    spacing = 1.02 * config.d_large
    n_x = max(int(config.length_x / spacing), 1)
    n_y = max(int((config.width_y - config.d_large) / spacing) + 1, 1)
    gap_x = config.length_x / n_x
    gap_y = (config.width_y - config.d_large) / max(n_y - 1, 1) if n_y > 1 else 0.0
    commands = ["variable z_layer equal c_zmax+" + repr(config.d_large), "run 0 post no"]
    for i in range(n_x):
        for j in range(n_y):
            x = (i + 0.5) * gap_x
            y = config.d_large / 2 + j * gap_y if n_y > 1 else config.width_y / 2
            commands.append(f"create_atoms {DRIVEN} single {x!r} {y!r} ${{z_layer}} units box")
    return commands + [
        f"set type {DRIVEN} diameter {config.d_large!r}",
        f"set type {DRIVEN} density {config.density!r}",
        *drive_commands(config),
    ]


def drive_commands(config, set_velocity=True):
    """Driven layer: vx = u_top held by zero x/y force; point-particle integration keeps omega = 0."""
    velocity = [f"velocity top set {config.u_top!r} 0.0 0.0 units box"] if set_velocity else []
    return [
        f"group top type {DRIVEN}",
        *velocity,
        "fix drive top setforce 0.0 0.0 NULL",
        "fix integrate_top top nve",
    ]


def deck_fingerprint(config):
    """A short hash of every LAMMPS command a run of config issues (contact law, walls, deposition,
    drive, restart): two runs with the same fingerprint integrate the same physics.

    The lean style with LAMMPS's law (tangential_law = 'mindlin/force') is pair granular's law to
    round-off (tests/test_lean_style.py), so it has pair granular's fingerprint: a run may go on
    with either engine."""
    if config.tangential_law == "mindlin/force":
        config = replace(config, contact_engine="granular")
    commands = [
        *setup_commands(config, "bed.data"),
        *deposit_commands(config),
        *top_layer_commands(config),
        *restart_commands(config, "shear.restart"),
    ]
    commands = [c for c in commands if not c.startswith("plugin load")]  # its path names a build, not physics
    return hashlib.sha256("\n".join(commands).encode()).hexdigest()[:16]


def write_deck(config, out_dir, dump_dir: str = "dumps") -> Path:
    """Write a standalone LAMMPS input (in.bedarmor + bed.data) of the run: `lmp -in in.bedarmor`.

    It settles, adds the driven layer and shears, dumping particles every output_interval as text
    dumps (id type radius xu y z vx vz) that `bedarmor dem read-dumps` turns into a ParticleTable.

    Parameters
    ----------
    config : DemConfig
        The run.
    out_dir : path
        Folder for in.bedarmor, bed.data, config.toml and the dump folder.
    dump_dir : str
        Name of the dump folder.

    Returns
    -------
    Path
        The input file.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_data_file(out / "bed.data", config)
    (out / dump_dir).mkdir(exist_ok=True)
    every = config.steps(config.output_interval)
    commands = [
        f"# bedarmor DEM deck: dt = {config.timestep:.4g} s, {config.n_grains} bed grains, u_top = "
        f"{config.u_top} m/s",
        *setup_commands(config, "bed.data"),
        f"thermo {config.steps(config.thermo_interval)}",
        *deposit_commands(config),
        *top_layer_commands(config),
        "reset_timestep 0",
        f"dump frames all custom {every} {lammps_path(f'{dump_dir}/frame.*.dump', wildcard=True)} "
        "id type radius xu y z vx vz",
        "dump_modify frames sort id",
        f"run {config.steps(config.shear_time)}",
        "write_restart final.restart",
    ]
    (out / "in.bedarmor").write_text("\n".join(commands) + "\n")
    (out / "config.toml").write_text(config.to_toml())
    return out / "in.bedarmor"
