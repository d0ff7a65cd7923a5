"""Friction law of the paper (Eq. 1-4): Stribeck + Coulomb + viscous, Armstrong & Canudas de Wit form.

    F = sqrt(2e) (F_brk - F_C) exp(-(v/v_St)^2) (v/v_St) + F_C tanh(v/v_Coul) + f v      (Eq. 1)
    v_St = v_brk sqrt(2)                                                                  (Eq. 2)
    v_Coul = v_brk / 10                                                                   (Eq. 3)
    v = v_R - v_C                                                                         (Eq. 4)

The sqrt(2e) factor makes the Stribeck term peak at exactly F_brk - F_C when v = v_brk.
"""

from __future__ import annotations

import math

from .jit import njit

SQRT_2E = math.sqrt(2.0 * math.e)


@njit
def stribeck_velocity(v_brk):
    """Stribeck velocity v_St = v_brk sqrt(2) (Eq. 2) [m/s]."""
    return v_brk * math.sqrt(2.0)


@njit
def coulomb_velocity(v_brk):
    """Coulomb velocity v_Coul = v_brk / 10 (Eq. 3) [m/s]."""
    return v_brk / 10.0


@njit
def friction_force(v, f_brk, f_c, v_brk, f_visc):
    """Friction force (Eq. 1) for the relative velocity ``v`` = v_R - v_C (Eq. 4).

    Parameters
    ----------
    v : float
        Relative sliding velocity [m/s] (or [rad/s] with moments in place of forces).
    f_brk, f_c : float
        Breakaway and Coulomb friction forces [N].
    v_brk : float
        Breakaway velocity [m/s], > 0.
    f_visc : float
        Viscous coefficient f [N.s/m].

    Returns
    -------
    float
        The friction force [N], of the sign of ``v`` (it opposes the motion when applied as -F).
    """
    v_st = v_brk * math.sqrt(2.0)
    v_coul = v_brk / 10.0
    x = v / v_st
    return SQRT_2E * (f_brk - f_c) * math.exp(-x * x) * x + f_c * math.tanh(v / v_coul) + f_visc * v


@njit
def implicit_friction(slip, normal, mu_brk, mu_c, v_brk, f_visc, k):
    """Friction force magnitude [N] of Eq. 1 at the slip it leaves behind (a backward-Euler solve).

    A contact point slips at ``slip`` [m/s] (> 0) before friction acts over a (half) step; a force
    F along the slip changes the slip by -k F, k = (step) x (mobility of the point along the slip)
    [m/(N.s)]. The returned F solves F = F_eq1(s), s = slip - k F, with
    F_eq1(s) = normal mu(s) + f_visc s (Eq. 1 per unit normal force plus its viscous term):
    stable however steep the regularised law is near zero slip, and under a steady load the creep
    speed is Eq. 1's own, whatever the step. Solved by safeguarded Newton on s in [0, slip].
    """
    if slip <= 0.0 or (normal <= 0.0 and f_visc <= 0.0):
        return 0.0
    v_st = v_brk * math.sqrt(2.0)
    v_c = v_brk / 10.0
    a = SQRT_2E * (mu_brk - mu_c) * normal
    b = mu_c * normal
    x = slip / v_st
    f0 = a * math.exp(-x * x) * x + b * math.tanh(slip / v_c) + f_visc * slip
    if k * (abs(a) / v_st + b / v_c + f_visc) < 1e-12:
        return f0  # the steepest slope of the law times k: friction cannot change the slip
    # start from the solution for the secant law F = (f0 / slip) s: exact when the law is linear
    s = slip / (1.0 + k * f0 / slip)
    lo = 0.0
    hi = slip
    for _ in range(40):
        x = s / v_st
        e = math.exp(-x * x)
        t = math.tanh(s / v_c)
        f = a * e * x + b * t + f_visc * s
        g = s + k * f - slip
        if g > 0.0:
            hi = s
        else:
            lo = s
        dg = 1.0 + k * (a * e * (1.0 - 2.0 * x * x) / v_st + b * (1.0 - t * t) / v_c + f_visc)
        s_new = s - g / dg if dg > 0.0 else -1.0
        if not (lo <= s_new <= hi):
            s_new = 0.5 * (lo + hi)  # bisection where Newton leaves the bracket (Stribeck slope)
        done = abs(s_new - s) <= 1e-13 * slip
        s = s_new
        if done:
            break
    x = s / v_st
    return a * math.exp(-x * x) * x + b * math.tanh(s / v_c) + f_visc * s
