"""Critical-plane multiaxial fatigue under non-periodic loading (Code_Aster POST_FATIGUE).

Implements, after Code_Aster R7.04.04 (CHARGEMENT='MULTIAXIAL', TYPE_CHARGE='NON_PERIODIQUE'):

1. the 209 normals of the hemisphere grid (gamma = 0..170 deg by 10 deg, ring counts
   1, 3, 6, ..., 3; phi = dphi/2 + i dphi with dphi = 180 deg / count), each with its in-plane
   basis (u, v);
2. the shear path (tau_u, tau_v)(t) on each plane, projected on one axis (UN_AXE) or two axes
   (DEUX_AXES) of its bounding box, giving one signed history per plane;
3. the peak filter (DELTA_OSCI), the closing of the history as a repeated block and the rainflow
   count (ASTM E1049-85) of that history;
4. the equivalent amplitude of every cycle from MATAKE_MODI_AV, DANG_VAN_MODI_AV or
   FATESOCI_MODI_AV, the cycles to failure from the life curve and Miner's sum per plane;
5. the maximum over planes, refined around the two worst planes of the grid by four 3 x 3
   patches of normals with steps of 2, 1, 0.5 and 0.25 deg.

Stress tensors are stored in Voigt order ``(xx, yy, zz, xy, xz, yz)`` (Code_Aster SIXX, SIYY,
SIZZ, SIXY, SIXZ, SIYZ), in Pa.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from fatigue._minmax import fmax, fmin
from fatigue.curves import LifeCurve
from fatigue.options import CRITERIA, PROJECTIONS, CriterionKind
from fatigue.rainflow import close_block, count_cycles, extract_reversals
from fmus.errors import InputError

VOIGT = ("xx", "yy", "zz", "xy", "xz", "yz")

#: Normals per ring of the hemisphere grid, gamma = 0, 10, ..., 170 deg (R7.04.04).
RING_COUNTS = (1, 3, 6, 9, 12, 14, 16, 17, 18, 18, 18, 17, 16, 14, 12, 9, 6, 3)

#: Angular steps (deg) of the four successive refinements around a worst plane.
REFINEMENT_STEPS_DEG = (2.0, 1.0, 0.5, 0.25)

#: Samples per block of the stress-component boxes behind the plane damage bounds and the
#: quadrant sweep of the shear projection.
BOUND_BLOCK = 32

#: Relative allowance for round-off in the plane damage bounds: the kernels compute the
#: amplitudes they bound to about 1e-14 relative, and damage exponents stay below ~30.
_BOUND_MARGIN = 1e-9


@dataclass(frozen=True)
class Criterion:
    """A critical-plane criterion with its constants.

    Parameters
    ----------
    name : {"MATAKE_MODI_AV", "DANG_VAN_MODI_AV", "FATESOCI_MODI_AV"}
        Per cycle, with half shear range ``dtau/2`` and the normal stress ``sigma_n`` (or the
        hydrostatic pressure ``p``) at the two reversal instants (R7.04.04):
        MATAKE: ``coef (c_p dtau/2 + a max(sigma_n1, sigma_n2, 0))``;
        DANG VAN: ``coef (c_p dtau/2 + a max(p1, p2, 0))``;
        FATEMI-SOCIE: ``coef c_p dgamma/2 (1 + a max(sigma_n1, sigma_n2, 0))`` with the
        tensorial shear strain ``gamma/2 = tau / (2 G)`` (linear elastic), used with a
        strain-life curve.
    a : float
        MATAKE_A or D_VAN_A (-), or the Fatemi-Socie constant k / sigma_y (1/Pa).
    coef : float
        Shear-to-uniaxial passage coefficient: COEF_FLEX_TORS (Matake), COEF_CISA_TRAC
        (Dang Van), 1 for Fatemi-Socie in Code_Aster.
    projection : {"UN_AXE", "DEUX_AXES"}
        Shear path projection.
    delta_osci : float
        Peak filter threshold DELTA_OSCI (Pa for stress criteria, strain for Fatemi-Socie).
    coef_preecrou : float
        Work-hardening coefficient c_p (COEF_PREECROU), default 1.
    shear_modulus : float, optional
        G (Pa); required by FATESOCI_MODI_AV.
    plane_selection : {"damage", "shear_amplitude"}
        How the critical plane is chosen. "damage" (default) is the non-periodic method of
        R7.04.04: the plane of largest Miner sum. "shear_amplitude" takes the plane of largest
        half shear range, as the periodic MATAKE_MODI_AC / DANG_VAN_MODI_AC criteria do
        (Code_Aster test sslv135a), and evaluates the damage of its counted cycles.
    """

    name: str
    a: float
    coef: float
    projection: str = "UN_AXE"
    delta_osci: float = 0.0
    coef_preecrou: float = 1.0
    shear_modulus: float | None = None
    plane_selection: str = "damage"

    def __post_init__(self) -> None:
        if self.name not in CRITERIA:
            raise InputError(f"unknown criterion {self.name!r}; choose one of {', '.join(CRITERIA)}")
        if self.projection not in PROJECTIONS:
            raise InputError(f"unknown projection {self.projection!r}; choose UN_AXE or DEUX_AXES")
        if not (np.isfinite(self.a) and self.a >= 0):
            raise InputError(f"criterion constant a must be finite and >= 0, got {self.a}")
        if not (self.coef > 0 and self.coef_preecrou > 0):
            raise InputError("criterion coefficients coef and coef_preecrou must be positive")
        if self.delta_osci < 0:
            raise InputError(f"delta_osci must be >= 0, got {self.delta_osci}")
        if self.plane_selection not in ("damage", "shear_amplitude"):
            raise InputError(
                f"unknown plane_selection {self.plane_selection!r}; choose damage or shear_amplitude"
            )
        if self.kind == CriterionKind.FATESOCI_MODI_AV and not (self.shear_modulus and self.shear_modulus > 0):
            raise InputError("FATESOCI_MODI_AV needs the shear modulus G of the material")

    @property
    def kind(self) -> CriterionKind:
        return CriterionKind[self.name]

    @property
    def shear_scale(self) -> float:
        """Factor from shear stress to the criterion's shear measure (1, or 1/(2G) for strains)."""
        return 1.0 / (2.0 * self.shear_modulus) if self.kind == CriterionKind.FATESOCI_MODI_AV else 1.0


class DamageLaw(NamedTuple):
    """A criterion and the damage exponent of its life curve, as the numba kernels take them."""

    kind: int  # a CriterionKind
    a: float
    coef: float
    c_p: float  # COEF_PREECROU
    shear_scale: float  # see Criterion.shear_scale
    two_axes: bool  # DEUX_AXES projection
    exponent: float  # LifeCurve.damage_exponent


def damage_law(criterion: Criterion, curve: LifeCurve) -> DamageLaw:
    """The kernels' form of a criterion used with a life curve."""
    c = criterion
    return DamageLaw(int(c.kind), float(c.a), float(c.coef), float(c.coef_preecrou), float(c.shear_scale),
                     c.projection == "DEUX_AXES", curve.damage_exponent())


@njit(cache=True, nogil=True)
def _amplitude_line(law, normal):
    """(shift, gain) of the equivalent amplitude ``coef (h + shift) gain`` of a cycle.

    The criteria of R7.04.04, per cycle of half shear range h (times c_p) whose larger normal
    stress (hydrostatic pressure for Dang Van) at its two reversal instants is ``normal`` >= 0:
    MATAKE and DANG VAN ``coef (h + a sigma_n)``, FATEMI-SOCIE ``coef h (1 + a sigma_n)``.
    Written without branches on ``normal`` so that it takes arrays as well as numbers, and
    multiplying by exact ones and zeros so that every criterion keeps its own rounding.
    """
    fatemi = 1.0 if law.kind == CriterionKind.FATESOCI_MODI_AV else 0.0
    return law.a * normal * (1.0 - fatemi), 1.0 + law.a * normal * fatemi


@njit(cache=True, nogil=True)
def equivalent_amplitude(law, half_range, normal):
    """Equivalent amplitude (Pa, or strain) of a cycle; see :func:`_amplitude_line`.

    Affine and nondecreasing in the half range ``half_range`` (c_p times the criterion's shear
    measure) and in ``normal``: what the damage bounds rest on. Numbers or arrays.
    """
    shift, gain = _amplitude_line(law, normal)
    return law.coef * (half_range + shift) * gain


@njit(cache=True, nogil=True)
def half_range_reaching(law, amplitude, normal):
    """The half range at which :func:`equivalent_amplitude` equals ``amplitude`` (its inverse)."""
    shift, gain = _amplitude_line(law, normal)
    return amplitude / (law.coef * gain) - shift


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


def normal_angles(normal) -> tuple[np.ndarray, np.ndarray]:
    """Spherical angles (gamma, phi) of unit normals, shape (P, 3) -> two arrays (P,) in rad."""
    n = np.atleast_2d(np.asarray(normal, dtype=float))
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    gamma = np.arccos(np.clip(n[:, 2], -1.0, 1.0))
    pole = np.hypot(n[:, 0], n[:, 1]) < 1e-12
    phi = np.where(pole, 0.0, np.arctan2(n[:, 1], n[:, 0]))
    return gamma, phi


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


@njit(cache=True)
def _cycles_to_failure(s, curve):
    """N(s) of a life curve given as :class:`fatigue.curves.CurveArrays`."""
    if s <= 0.0:
        return np.inf
    log_s, log_n = curve.log_s, curve.log_n
    x = np.log(s)
    k = log_s.shape[0]
    if x < log_s[0]:
        if curve.infinite_below:
            return np.inf
        return np.exp(log_n[0] + (x - log_s[0]) * curve.slope_below)
    if x >= log_s[k - 1]:
        return np.exp(log_n[k - 1] + (x - log_s[k - 1]) * curve.slope_above)
    lo = 0
    hi = k - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if log_s[mid] <= x:
            lo = mid
        else:
            hi = mid
    w = (x - log_s[lo]) / (log_s[hi] - log_s[lo])
    return np.exp(log_n[lo] + w * (log_n[hi] - log_n[lo]))


class BoundInputs(NamedTuple):
    """What the plane damage bounds need from a node's history (see :func:`_bound_inputs`)."""

    variation: np.ndarray  # (6,) total variation sum_t |d sigma_c| of each stress component
    pressure_max: float  # largest hydrostatic stress
    peak: float  # largest |sigma|, the scale of the round-off allowances
    mid: np.ndarray  # (6, ceil(T / BOUND_BLOCK)) centre of each component's range over each block
    half: np.ndarray  # and its half width


# The per-sample loops use no fast math: strict IEEE order keeps every result reproducible, and
# their min/max reductions vectorise through fatigue._minmax instead.


@njit(cache=True, nogil=True)
def _sweep_quadrants(tu, tv, start, stop, umin, umax, vmin, vmax, u0, v0, side2, a1u, a1v, extremes):
    """The quadrant extremes of :func:`_project_shear` over samples ``start:stop``, in place."""
    max2, max3, min1, min4 = extremes[0], extremes[1], extremes[2], extremes[3]
    for t in range(start, stop):
        ui = tu[t]
        vi = tv[t]
        right = ui >= u0
        up = vi >= v0
        # the farthest corner is the one opposite the point's quadrant
        fu = ui - umin if right else umax - ui
        fv = vi - vmin if up else vmax - vi
        far = fu * fu + fv * fv >= side2
        along_u = (ui - u0) * a1u
        along_v = (vi - v0) * a1v
        p1 = along_u + along_v
        p2 = along_u - along_v  # a2u = a1u, a2v = -a1v: exactly the same rounding
        # bitwise operators: `and`/`or` would branch and keep the loop scalar
        max2 = fmax(max2, p1 if far & right & up else 0.0)
        max3 = fmax(max3, p2 if far & right & ~up else 0.0)
        min1 = fmin(min1, p2 if far & up & ~right else 0.0)
        min4 = fmin(min4, p1 if far & ~(right | up) else 0.0)
    extremes[0], extremes[1], extremes[2], extremes[3] = max2, max3, min1, min4


@njit(cache=True, nogil=True)
def _may_hold_far_points(op, mid, half, b, slack_u, slack_v, umin, umax, vmin, vmax, side2):
    """Whether block ``b`` can hold a point at least sqrt(side2) from its opposite box corner."""
    cu = 0.0
    ru = 0.0
    cv = 0.0
    rv = 0.0
    for c in range(6):
        cu += op[0, c] * mid[c, b]
        ru += abs(op[0, c]) * half[c, b]
        cv += op[1, c] * mid[c, b]
        rv += abs(op[1, c]) * half[c, b]
    fu = max(cu + ru + slack_u - umin, umax - (cu - ru - slack_u))
    fv = max(cv + rv + slack_v - vmin, vmax - (cv - rv - slack_v))
    return fu * fu + fv * fv >= side2


@njit(cache=True, nogil=True)
def _project_shear(tu, tv, umin, umax, vmin, vmax, two_axes, eps, op, bound_inputs, x):
    """Signed shear history on one plane: UN_AXE or DEUX_AXES projection (R7.04.04).

    The path (tau_u, tau_v)(t) is framed by its bounding box ``[umin, umax] x [vmin, vmax]``.
    Points far from a corner (at a distance of at least the larger side) are sorted into the four
    quadrants around the box centre; the occupied quadrants choose the diagonal (axis 1:
    lower-left to upper-right, axis 2: upper-left to lower-right), ties going to the diagonal with
    the larger projected spread of those points. UN_AXE projects every point orthogonally on that
    diagonal; DEUX_AXES keeps the distance to the centre, signed by the projection on the
    diagonal. A path aligned with u or v is measured along that line; a path inside a box smaller
    than ``eps`` has no cycles.

    ``op`` is the plane operator and ``bound_inputs`` a :class:`BoundInputs` (with no blocks,
    every sample is swept).

    Returns
    -------
    bool
        False when the path is degenerate (no shear cycles).
    """
    peak, mid, half = bound_inputs.peak, bound_inputs.mid, bound_inputs.half
    t_len = tu.shape[0]
    du = umax - umin
    dv = vmax - vmin
    u0 = umin + 0.5 * du
    v0 = vmin + 0.5 * dv
    if du < eps and dv < eps:
        return False
    if du < eps or dv < eps:
        # aligned with v (du ~ 0) or with u (dv ~ 0): signed distance to the centre
        for t in range(t_len):
            dist = np.sqrt((tu[t] - u0) ** 2 + (tv[t] - v0) ** 2)
            if du < eps:
                x[t] = -dist if tv[t] < v0 else dist
            else:
                x[t] = -dist if tu[t] < u0 else dist
        return True
    side2 = max(du, dv) ** 2
    diag = np.sqrt(du * du + dv * dv)
    # unit directions of the two diagonals, both with a positive u component
    a1u = du / diag
    a1v = dv / diag
    a2u = du / diag
    a2v = -dv / diag
    # quadrants 1 (upper-left), 2 (upper-right), 3 (lower-right), 4 (lower-left): the extreme
    # projections of their far points, written with selects, not branches, because the quadrant
    # of successive points is unpredictable. A far point is not the centre and both terms of its
    # projection have the quadrant's sign, so that projection is nonzero with that sign: a
    # quadrant holds far points exactly when its extreme is nonzero.
    # Only blocks that can hold a far point are swept: over a block the shear lies within the
    # box of the blocks' stress components (see _bound_inputs), and a block whose farthest
    # corner distance from there stays below the larger side holds none (about 10 % of the
    # blocks remain on the hot spots of the bit joint). Monotone rounding keeps the test exact.
    extremes = np.zeros(4)  # max2, max3, min1, min4
    n_blocks = mid.shape[1]
    if n_blocks == 0:
        _sweep_quadrants(tu, tv, 0, t_len, umin, umax, vmin, vmax, u0, v0, side2, a1u, a1v, extremes)
    slack_u = 0.0
    slack_v = 0.0
    for c in range(6):
        slack_u += abs(op[0, c])
        slack_v += abs(op[1, c])
    slack_u *= 1e-12 * peak
    slack_v *= 1e-12 * peak
    b = 0
    while b < n_blocks:
        start = b
        while b < n_blocks and _may_hold_far_points(op, mid, half, b, slack_u, slack_v, umin, umax, vmin,
                                                     vmax, side2):
            b += 1
        if b > start:
            _sweep_quadrants(tu, tv, start * BOUND_BLOCK, min(t_len, b * BOUND_BLOCK), umin, umax, vmin,
                             vmax, u0, v0, side2, a1u, a1v, extremes)
        else:
            b += 1
    max2, max3, min1, min4 = extremes[0], extremes[1], extremes[2], extremes[3]
    s1 = min1 < 0.0
    s2 = max2 > 0.0
    s3 = max3 > 0.0
    s4 = min4 < 0.0
    if s2 and s4 and not (s1 and s3):
        axis = 1
    elif s1 and s3 and not (s2 and s4):
        axis = 2
    else:
        axis = 1 if (max2 - min4) > (max3 - min1) else 2
    au = a1u if axis == 1 else a2u
    av = a1v if axis == 1 else a2v
    if two_axes:
        for t in range(t_len):
            p = (tu[t] - u0) * au + (tv[t] - v0) * av
            dist = np.sqrt((tu[t] - u0) ** 2 + (tv[t] - v0) ** 2)
            x[t] = -dist if p < 0.0 else dist
    else:
        for t in range(t_len):
            x[t] = (tu[t] - u0) * au + (tv[t] - v0) * av
    return True


@njit(cache=True, nogil=True)
def _damage_bound(du, dv, normal_max, travel, t_len, law, curve):
    """Upper bound of the damage on a plane (see :func:`_plane_damage`), from its shear box.

    As the node bound of :mod:`fatigue.prognosis`, but per plane:

    * every cycle's half shear range is at most h = diag / 2, half the diagonal of the box
      ``du x dv`` of the shear path (UN_AXE projects on a diagonal, DEUX_AXES measures from the
      centre), and its normal stress is at most ``normal_max``, so its equivalent amplitude is at
      most ``s_b``, the :func:`equivalent_amplitude` of h and ``normal_max``, affine in h;
    * the rainflow cycles of a closed block share its travel (ASTM E1049: removing a cycle of
      range r removes 2 r of it), sum_k w_k h_k = travel / 4, where ``travel`` bounds the total
      variation of the projected history (UN_AXE only; pass a negative value for none) and the
      closing segment of the block adds at most diag;
    * with 1/N(s) <= g_b (s / s_b)**m (m the curve's smallest damage exponent, >= 1), convex in
      h, the damage is at most that of the weight sum W = T/2 + 1 of cycles at h = 0 plus the
      chord to h for the travel; with an endurance limit only cycles whose half range reaches the
      knee count, at most travel / (4 h_knee) of them.

    ``law`` is a :class:`DamageLaw` and ``curve`` a :class:`fatigue.curves.CurveArrays`. The
    result is inflated for round-off.
    """
    diag = np.sqrt(du * du + dv * dv)
    h = 0.5 * diag * (1.0 + _BOUND_MARGIN)
    # h and the travel are in units of shear stress, the amplitude's half range scaled from them
    scale = law.c_p * law.shear_scale
    s_b = equivalent_amplitude(law, scale * h, normal_max) * (1.0 + _BOUND_MARGIN)
    g_b = 1.0 / _cycles_to_failure(s_b, curve)
    weight = t_len / 2.0 + 1.0
    bound = weight * g_b
    if g_b > 0.0 and h > 0.0 and travel >= 0.0 and not law.two_axes:
        half_range_sum = ((travel + diag) * (1.0 + _BOUND_MARGIN) + t_len * 1e-12 * diag) / 4.0
        if law.exponent >= 1.0:
            g_0 = g_b * (equivalent_amplitude(law, 0.0, normal_max) / s_b) ** law.exponent
            bound = min(bound, weight * g_0 + (g_b - g_0) * half_range_sum / h)
        if curve.infinite_below:
            knee = np.exp(curve.log_s[0]) * (1.0 - _BOUND_MARGIN)
            h_knee = half_range_reaching(law, knee, normal_max) / scale
            if h_knee > 0.0:
                bound = min(bound, g_b * min(weight, half_range_sum / h_knee))
    return bound * (1.0 + 1e3 * _BOUND_MARGIN)


@njit(cache=True, nogil=True)
def _shear_travel(op, variation):
    """Bounds sum_c |op_uc| TV(sigma_c) and the same for v of the shear paths' total variations."""
    tv_u = 0.0
    tv_v = 0.0
    for c in range(6):
        tv_u += abs(op[0, c]) * variation[c]
        tv_v += abs(op[1, c]) * variation[c]
    return tv_u, tv_v


@njit(cache=True, nogil=True)
def _plane_damage(sig, hydro, op, law, curve, delta, eps, floor, bound_inputs, work, iwork):
    """Miner damage, largest equivalent amplitude, cycle count and largest half shear range.

    Parameters
    ----------
    sig : ndarray, shape (6, T)
        Stress history (Pa), one Voigt component per row (rows are contiguous in time).
    hydro : ndarray, shape (T,)
        Hydrostatic stress trace/3 (Pa).
    op : ndarray, shape (3, 6)
        Plane operator (see :func:`plane_operators`).
    law : DamageLaw
    curve : fatigue.curves.CurveArrays
    delta, eps : float
        Peak filter threshold and degenerate-path tolerance.
    floor : float
        When positive, the plane is given up (damage -1, the rest 0) as soon as its damage bound
        from the exact shear box (:func:`_damage_bound`) is below ``floor``.
    bound_inputs : BoundInputs
    work : ndarray, shape (9, T + 2)
        Float work space; ``iwork`` (5, T + 2) int64 work space.
    """
    dang_van = law.kind == CriterionKind.DANG_VAN_MODI_AV
    shear_scale = law.shear_scale
    t_len = sig.shape[1]
    tu, tv, x = work[0, :t_len], work[1, :t_len], work[2, :t_len]
    s0, s1, s2, s3, s4, s5 = sig[0], sig[1], sig[2], sig[3], sig[4], sig[5]
    u0, u1, u2, u3, u4, u5 = op[0, 0], op[0, 1], op[0, 2], op[0, 3], op[0, 4], op[0, 5]
    v0, v1, v2, v3, v4, v5 = op[1, 0], op[1, 1], op[1, 2], op[1, 3], op[1, 4], op[1, 5]
    umin = np.inf
    umax = -np.inf
    vmin = np.inf
    vmax = -np.inf
    normal_max = max(bound_inputs.pressure_max, 0.0)
    if floor > 0.0 and not dang_van:
        n0, n1, n2, n3, n4, n5 = op[2, 0], op[2, 1], op[2, 2], op[2, 3], op[2, 4], op[2, 5]
        normal_max = 0.0
        for t in range(t_len):
            su = u0 * s0[t] + u1 * s1[t] + u2 * s2[t] + u3 * s3[t] + u4 * s4[t] + u5 * s5[t]
            sv = v0 * s0[t] + v1 * s1[t] + v2 * s2[t] + v3 * s3[t] + v4 * s4[t] + v5 * s5[t]
            # summed in the order of the normal stress at the reversals below: the same values
            sn = 0.0 + n0 * s0[t] + n1 * s1[t] + n2 * s2[t] + n3 * s3[t] + n4 * s4[t] + n5 * s5[t]
            tu[t] = su
            tv[t] = sv
            umin = fmin(umin, su)
            umax = fmax(umax, su)
            vmin = fmin(vmin, sv)
            vmax = fmax(vmax, sv)
            normal_max = fmax(normal_max, sn)
    else:
        for t in range(t_len):
            su = u0 * s0[t] + u1 * s1[t] + u2 * s2[t] + u3 * s3[t] + u4 * s4[t] + u5 * s5[t]
            sv = v0 * s0[t] + v1 * s1[t] + v2 * s2[t] + v3 * s3[t] + v4 * s4[t] + v5 * s5[t]
            tu[t] = su
            tv[t] = sv
            umin = fmin(umin, su)
            umax = fmax(umax, su)
            vmin = fmin(vmin, sv)
            vmax = fmax(vmax, sv)
    if floor > 0.0:
        du = umax - umin
        dv = vmax - vmin
        tv_u, tv_v = _shear_travel(op, bound_inputs.variation)
        if du < eps or dv < eps:
            # a path along u or v is measured by its signed distance to the centre (see
            # _project_shear): each sign change costs at most the other side more
            travel = tv_u + tv_v + t_len * min(du, dv)
        else:
            # the projection on a unit diagonal (du, +-dv) / diag
            travel = (du * tv_u + dv * tv_v) / np.sqrt(du * du + dv * dv)
        if _damage_bound(du, dv, normal_max, travel, t_len, law, curve) < floor:
            return -1.0, 0.0, 0.0, 0.0
    if not _project_shear(tu, tv, umin, umax, vmin, vmax, law.two_axes, eps, op, bound_inputs, x):
        return 0.0, 0.0, 0.0, 0.0
    rev_v, q_v, hi_v, lo_v, w, stack_v = work[3], work[4], work[5], work[6], work[7], work[8]
    rev_i, q_i, hi_i, lo_i, stack_i = iwork[0], iwork[1], iwork[2], iwork[3], iwork[4]
    n_rev = extract_reversals(x, delta / shear_scale, rev_v, rev_i)
    n_q = close_block(rev_v, rev_i, n_rev, q_v, q_i)
    n_c = count_cycles(q_v, q_i, n_q, hi_v, lo_v, hi_i, lo_i, w, stack_v, stack_i)
    damage = 0.0
    seq_max = 0.0
    cycles = 0.0
    half_range_max = 0.0
    for k in range(n_c):
        half_range = law.c_p * shear_scale * 0.5 * abs(hi_v[k] - lo_v[k])
        if half_range > half_range_max:
            half_range_max = half_range
        if dang_van:
            normal = max(hydro[hi_i[k]], hydro[lo_i[k]], 0.0)
        else:
            s_hi = 0.0
            s_lo = 0.0
            for c in range(6):
                s_hi += op[2, c] * sig[c, hi_i[k]]
                s_lo += op[2, c] * sig[c, lo_i[k]]
            normal = max(s_hi, s_lo, 0.0)
        s_eq = equivalent_amplitude(law, half_range, normal)
        if s_eq > seq_max:
            seq_max = s_eq
        damage += w[k] / _cycles_to_failure(s_eq, curve)
        cycles += w[k]
    return damage, seq_max, cycles, half_range_max


@njit(cache=True, nogil=True)
def _coarse_bounds(ops, eps, t_len, law, curve, bound_inputs):
    """Damage bounds of the planes of ``ops`` from the blocks' boxes of the stress components.

    Over a block whose components lie in ``mid +- half``, a linear stress map ``l`` stays within
    ``l.mid +- |l|.half``; the shear box and the largest normal stress of each plane follow from
    the blocks without a sweep over the samples (about 30 times fewer operations). The travel is
    bounded for either projection mode of :func:`_project_shear`, TV_u + TV_v + T eps.
    """
    variation, pressure_max, peak, mid, half = bound_inputs
    dang_van = law.kind == CriterionKind.DANG_VAN_MODI_AV
    n_blocks = mid.shape[1]
    bounds = np.empty(ops.shape[0])
    lo = np.empty(3)
    hi = np.empty(3)
    for p in range(ops.shape[0]):
        op = ops[p]
        for r in range(3):
            l0, l1, l2, l3, l4, l5 = op[r, 0], op[r, 1], op[r, 2], op[r, 3], op[r, 4], op[r, 5]
            a0, a1, a2, a3, a4, a5 = abs(l0), abs(l1), abs(l2), abs(l3), abs(l4), abs(l5)
            lo_r = np.inf
            hi_r = -np.inf
            for b in range(n_blocks):
                centre = (l0 * mid[0, b] + l1 * mid[1, b] + l2 * mid[2, b] + l3 * mid[3, b]
                          + l4 * mid[4, b] + l5 * mid[5, b])
                spread = (a0 * half[0, b] + a1 * half[1, b] + a2 * half[2, b] + a3 * half[3, b]
                          + a4 * half[4, b] + a5 * half[5, b])
                lo_r = fmin(lo_r, centre - spread)
                hi_r = fmax(hi_r, centre + spread)
            # the samples' own sums differ from these by round-off of the terms
            slack = 1e-12 * (a0 + a1 + a2 + a3 + a4 + a5) * peak
            lo[r] = lo_r - slack
            hi[r] = hi_r + slack
        du = hi[0] - lo[0]
        dv = hi[1] - lo[1]
        normal_max = max(pressure_max, 0.0) if dang_van else max(hi[2], 0.0)
        tv_u, tv_v = _shear_travel(op, variation)
        travel = tv_u + tv_v + t_len * eps
        bounds[p] = _damage_bound(du, dv, normal_max, travel, t_len, law, curve)
    return bounds


class PlaneOutcomes(NamedTuple):
    """Per plane, shape (P,) each: what :func:`_plane_damage` returns."""

    damage: np.ndarray  # Miner damage of the block; -1 for a plane skipped
    equivalent_stress: np.ndarray  # largest equivalent amplitude of a cycle (Pa, or strain)
    cycles: np.ndarray  # rainflow cycles counted
    shear_amplitude: np.ndarray  # largest half shear range times c_p


@njit(cache=True, nogil=True)
def _planes_damage(sig, hydro, ops, law, curve, delta, eps, bound_inputs, bounds, adaptive):
    """:func:`_plane_damage` for the planes of ``ops`` (P, 3, 6) that can matter; releases the GIL.

    A plane is skipped (damage -1, the other results 0) when its entry in ``bounds`` is negative
    (a plane already known). With ``adaptive``, ``bounds`` are damage bounds: planes are visited
    in decreasing order of them, so that the most damaged ones come first, and a plane is skipped
    when its bound, or the finer bound from its exact shear box, is below the second largest
    damage found so far. A skipped plane is then neither among the two most damaged planes nor
    tied with them, so a search ranking by damage picks the same planes as without skipping.

    Serial: :func:`fatigue.prognosis.prognose` runs nodes in parallel threads instead, which
    keeps both cores busy without a thread fork and join per call.
    """
    n_planes = ops.shape[0]
    size = sig.shape[1] + 2
    damage = np.full(n_planes, -1.0)
    seq = np.zeros(n_planes)
    cycles = np.zeros(n_planes)
    half_range = np.zeros(n_planes)
    work = np.empty((9, size))
    iwork = np.empty((5, size), dtype=np.int64)
    order = np.argsort(-bounds, kind="mergesort") if adaptive else np.arange(n_planes)
    first = -1.0
    second = -1.0
    for p in order:
        if bounds[p] < 0.0:
            continue
        floor = -1.0
        if adaptive:
            if bounds[p] < second:
                break
            floor = second
        damage[p], seq[p], cycles[p], half_range[p] = _plane_damage(
            sig, hydro, ops[p], law, curve, delta, eps, floor, bound_inputs, work, iwork,
        )
        if damage[p] > first:
            second = first
            first = damage[p]
        elif damage[p] > second:
            second = damage[p]
    return PlaneOutcomes(damage, seq, cycles, half_range)


@dataclass(frozen=True)
class PlaneResult:
    """Outcome of the critical-plane search at one point.

    Attributes
    ----------
    damage : float
        Miner damage of one load block (the whole history), maximum over planes.
    normal : ndarray, shape (3,)
        Critical-plane normal.
    equivalent_stress : float
        Largest equivalent amplitude of a cycle on the critical plane (Pa, or strain).
    cycles : float
        Number of rainflow cycles counted on the critical plane.
    shear_amplitude : float
        Largest half shear range of a cycle on the critical plane, times c_p (Code_Aster DTAUM).
    """

    damage: float
    normal: np.ndarray = field(repr=False)
    equivalent_stress: float
    cycles: float
    shear_amplitude: float


@njit(cache=True, nogil=True)
def _hydrostatic_and_tolerance(sig):
    """Hydrostatic stress history (T,) and the degenerate-path tolerance of a (6, T) history.

    The tolerance is relative to the stress level, 1e-9 max |sigma| (Code_Aster uses 1e-7
    absolute). In numba: the NumPy reductions took about 1 ms per node.
    """
    s0, s1, s2 = sig[0], sig[1], sig[2]
    hydro = np.empty(sig.shape[1])
    for t in range(sig.shape[1]):
        hydro[t] = (s0[t] + s1[t] + s2[t]) / 3.0
    peak = 0.0
    for c in range(6):
        row = sig[c]
        for t in range(sig.shape[1]):
            peak = fmax(peak, abs(row[t]))
    return hydro, 1e-9 * max(peak, 1e-300)


@njit(cache=True, nogil=True)
def _bound_inputs(sig, hydro, eps):
    """:class:`BoundInputs` of a (6, T) history, its hydrostatic stress and tolerance."""
    block = BOUND_BLOCK
    t_len = sig.shape[1]
    variation = np.zeros(6)
    n_blocks = (t_len + block - 1) // block
    mid = np.empty((6, n_blocks))
    half = np.empty((6, n_blocks))
    for c in range(6):
        row = sig[c]
        total = 0.0
        for t in range(1, t_len):
            total += abs(row[t] - row[t - 1])
        variation[c] = total
        for b in range(n_blocks):
            lo = np.inf
            hi = -np.inf
            for t in range(b * block, min(t_len, (b + 1) * block)):
                lo = fmin(lo, row[t])
                hi = fmax(hi, row[t])
            mid[c, b] = 0.5 * (lo + hi)
            # half the width, rounded up so that [mid - half, mid + half] holds [lo, hi]
            half[c, b] = max(hi - mid[c, b], mid[c, b] - lo) * (1.0 + 1e-15) + 1e-300
    pressure_max = -np.inf
    for t in range(t_len):
        pressure_max = fmax(pressure_max, hydro[t])
    return BoundInputs(variation, pressure_max, eps / 1e-9, mid, half)


def _as_history(stress) -> np.ndarray:
    """Validated stress history (T, 6) as the kernels' layout: (6, T), rows contiguous."""
    sig = np.asarray(stress, dtype=float)
    if sig.ndim != 2 or sig.shape[1] != 6:
        raise InputError(f"stress history must have shape (T, 6) in Voigt order, got {sig.shape}")
    if sig.shape[0] < 2:
        raise InputError("stress history needs at least two instants")
    if not np.all(np.isfinite(sig)):
        raise InputError("stress history contains NaN or infinite values")
    return np.ascontiguousarray(sig.T)


class PlaneSearch:
    """Critical-plane search for one criterion and one life curve (Code_Aster non-periodic).

    Parameters
    ----------
    criterion : Criterion
    curve : LifeCurve
        Stress-life curve (Pa), or strain-life curve for FATESOCI_MODI_AV.
    """

    def __init__(self, criterion: Criterion, curve: LifeCurve):
        self.criterion = criterion
        self.curve = curve
        self._curve_arrays = curve.arrays()
        self._law = damage_law(criterion, curve)
        gamma, phi = hemisphere_grid()
        self.grid_gamma = gamma
        self.grid_phi = phi
        self.grid_ops = plane_operators(*plane_basis(gamma, phi))

    def _evaluate(self, sig, hydro, eps, ops, bound_inputs=None, bounds=None, adaptive=False):
        """:func:`_planes_damage`; every plane unless ``bounds`` says otherwise."""
        if bounds is None:
            bounds = np.full(len(ops), np.inf)
        if bound_inputs is None:
            bound_inputs = _bound_inputs(sig, hydro, eps)
        return _planes_damage(sig, hydro, ops, self._law, self._curve_arrays, float(self.criterion.delta_osci),
                              eps, bound_inputs, bounds, adaptive)

    def planes(self, stress, gamma, phi):
        """Damage, equivalent amplitude and cycles on given planes.

        Parameters
        ----------
        stress : array_like, shape (T, 6)
            Stress history (Pa), Voigt order.
        gamma, phi : array_like, shape (P,)
            Plane angles (rad), see :func:`plane_basis`.

        Returns
        -------
        PlaneOutcomes
        """
        sig = _as_history(stress)
        ops = plane_operators(*plane_basis(gamma, phi))
        return self._evaluate(sig, *_hydrostatic_and_tolerance(sig), ops)

    def search(self, stress) -> PlaneResult:
        """Grid search over 209 normals, then refinement around the two worst planes.

        With ``plane_selection="damage"`` planes are ranked by damage, or by equivalent
        amplitude when no plane is damaged (below the endurance limit), so that the reported plane
        is still the most loaded one; with "shear_amplitude" by their largest half shear range.
        Ties go to the first plane of the grid.

        Parameters
        ----------
        stress : array_like, shape (T, 6)
            Stress history (Pa), Voigt order.
        """
        return self.search_components(_as_history(stress))

    def search_components(self, sig) -> PlaneResult:
        """:meth:`search` for a history already in the kernels' layout.

        Parameters
        ----------
        sig : ndarray, shape (6, T), C-contiguous
            Stress history (Pa), one Voigt component per row, finite (not checked again).
        """
        hydro, eps = _hydrostatic_and_tolerance(sig)
        # Grid planes that cannot be among the two most damaged are skipped on their damage
        # bounds: the refinement starts from the same planes as without skipping.
        inputs = _bound_inputs(sig, hydro, eps)
        if self.criterion.plane_selection == "damage":
            bounds = _coarse_bounds(self.grid_ops, eps, sig.shape[1], self._law, self._curve_arrays, inputs)
            result = self._evaluate(sig, hydro, eps, self.grid_ops, inputs, bounds, adaptive=True)
        else:
            result = self._evaluate(sig, hydro, eps, self.grid_ops, inputs)
        rank = self._ranking(result)
        key = rank(result)
        starts = np.argsort(-key, kind="stable")[:2]
        best = [_Candidate(key[i], *(r[i] for r in result), self.grid_gamma[i], self.grid_phi[i]) for i in starts]
        for step in REFINEMENT_STEPS_DEG:
            patches = [refinement_patch(b.gamma, b.phi, step) for b in best]
            pg = np.concatenate([p[0] for p in patches])
            pf = np.concatenate([p[1] for p in patches])
            ops = plane_operators(*plane_basis(pg, pf))
            # the centre of a 3 x 3 patch is the plane it refines, already known
            known = np.concatenate([np.arange(g.size) == 4 if g.size == 9 else np.zeros(g.size, bool)
                                    for g, _ in patches])
            bounds = np.where(known, -1.0, np.inf)
            out = self._evaluate(sig, hydro, eps, ops, inputs, bounds)
            k = rank(out)
            offset = 0
            for c, (g, _) in enumerate(patches):
                i = offset + int(np.argmax(k[offset:offset + g.size]))
                if k[i] > best[c].key:
                    best[c] = _Candidate(k[i], *(r[i] for r in out), pg[i], pf[i])
                offset += g.size
        top = max(best, key=lambda b: b.key)
        normal = plane_basis(top.gamma, top.phi)[0][0]
        return PlaneResult(float(top.damage), normal, float(top.equivalent_stress), float(top.cycles),
                           float(top.shear_amplitude))

    def _ranking(self, grid_result: PlaneOutcomes):
        """Key that orders planes, fixed once from the grid pass."""
        if self.criterion.plane_selection == "shear_amplitude":
            return lambda r: r.shear_amplitude
        if grid_result.damage.max() > 0.0:
            return lambda r: r.damage
        return lambda r: r.equivalent_stress


class _Candidate(NamedTuple):
    """A plane the refinement starts from or has reached, with its :class:`PlaneOutcomes`."""

    key: float  # the ranking value
    damage: float
    equivalent_stress: float
    cycles: float
    shear_amplitude: float
    gamma: float
    phi: float
