"""Linearisation of the drillstring about its static state: natural modes and the step they allow.

The lumped model's natural frequencies come from the stiffness matrix obtained by central finite
differences of the kernel's own forces (so the check against :mod:`.rod_theory` exercises the code
that runs), with body translations and body-frame rotation vectors as coordinates. The
Drillstring FMU calls this at initialisation to choose its internal step, so it needs numpy only.
"""

from __future__ import annotations

import math

import numpy as np

from .drillstring_kernels import N_U, State, forces, new_work, rotate_quaternion
from .drillstring_layout import Layout


def _forces(string: Layout, P, Q, ext):
    """Forces and moments on every body at rest in the configuration (P, Q), shape (6 nb,)."""
    nb = len(string.mass)
    zeros = np.zeros((nb, 3))
    _, F, M, *_ = work = new_work(nb)
    forces((P, zeros, Q, zeros, ext, np.zeros((nb, 6))), tuple(string), work, np.zeros(N_U))
    return np.concatenate([F, M], axis=1).ravel()


def linearise(string: Layout, state: State, eps: float = 1e-7):
    """Stiffness and mass matrices of the string laid out as ``string`` about the configuration of ``state``.

    Returns
    -------
    K, Mass : ndarray, shape (6 nb, 6 nb)
        Coordinates per body: x, y, z translation [m], then rotation vector in the body frame [rad].
    """
    nb = len(string.mass)
    n = 6 * nb
    K = np.zeros((n, n))
    for b in range(nb):
        for c in range(6):
            Pp, Pm = state.P.copy(), state.P.copy()
            Qp, Qm = state.Q.copy(), state.Q.copy()
            if c < 3:
                Pp[b, c] += eps
                Pm[b, c] -= eps
            else:
                w = np.zeros(3)
                w[c - 3] = 1.0
                rotate_quaternion(Qp, b, w[0], w[1], w[2], eps)
                rotate_quaternion(Qm, b, w[0], w[1], w[2], -eps)
            K[:, 6 * b + c] = -(_forces(string, Pp, Qp, state.ext) - _forces(string, Pm, Qm, state.ext)) / (2 * eps)
    K = 0.5 * (K + K.T)
    diag = np.stack([string.mass, string.mass, string.mass, string.Jt, string.Jt, string.Jz], axis=1)
    return K, np.diag(diag.ravel())


def natural_modes(string: Layout, state: State):
    """Natural frequencies [Hz] and mode families of the string linearised about ``state``.

    Returns
    -------
    dict
        ``axial``, ``torsional``, ``bending`` : ascending frequencies [Hz] of the modes whose
        kinetic energy is dominated by axial translation, spin, or lateral motion and tilt.
        ``omega_max`` : highest circular frequency [rad/s].
    """
    K, M = linearise(string, state)
    minv = 1.0 / np.sqrt(np.diag(M))
    A = K * minv[:, None] * minv[None, :]
    w2, vec = np.linalg.eigh(A)
    x = vec * minv[:, None]  # physical mode shapes
    m = np.diag(M)
    families = {"axial": [], "torsional": [], "bending": []}
    for k in range(len(w2)):
        if w2[k] <= 1e-6:
            continue
        ke = m * x[:, k] ** 2
        per = ke.reshape(-1, 6).sum(axis=0)
        f = math.sqrt(w2[k]) / (2 * math.pi)
        share_axial = per[2] / per.sum()
        share_tors = per[5] / per.sum()
        if share_axial > 0.5:
            families["axial"].append(f)
        elif share_tors > 0.5:
            families["torsional"].append(f)
        else:
            families["bending"].append(f)
    out = {k: np.array(sorted(v)) for k, v in families.items()}
    out["omega_max"] = math.sqrt(max(w2.max(), 0.0))
    return out


def verlet_stability_limit(zeta: float) -> float:
    """Largest stable omega h of the kernel's kick-drift-kick scheme for x'' = -w^2 x - 2 zeta w x'.

    The dampers see the predicted end-of-step velocity, so damping shrinks the limit below the
    undamped 2 (1.64 at zeta = 0.1, 1.13 at 0.3). Found by bisection on the spectral radius of the
    scheme's amplification matrix over (x, v, a).
    """

    def radius(wh):
        amp = np.zeros((3, 3))
        for k in range(3):
            x, v, a = np.eye(3)[k]
            vh = v + 0.5 * wh * a
            x1 = x + wh * vh
            a1 = -x1 - 2.0 * zeta * (vh + 0.5 * wh * a)
            amp[:, k] = (x1, vh + 0.5 * wh * a1, a1)
        return np.abs(np.linalg.eigvals(amp)).max()

    lo, hi = 0.0, 2.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid) <= 1.0 + 1e-12 else (lo, mid)
    return lo
