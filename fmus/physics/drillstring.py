"""Lumped-segment 3D drillstring with platform, wellbore contact and cam bit (paper Section V).

Frames and signs
----------------
Global frame: Z points down (depth), X and Y horizontal. Each body has a body-fixed frame whose
z axis runs down the string axis; positive rotation about z is clockwise seen from above (the
drilling direction). Axial positions are depths [m].

Bodies: ``n_segments`` rigid segments (6 DOF each, Newton-Euler in body-fixed frames) and the bit.
Interfaces (bond-graph C elements with parallel R elements) join the lower end of segment j to the
upper end of segment j+1 and the lower end of the last segment to the top of the bit: axial, two
shear, two bending and a torsional spring, each stiffness derived from geometry and material:

    k_ax = E A / l,   k_sh = kappa G A / l,   k_b = E I / l,   k_t = G J / l     (J = 2 I)

with l the distance between the centres the interface joins (half a segment at the bit, so that
the chain's compliance is exactly L / EA). Deflections are computed from positions and
orientations, never integrated from relative velocities (no drift in the spinning frame).

The top of the first segment is held laterally by the coupling holder; its axial motion and spin
are driven by the flexible coupling through the ports ``top.f`` and ``top.tau``. The platform
(rig floor carrying the motor) is a mass on its supports; the coupling's axial force acts on it
through ``platform.f``. The static hook load T0 = (string + bit weight) - WOB is a preload carried
inside this model between platform and string top, so the coupling ports carry the dynamic part only;
the platform support's rest height follows from WOB (that is how its height sets WOB).

Integration: velocity-Verlet (kick-drift-kick) with quaternion exponential updates at a fixed
internal step chosen from the highest natural frequency of the chain. Velocity-dependent forces
(dampers, gyroscopic terms) are evaluated at the predicted end-of-step velocity. Friction (Eq. 1 at
the wall, the rubber skin, the bit face and the cam face) is solved after the closing half kick by
backward Euler over that half step, with the contact point's exact mobility, and kept for the
opening half kick of the next step: a trapezoidal rule whose stiff end is implicit, stable however
steep the regularised law is near zero slip, with the creep speed of Eq. 1 itself whatever the step
(the regularisation's time constant is shorter than the internal step), and second order where
friction is smooth.
"""

from __future__ import annotations

import math

import numpy as np

from . import modal  # no lazy imports in this package: an FMU's extracted copy may be deleted
from ._jit import njit
from .contract import INPUT, OUTPUT, Component, Port
from .coupling import coupling_shortening, coupling_shortening_rate, coupling_transmitted_torque, partner_acceleration
from .friction import implicit_friction
from .params import Param, validate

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

PARAMETER_NAMES = tuple(p.name for p in PARAMETERS)
MAX_SEGMENTS = 60
STEP_SAFETY = 0.85  # internal step as a fraction of the Verlet stability limit 2 / omega_max

# --- layout of the scalar parameter vector passed to the kernel ---------------------------------
(
    P_G, P_T0, P_TOP_CLAMPED, P_HOLD_K, P_HOLD_C, P_HOLD_KB,
    P_MP, P_KP, P_CP, P_ZP0,
    P_CAM_LOBES, P_CAM_H, P_CAM_K, P_CAM_C, P_CAM_LOCK, P_ZBASE, P_RF,
    P_BIT_MU_BRK, P_BIT_MU_C, P_BIT_V_BRK, P_FLUID, P_FLUID_LAT, P_DT,
    P_IMB, P_KAX, P_CAX,
    N_PRM,
) = range(27)

# --- layout of the output vector the kernel fills after each macro step -----------------------
OUT_NAMES = (
    "top.phi", "top.w", "top.z", "top.v", "platform.z", "platform.v",
    "platform.a", "top.a_lat",
    "bit_joint.Fx", "bit_joint.Fy", "bit_joint.Fz", "bit_joint.Mx", "bit_joint.My", "bit_joint.Mz",
    "bit.w", "bit.phi", "bit.z", "bit.contact_force", "bit.x", "bit.y", "bit.locked",
    "energy.kinetic", "energy.potential",
)
OUT = {name: i for i, name in enumerate(OUT_NAMES)}
N_OUT_SCALAR = len(OUT_NAMES)
# then per contact point (segment lower end) j: lateral x, lateral y, wall force.
N_OUT = N_OUT_SCALAR + 3 * MAX_SEGMENTS

# --- state layout: bodies then extras -----------------------------------------------------------
# extras: platform z, platform v, top spin angle, bit spin angle, cam lobe index, then the coupling
# expansion's drive speed at the last communication point and 1 once there was one (for the drive's
# acceleration, coupling.partner_acceleration)
X_ZP, X_VP, X_PHI_TOP, X_PHI_BIT, X_LOBE, X_DRIVE_W_LAST, X_DRIVE_SEEN, N_EXTRA = range(8)

# Input vector (coupling mode, the drillstring's input ports in order): torque on the string top,
# the coupling's axial shortening and its rate (the modulated flow source, followed through a step
# to first order), then the coupling's expansion about the communication point: stiffness and
# damping of the torque, slope and curvature of the shortening, and the twist, twist rate and
# motor-side flange angle and speed it was taken at. The kernel evaluates the expanded law at
# every internal step with the top's own angle and speed; zero slopes hold the torque over the step. In the monolithic mode the coupling
# inputs come from `mono` instead.
(U_TAU, U_SHORT, U_SHORT_RATE, U_STIFFNESS, U_DAMPING, U_SHORT_SLOPE, U_SHORT_CURVATURE, U_TWIST,
 U_TWIST_RATE, U_DRIVE_PHI, U_DRIVE_W, N_U) = range(12)
#: The inputs of a held coupling (torque, shortening, its rate): Drillstring.step pads the rest with 0.
N_U_HELD = 3


# =============================================================================================
# Small allocation-free vector helpers
# =============================================================================================
@njit(inline="always")
def _rotation(Q, b, R):
    """R[b] = rotation matrix (body -> global) of unit quaternion Q[b] = (w, x, y, z)."""
    w = Q[b, 0]
    x = Q[b, 1]
    y = Q[b, 2]
    z = Q[b, 3]
    R[b, 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[b, 0, 1] = 2.0 * (x * y - w * z)
    R[b, 0, 2] = 2.0 * (x * z + w * y)
    R[b, 1, 0] = 2.0 * (x * y + w * z)
    R[b, 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[b, 1, 2] = 2.0 * (y * z - w * x)
    R[b, 2, 0] = 2.0 * (x * z - w * y)
    R[b, 2, 1] = 2.0 * (y * z + w * x)
    R[b, 2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(inline="always")
def _rotate_quaternion(Q, b, wx, wy, wz, h):
    """Q[b] <- Q[b] * exp(h w / 2): rotate body b by the body-frame rotation vector h w."""
    ax = wx * h
    ay = wy * h
    az = wz * h
    a2 = ax * ax + ay * ay + az * az
    if a2 < 1e-4:
        # series of cos(a/2) and sin(a/2)/a: exact to 1e-17 for a < 0.01 rad per step
        c = 1.0 - a2 / 8.0 + a2 * a2 / 384.0
        s = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0
    else:
        ang = math.sqrt(a2)
        c = math.cos(0.5 * ang)
        s = math.sin(0.5 * ang) / ang
    dx = s * ax
    dy = s * ay
    dz = s * az
    w = Q[b, 0]
    x = Q[b, 1]
    y = Q[b, 2]
    z = Q[b, 3]
    nw = w * c - x * dx - y * dy - z * dz
    nx = w * dx + x * c + y * dz - z * dy
    ny = w * dy - x * dz + y * c + z * dx
    nz = w * dz + x * dy - y * dx + z * c
    n = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    Q[b, 0] = nw * n
    Q[b, 1] = nx * n
    Q[b, 2] = ny * n
    Q[b, 3] = nz * n


# =============================================================================================
# Forces
# =============================================================================================
@njit(inline="always")
def _interface(a, b, R, P, V, W, ra, rb, K, C, F, M, loads, k_load, ground):
    """Spring-damper interface between end ``ra`` of body a and end ``rb`` of body b.

    ``a`` < 0 means the fixed ground frame (identity rotation, origin) for a top clamp.
    Accumulates global forces into F and body-frame moments into M. Writes the efforts
    (force and moment in frame a, K d + C d') into loads[k_load] when k_load >= 0.
    Returns the elastic energy.
    """
    # Rotation of a and end point pB on a (global), its velocity.
    if a < 0:
        Ra00 = 1.0; Ra01 = 0.0; Ra02 = 0.0
        Ra10 = 0.0; Ra11 = 1.0; Ra12 = 0.0
        Ra20 = 0.0; Ra21 = 0.0; Ra22 = 1.0
        pBx = ground[0]; pBy = ground[1]; pBz = ground[2]
        vBx = 0.0; vBy = 0.0; vBz = 0.0
        wax = 0.0; way = 0.0; waz = 0.0
        pax = pBx; pay = pBy; paz = pBz
    else:
        Ra00 = R[a, 0, 0]; Ra01 = R[a, 0, 1]; Ra02 = R[a, 0, 2]
        Ra10 = R[a, 1, 0]; Ra11 = R[a, 1, 1]; Ra12 = R[a, 1, 2]
        Ra20 = R[a, 2, 0]; Ra21 = R[a, 2, 1]; Ra22 = R[a, 2, 2]
        wax = W[a, 0]; way = W[a, 1]; waz = W[a, 2]
        pax = P[a, 0]; pay = P[a, 1]; paz = P[a, 2]
        # r_end in global
        gx = Ra00 * ra[0] + Ra01 * ra[1] + Ra02 * ra[2]
        gy = Ra10 * ra[0] + Ra11 * ra[1] + Ra12 * ra[2]
        gz = Ra20 * ra[0] + Ra21 * ra[1] + Ra22 * ra[2]
        pBx = pax + gx; pBy = pay + gy; pBz = paz + gz
        # w x r (body) then to global
        cx = way * ra[2] - waz * ra[1]
        cy = waz * ra[0] - wax * ra[2]
        cz = wax * ra[1] - way * ra[0]
        vBx = V[a, 0] + Ra00 * cx + Ra01 * cy + Ra02 * cz
        vBy = V[a, 1] + Ra10 * cx + Ra11 * cy + Ra12 * cz
        vBz = V[a, 2] + Ra20 * cx + Ra21 * cy + Ra22 * cz
    Rb00 = R[b, 0, 0]; Rb01 = R[b, 0, 1]; Rb02 = R[b, 0, 2]
    Rb10 = R[b, 1, 0]; Rb11 = R[b, 1, 1]; Rb12 = R[b, 1, 2]
    Rb20 = R[b, 2, 0]; Rb21 = R[b, 2, 1]; Rb22 = R[b, 2, 2]
    wbx = W[b, 0]; wby = W[b, 1]; wbz = W[b, 2]
    gbx = Rb00 * rb[0] + Rb01 * rb[1] + Rb02 * rb[2]
    gby = Rb10 * rb[0] + Rb11 * rb[1] + Rb12 * rb[2]
    gbz = Rb20 * rb[0] + Rb21 * rb[1] + Rb22 * rb[2]
    pAx = P[b, 0] + gbx; pAy = P[b, 1] + gby; pAz = P[b, 2] + gbz
    cx = wby * rb[2] - wbz * rb[1]
    cy = wbz * rb[0] - wbx * rb[2]
    cz = wbx * rb[1] - wby * rb[0]
    vAx = V[b, 0] + Rb00 * cx + Rb01 * cy + Rb02 * cz
    vAy = V[b, 1] + Rb10 * cx + Rb11 * cy + Rb12 * cz
    vAz = V[b, 2] + Rb20 * cx + Rb21 * cy + Rb22 * cz
    # Relative displacement in frame a and its exact rate (with the -w x d term).
    Dx = pAx - pBx; Dy = pAy - pBy; Dz = pAz - pBz
    dx = Ra00 * Dx + Ra10 * Dy + Ra20 * Dz
    dy = Ra01 * Dx + Ra11 * Dy + Ra21 * Dz
    dz = Ra02 * Dx + Ra12 * Dy + Ra22 * Dz
    ux = vAx - vBx; uy = vAy - vBy; uz = vAz - vBz
    ddx = Ra00 * ux + Ra10 * uy + Ra20 * uz - (way * dz - waz * dy)
    ddy = Ra01 * ux + Ra11 * uy + Ra21 * uz - (waz * dx - wax * dz)
    ddz = Ra02 * ux + Ra12 * uy + Ra22 * uz - (wax * dy - way * dx)
    flx = K[0] * dx + C[0] * ddx
    fly = K[1] * dy + C[1] * ddy
    flz = K[2] * dz + C[2] * ddz
    energy = 0.5 * (K[0] * dx * dx + K[1] * dy * dy + K[2] * dz * dz)
    fgx = Ra00 * flx + Ra01 * fly + Ra02 * flz
    fgy = Ra10 * flx + Ra11 * fly + Ra12 * flz
    fgz = Ra20 * flx + Ra21 * fly + Ra22 * flz
    # Force +fg on a acting at pA (potential-consistent for anisotropic K), -fg on b at pA.
    if a >= 0:
        F[a, 0] += fgx; F[a, 1] += fgy; F[a, 2] += fgz
        lx = ra[0] + dx; ly = ra[1] + dy; lz = ra[2] + dz
        M[a, 0] += ly * flz - lz * fly
        M[a, 1] += lz * flx - lx * flz
        M[a, 2] += lx * fly - ly * flx
    F[b, 0] -= fgx; F[b, 1] -= fgy; F[b, 2] -= fgz
    fbx = Rb00 * fgx + Rb10 * fgy + Rb20 * fgz
    fby = Rb01 * fgx + Rb11 * fgy + Rb21 * fgz
    fbz = Rb02 * fgx + Rb12 * fgy + Rb22 * fgz
    M[b, 0] -= rb[1] * fbz - rb[2] * fby
    M[b, 1] -= rb[2] * fbx - rb[0] * fbz
    M[b, 2] -= rb[0] * fby - rb[1] * fbx
    # Relative rotation R_rel = Ra^T Rb.
    r00 = Ra00 * Rb00 + Ra10 * Rb10 + Ra20 * Rb20
    r01 = Ra00 * Rb01 + Ra10 * Rb11 + Ra20 * Rb21
    r02 = Ra00 * Rb02 + Ra10 * Rb12 + Ra20 * Rb22
    r10 = Ra01 * Rb00 + Ra11 * Rb10 + Ra21 * Rb20
    r11 = Ra01 * Rb01 + Ra11 * Rb11 + Ra21 * Rb21
    r12 = Ra01 * Rb02 + Ra11 * Rb12 + Ra21 * Rb22
    r20 = Ra02 * Rb00 + Ra12 * Rb10 + Ra22 * Rb20
    r21 = Ra02 * Rb01 + Ra12 * Rb11 + Ra22 * Rb21
    r22 = Ra02 * Rb02 + Ra12 * Rb12 + Ra22 * Rb22
    phx = 0.5 * (r21 - r12)
    phy = 0.5 * (r02 - r20)
    phz = 0.5 * (r10 - r01)
    mex = K[3] * phx
    mey = K[4] * phy
    mez = K[5] * phz
    energy += 0.5 * (K[3] * phx * phx + K[4] * phy * phy + K[5] * phz * phz)
    # Relative angular velocity in frame a: R_rel wb - wa; damping moment.
    orx = r00 * wbx + r01 * wby + r02 * wbz - wax
    ory = r10 * wbx + r11 * wby + r12 * wbz - way
    orz = r20 * wbx + r21 * wby + r22 * wbz - waz
    mdx = C[3] * orx
    mdy = C[4] * ory
    mdz = C[5] * orz
    tr = r00 + r11 + r22
    # Elastic moments: on b (frame b) -1/2 (tr I - R_rel) me ; on a (frame a) +1/2 (tr I - R_rel^T) me.
    if a >= 0:
        M[a, 0] += 0.5 * ((tr - r00) * mex - r10 * mey - r20 * mez) + mdx
        M[a, 1] += 0.5 * (-r01 * mex + (tr - r11) * mey - r21 * mez) + mdy
        M[a, 2] += 0.5 * (-r02 * mex - r12 * mey + (tr - r22) * mez) + mdz
    M[b, 0] -= 0.5 * ((tr - r00) * mex - r01 * mey - r02 * mez) + (r00 * mdx + r10 * mdy + r20 * mdz)
    M[b, 1] -= 0.5 * (-r10 * mex + (tr - r11) * mey - r12 * mez) + (r01 * mdx + r11 * mdy + r21 * mdz)
    M[b, 2] -= 0.5 * (-r20 * mex - r21 * mey + (tr - r22) * mez) + (r02 * mdx + r12 * mdy + r22 * mdz)
    if k_load >= 0:
        loads[0] = flx
        loads[1] = fly
        loads[2] = flz
        loads[3] = mex + mdx
        loads[4] = mey + mdy
        loads[5] = mez + mdz
    return energy


@njit(inline="always")
def _body_moment(b, R, P, qx, qy, qz, fx, fy, fz):
    """Moment about body b's centre of mass of the global force f at the global point q, in the
    body frame: R^T ((q - c) x f)."""
    lx = qx - P[b, 0]
    ly = qy - P[b, 1]
    lz = qz - P[b, 2]
    mx = ly * fz - lz * fy
    my = lz * fx - lx * fz
    mz = lx * fy - ly * fx
    return (R[b, 0, 0] * mx + R[b, 1, 0] * my + R[b, 2, 0] * mz,
            R[b, 0, 1] * mx + R[b, 1, 1] * my + R[b, 2, 1] * mz,
            R[b, 0, 2] * mx + R[b, 1, 2] * my + R[b, 2, 2] * mz)


@njit(inline="always")
def _mobility(b, R, P, mass, Jt, Jz, qx, qy, qz, tx, ty, tz):
    """Velocity change along the unit vector t of the point q of body b per unit impulse applied
    there along t [1/kg]: 1/m + (l x t)^T J^-1 (l x t), l the lever from the centre of mass."""
    bx, by, bz = _body_moment(b, R, P, qx, qy, qz, tx, ty, tz)
    return 1.0 / mass[b] + (bx * bx + by * by) / Jt[b] + bz * bz / Jz[b]


@njit(inline="always")
def _impulse(b, R, P, V, W, mass, Jt, Jz, qx, qy, qz, fx, fy, fz, h, FR):
    """Apply the global force f at the global point q of body b over the time h to its velocities,
    and add f and its body-frame moment to the friction efforts FR[b]."""
    V[b, 0] += h * fx / mass[b]
    V[b, 1] += h * fy / mass[b]
    V[b, 2] += h * fz / mass[b]
    bx, by, bz = _body_moment(b, R, P, qx, qy, qz, fx, fy, fz)
    W[b, 0] += h * bx / Jt[b]
    W[b, 1] += h * by / Jt[b]
    W[b, 2] += h * bz / Jz[b]
    FR[b, 0] += fx
    FR[b, 1] += fy
    FR[b, 2] += fz
    FR[b, 3] += bx
    FR[b, 4] += by
    FR[b, 5] += bz


@njit(inline="always")
def _point_friction(b, R, P, V, W, mass, Jt, Jz, qx, qy, qz, sx, sy, sz, normal, mu_brk, mu_c,
                    v_brk, visc, h, FR):
    """Friction (Eq. 1) against the slip velocity s of the point q of body b, solved implicitly
    over the closing half step h with the point's exact mobility along the slip."""
    speed = math.sqrt(sx * sx + sy * sy + sz * sz)
    if speed <= 0.0:
        return
    tx = sx / speed
    ty = sy / speed
    tz = sz / speed
    k = h * _mobility(b, R, P, mass, Jt, Jz, qx, qy, qz, tx, ty, tz)
    f = implicit_friction(speed, normal, mu_brk, mu_c, v_brk, visc, k)
    _impulse(b, R, P, V, W, mass, Jt, Jz, qx, qy, qz, -f * tx, -f * ty, -f * tz, h, FR)


@njit(inline="always")
def _friction(P, V, W, R, mass, Jt, Jz, cp, prm, contact, en, h, FR, A, AL):
    """All friction (wall, rubber skin, bit face, cam face), implicit in the end-of-step velocity.

    Called after the closing half kick of the other forces: each contact's friction is solved by
    backward Euler over that half step h = dt/2 (contacts one after the other, on the velocities
    the previous ones left), applied to V and W, and kept in FR for the opening half kick of the
    next step. Friction thus enters the velocity update as a trapezoidal rule whose stiff end is
    implicit: stable however steep the regularised law is, and second order where it is smooth.
    """
    nb = mass.shape[0]
    ns = nb - 1
    for b in range(nb):
        for c in range(6):
            FR[b, c] = 0.0
    for j in range(ns):
        fn = contact[j, 2]
        if fn <= 0.0:
            continue
        qx = contact[j, 3]
        qy = contact[j, 4]
        qz = contact[j, 5]
        e = math.sqrt(qx * qx + qy * qy)
        nx = qx / e
        ny = qy / e
        vx, vy, vz, _, _, _ = _point_velocity(j, R, P, V, W, qx, qy, qz)
        vn = vx * nx + vy * ny
        _point_friction(j, R, P, V, W, mass, Jt, Jz, qx, qy, qz, vx - vn * nx, vy - vn * ny, vz,
                        fn, cp[j, 4], cp[j, 5], cp[j, 6], cp[j, 7], h, FR)
    bit = ns
    wob = en[2]
    if wob > 0.0:
        # torque against spin, at the mean friction radius
        rf = prm[P_RF]
        spin = W[bit, 2]
        f = implicit_friction(abs(spin) * rf, wob, prm[P_BIT_MU_BRK], prm[P_BIT_MU_C], prm[P_BIT_V_BRK],
                              0.0, h * rf * rf / Jz[bit])
        tz = -f * rf if spin > 0.0 else f * rf
        W[bit, 2] += h * tz / Jz[bit]
        FR[bit, 5] += tz
        # force against the lateral sliding of the bit's bottom
        bx = en[4]
        by = en[5]
        bz = en[8]
        vx, vy, vz, _, _, _ = _point_velocity(bit, R, P, V, W, bx, by, bz)
        _point_friction(bit, R, P, V, W, mass, Jt, Jz, bx, by, bz, vx, vy, 0.0, wob,
                        prm[P_BIT_MU_BRK], prm[P_BIT_MU_C], prm[P_BIT_V_BRK], 0.0, h, FR)
    nface = en[7]
    if nface > 0.0:
        # the locked cam face against the bit's axial motion
        bx = en[4]
        by = en[5]
        bz = en[8]
        vx, vy, vz, _, _, _ = _point_velocity(bit, R, P, V, W, bx, by, bz)
        _point_friction(bit, R, P, V, W, mass, Jt, Jz, bx, by, bz, 0.0, 0.0, vz, nface,
                        prm[P_BIT_MU_BRK], prm[P_BIT_MU_C], prm[P_BIT_V_BRK], 0.0, h, FR)
    _add_friction(FR, mass, Jt, Jz, A, AL)


@njit(inline="always")
def _add_friction(FR, mass, Jt, Jz, A, AL):
    """Add the friction efforts FR to the accelerations."""
    for b in range(mass.shape[0]):
        A[b, 0] += FR[b, 0] / mass[b]
        A[b, 1] += FR[b, 1] / mass[b]
        A[b, 2] += FR[b, 2] / mass[b]
        AL[b, 0] += FR[b, 3] / Jt[b]
        AL[b, 1] += FR[b, 4] / Jt[b]
        AL[b, 2] += FR[b, 5] / Jz[b]


@njit(inline="always")
def _point_velocity(b, R, P, V, W, px, py, pz):
    """Global velocity of the global point p on body b, v + (R w) x (p - c), and R w."""
    wgx = R[b, 0, 0] * W[b, 0] + R[b, 0, 1] * W[b, 1] + R[b, 0, 2] * W[b, 2]
    wgy = R[b, 1, 0] * W[b, 0] + R[b, 1, 1] * W[b, 1] + R[b, 1, 2] * W[b, 2]
    wgz = R[b, 2, 0] * W[b, 0] + R[b, 2, 1] * W[b, 1] + R[b, 2, 2] * W[b, 2]
    lx = px - P[b, 0]
    ly = py - P[b, 1]
    lz = pz - P[b, 2]
    return (V[b, 0] + wgy * lz - wgz * ly, V[b, 1] + wgz * lx - wgx * lz, V[b, 2] + wgx * ly - wgy * lx,
            wgx, wgy, wgz)


@njit(inline="always")
def _point_force(b, R, P, px, py, pz, fx, fy, fz, F, M):
    """Apply the global force f at the global point p to body b (force and body-frame moment)."""
    F[b, 0] += fx
    F[b, 1] += fy
    F[b, 2] += fz
    lx = px - P[b, 0]
    ly = py - P[b, 1]
    lz = pz - P[b, 2]
    mx = ly * fz - lz * fy
    my = lz * fx - lx * fz
    mz = lx * fy - ly * fx
    M[b, 0] += R[b, 0, 0] * mx + R[b, 1, 0] * my + R[b, 2, 0] * mz
    M[b, 1] += R[b, 0, 1] * mx + R[b, 1, 1] * my + R[b, 2, 1] * mz
    M[b, 2] += R[b, 0, 2] * mx + R[b, 1, 2] * my + R[b, 2, 2] * mz


@njit  # not inlined: inlining it into advance tripled the cold compile (31 vs 12 s CPU) for no speed
def _forces(P, V, Q, W, ext, R, F, M, mass, Jt, Jz, rA, rB, Ki, Ci, Kg, Cg,
            cp, prm, u, lobe, phi_bit, loads, contact_out, energies, dt, ground):
    """All forces on all bodies for the state (P, V, Q, W). Returns the platform's force balance."""
    nb = mass.shape[0]
    ns = nb - 1
    g = prm[P_G]
    for b in range(nb):
        _rotation(Q, b, R)
        F[b, 0] = 0.0
        F[b, 1] = 0.0
        F[b, 2] = mass[b] * g
        M[b, 0] = 0.0
        M[b, 1] = 0.0
        M[b, 2] = 0.0
    e_spring = 0.0
    # Interfaces segment j -> j+1, and last segment -> bit (k_load = 0 marks the bit joint).
    for j in range(ns):
        e_spring += _interface(j, j + 1, R, P, V, W, rB[j], rA[j + 1], Ki[j], Ci[j], F, M,
                               loads, 0 if j == ns - 1 else -1, rA[0])
    # Top boundary.
    if prm[P_TOP_CLAMPED] > 0.5:
        e_spring += _interface(-1, 0, R, P, V, W, rA[0], rA[0], Kg, Cg, F, M, loads, -1, ground)
    else:
        # Top end point of segment 0 and its velocity.
        gx = R[0, 0, 2] * rA[0, 2]
        gy = R[0, 1, 2] * rA[0, 2]
        gz = R[0, 2, 2] * rA[0, 2]
        px = P[0, 0] + gx
        py = P[0, 1] + gy
        pz = P[0, 2] + gz
        cx = W[0, 1] * rA[0, 2]
        cy = -W[0, 0] * rA[0, 2]
        vx = V[0, 0] + R[0, 0, 0] * cx + R[0, 0, 1] * cy
        vy = V[0, 1] + R[0, 1, 0] * cx + R[0, 1, 1] * cy
        kh = prm[P_HOLD_K]
        ch = prm[P_HOLD_C]
        # Axial: the coupling's axial compliance between platform and top, driven by the shortening
        # flow source, on top of the static hook load T0 (a preload). Tension pulls the top up.
        vz = V[0, 2] + R[0, 2, 0] * cx + R[0, 2, 1] * cy
        elong = pz - ext[X_ZP] + u[U_SHORT]
        tension = prm[P_T0] + prm[P_KAX] * elong + prm[P_CAX] * (vz - ext[X_VP] + u[U_SHORT_RATE])
        energies[0] = tension
        _point_force(0, R, P, px, py, pz, -kh * px - ch * vx, -kh * py - ch * vy, -tension, F, M)
        e_spring += 0.5 * kh * (px * px + py * py) + prm[P_T0] * (pz - ext[X_ZP]) + 0.5 * prm[P_KAX] * elong * elong
        # Coupling torque about the global vertical, expressed in the body frame.
        M[0, 0] += R[0, 2, 0] * u[U_TAU]
        M[0, 1] += R[0, 2, 1] * u[U_TAU]
        M[0, 2] += R[0, 2, 2] * u[U_TAU]
        # Holder tilt spring: V = kb (1 - ez . Z), torque kb (ez x Z) (global).
        kb = prm[P_HOLD_KB]
        if kb > 0.0:
            ex = R[0, 0, 2]
            ey = R[0, 1, 2]
            ez = R[0, 2, 2]
            tx = kb * ey
            ty = -kb * ex
            M[0, 0] += R[0, 0, 0] * tx + R[0, 1, 0] * ty
            M[0, 1] += R[0, 0, 1] * tx + R[0, 1, 1] * ty
            M[0, 2] += R[0, 0, 2] * tx + R[0, 1, 2] * ty
            e_spring += kb * (1.0 - ez)
    # Fluid damping of lateral motion.
    cl = prm[P_FLUID_LAT]
    for b in range(ns):
        F[b, 0] -= cl * V[b, 0]
        F[b, 1] -= cl * V[b, 1]
    # Wall contact at the lower end of each segment.
    for j in range(ns):
        # columns of cp: 0 clearance, 1 contact radius, 2 k, 3 c, 4 mu_brk, 5 mu_c, 6 v_brk, 7 visc
        rz = rB[j, 2]
        px = P[j, 0] + R[j, 0, 2] * rz
        py = P[j, 1] + R[j, 1, 2] * rz
        pz = P[j, 2] + R[j, 2, 2] * rz
        contact_out[j, 0] = px
        contact_out[j, 1] = py
        contact_out[j, 2] = 0.0
        k = cp[j, 2]
        if k <= 0.0:
            continue
        e = math.sqrt(px * px + py * py)
        delta = e - cp[j, 0]
        if delta <= 0.0:
            continue
        nx = px / e
        ny = py / e
        vpx, vpy, vpz, wgx, wgy, wgz = _point_velocity(j, R, P, V, W, px, py, pz)
        ddelta = vpx * nx + vpy * ny
        fn = k * delta + cp[j, 3] * ddelta
        e_spring += 0.5 * k * delta * delta
        if fn <= 0.0:
            continue
        # the normal force acts at the contact point on the string's surface; its friction is
        # solved implicitly after the velocity update (_friction), from the point recorded here
        rc = cp[j, 1]
        qx = px + rc * nx
        qy = py + rc * ny
        _point_force(j, R, P, qx, qy, pz, -fn * nx, -fn * ny, 0.0, F, M)
        contact_out[j, 2] = fn
        contact_out[j, 3] = qx
        contact_out[j, 4] = qy
        contact_out[j, 5] = pz
    # Bit-rock contact: cam chatter mechanism (Fig. 5).
    bit = ns
    rbz = rA[bit, 2] * -1.0  # bottom of the bit, on its axis, body frame (-imbalance, 0, +l_b/2)
    rbx = rA[bit, 0]
    bx = P[bit, 0] + R[bit, 0, 0] * rbx + R[bit, 0, 2] * rbz
    by = P[bit, 1] + R[bit, 1, 0] * rbx + R[bit, 1, 2] * rbz
    bz = P[bit, 2] + R[bit, 2, 0] * rbx + R[bit, 2, 2] * rbz
    bvx, bvy, bvz, _, _, _ = _point_velocity(bit, R, P, V, W, bx, by, bz)
    height = prm[P_ZBASE] - bz  # bit bottom above the base reference
    spin = W[bit, 2]
    wob = 0.0
    energies[6] = 0.0
    energies[7] = 0.0
    kc = prm[P_CAM_K]
    if kc > 0.0:
        lam = 2.0 * math.pi / prm[P_CAM_LOBES]
        h = prm[P_CAM_H]
        psi = phi_bit - lobe * lam  # angle on the lobe the bit is assigned to; < 0: against the face
        slope = h / lam
        tz = 0.0
        if psi >= 0.0:
            floor = slope * psi
            pen = floor - height
            if pen > 0.0:
                wob = kc * pen + prm[P_CAM_C] * (slope * spin + bvz)
                if wob < 0.0:
                    wob = 0.0
                e_spring += 0.5 * kc * pen * pen
                tz = -wob * slope  # riding the ramp costs torque (potential-consistent)
        else:
            # Locked against the cliff face: rotational penalty, weight carried by the floor.
            pen = -height
            if pen > 0.0:
                wob = kc * pen + prm[P_CAM_C] * bvz
                if wob < 0.0:
                    wob = 0.0
                e_spring += 0.5 * kc * pen * pen
            klock = prm[P_CAM_LOCK]
            energies[6] = 1.0
            # unilateral: the face pushes the bit forward, never pulls it back
            tlock = max(0.0, -klock * psi - 2.0 * 0.05 * math.sqrt(klock * Jz[bit]) * spin)
            tz = tlock
            e_spring += 0.5 * klock * psi * psi
            # the face's normal force (its friction against the bit's axial motion: _friction)
            energies[7] = tlock / prm[P_RF]
        if wob > 0.0:
            _point_force(bit, R, P, bx, by, bz, 0.0, 0.0, -wob, F, M)
        M[bit, 2] += tz
    M[bit, 2] -= prm[P_FLUID] * spin
    energies[1] = e_spring
    energies[2] = wob
    energies[3] = height
    energies[4] = bx
    energies[5] = by
    energies[8] = bz


@njit(inline="always")
def _accelerations(F, M, W, mass, Jt, Jz, A, AL, half):
    """Accelerations from the forces; the gyroscopic terms at the angular velocity W + half AL
    (``half`` = dt/2 with the previous AL: the predicted end-of-step velocity, at which the other
    velocity-dependent forces were evaluated too; a lagged W would make the scheme first order)."""
    nb = mass.shape[0]
    for b in range(nb):
        A[b, 0] = F[b, 0] / mass[b]
        A[b, 1] = F[b, 1] / mass[b]
        A[b, 2] = F[b, 2] / mass[b]
        wx = W[b, 0] + half * AL[b, 0]
        wy = W[b, 1] + half * AL[b, 1]
        wz = W[b, 2] + half * AL[b, 2]
        AL[b, 0] = (M[b, 0] + (Jt[b] - Jz[b]) * wy * wz) / Jt[b]
        AL[b, 1] = (M[b, 1] - (Jt[b] - Jz[b]) * wz * wx) / Jt[b]
        AL[b, 2] = M[b, 2] / Jz[b]


@njit(inline="always")
def _linear_coupling(u, uu, ext, W, n, dt, a):
    """Coupling inputs ``uu`` at time s = n dt [s] into the communication step from the coupling's
    expansion ``u`` about the step's start, with the string top's own angle and (predicted) speed.

    The motor side is extrapolated with its speed and the acceleration ``a`` between the last two
    communication points (0 at the first), phi_a = drive_phi + drive_w s +
    a s^2 / 2, the twist is theta = phi_a - phi_top and d = theta - theta0. The torque is linear,
    tau = tau0 + k d + c (theta_dot - theta_dot0); the shortening is expanded to second order,
    c0 + c' d + c'' d^2 / 2, written as its rate's ramp plus the slope times the twist's deviation
    from the ramp's twist, and its rate is the time derivative of that. With zero slopes the torque
    is held and the shortening ramped with its rate, as from a coupling without the expansion.
    The shortening's second order matters: its rate c'(theta) theta_dot carries the string top's
    fast torsional vibration into the axial damper, so its slope has to follow the twist.
    """
    s = n * dt
    dtheta = u[U_DRIVE_PHI] + (u[U_DRIVE_W] + 0.5 * a * s) * s - ext[X_PHI_TOP] - u[U_TWIST]
    drate = u[U_DRIVE_W] + a * s - W[0, 2] - u[U_TWIST_RATE]
    uu[U_TAU] = u[U_TAU] + u[U_STIFFNESS] * dtheta + u[U_DAMPING] * drate
    curv = u[U_SHORT_CURVATURE]
    uu[U_SHORT] = (u[U_SHORT] + u[U_SHORT_RATE] * n * dt + u[U_SHORT_SLOPE] * (dtheta - u[U_TWIST_RATE] * s)
                   + 0.5 * curv * dtheta * dtheta)
    uu[U_SHORT_RATE] = u[U_SHORT_RATE] + u[U_SHORT_SLOPE] * drate + curv * dtheta * (u[U_TWIST_RATE] + drate)


@njit
def advance(P, V, Q, W, ext, FR, mass, Jt, Jz, rA, rB, Ki, Ci, Kg, Cg, cp, prm, u,
            n_sub, mono, mono_prm, out):
    """Advance the drillstring by ``n_sub`` internal steps of prm[P_DT] with inputs ``u``.

    ``mono`` (length 5: motor current, speed, angle, supply voltage, torque on the motor) non-empty means
    the monolithic mode: the DC motor and the flexible coupling are integrated inside the same
    loop (parameters in ``mono_prm``) instead of entering through ``u``.

    Returns 0, or a positive code when the state is no longer finite.
    """
    nb = mass.shape[0]
    ns = nb - 1
    dt = prm[P_DT]
    R = np.empty((nb, 3, 3))
    F = np.empty((nb, 3))
    M = np.empty((nb, 3))
    A = np.zeros((nb, 3))
    AL = np.zeros((nb, 3))  # read as W + 0 * AL by the first _accelerations: never garbage
    loads = np.zeros(6)
    contact = np.zeros((ns, 6))
    en = np.zeros(10)
    ground = np.zeros(3)
    uu = np.empty(N_U)
    for k in range(N_U):
        uu[k] = u[k]
    monolithic = mono.shape[0] > 0
    mp = prm[P_MP]
    kp = prm[P_KP]
    cpl = prm[P_CP]
    zp0 = prm[P_ZP0]
    g = prm[P_G]
    drive_a = 0.0
    if monolithic:
        _mono_inputs(P, V, Q, W, ext, rA, mono, mono_prm, uu)
    else:
        drive_a = partner_acceleration(ext, X_DRIVE_W_LAST, u[U_DRIVE_W], n_sub * dt)
        _linear_coupling(u, uu, ext, W, 0, dt, drive_a)
    _forces(P, V, Q, W, ext, R, F, M, mass, Jt, Jz, rA, rB, Ki, Ci, Kg, Cg, cp, prm, uu,
            ext[X_LOBE], ext[X_PHI_BIT], loads, contact, en, dt, ground)
    _accelerations(F, M, W, mass, Jt, Jz, A, AL, 0.0)
    _add_friction(FR, mass, Jt, Jz, A, AL)  # the friction solved at the end of the last step
    ap = (mp * g + kp * (zp0 - ext[X_ZP]) - cpl * ext[X_VP] + en[0]) / mp
    # Accelerometers read the mean acceleration over the step (an integrate-and-dump anti-alias
    # filter): the chain's kHz modes do not alias into the 1 kHz samples.
    vp_start = ext[X_VP]
    vx_start = V[0, 0]
    for step in range(n_sub):
        # kick (half) and drift
        for b in range(nb):
            for c in range(3):
                V[b, c] += 0.5 * dt * A[b, c]
                W[b, c] += 0.5 * dt * AL[b, c]
                P[b, c] += dt * V[b, c]
            _rotate_quaternion(Q, b, W[b, 0], W[b, 1], W[b, 2], dt)
        ext[X_PHI_TOP] += dt * W[0, 2]
        ext[X_PHI_BIT] += dt * W[ns, 2]
        ext[X_VP] += 0.5 * dt * ap
        ext[X_ZP] += dt * ext[X_VP]
        # cam: moving forward onto the next lobe is always possible; backward only over the cliff top
        if prm[P_CAM_K] > 0.0:
            lam = 2.0 * math.pi / prm[P_CAM_LOBES]
            kgeo = math.floor(ext[X_PHI_BIT] / lam)
            if kgeo > ext[X_LOBE] or prm[P_CAM_H] <= 0.0:  # a flat base has no cliffs to lock against
                ext[X_LOBE] = kgeo
            elif kgeo < ext[X_LOBE]:
                rbz = -rA[ns, 2]
                bz = P[ns, 2] + R[ns, 2, 0] * rA[ns, 0] + R[ns, 2, 2] * rbz
                if prm[P_ZBASE] - bz >= prm[P_CAM_H]:
                    ext[X_LOBE] = kgeo
        # velocity predictor for the dampers and friction at the end of the step
        for b in range(nb):
            for c in range(3):
                V[b, c] += 0.5 * dt * A[b, c]
                W[b, c] += 0.5 * dt * AL[b, c]
        vp_half = ext[X_VP]
        ext[X_VP] += 0.5 * dt * ap
        if monolithic:
            _mono_step(mono, mono_prm, uu, dt)
            _mono_inputs(P, V, Q, W, ext, rA, mono, mono_prm, uu)
        else:
            _linear_coupling(u, uu, ext, W, step + 1, dt, drive_a)
        _forces(P, V, Q, W, ext, R, F, M, mass, Jt, Jz, rA, rB, Ki, Ci, Kg, Cg, cp, prm, uu,
                ext[X_LOBE], ext[X_PHI_BIT], loads, contact, en, dt, ground)
        # undo the predictor, then the closing half kick with the new accelerations
        for b in range(nb):
            for c in range(3):
                V[b, c] -= 0.5 * dt * A[b, c]
                W[b, c] -= 0.5 * dt * AL[b, c]
        _accelerations(F, M, W, mass, Jt, Jz, A, AL, 0.5 * dt)
        ap = (mp * g + kp * (zp0 - ext[X_ZP]) - cpl * ext[X_VP] + en[0]) / mp
        for b in range(nb):
            for c in range(3):
                V[b, c] += 0.5 * dt * A[b, c]
                W[b, c] += 0.5 * dt * AL[b, c]
        _friction(P, V, W, R, mass, Jt, Jz, cp, prm, contact, en, 0.5 * dt, FR, A, AL)
        ext[X_VP] = vp_half + 0.5 * dt * ap
    # outputs
    top_z, top_v = _top_motion(P, V, Q, W, rA)
    out[0] = ext[X_PHI_TOP]
    out[1] = W[0, 2]
    out[2] = top_z
    out[3] = top_v
    out[4] = ext[X_ZP]
    out[5] = ext[X_VP]
    if n_sub > 0:
        out[6] = (ext[X_VP] - vp_start) / (n_sub * dt)
        out[7] = (V[0, 0] - vx_start) / (n_sub * dt)
    else:
        out[6] = ap
        out[7] = A[0, 0]
    for k in range(6):
        out[8 + k] = loads[k]
    out[14] = W[ns, 2]
    out[15] = ext[X_PHI_BIT]
    out[16] = en[3]
    out[17] = en[2]
    out[18] = en[4]
    out[19] = en[5]
    out[20] = en[6]
    ke = 0.5 * mp * ext[X_VP] * ext[X_VP]
    pe = en[1] + 0.5 * kp * (ext[X_ZP] - zp0) ** 2 - mp * g * ext[X_ZP]
    for b in range(nb):
        ke += 0.5 * mass[b] * (V[b, 0] ** 2 + V[b, 1] ** 2 + V[b, 2] ** 2)
        ke += 0.5 * (Jt[b] * (W[b, 0] ** 2 + W[b, 1] ** 2) + Jz[b] * W[b, 2] ** 2)
        pe -= mass[b] * g * P[b, 2]
    out[21] = ke
    out[22] = pe
    for j in range(ns):
        out[N_OUT_SCALAR + 3 * j] = contact[j, 0]
        out[N_OUT_SCALAR + 3 * j + 1] = contact[j, 1]
        out[N_OUT_SCALAR + 3 * j + 2] = contact[j, 2]
    if not (abs(ke) < 1e100 and abs(pe) < 1e100):  # false for NaN as well as for runaway energy
        return 1
    return 0


@njit
def interface_loads(P, V, Q, W, rA, rB, Ki, Ci, out):
    """Efforts (force, moment in the upper body's frame) of every interface into out[j, :6]."""
    nb = P.shape[0]
    R = np.empty((nb, 3, 3))
    F = np.zeros((nb, 3))
    M = np.zeros((nb, 3))
    for b in range(nb):
        _rotation(Q, b, R)
    for j in range(nb - 1):
        _interface(j, j + 1, R, P, V, W, rB[j], rA[j + 1], Ki[j], Ci[j], F, M, out[j], 0, rA[0])


# --- monolithic mode: motor and coupling inside the loop --------------------------------------
# mono_prm layout
(M_R, M_L, M_K, M_J, M_B, M_RATIO, M_ETA, C_CT, C_KSTOP, N_MONO) = range(10)


@njit(inline="always")
def _top_motion(P, V, Q, W, rA):
    """Depth [m] and downward velocity [m/s] of the string's top end point."""
    x = Q[0, 1]
    y = Q[0, 2]
    z = Q[0, 3]
    w = Q[0, 0]
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    rz = rA[0, 2]
    return P[0, 2] + r22 * rz, V[0, 2] + r20 * W[0, 1] * rz - r21 * W[0, 0] * rz


@njit(inline="always")
def _mono_inputs(P, V, Q, W, ext, rA, mono, mp_, uu):
    """Coupling outputs from the motor state and the string top's spin (monolithic mode)."""
    theta = mono[2] - ext[X_PHI_TOP]
    theta_dot = mono[1] - W[0, 2]
    tau = coupling_transmitted_torque(theta, theta_dot, mp_[C_CT], mp_[C_KSTOP])
    uu[U_TAU] = tau
    uu[U_SHORT] = coupling_shortening(theta)
    uu[U_SHORT_RATE] = coupling_shortening_rate(theta, theta_dot)
    mono[4] = -tau  # torque acting on the motor at its flange


@njit(inline="always")
def _mono_step(mono, mp_, uu, h):
    """One step of the DC gear motor with the coupling torque frozen over the step (RK4)."""
    i = mono[0]
    w = mono[1]
    v = mono[3]
    tau = mono[4]
    R = mp_[M_R]
    L = mp_[M_L]
    k = mp_[M_K]
    J = mp_[M_J]
    b = mp_[M_B]
    r = mp_[M_RATIO]
    eta = mp_[M_ETA]
    Jr = J * r * r
    k1i = (v - R * i - k * r * w) / L
    k1w = (eta * r * (k * i - b * r * w) + tau) / Jr
    i2 = i + 0.5 * h * k1i
    w2 = w + 0.5 * h * k1w
    k2i = (v - R * i2 - k * r * w2) / L
    k2w = (eta * r * (k * i2 - b * r * w2) + tau) / Jr
    i3 = i + 0.5 * h * k2i
    w3 = w + 0.5 * h * k2w
    k3i = (v - R * i3 - k * r * w3) / L
    k3w = (eta * r * (k * i3 - b * r * w3) + tau) / Jr
    i4 = i + h * k3i
    w4 = w + h * k3w
    k4i = (v - R * i4 - k * r * w4) / L
    k4w = (eta * r * (k * i4 - b * r * w4) + tau) / Jr
    mono[2] += h / 6.0 * (w + 2.0 * w2 + 2.0 * w3 + w4)
    mono[0] = i + h / 6.0 * (k1i + 2.0 * k2i + 2.0 * k3i + k4i)
    mono[1] = w + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)


# =============================================================================================
# The model object: geometry, derived stiffness, initial state, stepping
# =============================================================================================
_NO_MONO = np.zeros(0)  # the kernel's "coupling mode" marker (read only, shared)


class Drillstring:
    """The lumped-segment drillstring with its platform.

    Parameters
    ----------
    params : dict
        Values for :data:`PARAMETERS` (defaults for the rest). Raises ValueError naming the first
        non-physical one.
    """

    def __init__(self, params: dict | None = None):
        self.p = validate(PARAMETERS, dict(params or {}))
        self._build()
        (self.P, self.V, self.Q, self.W, self.ext), _ = self.static_state()
        self.dt_stable = self.stability_step()
        # The dampers shrink the scheme's stability limit below omega dt = 2.
        shrink = modal.verlet_stability_limit(self.p["damping_ratio"]) / 2.0
        self.dt_max = self.p["max_step"] or STEP_SAFETY * self.dt_stable * shrink
        self.prm[P_DT] = self.dt_max
        self.reset()

    # -- derived quantities -------------------------------------------------------------------
    def _build(self):
        p = self.p
        n = p["n_segments"]
        l = p["length"] / n
        r = 0.5 * p["diameter"]
        A = math.pi * r * r
        I = math.pi * r**4 / 4.0
        m = p["rho"] * A * l
        self.segment_length = l
        self.section = dict(A=A, I=I, J=2.0 * I, m=m)
        nb = n + 1
        self.n_bodies = nb
        mass = np.full(nb, m)
        Jt = np.full(nb, m * (l * l / 12.0 + r * r / 4.0))
        Jz = np.full(nb, 0.5 * m * r * r)
        mb = p["bit_mass"]
        rb, lb = p["bit_radius"], p["bit_length"]
        mass[n] = mb
        if not p["top_clamped"]:
            # The coupling hub rides on the top segment's upper end.
            mh, jh = p["top_mass"], p["top_inertia"]
            Jt[0] = Jt[0] + mh * (0.5 * l) ** 2 * m / (m + mh)
            mass[0] = m + mh
            Jz[0] = Jz[0] + jh
        Jt[n] = mb * (lb * lb / 12.0 + rb * rb / 4.0)
        Jz[n] = 0.5 * mb * rb * rb
        self.mass, self.Jt, self.Jz = mass, Jt, Jz
        # End points in body frames: A = upper end, B = lower end.
        rA = np.zeros((nb, 3))
        rB = np.zeros((nb, 3))
        rA[:n, 2] = -0.5 * l
        rB[:n, 2] = 0.5 * l
        e = p["bit_imbalance"]
        rA[n] = (-e, 0.0, -0.5 * lb)  # the bit's axis is offset by -e from its centre of mass
        rB[n] = (-e, 0.0, 0.5 * lb)
        self.rA, self.rB = rA, rB
        # Interface stiffness (segment-segment over l, last segment-bit over l/2).
        E, G, kap = p["E"], p["G"], p["shear_coefficient"]
        kvec = np.array([kap * G * A, kap * G * A, E * A, E * I, E * I, G * 2.0 * I]) / l
        Ki = np.tile(kvec, (n, 1))
        Ki[n - 1] *= 2.0
        zeta = p["damping_ratio"]
        # Damping c = 2 zeta sqrt(k m_eff), m_eff the reduced mass (inertia) of the two bodies.
        Ci = np.empty_like(Ki)
        for j in range(n):
            mt = mass[j] * mass[j + 1] / (mass[j] + mass[j + 1])
            jt = Jt[j] * Jt[j + 1] / (Jt[j] + Jt[j + 1])
            jz = Jz[j] * Jz[j + 1] / (Jz[j] + Jz[j + 1])
            meff = np.array([mt, mt, mt, jt, jt, jz])
            Ci[j] = 2.0 * zeta * np.sqrt(Ki[j] * meff)
        self.Ki, self.Ci = Ki, Ci
        Kg = 2.0 * kvec
        self.Kg = Kg
        self.Cg = 2.0 * zeta * np.sqrt(Kg * np.array([m, m, m, Jt[0], Jt[0], Jz[0]]))
        # Wall contact parameters per contact point (the lower end of each segment).
        cp = np.zeros((n, 8))
        for j in range(n):
            depth = (j + 1) * l
            if depth <= p["rubber_depth"]:
                cp[j] = (p["rubber_clearance"], p["rubber_contact_radius"], p["rubber_stiffness"],
                         p["rubber_damping"], p["rubber_mu_brk"], p["rubber_mu_c"], p["rubber_v_brk"],
                         p["wall_viscous"])
            else:
                cp[j] = (p["wall_clearance"], r, p["wall_stiffness"], p["wall_damping"],
                         p["wall_mu_brk"], p["wall_mu_c"], p["wall_v_brk"], p["wall_viscous"])
        self.cp = cp
        weight = (mass.sum()) * p["gravity"]
        self.hook_load = weight - p["wob"] if not p["top_clamped"] else 0.0
        prm = np.zeros(N_PRM)
        prm[P_G] = p["gravity"]
        prm[P_T0] = self.hook_load
        prm[P_TOP_CLAMPED] = p["top_clamped"]
        kh = p["holder_stiffness"] or 2.0 * kvec[0]
        prm[P_HOLD_K] = kh
        prm[P_HOLD_C] = 2.0 * zeta * math.sqrt(kh * m)
        prm[P_HOLD_KB] = p["holder_tilt_stiffness"]
        mp, kp = p["platform_mass"], p["platform_stiffness"]
        prm[P_MP], prm[P_KP] = mp, kp
        prm[P_CP] = 2.0 * p["platform_damping_ratio"] * math.sqrt(kp * mp)
        prm[P_ZP0] = -(mp * p["gravity"] + self.hook_load) / kp
        prm[P_CAM_LOBES] = p["cam_lobes"]
        prm[P_CAM_H] = p["cam_step"]
        prm[P_CAM_K] = p["cam_stiffness"]
        prm[P_CAM_C] = p["cam_damping"]
        prm[P_CAM_LOCK] = p["cam_lock_stiffness"]
        prm[P_RF] = 2.0 / 3.0 * rb  # mean friction radius of a flat annulus-free face
        prm[P_BIT_MU_BRK] = p["bit_mu_brk"]
        prm[P_BIT_MU_C] = p["bit_mu_c"]
        prm[P_BIT_V_BRK] = p["bit_v_brk"]
        prm[P_FLUID] = p["fluid_damping"]
        prm[P_FLUID_LAT] = p["fluid_lateral_damping"]
        prm[P_IMB] = e
        prm[P_KAX] = p["coupling_axial_stiffness"]
        prm[P_CAX] = p["coupling_axial_damping"]
        prm[P_DT] = 1e-6
        self.prm = prm

    def stability_step(self) -> float:
        """Velocity-Verlet stability limit 2/omega_max [s] of the model linearised at its state.

        The highest mode is the chain's axial / shear-rotation mode; the contact penalties and the
        holder spring are included in the linearisation when they are engaged.
        """
        w_max = modal.natural_modes(self)["omega_max"]
        w_max = max(w_max, math.sqrt(self.p["wall_stiffness"] / self.mass[0]),
                    math.sqrt(self.p["rubber_stiffness"] / self.mass[0]),
                    math.sqrt(self.p["platform_stiffness"] / self.p["platform_mass"]))
        return 2.0 / w_max

    # -- state --------------------------------------------------------------------------------
    def static_state(self):
        """Straight string in static axial equilibrium under gravity, hook load and WOB.

        Returns (P, V, Q, W, ext) and the interface tensions [N] (top to bottom).
        """
        p = self.p
        n, l, g = p["n_segments"], self.segment_length, p["gravity"]
        nb = self.n_bodies
        P = np.zeros((nb, 3))
        V = np.zeros((nb, 3))
        Q = np.zeros((nb, 4))
        Q[:, 0] = 1.0
        W = np.zeros((nb, 3))
        tension = np.empty(n)
        top_force = self.hook_load if not p["top_clamped"] else 0.0
        # Top end position: at 0, or held by the clamp spring under the whole weight.
        if p["top_clamped"]:
            t_top = self.mass.sum() * g - (p["wob"] if p["cam_stiffness"] > 0 else 0.0)
            z_top = t_top / self.Kg[2]
        else:
            t_top = top_force
            z_top = 0.0
        # Chain the bodies down from the top end along the initial centre line: straight, or the
        # half-sine bow x(s) = a sin(pi s / L) of the lateral disturbance (segments tilted along
        # its slope, so that the disturbance is pure bending, not shear).
        a = p["lateral_disturbance"]
        length = p["length"]
        t = t_top
        end = np.array([0.0, 0.0, z_top])
        for j in range(n):
            s_mid = (j + 0.5) * l
            theta = math.atan(a * math.pi / length * math.cos(math.pi * s_mid / length))
            axis = np.array([math.sin(theta), 0.0, math.cos(theta)])
            Q[j] = (math.cos(0.5 * theta), 0.0, math.sin(0.5 * theta), 0.0)
            t -= self.mass[j] * g
            tension[j] = t
            P[j] = end + 0.5 * l * axis
            end = P[j] + 0.5 * l * axis + np.array([0.0, 0.0, t / self.Ki[j, 2]])
        # the bit hangs from the last segment's end (the joint elongation included above)
        P[n] = end + np.array([p["bit_imbalance"], 0.0, 0.5 * p["bit_length"]])
        ext = np.zeros(N_EXTRA)
        ext[X_PHI_BIT] = p["cam_phase"]
        lam = 2.0 * math.pi / p["cam_lobes"]
        ext[X_LOBE] = math.floor(p["cam_phase"] / lam)
        # Base reference such that the static contact carries the WOB.
        z_bottom = P[n, 2] + 0.5 * p["bit_length"]
        floor = p["cam_step"] / lam * (p["cam_phase"] - ext[X_LOBE] * lam)
        pen = p["wob"] / p["cam_stiffness"] if p["cam_stiffness"] > 0 else 0.0
        self.prm[P_ZBASE] = z_bottom + floor - pen
        return (P, V, Q, W, ext), tension

    def reset(self):
        """Back to the static operating point at t = 0."""
        (self.P, self.V, self.Q, self.W, self.ext), self.static_tension = self.static_state()
        self.FR = np.zeros((self.n_bodies, 6))  # friction efforts solved at the end of the last step
        self.out = np.zeros(N_OUT)
        self.time = 0.0
        self.step(np.zeros(N_U), 0.0)

    def get_state(self):
        """A copy of the full internal state (for FMU state save/restore)."""
        return (self.P.copy(), self.V.copy(), self.Q.copy(), self.W.copy(), self.ext.copy(), self.FR.copy(),
                self.out.copy(), self.time)

    def set_state(self, state):
        P, V, Q, W, ext, FR, out, time = state
        self.FR[...] = FR
        self.P[...] = P
        self.V[...] = V
        self.Q[...] = Q
        self.W[...] = W
        self.ext[...] = ext
        self.out[...] = out
        self.time = float(time)

    def substeps(self, h: float) -> int:
        """Internal steps per communication step ``h`` (the internal step divides h exactly)."""
        return max(1, math.ceil(h / self.dt_max - 1e-9))

    def step(self, u, h: float, mono=None, mono_prm=None) -> None:
        """Advance by ``h`` [s] with the coupling inputs ``u`` (see N_U: torque, shortening, its rate
        and the coupling's linearisation; the first three alone hold the torque over the step).

        Raises
        ------
        FloatingPointError
            When the state diverged, naming the time and the variable.
        """
        u = np.asarray(u, dtype=float)
        if u.shape == (N_U_HELD,):  # no linearisation: the torque held over the step
            u = np.concatenate((u, np.zeros(N_U - N_U_HELD)))
        if u.shape != (N_U,):
            raise ValueError(f"inputs must be {N_U_HELD} values (top.tau, top.shortening, top.shortening_rate) "
                             f"or {N_U} (the drillstring's input ports, with the coupling's linearisation)")
        n_sub = self.substeps(h) if h > 0 else 0
        prm = self.prm
        if n_sub:
            prm[P_DT] = h / n_sub  # an internal step that divides h: outputs on the grid t0 + k h
        if mono is None:
            mono = mono_prm = _NO_MONO
        code = advance(self.P, self.V, self.Q, self.W, self.ext, self.FR, self.mass, self.Jt, self.Jz,
                       self.rA, self.rB, self.Ki, self.Ci, self.Kg, self.Cg, self.cp, prm,
                       u, n_sub, mono,
                       mono_prm, self.out)
        if h > 0:
            self.time += h
        if code:  # the kernel's energy sums see any non-finite position, velocity or rotation
            raise FloatingPointError(f"drillstring state diverged at t = {self.time:.6g} s: {self._diverged_variable()}")

    def _diverged_variable(self) -> str:
        """The first state variable that is not finite, or the runaway energy, named for a user."""
        n = self.n_bodies - 1
        body = lambda b: "bit" if b == n else f"segment[{b}]"  # noqa: E731
        for arr, what, axes in ((self.P, "position", "xyz"), (self.V, "velocity", "xyz"),
                                (self.W, "angular velocity", "xyz"), (self.Q, "orientation quaternion", "wxyz")):
            bad = np.argwhere(~np.isfinite(arr))
            if bad.size:
                b, c = bad[0]
                return f"{body(b)} {what} {axes[c]} is {arr[b, c]}"
        for i, name in enumerate(("platform position", "platform velocity", "top spin angle", "bit spin angle")):
            if not math.isfinite(self.ext[i]):
                return f"{name} is {self.ext[i]}"
        ke = self.out[OUT["energy.kinetic"]]
        b = int(np.argmax(self.mass * (self.V ** 2).sum(axis=1)))
        return f"kinetic energy ran away to {ke:.3g} J (largest: {body(b)} velocity {np.abs(self.V[b]).max():.3g} m/s)"

    def interface_efforts(self) -> np.ndarray:
        """Efforts of all interfaces, shape (n_segments, 6): shear x, shear y, axial (tension +) [N],
        bending x, bending y, torque [N.m] in the upper body's frame; the last row is the bit joint."""
        out = np.zeros((self.n_bodies - 1, 6))
        interface_loads(self.P, self.V, self.Q, self.W, self.rA, self.rB, self.Ki, self.Ci, out)
        return out

    def output(self, name: str) -> float:
        return float(self.out[OUT[name]])

    def energy(self) -> float:
        """Total mechanical energy [J]: kinetic + gravity + springs + contacts + platform."""
        return float(self.out[OUT["energy.kinetic"]] + self.out[OUT["energy.potential"]])


_DRILLSTRING_OUTPUTS = {
    "top.phi": ("rad", "string top angle"),
    "top.w": ("rad/s", "string top angular speed (the rotary speed measurement)"),
    "top.z": ("m", "string top depth from the static operating point"),
    "top.v": ("m/s", "string top axial velocity (down)"),
    "platform.z": ("m", "platform displacement from its static position (down)"),
    "platform.v": ("m/s", "platform velocity (down)"),
    "platform.a": ("m/s2", "platform axial acceleration (down), mean over the step: the rig-floor accelerometer"),
    "top.a_lat": ("m/s2", "lateral acceleration of the top segment along the rig's x axis, mean over the step (rotary-table accelerometer)"),
    "bit_joint.Fx": ("N", "bit joint shear force, string-fixed x"),
    "bit_joint.Fy": ("N", "bit joint shear force, string-fixed y"),
    "bit_joint.Fz": ("N", "bit joint axial force, tension positive"),
    "bit_joint.Mx": ("N.m", "bit joint bending moment about string-fixed x"),
    "bit_joint.My": ("N.m", "bit joint bending moment about string-fixed y"),
    "bit_joint.Mz": ("N.m", "bit joint torque about the string axis"),
    "bit.w": ("rad/s", "downhole truth: bit angular speed"),
    "bit.phi": ("rad", "downhole truth: bit angle"),
    "bit.z": ("m", "downhole truth: height of the bit's bottom above the base reference"),
    "bit.contact_force": ("N", "downhole truth: bit-base contact force (the dynamic weight on bit)"),
    "bit.x": ("m", "downhole truth: lateral position of the bit's axis, x"),
    "bit.y": ("m", "downhole truth: lateral position of the bit's axis, y"),
    "bit.locked": ("1", "downhole truth: 1 while the bit is locked against a cam cliff face (the stick phase), else 0"),
    "energy.kinetic": ("J", "kinetic energy of string, bit and platform"),
    "energy.potential": ("J", "potential energy: gravity, springs, contact penalties, preload"),
}
_SEGMENT_OUTPUTS = {
    "x": ("m", "downhole truth: lateral x of segment {j}'s lower end (0 beyond n_segments)"),
    "y": ("m", "downhole truth: lateral y of segment {j}'s lower end (0 beyond n_segments)"),
    "wall_force": ("N", "downhole truth: wall contact force at segment {j}'s lower end (0 beyond n_segments)"),
}


def _drillstring_ports() -> tuple[Port, ...]:
    """Inputs, then outputs in the order of the kernel's output vector (so no copy is needed)."""
    ports = [
        Port("top.tau", INPUT, "N.m", "torque acting on the string top about the vertical (clockwise positive)"),
        Port("top.shortening", INPUT, "m", "axial shortening of the coupling between platform and string top"),
        Port("top.shortening_rate", INPUT, "m/s", "rate of the coupling's axial shortening (flow source), also used to follow it through a step"),
        # the coupling's linearisation: 0 slopes (the start values) hold top.tau over the step
        Port("top.stiffness", INPUT, "N.m/rad", "coupling stiffness d top.tau / d twist at the communication point "
             "(0: torque held over the step)"),
        Port("top.damping", INPUT, "N.m.s/rad", "coupling damping d top.tau / d twist rate at the communication point"),
        Port("top.shortening_slope", INPUT, "m/rad", "d top.shortening / d twist at the communication point"),
        Port("top.shortening_curvature", INPUT, "m/rad2", "d2 top.shortening / d twist2 at the communication point"),
        Port("top.twist", INPUT, "rad", "coupling twist at the communication point (motor-side angle - top angle)"),
        Port("top.twist_rate", INPUT, "rad/s", "coupling twist rate at the communication point"),
        Port("top.drive_phi", INPUT, "rad", "motor-side flange angle at the communication point, extrapolated "
             "with top.drive_w and its change since the last communication point through the step"),
        Port("top.drive_w", INPUT, "rad/s", "motor-side flange speed at the communication point"),
    ]
    ports += [Port(name, OUTPUT, *_DRILLSTRING_OUTPUTS[name]) for name in OUT_NAMES]
    for j in range(1, MAX_SEGMENTS + 1):
        ports += [Port(f"segment[{j}].{field}", OUTPUT, unit, text.format(j=j))
                  for field, (unit, text) in _SEGMENT_OUTPUTS.items()]
    return tuple(ports)


COMPONENT = Component(
    "Drillstring",
    "drillstring",
    "Lumped-segment 3D bond-graph drillstring (Newton-Euler, body-fixed frames) with platform, "
    "wellbore contact with Stribeck friction, rubber-skinned holder region and cam bit (chatter mechanism)",
    _drillstring_ports(),
    PARAMETERS,
)
