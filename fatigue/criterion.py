"""A critical-plane criterion and its damage law, as the kernels of :mod:`fatigue.critical_plane` use them.

:class:`Criterion` holds a Code_Aster POST_FATIGUE criterion with its constants (R7.04.04); :class:`DamageLaw`
is the same with its life curve's damage exponent, in the plain form numba kernels take.  Per cycle,
:func:`equivalent_amplitude` gives the criterion's equivalent amplitude (and :func:`half_range_reaching` its
inverse) and :func:`cycles_to_failure` the cycles to failure at it on a life curve
(:class:`fatigue.curves.CurveArrays`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from fatigue.curves import LifeCurve
from fatigue.options import CRITERIA, PROJECTIONS, CriterionKind
from fmus.errors import InputError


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


@njit(cache=True)
def cycles_to_failure(s, curve):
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
