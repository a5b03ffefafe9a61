"""The grain contact law (LAMMPS `pair granular`) and two-body impacts that check it against theory.

The law is LIGGGHTS's `model hertz tangential history` (the paper's) written for LAMMPS:

    hertz/material E e nu  damping coeff_restitution  tangential mindlin/force NULL x_gt mu

`mindlin/force` keeps the elastic tangential *force* as the contact's history and, while sliding,
caps the total tangential force at mu |F_n|, as LIGGGHTS does. Plain `tangential mindlin` stores a
displacement that, while sliding, is overwritten with the damping force included; at the paper's
e = 0.01 an oblique impact then leaves almost without spin (docs/dem.md, "The contact law").
Storing a force makes the law incremental (dF_t = k_t(delta) dx, Mindlin-Deresiewicz without slip),
so a contact walks under load cycles that never slide (`load_cycle_drift`); LIGGGHTS's displacement
history does not (docs/dem.md, "The two laws, read from their sources").
"""

import math
from dataclasses import dataclass

import numpy as np

TANGENTIAL_LAW = "mindlin/force"


def tangential_damping_ratio(nu):
    """gamma_t / gamma_n of LIGGGHTS's Hertz-Mindlin for like materials: sqrt(2(1-nu)/(2-nu))."""
    return math.sqrt(2 * (1 - nu) / (2 - nu))


def contact_model(config, tangential=TANGENTIAL_LAW, extra=""):
    """The granular contact model arguments shared by pair_coeff and fix wall/gran.

    `tangential` and `extra` (e.g. "limit_damping") exist for the contact tests, which show what
    the other LAMMPS forms would do; runs use the defaults.
    """
    x_gt = tangential_damping_ratio(config.poisson_ratio)
    return (
        f"hertz/material {config.youngs_modulus!r} {config.restitution!r} {config.poisson_ratio!r} "
        f"damping coeff_restitution tangential {tangential} NULL {x_gt!r} {config.friction!r}{extra}"
    )


def lean_coefficients(config):
    """pair_coeff arguments of bedarmor's plugin style: E e nu x_gt mu law (the same law as
    `contact_model`, with config.tangential_law)."""
    x_gt = tangential_damping_ratio(config.poisson_ratio)
    return (
        f"{config.youngs_modulus!r} {config.restitution!r} {config.poisson_ratio!r} {x_gt!r} "
        f"{config.friction!r} {config.tangential_law}"
    )


def pair_commands(config, walls, model=None):
    """LAMMPS commands of the grain contacts for config.contact_engine.

    walls: (fix id, plane, lo, hi) of each flat wall, lo/hi as LAMMPS words ('NULL' for none). The
    lean style takes them in its pair_style (and, after read_restart of a pair granular run, the
    histories of the wall fixes of those ids); `pair granular` leaves them to `wall_fixes`. `model`
    replaces contact_model(config) (pair granular only: the contact tests' other LAMMPS forms)."""
    if config.contact_engine == "lean":
        if model is not None:
            raise ValueError("a pair granular model string does not apply to the lean style")
        from bedarmor.dem.plugin import load_commands

        planes = "".join(f" {plane} {lo} {hi}" for _, plane, lo, hi in walls)
        planes += " carry " + " ".join(name for name, *_ in walls) if walls else ""
        return [
            *load_commands(),
            "newton off",  # the lean style computes a pair across processors on both sides
            f"pair_style bedarmor/granular{planes}",
            f"pair_coeff * * {lean_coefficients(config)}",
        ]
    return ["pair_style granular", f"pair_coeff * * {contact_model(config) if model is None else model}"]


def wall_fixes(config, walls, model=None):
    """The `fix wall/gran` commands of the walls under pair granular (none for the lean style)."""
    if config.contact_engine == "lean":
        return []
    model = contact_model(config) if model is None else model
    return [f"fix {name} all wall/gran granular {model} {plane} {lo} {hi}" for name, plane, lo, hi in walls]


def effective_moduli(config):
    """(E*, G*) [Pa] of two like grains (or a grain and a wall of the same material)."""
    nu, young = config.poisson_ratio, config.youngs_modulus
    shear = young / (2 * (1 + nu))
    return young / (2 * (1 - nu**2)), shear / (2 * (2 - nu))


def hertz_overlap(config, force, radius):
    """Static Hertz overlap [m] of a sphere of radius [m] pressed on a wall with force [N]."""
    e_star, _ = effective_moduli(config)
    return (3 * force / (4 * e_star * math.sqrt(radius))) ** (2 / 3)


def mindlin_stiffness(config, radius, overlap):
    """Sticking tangential stiffness k_t = 8 G* sqrt(R* delta) [N/m] of a grain on a wall."""
    _, g_star = effective_moduli(config)
    return 8 * g_star * math.sqrt(radius * overlap)


@dataclass(frozen=True)
class Impact:
    """Velocities [m/s] after a two-body impact: of centres along the contact normal and tangent,
    and of the contact point's rotation (R omega, summed over both bodies for grain pairs)."""

    normal: float
    tangential: float
    spin: float


def _lammps(commands):
    from bedarmor.dem.engine import lammps_module

    lmp = lammps_module().lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    lmp.commands_list(commands)
    return lmp


def _state(lmp, name):
    return np.ctypeslib.as_array(lmp.gather_atoms(name, 1, 3)).reshape(-1, 3).copy()


FLOOR = [("wall", "zplane", "0.0", "NULL")]


def _box(config, z_low, model=None, walls=()):
    return [
        "units si",
        "atom_style sphere",
        "atom_modify map array",
        "boundary p p f",
        "newton off",
        "comm_modify vel yes",
        f"region box block -0.05 0.05 -0.05 0.05 {z_low!r} 0.05",
        "create_box 1 box",
        *pair_commands(config, walls, model),
        "neighbor 0.001 bin",
    ]


def collision_time(config, speed, diameter):
    """Hertz contact duration [s] of a grain of diameter [m] on a wall at normal speed [m/s]."""
    e_star, _ = effective_moduli(config)
    radius = diameter / 2
    mass = config.density * math.pi / 6 * diameter**3
    return 2.87 * (mass**2 / (radius * e_star**2 * speed)) ** 0.2


def impact(config, v_normal, v_tangential, diameter=None, wall=True, model=None, steps_per_contact=2000):
    """Shoot a grain at a wall (or at an equal grain at rest) and return the Impact after separation.

    The grain touches the target at the start, moving at v_normal [m/s] towards it and
    v_tangential [m/s] along x, without spin; gravity is off. For a grain pair the velocities are
    relative ones (mover minus target) and the spin is R (omega_1 + omega_2). `model` replaces
    contact_model(config).
    """
    d = config.d_large if diameter is None else diameter
    r = d / 2
    t_c = collision_time(config, v_normal, d)
    dt = t_c / steps_per_contact
    walls = FLOOR if wall else ()
    commands = _box(config, -0.05, model, walls)
    if wall:
        commands += [f"create_atoms 1 single 0 0 {r!r} units box", *wall_fixes(config, walls, model)]
    else:
        commands += ["create_atoms 1 single 0 0 0 units box", f"create_atoms 1 single 0 0 {d!r} units box"]
    commands += [
        f"set group all diameter {d!r}",
        f"set group all density {config.density!r}",
        "velocity all set 0 0 0 units box",
        f"set atom {1 if wall else 2} vx {v_tangential!r} vz {-v_normal!r}",
        f"timestep {dt!r}",
        "fix integrate all nve/sphere",
        f"run {4 * steps_per_contact}",
    ]
    lmp = _lammps(commands)
    v, omega = _state(lmp, "v"), _state(lmp, "omega")
    lmp.close()
    if wall:
        return Impact(normal=v[0, 2], tangential=v[0, 0], spin=r * omega[0, 1])
    relative = v[1] - v[0]
    return Impact(normal=relative[2], tangential=relative[0], spin=r * (omega[0, 1] + omega[1, 1]))


def sticking_stiffness(config, normal_force, tangential_force, diameter=None, settle_time=0.05):
    """(k_t measured, overlap) of a non-rotating grain pressed on a wall by normal_force [N]
    and pulled along x by tangential_force [N]: k_t = F_t / (tangential displacement) [N/m]."""
    d = config.d_large if diameter is None else diameter
    r = d / 2
    overlap = hertz_overlap(config, normal_force, r)
    dt = collision_time(config, 0.01, d) / 500
    steps = int(settle_time / dt)
    commands = _box(config, 0.0, walls=FLOOR) + [
        f"create_atoms 1 single 0 0 {r - overlap!r} units box",
        f"set group all diameter {d!r}",
        f"set group all density {config.density!r}",
        *wall_fixes(config, FLOOR),
        f"fix push all addforce 0.0 0.0 {-normal_force!r}",
        f"timestep {dt!r}",
        "fix integrate all nve",
        f"run {steps}",  # point-particle integration: omega stays 0
    ]
    lmp = _lammps(commands)
    x_before = _state(lmp, "x")[0]
    lmp.commands_list(
        ["unfix push", f"fix push all addforce {tangential_force!r} 0.0 {-normal_force!r}", f"run {steps}"]
    )
    x_after = _state(lmp, "x")[0]
    lmp.close()
    return tangential_force / (x_after[0] - x_before[0]), r - x_before[2]


def load_cycle(config, amplitude=0.5, pull=0.3, normal_force=1e-3, period=0.05, model=None):
    """LAMMPS commands that settle a non-rotating grain (d_l) on a wall for one period, then load it
    with F_n = normal_force (1 + amplitude cos theta) [N] and F_t = pull mu normal_force sin theta,
    theta = 2 pi t / period [s] (each `run` of steps-per-cycle is one cycle). Returns (commands,
    steps per cycle, time step [s])."""
    r = config.d_large / 2
    dt = collision_time(config, 0.01, config.d_large) / 500
    steps = round(period / dt)
    f_n, f_t = normal_force, pull * config.friction * normal_force
    theta = f"(2*PI*step/{steps})"
    setup = _box(config, 0.0, model, FLOOR) + [
        f"create_atoms 1 single 0 0 {r - hertz_overlap(config, f_n * (1 + amplitude), r)!r} units box",
        f"set group all diameter {config.d_large!r}",
        f"set group all density {config.density!r}",
        *wall_fixes(config, FLOOR, model),
        f"fix push all addforce 0.0 0.0 {-f_n * (1 + amplitude)!r}",
        f"timestep {dt!r}",
        "fix integrate all nve",  # point-particle integration: omega stays 0
        f"run {steps}",
        "unfix push",
        "reset_timestep 0",
        f"variable fx equal {f_t!r}*sin{theta}",
        f"variable fz equal {-f_n!r}*(1+{amplitude!r}*cos{theta})",
        "fix push all addforce v_fx 0.0 v_fz",
    ]
    return setup, steps, dt


def load_cycle_drift(config, tangential=TANGENTIAL_LAW, cycles=4, **load):
    """Streamwise drift [m] per load cycle (`load_cycle`) under a LAMMPS tangential law (`tangential`,
    pair granular only; the lean style runs config.tangential_law): the mean step
    of x between the cycles' starts (F_t = 0). The contact sticks throughout while
    pull |sin theta| < 1 + amplitude cos theta (the defaults 0.3 and 0.5 do)."""
    model = None if config.contact_engine == "lean" else contact_model(config, tangential)
    setup, steps, _ = load_cycle(config, model=model, **load)
    lmp = _lammps(setup)
    x = [_state(lmp, "x")[0, 0]]
    for _ in range(cycles):
        lmp.command(f"run {steps}")
        x.append(_state(lmp, "x")[0, 0])
    lmp.close()
    return float(np.mean(np.diff(x)))


def incremental_cycle_drift(config, amplitude=0.5, pull=0.3, normal_force=1e-3, period=None):
    """Theory of `load_cycle_drift` for a law that loads the tangential force incrementally
    (dF_t = k_t(delta) dx, Mindlin-Deresiewicz without slip): the loop integral of dF_t / k_t [m].
    A law that stores the displacement (F_t = k_t(delta) x, LIGGGHTS's) gives 0. Quasi-static: the
    period is accepted, as `load_cycle` takes it, and does not enter."""
    from scipy.integrate import quad

    r = config.d_large / 2
    f_t = pull * config.friction * normal_force

    def slope(theta):
        f_n = normal_force * (1 + amplitude * math.cos(theta))
        return f_t * math.cos(theta) / mindlin_stiffness(config, r, hertz_overlap(config, f_n, r))

    return quad(slope, 0.0, 2 * math.pi)[0]
