"""Continuous-rod theory of the drillstring's natural frequencies, to check the lumped model.

The rod is clamped at the top and carries the bit as a rigid tip body:

* axial / torsional (wave equation with a tip inertia):   beta L tan(beta L) = rod inertia / tip inertia
* bending (Euler-Bernoulli, clamped - tip body of mass M, inertia J_c about its centre at a
  distance a below the string end): roots of the 4x4 boundary-condition determinant.

Used by the verification tests, never by an FMU (it needs scipy, which the FMUs do not declare).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq


# --------------------------------------------------------------------------------------------
def _tan_roots(ratio: float, count: int):
    """First ``count`` roots x of x tan x = ratio (x in ((k) pi, (k + 1/2) pi))."""
    roots = []
    for k in range(count):
        lo = k * math.pi + 1e-12
        hi = (k + 0.5) * math.pi - 1e-12
        roots.append(brentq(lambda x: x * math.tan(x) - ratio, lo, hi))
    return np.array(roots)


def rod_axial_frequencies(p: dict, count: int = 2):
    """Axial natural frequencies [Hz] of the clamped rod carrying the bit mass at its free end."""
    r = 0.5 * p["diameter"]
    A = math.pi * r * r
    m_rod = p["rho"] * A * p["length"]
    c = math.sqrt(p["E"] / p["rho"])
    x = _tan_roots(m_rod / p["bit_mass"], count)
    return x * c / p["length"] / (2 * math.pi)


def rod_torsional_frequencies(p: dict, count: int = 2):
    """Torsional natural frequencies [Hz] of the clamped rod carrying the bit inertia."""
    r = 0.5 * p["diameter"]
    Jp = math.pi * r**4 / 2.0
    j_rod = p["rho"] * Jp * p["length"]
    j_bit = 0.5 * p["bit_mass"] * p["bit_radius"] ** 2
    c = math.sqrt(p["G"] / p["rho"])
    x = _tan_roots(j_rod / j_bit, count)
    return x * c / p["length"] / (2 * math.pi)


def beam_bending_frequencies(p: dict, count: int = 1):
    """Bending natural frequencies [Hz] of the clamped beam carrying the bit as a rigid tip body.

    w(x) = A cos(bx) + B sin(bx) + C cosh(bx) + D sinh(bx), clamped at x = 0; at x = L the beam's
    shear force and moment drive the tip body (mass M, inertia J_c about its centre, a below the end).
    """
    r = 0.5 * p["diameter"]
    A = math.pi * r * r
    EI = p["E"] * math.pi * r**4 / 4.0
    mu = p["rho"] * A
    L = p["length"]
    M = p["bit_mass"]
    a = 0.5 * p["bit_length"]
    Jc = M * (p["bit_length"] ** 2 / 12.0 + p["bit_radius"] ** 2 / 4.0)

    def det(beta):
        w2 = EI * beta**4 / mu
        bL = beta * L
        c, s, ch, sh = math.cos(bL), math.sin(bL), math.cosh(bL), math.sinh(bL)
        # basis functions and derivatives at L for [cos, sin, cosh, sinh]
        f = np.array([c, s, ch, sh])
        f1 = beta * np.array([-s, c, sh, ch])
        f2 = beta**2 * np.array([-c, -s, ch, sh])
        f3 = beta**3 * np.array([s, -c, sh, ch])
        # Tip body: centre displacement u = w + a w'. Newton: -M w2 u = shear on body = EI w''';
        # Euler about the centre: -Jc w2 w' = -EI w'' - a EI w''' (moment of the end force about the centre).
        row_v = EI * f3 + M * w2 * (f + a * f1)
        row_m = -EI * f2 - a * EI * f3 + Jc * w2 * f1
        mat = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0], row_v, row_m])
        mat[1] *= beta
        return np.linalg.det(mat)

    roots = []
    grid = np.linspace(0.05, 40.0, 8000) / L
    vals = [det(b) for b in grid]
    for k in range(len(grid) - 1):
        if vals[k] == 0.0 or vals[k] * vals[k + 1] < 0:
            b = brentq(det, grid[k], grid[k + 1])
            roots.append(math.sqrt(EI / mu) * b * b / (2 * math.pi))
            if len(roots) == count:
                break
    return np.array(roots)
