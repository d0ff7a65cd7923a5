"""The planes of the critical-plane search and the maps onto them (Code_Aster R7.04.04).

A plane is given by the spherical angles (gamma, phi) of its normal n, with the in-plane basis (u, v) of
:func:`plane_basis`; :func:`hemisphere_grid` gives the 209 normals searched first and
:func:`refinement_patch` the normals around a worst plane at each of :data:`REFINEMENT_STEPS_DEG`.
:func:`plane_operators` maps a Voigt stress vector ``(xx, yy, zz, xy, xz, yz)`` (Pa) to the shear
(tau_u, tau_v) and normal stress on each plane.
"""

from __future__ import annotations

import numpy as np

#: Normals per ring of the hemisphere grid, gamma = 0, 10, ..., 170 deg (R7.04.04).
RING_COUNTS = (1, 3, 6, 9, 12, 14, 16, 17, 18, 18, 18, 17, 16, 14, 12, 9, 6, 3)

#: Angular steps (deg) of the four successive refinements around a worst plane.
REFINEMENT_STEPS_DEG = (2.0, 1.0, 0.5, 0.25)


def plane_basis(gamma, phi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normal n and in-plane basis (u, v) of planes given by their spherical angles.

    n = (sin g cos f, sin g sin f, cos g), u = (-sin f, cos f, 0),
    v = (-cos g cos f, -cos g sin f, sin g)  (Code_Aster R7.04.04).

    Parameters
    ----------
    gamma, phi : array_like, shape (P,)
        Angles (rad).

    Returns
    -------
    n, u, v : ndarray, shape (P, 3)
    """
    g = np.atleast_1d(np.asarray(gamma, dtype=float))
    f = np.atleast_1d(np.asarray(phi, dtype=float))
    sg, cg, sf, cf = np.sin(g), np.cos(g), np.sin(f), np.cos(f)
    n = np.column_stack([sg * cf, sg * sf, cg])
    u = np.column_stack([-sf, cf, np.zeros_like(f)])
    v = np.column_stack([-cg * cf, -cg * sf, sg])
    return n, u, v


def hemisphere_grid() -> tuple[np.ndarray, np.ndarray]:
    """The 209 (gamma, phi) pairs of the Code_Aster hemisphere grid, in rad."""
    gammas, phis = [], []
    for ring, count in enumerate(RING_COUNTS):
        dphi = np.pi / count
        gammas.append(np.full(count, np.radians(10.0 * ring)))
        phis.append(dphi / 2.0 + dphi * np.arange(count))
    return np.concatenate(gammas), np.concatenate(phis)


def plane_operators(n, u, v) -> np.ndarray:
    """Linear maps from a Voigt stress vector to (tau_u, tau_v, sigma_n) on each plane.

    Parameters
    ----------
    n, u, v : ndarray, shape (P, 3)

    Returns
    -------
    ndarray, shape (P, 3, 6)
        ``ops[p, 0] @ s = u.sigma.n``, ``ops[p, 1] @ s = v.sigma.n``, ``ops[p, 2] @ s = n.sigma.n``.
    """

    def row(a, b):
        return np.column_stack(
            [
                a[:, 0] * b[:, 0],
                a[:, 1] * b[:, 1],
                a[:, 2] * b[:, 2],
                a[:, 0] * b[:, 1] + a[:, 1] * b[:, 0],
                a[:, 0] * b[:, 2] + a[:, 2] * b[:, 0],
                a[:, 1] * b[:, 2] + a[:, 2] * b[:, 1],
            ]
        )

    return np.ascontiguousarray(np.stack([row(u, n), row(v, n), row(n, n)], axis=1))


def refinement_patch(gamma: float, phi: float, step_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Normals around (gamma, phi) for one refinement level (R7.04.04).

    A 3 x 3 patch ``gamma + i dg, phi + j dg / sin(gamma)``, i, j in {-1, 0, 1}; at the pole the
    six normals of the 5 deg ring (60 deg apart) and the pole itself.
    """
    if gamma < 1e-7 or np.pi - gamma < 1e-7:
        g = np.concatenate([np.full(6, np.radians(5.0)), [0.0]])
        f = np.concatenate([np.radians(60.0) * np.arange(6), [0.0]])
        if gamma > np.pi / 2:
            g = np.pi - g
        return g, f
    dg = np.radians(step_deg)
    dphi = dg / np.sin(gamma)
    i, j = np.meshgrid([-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], indexing="ij")
    return (gamma + i * dg).ravel(), (phi + j * dphi).ravel()
