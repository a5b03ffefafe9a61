"""Dimensionless groups and time scales of the paper, in SI units.

Material constants are the paper's (Experiments section; SI section 1; Table S2).
"""

import math

G = 9.81  # gravitational acceleration [m/s^2]
D_SMALL = 1.5e-3  # small-grain diameter d_s [m]
D_LARGE = 3.0e-3  # large-grain diameter d_l [m]
RHO_GRAIN = 1190.0  # grain density rho_p [kg/m^3]
RHO_FLUID = 1050.0  # fluid density rho [kg/m^3]
ETA_FLUID = 72.2e-3  # fluid viscosity eta [Pa s]
TAU_CRITICAL_SMALL = 0.1  # critical Shields number tau*_cs of a monodisperse small-grain bed
FLUME_RADIUS = 0.17  # radial distance to the channel centre R [m]
FLUME_LENGTH = 2 * math.pi * FLUME_RADIUS  # centreline length L [m]
BED_HEIGHT = 15.5 * D_SMALL  # settled bed thickness H [m] (SI section 1)
A_RATIO = 1e-3  # a = <u_z,l> / U_sf, measured at tau*_s = 4.1 tau*_cs


def boundary_stress(U_f, h_f, eta=ETA_FLUID):
    """Fluid boundary shear stress tau = eta U_f / h_f [Pa] (plate speed U_f [m/s], gap h_f [m])."""
    return eta * U_f / h_f


def shields_number(tau, d=D_SMALL, rho_p=RHO_GRAIN, rho=RHO_FLUID, g=G):
    """Shields number tau* = tau / ((rho_p - rho) g d) for grains of diameter d [m]."""
    return tau / ((rho_p - rho) * g * d)


def shields_large(tau_small, d_s=D_SMALL, d_l=D_LARGE):
    """Large-grain Shields number tau*_l = (d_s / d_l) tau*_s."""
    return tau_small * d_s / d_l


def stress_for_shields(tau_star, d=D_SMALL, rho_p=RHO_GRAIN, rho=RHO_FLUID, g=G):
    """Boundary stress [Pa] that gives Shields number tau_star for grains of diameter d."""
    return tau_star * (rho_p - rho) * g * d


def reynolds_number(U_plate, h_f, rho=RHO_FLUID, eta=ETA_FLUID):
    """Channel Reynolds number Re = rho U_plate h_f / eta (SI section 1)."""
    return rho * U_plate * h_f / eta


def stokes_number(u, d=D_LARGE, rho_p=RHO_GRAIN, eta=ETA_FLUID):
    """Collision Stokes number St = rho_p u d / (9 eta) for a grain of diameter d at speed u.

    The paper gives no formula; this is the usual particle-collision definition (Joseph et al. 2001).
    """
    return rho_p * u * d / (9 * eta)


def rayleigh_time(d, rho=RHO_GRAIN, E=5e6, nu=0.45):
    """Rayleigh time of a grain of diameter d [s]: pi R sqrt(rho / G) / (0.1631 nu + 0.8766)."""
    shear_modulus = E / (2 * (1 + nu))
    return math.pi * (d / 2) * math.sqrt(rho / shear_modulus) / (0.1631 * nu + 0.8766)


def advection_time(h_bl, U_sf, a=A_RATIO):
    """Bed-load armoring time t_adv = h_bl / (a U_sf) [s] (h_bl [m], U_sf [m/s])."""
    return h_bl / (a * U_sf)


def field_advection_times(d=0.01, U_sf=0.01, a=A_RATIO, h_bl_grains=(3.0, 5.0)):
    """Field-scale t_adv [s] for a bed-load layer of h_bl_grains grain diameters (paper, Discussion).

    The paper's defaults: d ~ 1 cm, U_sf ~ 1 cm/s, a ~ 1e-3, h_bl = 3-5 d; it quotes 1-2 h.
    """
    return tuple(advection_time(n * d, U_sf, a) for n in h_bl_grains)
