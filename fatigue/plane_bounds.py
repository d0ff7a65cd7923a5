"""Upper bounds of the damage on a plane, which let the critical-plane search skip planes that cannot matter.

From a node's stress history, :func:`bound_inputs_of` takes the total variation of each stress component and
its range over blocks of :data:`BOUND_BLOCK` samples (:class:`BoundInputs`).  :func:`coarse_bounds` bounds
the damage of every plane from those boxes alone, without a pass over the samples;
:func:`damage_bound` bounds it from a plane's exact shear box, and :func:`may_hold_far_points` tells the
shear projection of :mod:`fatigue.critical_plane` which blocks it can pass over.  Every bound is inflated
for round-off, so that a plane skipped on one could not have been chosen.

The per-sample loops use no fast math: strict IEEE order keeps every result reproducible, and their
min/max reductions vectorise through ``fatigue._minmax`` instead.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from fatigue._minmax import fmax, fmin
from fatigue.criterion import cycles_to_failure, equivalent_amplitude, half_range_reaching
from fatigue.options import CriterionKind

#: Samples per block of the stress-component boxes behind the plane damage bounds and the
#: quadrant sweep of the shear projection.
BOUND_BLOCK = 32

#: Relative allowance for round-off in the plane damage bounds: the kernels compute the
#: amplitudes they bound to about 1e-14 relative, and damage exponents stay below ~30.
_BOUND_MARGIN = 1e-9


class BoundInputs(NamedTuple):
    """What the plane damage bounds need from a node's history (see :func:`bound_inputs_of`)."""

    variation: np.ndarray  # (6,) total variation sum_t |d sigma_c| of each stress component
    pressure_max: float  # largest hydrostatic stress
    peak: float  # largest |sigma|, the scale of the round-off allowances
    mid: np.ndarray  # (6, ceil(T / BOUND_BLOCK)) centre of each component's range over each block
    half: np.ndarray  # and its half width


@njit(cache=True, nogil=True)
def bound_inputs_of(sig, hydro, eps):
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


@njit(cache=True, nogil=True)
def may_hold_far_points(op, mid, half, b, slack_u, slack_v, umin, umax, vmin, vmax, side2):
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
def damage_bound(du, dv, normal_max, travel, t_len, law, curve):
    """Upper bound of the damage on a plane, from its shear box.

    The damage bounded is :func:`fatigue.critical_plane._plane_damage`'s. As the node bound of
    :mod:`fatigue.prognosis`, but per plane:

    * every cycle's half shear range is at most h = diag / 2, half the diagonal of the box
      ``du x dv`` of the shear path (UN_AXE projects on a diagonal, DEUX_AXES measures from the
      centre), and its normal stress is at most ``normal_max``, so its equivalent amplitude is at
      most ``s_b``, the :func:`fatigue.criterion.equivalent_amplitude` of h and ``normal_max``,
      affine in h;
    * the rainflow cycles of a closed block share its travel (ASTM E1049: removing a cycle of
      range r removes 2 r of it), sum_k w_k h_k = travel / 4, where ``travel`` bounds the total
      variation of the projected history (UN_AXE only; pass a negative value for none) and the
      closing segment of the block adds at most diag;
    * with 1/N(s) <= g_b (s / s_b)**m (m the curve's smallest damage exponent, >= 1), convex in
      h, the damage is at most that of the weight sum W = T/2 + 1 of cycles at h = 0 plus the
      chord to h for the travel; with an endurance limit only cycles whose half range reaches the
      knee count, at most travel / (4 h_knee) of them.

    ``law`` is a :class:`fatigue.criterion.DamageLaw` and ``curve`` a :class:`fatigue.curves.CurveArrays`. The
    result is inflated for round-off.
    """
    diag = np.sqrt(du * du + dv * dv)
    h = 0.5 * diag * (1.0 + _BOUND_MARGIN)
    # h and the travel are in units of shear stress, the amplitude's half range scaled from them
    scale = law.c_p * law.shear_scale
    s_b = equivalent_amplitude(law, scale * h, normal_max) * (1.0 + _BOUND_MARGIN)
    g_b = 1.0 / cycles_to_failure(s_b, curve)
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
def shear_travel(op, variation):
    """Bounds sum_c |op_uc| TV(sigma_c) and the same for v of the shear paths' total variations."""
    tv_u = 0.0
    tv_v = 0.0
    for c in range(6):
        tv_u += abs(op[0, c]) * variation[c]
        tv_v += abs(op[1, c]) * variation[c]
    return tv_u, tv_v


@njit(cache=True, nogil=True)
def coarse_bounds(ops, eps, t_len, law, curve, bound_inputs):
    """Damage bounds of the planes of ``ops`` from the blocks' boxes of the stress components.

    Over a block whose components lie in ``mid +- half``, a linear stress map ``l`` stays within
    ``l.mid +- |l|.half``; the shear box and the largest normal stress of each plane follow from
    the blocks without a sweep over the samples (about 30 times fewer operations). The travel is
    bounded for either projection mode of :func:`fatigue.critical_plane._project_shear`, TV_u + TV_v + T eps.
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
        tv_u, tv_v = shear_travel(op, variation)
        travel = tv_u + tv_v + t_len * eps
        bounds[p] = damage_bound(du, dv, normal_max, travel, t_len, law, curve)
    return bounds
