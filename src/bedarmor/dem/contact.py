"""The grain contact law (LAMMPS `pair granular`) and two-body impacts that check it against theory.

The law is LIGGGHTS's `model hertz tangential history` (the paper's) written for LAMMPS:

    hertz/material E e nu  damping coeff_restitution  tangential mindlin/force NULL x_gt mu

`mindlin/force` keeps the elastic tangential *force* as the contact's history and, while sliding,
caps the total tangential force at mu |F_n|, as LIGGGHTS does. Plain `tangential mindlin` stores a
displacement that, while sliding, is overwritten with the damping force included; at the paper's
e = 0.01 an oblique impact then leaves almost without spin (docs/dem.md, "The contact law").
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


def _box(model, z_low):
    return [
        "units si",
        "atom_style sphere",
        "atom_modify map array",
        "boundary p p f",
        "newton off",
        "comm_modify vel yes",
        f"region box block -0.05 0.05 -0.05 0.05 {z_low!r} 0.05",
        "create_box 1 box",
        "pair_style granular",
        f"pair_coeff * * {model}",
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
    model = contact_model(config) if model is None else model
    d = config.d_large if diameter is None else diameter
    r = d / 2
    t_c = collision_time(config, v_normal, d)
    dt = t_c / steps_per_contact
    commands = _box(model, -0.05)
    if wall:
        commands += [
            f"create_atoms 1 single 0 0 {r!r} units box",
            f"fix wall all wall/gran granular {model} zplane 0.0 NULL",
        ]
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
    model = contact_model(config)
    commands = _box(model, 0.0) + [
        f"create_atoms 1 single 0 0 {r - overlap!r} units box",
        f"set group all diameter {d!r}",
        f"set group all density {config.density!r}",
        f"fix wall all wall/gran granular {model} zplane 0.0 NULL",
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
