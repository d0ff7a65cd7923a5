"""The drillstring's numba kernels: forces on all bodies, the time integration, the interface loads.

Integration: velocity-Verlet (kick-drift-kick) with quaternion exponential updates at a fixed
internal step chosen from the highest natural frequency of the chain. Velocity-dependent forces
(dampers, gyroscopic terms) are evaluated at the predicted end-of-step velocity. Friction (Eq. 1 at
the wall, the rubber skin, the bit face and the cam face) is solved after the closing half kick by
backward Euler over that half step, with the contact point's exact mobility, and kept for the
opening half kick of the next step: a trapezoidal rule whose stiff end is implicit, stable however
steep the regularised law is near zero slip, with the creep speed of Eq. 1 itself whatever the step
(the regularisation's time constant is shorter than the internal step), and second order where
friction is smooth.

Deflections are computed from positions and orientations, never integrated from relative
velocities (no drift in the spinning frame). The top of the first segment is held laterally by the
coupling holder; its axial motion and spin are driven by the flexible coupling through the inputs
(the drillstring's ports ``top.*``); the platform is a mass on its supports, loaded by the
coupling's axial force.

The kernels take their arrays grouped in three tuples: the :class:`State` they advance, the string's
:class:`~.drillstring_layout.Layout` and the work arrays of :func:`new_work`, each unpacked in the
kernel in its fields' order. Plain tuples, not the named ones: numba's dispatcher knows a named
tuple by its class's name and fields (numba PR #6145), so with the FMU's copy of this package
loaded in the same process (a co-simulation beside the monolithic reference) every call of the
other copy's kernels took numba's slow typing path (about 200 us a call).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .jit import njit
from .coupling import coupling_shortening, coupling_shortening_rate, coupling_transmitted_torque, partner_acceleration
from .drillstring_layout import (
    CP_C, CP_CLEARANCE, CP_K, CP_MU_BRK, CP_MU_C, CP_RADIUS, CP_V_BRK, CP_VISC, MAX_SEGMENTS, P_BIT_MU_BRK,
    P_BIT_MU_C, P_BIT_V_BRK, P_CAM_C, P_CAM_H, P_CAM_K, P_CAM_LOBES, P_CAM_LOCK, P_CAX, P_CP, P_DT, P_FLUID,
    P_FLUID_LAT, P_G, P_HOLD_C, P_HOLD_K, P_HOLD_KB, P_KAX, P_KP, P_MP, P_RF, P_T0, P_TOP_CLAMPED, P_ZBASE, P_ZP0,
)
from .friction import implicit_friction
from .motor import motor_advance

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

# --- what the force evaluation reports besides the forces (new_work's en) -----------------------
# the coupling's axial tension on the string top [N], the elastic energy [J], the bit-base contact
# force (WOB) [N], the bit's height above the base reference [m], the bit bottom's position x, y [m],
# 1 while the bit is locked against a cliff face, that face's normal force [N], the bit bottom's z [m]
(E_TENSION, E_SPRING, E_WOB, E_HEIGHT, E_BIT_X, E_BIT_Y, E_LOCKED, E_FACE_NORMAL, E_BIT_Z, N_EN) = range(10)

# --- monolithic mode: motor and coupling inside the loop ----------------------------------------
# motor state: armature current [A], flange speed [rad/s] and angle [rad] (motor.motor_advance's
# state), supply voltage [V], torque on the motor at its flange [N.m]
MONO_I, MONO_W, MONO_PHI, MONO_V, MONO_TAU, N_MONO_STATE = range(6)
# parameters: the motor's (R, L, k, J, b, ratio, eta, motor.PARAMETERS' order), the coupling's c_t, k_stop
(M_R, M_L, M_K, M_J, M_B, M_RATIO, M_ETA, C_CT, C_KSTOP, N_MONO) = range(10)
MOTOR_LAW = ("R", "L", "k", "J", "b", "ratio", "eta")  # motor.motor_advance's parameters, in its order


def monolithic_parameters(motor: dict, coupling: dict) -> np.ndarray:
    """The monolithic mode's parameter vector from validated motor and coupling parameters."""
    out = np.zeros(N_MONO)
    out[M_R:M_ETA + 1] = [motor[k] for k in MOTOR_LAW]
    out[C_CT], out[C_KSTOP] = coupling["c_t"], coupling["k_stop"]
    return out


class State(NamedTuple):
    """What the kernels advance, ``nb`` bodies (the segments top down, then the bit); they take it
    as a plain tuple."""

    P: np.ndarray  #: (nb, 3) centre of mass, global [m]
    V: np.ndarray  #: (nb, 3) velocity of the centre of mass, global [m/s]
    Q: np.ndarray  #: (nb, 4) orientation, unit quaternion (w, x, y, z) body -> global
    W: np.ndarray  #: (nb, 3) angular velocity in the body frame [rad/s]
    ext: np.ndarray  #: (N_EXTRA,) platform, spin angles, cam lobe, coupling memory (X_*)
    FR: np.ndarray  #: (nb, 6) friction force [N] and body-frame moment [N.m] solved at the end of the last step


@njit
def new_work(nb):
    """The zeroed arrays a step fills, for ``nb`` bodies (``en``'s tension stays 0 with the top
    clamped; every other entry is written before it is read):

    R (nb, 3, 3) rotation matrices body -> global; F (nb, 3) force, global [N]; M (nb, 3) moment,
    body frame [N.m]; A (nb, 3) acceleration [m/s2]; AL (nb, 3) angular acceleration, body frame
    [rad/s2]; loads (6,) the bit joint's efforts (as :func:`interface_loads`); contact (nb - 1, 6)
    per contact point: lateral x, y [m], wall force [N], contact point x, y, z [m]; en (N_EN,)
    the force evaluation's other results (E_*); uu (N_U,) the coupling inputs at the internal step.
    """
    return (np.zeros((nb, 3, 3)), np.zeros((nb, 3)), np.zeros((nb, 3)), np.zeros((nb, 3)), np.zeros((nb, 3)),
            np.zeros(6), np.zeros((nb - 1, 6)), np.zeros(N_EN), np.zeros(N_U))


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
def rotate_quaternion(Q, b, wx, wy, wz, h):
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
def _interface(a, b, R, P, V, W, ra, rb, K, C, F, M, loads, k_load):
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
        pBx = 0.0; pBy = 0.0; pBz = 0.0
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
def _friction(s, string, w, h):
    """All friction (wall, rubber skin, bit face, cam face), implicit in the end-of-step velocity.

    Called after the closing half kick of the other forces: each contact's friction is solved by
    backward Euler over that half step h = dt/2 (contacts one after the other, on the velocities
    the previous ones left), applied to V and W, and kept in FR for the opening half kick of the
    next step. Friction thus enters the velocity update as a trapezoidal rule whose stiff end is
    implicit: stable however steep the regularised law is, and second order where it is smooth.
    """
    P, V, Q, W, ext, FR = s
    mass, Jt, Jz, rA, rB, Ki, Ci, Kg, Cg, cp, prm = string
    R, F, M, A, AL, loads, contact, en, uu = w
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
                        fn, cp[j, CP_MU_BRK], cp[j, CP_MU_C], cp[j, CP_V_BRK], cp[j, CP_VISC], h, FR)
    bit = ns
    wob = en[E_WOB]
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
        bx = en[E_BIT_X]
        by = en[E_BIT_Y]
        bz = en[E_BIT_Z]
        vx, vy, vz, _, _, _ = _point_velocity(bit, R, P, V, W, bx, by, bz)
        _point_friction(bit, R, P, V, W, mass, Jt, Jz, bx, by, bz, vx, vy, 0.0, wob,
                        prm[P_BIT_MU_BRK], prm[P_BIT_MU_C], prm[P_BIT_V_BRK], 0.0, h, FR)
    nface = en[E_FACE_NORMAL]
    if nface > 0.0:
        # the locked cam face against the bit's axial motion
        bx = en[E_BIT_X]
        by = en[E_BIT_Y]
        bz = en[E_BIT_Z]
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
def forces(s, string, w, u):
    """All forces on all bodies of the state ``s`` with the coupling inputs ``u`` (N_U), into the
    work arrays ``w``: rotations, forces and moments, the bit joint's loads, the contact points and
    what :data:`E_TENSION` and the rest name."""
    P, V, Q, W, ext, FR = s
    mass, Jt, Jz, rA, rB, Ki, Ci, Kg, Cg, cp, prm = string
    R, F, M, A, AL, loads, contact_out, energies, uu = w
    lobe, phi_bit = ext[X_LOBE], ext[X_PHI_BIT]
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
                               loads, 0 if j == ns - 1 else -1)
    # Top boundary.
    if prm[P_TOP_CLAMPED] > 0.5:
        e_spring += _interface(-1, 0, R, P, V, W, rA[0], rA[0], Kg, Cg, F, M, loads, -1)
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
        energies[E_TENSION] = tension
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
        rz = rB[j, 2]
        px = P[j, 0] + R[j, 0, 2] * rz
        py = P[j, 1] + R[j, 1, 2] * rz
        pz = P[j, 2] + R[j, 2, 2] * rz
        contact_out[j, 0] = px
        contact_out[j, 1] = py
        contact_out[j, 2] = 0.0
        k = cp[j, CP_K]
        if k <= 0.0:
            continue
        e = math.sqrt(px * px + py * py)
        delta = e - cp[j, CP_CLEARANCE]
        if delta <= 0.0:
            continue
        nx = px / e
        ny = py / e
        vpx, vpy, vpz, wgx, wgy, wgz = _point_velocity(j, R, P, V, W, px, py, pz)
        ddelta = vpx * nx + vpy * ny
        fn = k * delta + cp[j, CP_C] * ddelta
        e_spring += 0.5 * k * delta * delta
        if fn <= 0.0:
            continue
        # the normal force acts at the contact point on the string's surface; its friction is
        # solved implicitly after the velocity update (_friction), from the point recorded here
        rc = cp[j, CP_RADIUS]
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
    energies[E_LOCKED] = 0.0
    energies[E_FACE_NORMAL] = 0.0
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
            energies[E_LOCKED] = 1.0
            # unilateral: the face pushes the bit forward, never pulls it back
            tlock = max(0.0, -klock * psi - 2.0 * 0.05 * math.sqrt(klock * Jz[bit]) * spin)
            tz = tlock
            e_spring += 0.5 * klock * psi * psi
            # the face's normal force (its friction against the bit's axial motion: _friction)
            energies[E_FACE_NORMAL] = tlock / prm[P_RF]
        if wob > 0.0:
            _point_force(bit, R, P, bx, by, bz, 0.0, 0.0, -wob, F, M)
        M[bit, 2] += tz
    M[bit, 2] -= prm[P_FLUID] * spin
    energies[E_SPRING] = e_spring
    energies[E_WOB] = wob
    energies[E_HEIGHT] = height
    energies[E_BIT_X] = bx
    energies[E_BIT_Y] = by
    energies[E_BIT_Z] = bz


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
def advance(s, string, u, n_sub, mono, mono_prm, out):
    """Advance the state ``s`` of the string laid out as ``string`` by ``n_sub`` internal
    steps of prm[P_DT] with the inputs ``u`` (N_U), and write the outputs (OUT_NAMES, then the
    contact points') into ``out`` (N_OUT).

    ``mono`` (N_MONO_STATE: MONO_I and the rest) non-empty means the monolithic mode: the DC motor
    and the flexible coupling are integrated inside the same loop (parameters ``mono_prm``, N_MONO)
    instead of entering through ``u``.

    Returns 0, or a positive code when the state is no longer finite.
    """
    P, V, Q, W, ext, FR = s
    mass, Jt, Jz, rA, rB, Ki, Ci, Kg, Cg, cp, prm = string
    nb = mass.shape[0]
    ns = nb - 1
    dt = prm[P_DT]
    w = new_work(nb)  # AL is read as W + 0 * AL by the first _accelerations: never garbage
    R, F, M, A, AL, loads, contact, en, uu = w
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
        _mono_inputs(ext, W, mono, mono_prm, uu)
    else:
        drive_a = partner_acceleration(ext, X_DRIVE_W_LAST, u[U_DRIVE_W], n_sub * dt)
        _linear_coupling(u, uu, ext, W, 0, dt, drive_a)
    forces(s, string, w, uu)
    _accelerations(F, M, W, mass, Jt, Jz, A, AL, 0.0)
    _add_friction(FR, mass, Jt, Jz, A, AL)  # the friction solved at the end of the last step
    ap = (mp * g + kp * (zp0 - ext[X_ZP]) - cpl * ext[X_VP] + en[E_TENSION]) / mp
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
            rotate_quaternion(Q, b, W[b, 0], W[b, 1], W[b, 2], dt)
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
            _mono_step(mono, mono_prm, dt)
            _mono_inputs(ext, W, mono, mono_prm, uu)
        else:
            _linear_coupling(u, uu, ext, W, step + 1, dt, drive_a)
        forces(s, string, w, uu)
        # undo the predictor, then the closing half kick with the new accelerations
        for b in range(nb):
            for c in range(3):
                V[b, c] -= 0.5 * dt * A[b, c]
                W[b, c] -= 0.5 * dt * AL[b, c]
        _accelerations(F, M, W, mass, Jt, Jz, A, AL, 0.5 * dt)
        ap = (mp * g + kp * (zp0 - ext[X_ZP]) - cpl * ext[X_VP] + en[E_TENSION]) / mp
        for b in range(nb):
            for c in range(3):
                V[b, c] += 0.5 * dt * A[b, c]
                W[b, c] += 0.5 * dt * AL[b, c]
        _friction(s, string, w, 0.5 * dt)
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
    out[16] = en[E_HEIGHT]
    out[17] = en[E_WOB]
    out[18] = en[E_BIT_X]
    out[19] = en[E_BIT_Y]
    out[20] = en[E_LOCKED]
    ke = 0.5 * mp * ext[X_VP] * ext[X_VP]
    pe = en[E_SPRING] + 0.5 * kp * (ext[X_ZP] - zp0) ** 2 - mp * g * ext[X_ZP]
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
def interface_loads(s, string, out):
    """Efforts (force, moment in the upper body's frame) of every interface of the state ``s``
    into out[j, :6]."""
    P, V, Q, W, ext, FR = s
    mass, Jt, Jz, rA, rB, Ki, Ci, Kg, Cg, cp, prm = string
    nb = P.shape[0]
    R = np.empty((nb, 3, 3))
    F = np.zeros((nb, 3))
    M = np.zeros((nb, 3))
    for b in range(nb):
        _rotation(Q, b, R)
    for j in range(nb - 1):
        _interface(j, j + 1, R, P, V, W, rB[j], rA[j + 1], Ki[j], Ci[j], F, M, out[j], 0)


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
def _mono_inputs(ext, W, mono, mono_prm, uu):
    """Coupling outputs from the motor state and the string top's spin (monolithic mode)."""
    theta = mono[MONO_PHI] - ext[X_PHI_TOP]
    theta_dot = mono[MONO_W] - W[0, 2]
    tau = coupling_transmitted_torque(theta, theta_dot, mono_prm[C_CT], mono_prm[C_KSTOP])
    uu[U_TAU] = tau
    uu[U_SHORT] = coupling_shortening(theta)
    uu[U_SHORT_RATE] = coupling_shortening_rate(theta, theta_dot)
    mono[MONO_TAU] = -tau  # torque acting on the motor at its flange


@njit(inline="always")
def _mono_step(mono, mono_prm, h):
    """One RK4 step of the DC gear motor, the motor FMU's own law, with the coupling torque frozen over it."""
    motor_advance(mono, mono[MONO_V], mono[MONO_TAU], h, 1, mono_prm[M_R], mono_prm[M_L], mono_prm[M_K],
                  mono_prm[M_J], mono_prm[M_B], mono_prm[M_RATIO], mono_prm[M_ETA])
