"""The drillstring's layout: bodies, their masses and end points, the interface springs, the wall
contact table and the parameter vector the kernels read, all derived from :data:`PARAMETERS`.

Frames and signs
----------------
Global frame: Z points down (depth), X and Y horizontal. Each body has a body-fixed frame whose
z axis runs down the string axis; positive rotation about z is clockwise seen from above (the
drilling direction). Axial positions are depths [m].

Bodies: ``n_segments`` rigid segments and the bit. Interfaces (bond-graph C elements with parallel
R elements) join the lower end of segment j to the upper end of segment j+1 and the lower end of
the last segment to the top of the bit: axial, two shear, two bending and a torsional spring, each
stiffness derived from geometry and material:

    k_ax = E A / l,   k_sh = kappa G A / l,   k_b = E I / l,   k_t = G J / l     (J = 2 I)

with l the distance between the centres the interface joins (half a segment at the bit, so that
the chain's compliance is exactly L / EA).

The static hook load T0 = (string + bit weight) - WOB is a preload carried between platform and
string top, so the coupling ports carry the dynamic part only; the platform support's rest height
follows from WOB (that is how its height sets WOB).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .params import Param

PARAMETERS = (
    Param("n_segments", 9, "1", "number of rigid lumped segments of the string", low=2, high=60, integer=True, structural=True),
    Param("length", 1.8, "m", "string length", low=0.0, low_open=True),
    Param("diameter", 6.35e-3, "m", "string outer diameter (solid rod)", low=0.0, low_open=True),
    Param("E", 200e9, "Pa", "Young's modulus of the string", low=0.0, low_open=True),
    Param("G", 79.3e9, "Pa", "shear modulus of the string", low=0.0, low_open=True),
    Param("rho", 7850.0, "kg/m3", "density of the string", low=0.0, low_open=True),
    Param("shear_coefficient", 0.9, "1", "Timoshenko shear coefficient kappa of the section", low=0.0, high=1.0, low_open=True),
    Param("damping_ratio", 0.02, "1", "structural damping ratio zeta of the interface springs", low=0.0, high=1.0),
    Param("gravity", 9.81, "m/s2", "gravitational acceleration", low=0.0),
    Param("bit_mass", 0.8, "kg", "bit mass", low=0.0, low_open=True),
    Param("bit_radius", 0.025, "m", "bit radius", low=0.0, low_open=True),
    Param("bit_length", 0.05, "m", "bit length", low=0.0, low_open=True),
    Param("bit_imbalance", 0.0, "m", "offset of the bit's centre of mass from its axis", low=0.0, high=0.02),
    Param("wob", 20.0, "N", "static weight on bit the run starts from", low=0.0),
    Param("coupling_axial_stiffness", 1e4, "N/m", "axial stiffness of the coupling body and holder between platform and string top", low=0.0, low_open=True),
    Param("coupling_axial_damping", 20.0, "N.s/m", "axial damping of the coupling body and holder", low=0.0),
    Param("platform_mass", 5.0, "kg", "mass of the platform (rig floor) with the motor", low=0.0, low_open=True),
    Param("platform_stiffness", 1e6, "N/m", "axial stiffness of the platform supports (threaded rods)", low=0.0, low_open=True),
    Param("platform_damping_ratio", 0.03, "1", "damping ratio of the platform on its supports", low=0.0, high=1.0),
    Param("top_mass", 0.1, "kg", "mass of the coupling's string-side hub, carried by the top segment", low=0.0),
    Param("top_inertia", 2e-5, "kg.m2", "spin inertia of the coupling's string-side hub", low=0.0),
    Param("holder_stiffness", 0.0, "N/m", "lateral stiffness holding the string top (0: from the section, clamped)", low=0.0),
    Param("holder_tilt_stiffness", 0.0, "N.m/rad", "tilt stiffness at the string top (0: pinned)", low=0.0),
    Param("wall_clearance", 0.012, "m", "radial clearance between string and wellbore wall", low=0.0, low_open=True),
    Param("wall_stiffness", 5e4, "N/m", "wall contact penalty stiffness (0: no wall)", low=0.0),
    Param("wall_damping", 20.0, "N.s/m", "wall contact damping", low=0.0),
    Param("wall_mu_brk", 0.4, "1", "wall breakaway friction coefficient", low=0.0),
    Param("wall_mu_c", 0.3, "1", "wall Coulomb friction coefficient", low=0.0),
    Param("wall_v_brk", 5e-3, "m/s", "wall breakaway velocity", low=0.0, low_open=True),
    Param("wall_viscous", 0.0, "N.s/m", "wall viscous friction coefficient", low=0.0),
    Param("rubber_depth", 0.25, "m", "depth below the holder down to which the rubber-skinned wall extends", low=0.0),
    Param("rubber_contact_radius", 0.012, "m", "radius of the string's contact surface in the rubber region (holder sleeve)", low=0.0, low_open=True),
    Param("rubber_clearance", 0.004, "m", "radial clearance in the rubber region", low=0.0, low_open=True),
    Param("rubber_stiffness", 5e4, "N/m", "rubber skin contact stiffness", low=0.0),
    Param("rubber_damping", 20.0, "N.s/m", "rubber skin contact damping", low=0.0),
    Param("rubber_mu_brk", 0.8, "1", "rubber breakaway friction coefficient", low=0.0),
    Param("rubber_mu_c", 0.6, "1", "rubber Coulomb friction coefficient", low=0.0),
    Param("rubber_v_brk", 1e-2, "m/s", "rubber breakaway velocity", low=0.0, low_open=True),
    Param("cam_lobes", 3, "1", "number of cam lobes on bit and base", low=1, high=12, integer=True),
    Param("cam_step", 4e-3, "m", "cam step height h (0: flat base)", low=0.0, high=0.02),
    Param("cam_stiffness", 1e6, "N/m", "bit-base contact stiffness (0: bit free)", low=0.0),
    Param("cam_damping", 50.0, "N.s/m", "bit-base contact damping", low=0.0),
    Param("cam_lock_stiffness", 50.0, "N.m/rad", "rotational stiffness of the cliff faces when locked", low=0.0),
    Param("cam_phase", 0.3, "rad", "initial angle of the bit on its lobe", low=0.0, high=2.0 * math.pi),
    Param("bit_mu_brk", 0.4, "1", "bit-base breakaway friction coefficient", low=0.0),
    Param("bit_mu_c", 0.3, "1", "bit-base Coulomb friction coefficient", low=0.0),
    Param("bit_v_brk", 5e-3, "m/s", "bit-base breakaway velocity", low=0.0, low_open=True),
    Param("fluid_damping", 1e-4, "N.m.s/rad", "viscous (fluid) torque damping on the bit", low=0.0),
    Param("fluid_lateral_damping", 0.05, "N.s/m", "viscous (fluid) lateral damping per segment", low=0.0),
    Param("lateral_disturbance", 0.0, "m", "initial lateral offset of the string's middle (half-sine shape)", low=0.0, high=0.05),
    Param("top_clamped", 0, "1", "1: top clamped to the ground in all 6 DOF (verification), 0: driven by the coupling", low=0, high=1, integer=True),
    Param("max_step", 0.0, "s", "internal integration step (0: 0.8 of the stability limit of the stiffest mode)", low=0.0, high=1e-3),
)

MAX_SEGMENTS = 60

# --- the scalar parameter vector the kernels read ------------------------------------------------
(
    P_G, P_T0, P_TOP_CLAMPED, P_HOLD_K, P_HOLD_C, P_HOLD_KB,
    P_MP, P_KP, P_CP, P_ZP0,
    P_CAM_LOBES, P_CAM_H, P_CAM_K, P_CAM_C, P_CAM_LOCK, P_ZBASE, P_RF,
    P_BIT_MU_BRK, P_BIT_MU_C, P_BIT_V_BRK, P_FLUID, P_FLUID_LAT, P_DT,
    P_IMB, P_KAX, P_CAX,
    N_PRM,
) = range(27)

# --- columns of the wall contact table, one row per contact point (the lower end of a segment) ---
(CP_CLEARANCE, CP_RADIUS, CP_K, CP_C, CP_MU_BRK, CP_MU_C, CP_V_BRK, CP_VISC, N_CP) = range(9)


class Layout(NamedTuple):
    """What the kernels know of the string, constant through a run (``prm``'s base height and
    internal step are set by the model). ``nb`` bodies: the segments top down, then the bit. The
    kernels take it as a plain tuple (see :mod:`.drillstring_kernels`)."""

    mass: np.ndarray  #: (nb,) mass [kg]
    Jt: np.ndarray  #: (nb,) transverse moment of inertia about the centre of mass [kg.m2]
    Jz: np.ndarray  #: (nb,) spin moment of inertia [kg.m2]
    rA: np.ndarray  #: (nb, 3) upper end point in the body frame [m]
    rB: np.ndarray  #: (nb, 3) lower end point in the body frame [m]
    Ki: np.ndarray  #: (nb - 1, 6) interface stiffness: shear x, y, axial [N/m], bending x, y, torsion [N.m/rad]
    Ci: np.ndarray  #: (nb - 1, 6) interface damping, same order [N.s/m, N.m.s/rad]
    Kg: np.ndarray  #: (6,) stiffness of the top clamp to the ground (top_clamped), same order
    Cg: np.ndarray  #: (6,) damping of the top clamp
    cp: np.ndarray  #: (nb - 1, N_CP) wall contact table (columns CP_*)
    prm: np.ndarray  #: (N_PRM,) scalar parameters (indices P_*)


def segment_length(p: dict) -> float:
    """Length of one segment [m]."""
    return p["length"] / p["n_segments"]


def section(p: dict) -> dict:
    """The string's solid circular section: area A [m2], second moment I [m4], polar J [m4] and
    the mass m of one segment [kg]."""
    r = 0.5 * p["diameter"]
    A = math.pi * r * r
    I = math.pi * r**4 / 4.0
    return dict(A=A, I=I, J=2.0 * I, m=p["rho"] * A * segment_length(p))


def inertias(p: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass [kg], transverse and spin inertia [kg.m2] of each body: the segments (the top one
    carrying the coupling's hub unless the top is clamped), then the bit."""
    n, l, r = p["n_segments"], segment_length(p), 0.5 * p["diameter"]
    m = section(p)["m"]
    mass = np.full(n + 1, m)
    Jt = np.full(n + 1, m * (l * l / 12.0 + r * r / 4.0))
    Jz = np.full(n + 1, 0.5 * m * r * r)
    if not p["top_clamped"]:
        mh, jh = p["top_mass"], p["top_inertia"]
        Jt[0] = Jt[0] + mh * (0.5 * l) ** 2 * m / (m + mh)
        mass[0] = m + mh
        Jz[0] = Jz[0] + jh
    mb, rb, lb = p["bit_mass"], p["bit_radius"], p["bit_length"]
    mass[n] = mb
    Jt[n] = mb * (lb * lb / 12.0 + rb * rb / 4.0)
    Jz[n] = 0.5 * mb * rb * rb
    return mass, Jt, Jz


def end_points(p: dict) -> tuple[np.ndarray, np.ndarray]:
    """Upper (A) and lower (B) end points of each body in its frame [m], shape (nb, 3); the bit's
    axis is offset by -bit_imbalance from its centre of mass."""
    n, l = p["n_segments"], segment_length(p)
    rA = np.zeros((n + 1, 3))
    rB = np.zeros((n + 1, 3))
    rA[:n, 2] = -0.5 * l
    rB[:n, 2] = 0.5 * l
    e, lb = p["bit_imbalance"], p["bit_length"]
    rA[n] = (-e, 0.0, -0.5 * lb)
    rB[n] = (-e, 0.0, 0.5 * lb)
    return rA, rB


def section_stiffness(p: dict) -> np.ndarray:
    """Stiffness of one segment's length of string, in the interfaces' order (see the module docstring)."""
    s, kap = section(p), p["shear_coefficient"]
    return np.array([kap * p["G"] * s["A"], kap * p["G"] * s["A"], p["E"] * s["A"],
                     p["E"] * s["I"], p["E"] * s["I"], p["G"] * s["J"]]) / segment_length(p)


def interfaces(p: dict, mass, Jt, Jz) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and damping of the interfaces, shape (n_segments, 6): segment to segment over a
    segment's length, last segment to bit over half of it; damping c = 2 zeta sqrt(k m_eff) with
    m_eff the reduced mass (inertia) of the two bodies."""
    n = p["n_segments"]
    Ki = np.tile(section_stiffness(p), (n, 1))
    Ki[n - 1] *= 2.0
    Ci = np.empty_like(Ki)
    for j in range(n):
        mt = mass[j] * mass[j + 1] / (mass[j] + mass[j + 1])
        jt = Jt[j] * Jt[j + 1] / (Jt[j] + Jt[j + 1])
        jz = Jz[j] * Jz[j + 1] / (Jz[j] + Jz[j + 1])
        meff = np.array([mt, mt, mt, jt, jt, jz])
        Ci[j] = 2.0 * p["damping_ratio"] * np.sqrt(Ki[j] * meff)
    return Ki, Ci


def contact_table(p: dict) -> np.ndarray:
    """Wall contact parameters of each contact point, the lower end of each segment, shape
    (n_segments, N_CP): the rubber skin's down to ``rubber_depth`` below the holder, the wellbore
    wall's below it."""
    n, l = p["n_segments"], segment_length(p)
    cp = np.zeros((n, N_CP))
    for j in range(n):
        if (j + 1) * l <= p["rubber_depth"]:
            cp[j] = (p["rubber_clearance"], p["rubber_contact_radius"], p["rubber_stiffness"],
                     p["rubber_damping"], p["rubber_mu_brk"], p["rubber_mu_c"], p["rubber_v_brk"],
                     p["wall_viscous"])
        else:
            cp[j] = (p["wall_clearance"], 0.5 * p["diameter"], p["wall_stiffness"], p["wall_damping"],
                     p["wall_mu_brk"], p["wall_mu_c"], p["wall_v_brk"], p["wall_viscous"])
    return cp


def hook_load(p: dict, mass: np.ndarray) -> float:
    """The static hook load T0 [N]: string and bit weight less WOB (0 with the top clamped)."""
    return mass.sum() * p["gravity"] - p["wob"] if not p["top_clamped"] else 0.0


def build(p: dict) -> Layout:
    """The layout of the string with the validated parameters ``p``; ``prm[P_ZBASE]`` is left 0
    (the model's static state sets it) and ``prm[P_DT]`` at 1 us (the model sets its step)."""
    mass, Jt, Jz = inertias(p)
    rA, rB = end_points(p)
    Ki, Ci = interfaces(p, mass, Jt, Jz)
    kvec = section_stiffness(p)
    zeta, m = p["damping_ratio"], section(p)["m"]
    Kg = 2.0 * kvec
    Cg = 2.0 * zeta * np.sqrt(Kg * np.array([m, m, m, Jt[0], Jt[0], Jz[0]]))
    t0 = hook_load(p, mass)
    prm = np.zeros(N_PRM)
    prm[P_G] = p["gravity"]
    prm[P_T0] = t0
    prm[P_TOP_CLAMPED] = p["top_clamped"]
    kh = p["holder_stiffness"] or 2.0 * kvec[0]
    prm[P_HOLD_K] = kh
    prm[P_HOLD_C] = 2.0 * zeta * math.sqrt(kh * m)
    prm[P_HOLD_KB] = p["holder_tilt_stiffness"]
    mp, kp = p["platform_mass"], p["platform_stiffness"]
    prm[P_MP], prm[P_KP] = mp, kp
    prm[P_CP] = 2.0 * p["platform_damping_ratio"] * math.sqrt(kp * mp)
    prm[P_ZP0] = -(mp * p["gravity"] + t0) / kp
    prm[P_CAM_LOBES] = p["cam_lobes"]
    prm[P_CAM_H] = p["cam_step"]
    prm[P_CAM_K] = p["cam_stiffness"]
    prm[P_CAM_C] = p["cam_damping"]
    prm[P_CAM_LOCK] = p["cam_lock_stiffness"]
    prm[P_RF] = 2.0 / 3.0 * p["bit_radius"]  # mean friction radius of a flat annulus-free face
    prm[P_BIT_MU_BRK] = p["bit_mu_brk"]
    prm[P_BIT_MU_C] = p["bit_mu_c"]
    prm[P_BIT_V_BRK] = p["bit_v_brk"]
    prm[P_FLUID] = p["fluid_damping"]
    prm[P_FLUID_LAT] = p["fluid_lateral_damping"]
    prm[P_IMB] = p["bit_imbalance"]
    prm[P_KAX] = p["coupling_axial_stiffness"]
    prm[P_CAX] = p["coupling_axial_damping"]
    prm[P_DT] = 1e-6
    return Layout(mass, Jt, Jz, rA, rB, Ki, Ci, Kg, Cg, contact_table(p), prm)
