"""Fatigue life curves: Woehler (S-N) tables, Basquin laws and Manson-Coffin strain-life curves.

Every curve is held in one form, a piecewise-linear relation between log(amplitude) and log(N),
so that the damage kernel (:func:`fatigue.criterion.cycles_to_failure`) evaluates any of them the same way:

* a table is interpolated log-log between its points, as Code_Aster DEFI_MATERIAU/FATIGUE/WOHLER
  with a log-log interpolated function (R7.04.04 section 4); below its lowest amplitude the life
  is infinite (the lowest point acts as the endurance limit), above its highest amplitude the last
  segment is extrapolated (conservative: shorter lives);
* a Basquin law ``s = A N**b`` (Code_Aster WOHLER with the Basquin form) has one knee at the
  endurance limit, below which the life is infinite or follows a second slope ``b2``;
* either may continue below its knee with a second slope (:meth:`LifeCurve.with_second_slope`):
  under variable amplitude the larger cycles make the smaller ones damaging too, and Haibach's
  modified Miner rule (the FKM/Haibach convention) continues the curve with the Woehler slope
  ``k2 = 2 k - 1``; corrosive mud removes the endurance limit as well;
* a Manson-Coffin law ``eps_a = sigma_f/E (2N)**b + eps_f (2N)**c`` is tabulated densely.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from fmus.errors import InputError


class CurveArrays(NamedTuple):
    """A life curve as the numba kernels take it (see :class:`LifeCurve`)."""

    log_s: np.ndarray  # log of the breakpoint amplitudes
    log_n: np.ndarray  # log of the cycles to failure there
    slope_below: float  # d log N / d log s below the first breakpoint
    slope_above: float  # and above the last
    infinite_below: bool


@dataclass(frozen=True)
class LifeCurve:
    """A fatigue life curve as a piecewise log-log relation ``log N = f(log s)``.

    Parameters
    ----------
    amplitudes : tuple of float
        Breakpoint amplitudes, strictly increasing (Pa for stress curves, 1 for strain curves).
    cycles : tuple of float
        Cycles to failure at the breakpoints, strictly decreasing, > 0.
    infinite_below : bool
        Life is infinite below ``amplitudes[0]`` (endurance limit); otherwise the segment
        ``slope_below`` continues.
    slope_below, slope_above : float
        d(log N)/d(log s) used below the first and above the last breakpoint (< 0).
    description : str
        Where the curve comes from, written into every output's metadata.
    """

    amplitudes: tuple[float, ...]
    cycles: tuple[float, ...]
    infinite_below: bool
    slope_below: float
    slope_above: float
    description: str = ""

    def __post_init__(self) -> None:
        s = np.asarray(self.amplitudes, dtype=float)
        n = np.asarray(self.cycles, dtype=float)
        if s.ndim != 1 or s.size == 0 or s.shape != n.shape:
            raise InputError("Woehler curve: amplitudes and cycles must be non-empty and of equal length")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(n)) and np.all(s > 0) and np.all(n > 0)):
            raise InputError("Woehler curve: amplitudes and cycles must be finite and positive")
        if np.any(np.diff(s) <= 0) or np.any(np.diff(n) >= 0):
            raise InputError(
                "Woehler curve is not monotonic: amplitudes must increase strictly while cycles decrease strictly"
            )
        if not (self.slope_above < 0 and (self.infinite_below or self.slope_below < 0)):
            raise InputError("Woehler curve: extrapolation slopes must be negative")

    @classmethod
    def from_table(cls, amplitudes, cycles, description: str = "") -> "LifeCurve":
        """A tabulated curve, interpolated log-log; infinite life below the lowest amplitude.

        Parameters
        ----------
        amplitudes : array_like, shape (K,)
            Amplitudes, increasing (Pa). The table may be given in either order of N.
        cycles : array_like, shape (K,)
            Cycles to failure, decreasing as the amplitude increases.
        """
        s = np.asarray(amplitudes, dtype=float)
        n = np.asarray(cycles, dtype=float)
        if s.ndim != 1 or s.shape != n.shape or s.size < 2:
            raise InputError("Woehler table needs at least two (amplitude, cycles) points of equal count")
        if np.any(s <= 0) or np.any(n <= 0):
            raise InputError("Woehler table: amplitudes and cycles must be positive")
        order = np.argsort(s, kind="stable")
        s, n = s[order], n[order]
        if np.any(np.diff(s) <= 0) or np.any(np.diff(n) >= 0):
            raise InputError(
                "Woehler table is not monotonic: cycles to failure must decrease strictly as the amplitude increases"
            )
        last_slope = (np.log(n[-1]) - np.log(n[-2])) / (np.log(s[-1]) - np.log(s[-2]))
        return cls(tuple(s), tuple(n), True, last_slope, last_slope, description)

    @classmethod
    def basquin(
        cls,
        coefficient: float,
        exponent: float,
        endurance_limit: float | None = None,
        second_exponent: float | None = None,
        description: str = "",
    ) -> "LifeCurve":
        """Basquin law ``s = coefficient * N**exponent`` with an optional endurance limit.

        Parameters
        ----------
        coefficient : float
            Amplitude at N = 1 (Pa).
        exponent : float
            Basquin exponent b < 0.
        endurance_limit : float, optional
            Amplitude (Pa) below which the life is infinite, or below which ``second_exponent``
            applies. Without it the law holds for every amplitude.
        second_exponent : float, optional
            Basquin exponent b2 < 0 below the endurance limit (no endurance limit, e.g. in
            corrosive mud). Requires ``endurance_limit``.
        """
        if not (coefficient > 0 and np.isfinite(coefficient)):
            raise InputError(f"Basquin coefficient must be positive, got {coefficient}")
        if not exponent < 0:
            raise InputError(f"Basquin exponent must be negative, got {exponent}")
        if second_exponent is not None and endurance_limit is None:
            raise InputError("Basquin second_exponent needs an endurance_limit (the knee)")
        if second_exponent is not None and not second_exponent < 0:
            raise InputError(f"Basquin second_exponent must be negative, got {second_exponent}")
        knee = coefficient if endurance_limit is None else float(endurance_limit)
        if not (knee > 0 and np.isfinite(knee)):
            raise InputError(f"endurance limit must be positive, got {endurance_limit}")
        cycles_at_knee = (knee / coefficient) ** (1.0 / exponent)
        slope = 1.0 / exponent
        if endurance_limit is None:
            return cls((knee,), (cycles_at_knee,), False, slope, slope, description)
        if second_exponent is None:
            return cls((knee,), (cycles_at_knee,), True, slope, slope, description)
        return cls((knee,), (cycles_at_knee,), False, 1.0 / second_exponent, slope, description)

    @classmethod
    def manson_coffin(
        cls,
        youngs_modulus: float,
        fatigue_strength_coefficient: float,
        fatigue_strength_exponent: float,
        fatigue_ductility_coefficient: float,
        fatigue_ductility_exponent: float,
        description: str = "",
    ) -> "LifeCurve":
        """Strain-life curve ``eps_a = sigma_f/E (2N)**b + eps_f (2N)**c``, tabulated log-log.

        Parameters
        ----------
        youngs_modulus : float
            E (Pa).
        fatigue_strength_coefficient, fatigue_strength_exponent : float
            sigma'_f (Pa) and b < 0.
        fatigue_ductility_coefficient, fatigue_ductility_exponent : float
            eps'_f (-) and c < 0.
        """
        values = (fatigue_strength_coefficient, fatigue_ductility_coefficient, youngs_modulus)
        if not all(v > 0 for v in values):
            raise InputError("Manson-Coffin: E, sigma'_f and eps'_f must be positive")
        if not (fatigue_strength_exponent < 0 and fatigue_ductility_exponent < 0):
            raise InputError("Manson-Coffin: exponents b and c must be negative")
        # 40 points per decade from N = 1 to 1e12: log-log interpolation error below 1e-4.
        n = np.logspace(12, 0, 481)
        eps = (fatigue_strength_coefficient / youngs_modulus) * (2 * n) ** fatigue_strength_exponent + (
            fatigue_ductility_coefficient * (2 * n) ** fatigue_ductility_exponent
        )
        slope_low = 1.0 / fatigue_strength_exponent
        slope_high = (np.log(n[-1]) - np.log(n[-2])) / (np.log(eps[-1]) - np.log(eps[-2]))
        return cls(tuple(eps), tuple(n), False, slope_low, slope_high, description)

    @property
    def slope_at_knee(self) -> float:
        """Woehler slope k (N ~ s**-k) just above the lowest breakpoint (the knee)."""
        if len(self.amplitudes) == 1:
            return -float(self.slope_above)
        return -float((np.log(self.cycles[1]) - np.log(self.cycles[0]))
                      / (np.log(self.amplitudes[1]) - np.log(self.amplitudes[0])))

    def with_second_slope(self, k2: float | None = None) -> "LifeCurve":
        """This curve continued below its knee with the Woehler slope ``k2`` instead of no damage.

        Parameters
        ----------
        k2 : float, optional
            Slope of ``N ~ s**-k2`` below the lowest breakpoint, at least the slope k above it;
            by default Haibach's ``2 k - 1`` (modified Miner rule, Haibach, Betriebsfestigkeit,
            Springer; the FKM guideline's convention for variable-amplitude loading).
        """
        if not self.infinite_below:
            raise InputError("Woehler curve has no endurance limit for a second slope to continue below")
        k = self.slope_at_knee
        k2 = 2.0 * k - 1.0 if k2 is None else float(k2)
        if not (np.isfinite(k2) and k2 >= k):
            raise InputError(f"second Woehler slope k2 must be at least the slope above the knee ({k:.4g}), got {k2}")
        description = f"{self.description}; second slope k2 = {k2:.6g} below {self.amplitudes[0]:.6g}"
        return LifeCurve(self.amplitudes, self.cycles, False, -k2, self.slope_above, description)

    def arrays(self) -> CurveArrays:
        """This curve for the kernels."""
        return CurveArrays(
            np.log(np.asarray(self.amplitudes, dtype=float)),
            np.log(np.asarray(self.cycles, dtype=float)),
            float(self.slope_below),
            float(self.slope_above),
            bool(self.infinite_below),
        )

    def damage_exponent(self) -> float:
        """Smallest exponent m of the damage law 1/N ~ s**m over the curve's segments.

        With m >= 1, 1/N(s) <= (1/N(s_b)) (s / s_b)**m below any s_b: what the damage bounds
        of :mod:`fatigue.prognosis` and :mod:`fatigue.plane_bounds` rest on.
        """
        log_s, log_n, below, above, infinite = self.arrays()
        slopes = [above] + ([] if infinite else [below]) + list(np.diff(log_n) / np.diff(log_s))
        return float(min(-np.asarray(slopes)))

    def cycles_to_failure(self, amplitude) -> np.ndarray:
        """Cycles to failure N(s); ``inf`` for s <= 0 or below an endurance limit.

        Parameters
        ----------
        amplitude : array_like
            Equivalent amplitude (Pa, or strain for a strain-life curve).
        """
        log_s, log_n, below, above, infinite = self.arrays()
        s = np.atleast_1d(np.asarray(amplitude, dtype=float))
        out = np.full(s.shape, np.inf)
        pos = s > 0
        x = np.log(np.where(pos, s, 1.0))
        inside = np.interp(x, log_s, log_n)
        low = log_n[0] + (x - log_s[0]) * below
        high = log_n[-1] + (x - log_s[-1]) * above
        value = np.where(x < log_s[0], low, np.where(x > log_s[-1], high, inside))
        finite = pos & ~((x < log_s[0]) & infinite)
        out[finite] = np.exp(value[finite])
        return out.reshape(np.shape(amplitude)) if np.ndim(amplitude) else out[0]
