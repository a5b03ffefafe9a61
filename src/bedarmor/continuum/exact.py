"""Exact solution of phi_t + S (phi (1 - phi))_z = D phi_zz on [0, 1] with no-flux ends.

Gray & Chugunov (2006, J. Fluid Mech. 569) via the Cole–Hopf transformation: with Pe = S / D,

    phi = 1/2 + psi_z / (Pe psi),   psi_t = D psi_zz - (S^2 / 4D) psi,

and the no-flux condition becomes psi fixed in time at z = 0 and z = 1. So psi is a steady part
A e^{kz} + B e^{-kz} (k = Pe / 2) plus a sine series decaying as exp(-(D n^2 pi^2 + S^2/4D) t).
The initial condition is piecewise constant (uniform, or layered), so every Fourier coefficient
is an exact closed-form integral.

psi spans about exp(+-Pe/2) across the column, so a double-precision series cancels away all
accuracy above Pe ~ 100. The series is summed with mpmath at a precision that grows with Pe,
and every result is recomputed at a higher precision with more terms: if the two disagree,
the function raises instead of returning a wrong number.
"""

import math

import mpmath
import numpy as np

from bedarmor.errors import InputError

MAX_TERMS = 20_000
AGREEMENT = 1e-12  # the two precisions must agree this well (absolute, on phi)


def _layers(initial):
    """(breakpoints, values) of a piecewise-constant initial condition on [0, 1]."""
    if np.isscalar(initial):
        return [0.0, 1.0], [float(initial)]
    breaks, values = initial
    breaks = [float(b) for b in breaks]
    values = [float(v) for v in values]
    if breaks[0] != 0.0 or breaks[-1] != 1.0 or len(values) != len(breaks) - 1:
        raise InputError("a layered initial condition needs breakpoints from 0 to 1 and one value per layer.")
    if any(b2 <= b1 for b1, b2 in zip(breaks, breaks[1:])):
        raise InputError("the breakpoints of a layered initial condition must increase strictly.")
    if any(not 0.0 <= v <= 1.0 for v in values):
        raise InputError("every initial concentration must lie in [0, 1].")
    return breaks, values


def _sine_integral(c, z1, z2, n):
    """Integral of exp(c z) sin(n pi z) dz from z1 to z2 (mpmath)."""
    w = n * mpmath.pi
    antiderivative = lambda z: mpmath.exp(c * z) * (c * mpmath.sin(w * z) - w * mpmath.cos(w * z))
    return (antiderivative(z2) - antiderivative(z1)) / (c * c + w * w)


class _ColeHopf:
    """psi(z, t) for given S, D and initial layers, at the current mpmath precision."""

    def __init__(self, S, D, initial):
        self.S, self.D = mpmath.mpf(S), mpmath.mpf(D)
        self.Pe = self.S / self.D
        breaks, values = _layers(initial)
        self.breaks = [mpmath.mpf(b) for b in breaks]
        self.slopes = [self.Pe * (mpmath.mpf(v) - mpmath.mpf(0.5)) for v in values]
        self.offsets = [mpmath.mpf(0)]  # log psi0 is continuous and piecewise linear
        for j in range(1, len(values)):
            b = self.breaks[j]
            self.offsets.append(self.offsets[-1] + (self.slopes[j - 1] - self.slopes[j]) * b)
        log_psi_top = self.slopes[-1] + self.offsets[-1]
        k = self.k = self.Pe / 2
        # steady part A e^{kz} + B e^{-kz} with psi(0) = 1, psi(1) = psi0(1)
        self.A = (mpmath.exp(log_psi_top) - mpmath.exp(-k)) / (mpmath.exp(k) - mpmath.exp(-k))
        self.B = 1 - self.A
        self.coefficients = []

    def coefficient(self, n):
        """b_n = 2 int (psi0 - psi_steady) sin(n pi z) dz, cached."""
        while len(self.coefficients) < n:
            m = len(self.coefficients) + 1
            total = mpmath.mpf(0)
            for j, slope in enumerate(self.slopes):
                total += mpmath.exp(self.offsets[j]) * _sine_integral(
                    slope, self.breaks[j], self.breaks[j + 1], m
                )
            total -= self.A * _sine_integral(self.k, 0, 1, m) + self.B * _sine_integral(-self.k, 0, 1, m)
            self.coefficients.append(2 * total)
        return self.coefficients[n - 1]

    def terms_needed(self, t, digits):
        """Number of sine terms after which the tail is below 10^-digits of the smallest psi."""
        decay_needed = float(self.Pe) + digits * math.log(10) + 10
        return int(math.ceil(math.sqrt(decay_needed / (float(self.D) * math.pi**2 * t)))) + 5

    def psi_and_slope(self, z, t, n_terms):
        """psi and psi_z at points z (mpmath numbers) and time t > 0.

        sin(n pi z) and cos(n pi z) come from the Chebyshev recurrence, not one call per term.
        """
        t = mpmath.mpf(t)
        k = self.k
        base_rate = self.S**2 / (4 * self.D)
        weights = [
            self.coefficient(n) * mpmath.exp(-(self.D * (n * mpmath.pi) ** 2 + base_rate) * t)
            for n in range(1, n_terms + 1)
        ]
        psi, slope = [], []
        for zi in z:
            grow, shrink = mpmath.exp(k * zi), mpmath.exp(-k * zi)
            value, derivative = self.A * grow + self.B * shrink, k * (self.A * grow - self.B * shrink)
            c1 = mpmath.cos(mpmath.pi * zi)
            sin_prev, sin_now = mpmath.mpf(0), mpmath.sin(mpmath.pi * zi)
            cos_prev, cos_now = mpmath.mpf(1), c1
            for n, weight in enumerate(weights, start=1):
                value += weight * sin_now
                derivative += weight * n * mpmath.pi * cos_now
                sin_prev, sin_now = sin_now, 2 * c1 * sin_now - sin_prev
                cos_prev, cos_now = cos_now, 2 * c1 * cos_now - cos_prev
            psi.append(value)
            slope.append(derivative)
        return psi, slope


def _evaluate(S, D, initial, t, z, extra_digits, want):
    """phi at points z ('points') or cell averages between faces z ('cells'), at one precision."""
    digits = int(S / D / math.log(10)) + 20 + extra_digits
    with mpmath.workdps(digits):
        model = _ColeHopf(S, D, initial)
        n_terms = model.terms_needed(t, 20 + extra_digits)
        if n_terms > MAX_TERMS:
            raise InputError(
                f"t = {t:g} is too early for the exact series at S/D = {S / D:g} "
                f"(it would need {n_terms} terms, more than {MAX_TERMS})."
            )
        zs = [mpmath.mpf(float(v)) for v in z]
        psi, slope = model.psi_and_slope(zs, t, n_terms)
        if want == "points":
            values = [mpmath.mpf(0.5) + s / (model.Pe * p) for p, s in zip(psi, slope)]
        else:
            logs = [mpmath.log(p) for p in psi]
            values = [
                mpmath.mpf(0.5) + (l2 - l1) / (model.Pe * (z2 - z1))
                for l1, l2, z1, z2 in zip(logs, logs[1:], zs, zs[1:])
            ]
        return np.array([float(v) for v in values])


def _checked(S, D, initial, t, z, want):
    if not (S >= 0 and D > 0):
        raise InputError(f"the exact solution needs S >= 0 and D > 0 (got S = {S}, D = {D}).")
    if t < 0:
        raise InputError(f"time must be non-negative (got t = {t}).")
    if S == 0:
        raise InputError("the exact solution is written for S > 0; with S = 0 it is the heat equation.")
    first = _evaluate(S, D, initial, t, z, 0, want)
    second = _evaluate(S, D, initial, t, z, 15, want)
    worst = float(np.max(np.abs(first - second)))
    if not worst <= AGREEMENT:
        raise InputError(
            f"the exact series did not converge at S/D = {S / D:g}, t = {t:g} (precisions differ by "
            f"{worst:.1e})."
        )
    return second


def initial_cell_averages(initial, faces):
    """Exact cell averages of a piecewise-constant initial condition between the given faces."""
    breaks, values = _layers(initial)
    faces = np.asarray(faces, dtype=float)
    cumulative = lambda z: np.interp(z, breaks, np.concatenate([[0.0], np.cumsum(np.diff(breaks) * values)]))
    return np.diff(cumulative(faces)) / np.diff(faces)


def exact_cell_averages(S, D, initial, t, faces):
    """Exact cell averages of phi between consecutive faces (dimensionless z in [0, 1]) at time t.

    initial: a uniform concentration, or (breakpoints, values) of a layered one.
    Accurate to ~1e-12 at any Pe = S/D the precision allows; raises InputError rather than
    returning an unconverged value.
    """
    if t == 0:
        return initial_cell_averages(initial, faces)
    return _checked(S, D, initial, t, faces, "cells")


def exact_profile(S: float, D: float, initial, t: float, z) -> np.ndarray:
    """Exact point values of the constant-coefficient problem (Eq. 1 with uniform S and D).

    Parameters
    ----------
    S, D : float
        Uniform dimensionless segregation velocity and diffusivity.
    initial : float or sequence of (z_top, phi) layers
        The initial concentration (see `exact_cell_averages`).
    t : float
        Dimensionless time, > 0.
    z : array_like
        Dimensionless elevations in [0, 1].

    Returns
    -------
    numpy.ndarray
        phi(z, t), dimensionless.
    """
    if t <= 0:
        raise InputError(f"point values need t > 0 (got t = {t}); use exact_cell_averages at t = 0.")
    return _checked(S, D, initial, t, z, "points")
