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

This module holds steps 2 to 5 and the search (:class:`PlaneSearch`); the planes of steps 1 and 5
are :mod:`fatigue.planes`, the criteria of step 4 :mod:`fatigue.criterion`, and the damage bounds
that let the search skip planes which cannot be the critical one :mod:`fatigue.plane_bounds`.

Stress tensors are stored in Voigt order ``(xx, yy, zz, xy, xz, yz)`` (Code_Aster SIXX, SIYY,
SIZZ, SIXY, SIXZ, SIYZ), in Pa.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from fatigue._minmax import fmax, fmin
from fatigue.criterion import Criterion, cycles_to_failure, damage_law, equivalent_amplitude
from fatigue.curves import LifeCurve
from fatigue.options import CriterionKind
from fatigue.plane_bounds import (BOUND_BLOCK, bound_inputs_of, coarse_bounds, damage_bound, may_hold_far_points,
                                  shear_travel)
from fatigue.planes import REFINEMENT_STEPS_DEG, hemisphere_grid, plane_basis, plane_operators, refinement_patch
from fatigue.rainflow import close_block, count_cycles, extract_reversals
from fmus.errors import InputError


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

    ``op`` is the plane operator and ``bound_inputs`` a :class:`fatigue.plane_bounds.BoundInputs`
    (with no blocks, every sample is swept).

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
    # box of the blocks' stress components (see fatigue.plane_bounds.bound_inputs_of), and a
    # block whose farthest corner distance from there stays below the larger side holds none
    # (about 10 % of the blocks remain on the hot spots of the bit joint). Monotone rounding
    # keeps the test exact.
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
        while b < n_blocks and may_hold_far_points(op, mid, half, b, slack_u, slack_v, umin, umax, vmin,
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
def _plane_damage(sig, hydro, op, law, curve, delta, eps, floor, bound_inputs, work, iwork):
    """Miner damage, largest equivalent amplitude, cycle count and largest half shear range.

    Parameters
    ----------
    sig : ndarray, shape (6, T)
        Stress history (Pa), one Voigt component per row (rows are contiguous in time).
    hydro : ndarray, shape (T,)
        Hydrostatic stress trace/3 (Pa).
    op : ndarray, shape (3, 6)
        Plane operator (see :func:`fatigue.planes.plane_operators`).
    law : DamageLaw
    curve : fatigue.curves.CurveArrays
    delta, eps : float
        Peak filter threshold and degenerate-path tolerance.
    floor : float
        When positive, the plane is given up (damage -1, the rest 0) as soon as its damage bound
        from the exact shear box (:func:`fatigue.plane_bounds.damage_bound`) is below ``floor``.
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
        tv_u, tv_v = shear_travel(op, bound_inputs.variation)
        if du < eps or dv < eps:
            # a path along u or v is measured by its signed distance to the centre (see
            # _project_shear): each sign change costs at most the other side more
            travel = tv_u + tv_v + t_len * min(du, dv)
        else:
            # the projection on a unit diagonal (du, +-dv) / diag
            travel = (du * tv_u + dv * tv_v) / np.sqrt(du * du + dv * dv)
        if damage_bound(du, dv, normal_max, travel, t_len, law, curve) < floor:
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
        damage += w[k] / cycles_to_failure(s_eq, curve)
        cycles += w[k]
    return damage, seq_max, cycles, half_range_max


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
            bound_inputs = bound_inputs_of(sig, hydro, eps)
        return _planes_damage(sig, hydro, ops, self._law, self._curve_arrays, float(self.criterion.delta_osci),
                              eps, bound_inputs, bounds, adaptive)

    def planes(self, stress, gamma, phi):
        """Damage, equivalent amplitude and cycles on given planes.

        Parameters
        ----------
        stress : array_like, shape (T, 6)
            Stress history (Pa), Voigt order.
        gamma, phi : array_like, shape (P,)
            Plane angles (rad), see :func:`fatigue.planes.plane_basis`.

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
        inputs = bound_inputs_of(sig, hydro, eps)
        if self.criterion.plane_selection == "damage":
            bounds = coarse_bounds(self.grid_ops, eps, sig.shape[1], self._law, self._curve_arrays, inputs)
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
