"""What a fatigue life means: a safety factor against the endurance limit, and a verdict.

A life such as 1e35 h is a number nobody can act on. Beside it, the user reads the largest
equivalent stress amplitude found on the joint against the material's endurance limit (their ratio
is the fatigue safety factor), whether the life exceeds any service life (no fatigue concern, what
the paper says of its own rig), and whether the material's fatigue data are estimates.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from fatigue.curves import LifeCurve
from fatigue.prognosis import Prognosis

#: A life above this [h] exceeds any service life: more than a century of continuous rotation, far
#: beyond the years a drill-collar or a laboratory string is in service.
SERVICE_LIFE_HOURS = 1e6

#: Criteria whose equivalent amplitude is a strain, compared with a strain-life curve that has no
#: endurance limit: no stress safety factor.
STRAIN_CRITERIA = ("FATESOCI_MODI_AV",)


def endurance_limit(curve: LifeCurve) -> float | None:
    """The curve's knee: below it the life is infinite or follows a second, flatter slope.

    None for a single-slope curve, which has no endurance limit.
    """
    if curve.infinite_below or curve.slope_below != curve.slope_above:
        return float(curve.amplitudes[0])
    return None


@dataclass(frozen=True)
class Assessment:
    """The reading of one prognosis."""

    life_hours: float             # shortest life on the joint surface [h] (inf: no damage)
    amplitude_Pa: float | None    # largest equivalent stress amplitude on the searched surface [Pa]
    endurance_limit_Pa: float | None
    damage_below_limit: bool      # the curve continues below the limit on a second slope (Haibach, mud)
    safety_factor: float | None   # endurance limit / largest amplitude
    no_concern: bool              # the life exceeds any service life
    estimated_data: bool          # the material file flags its fatigue data as estimates
    material: str

    @property
    def verdict(self) -> str:
        if self.no_concern:
            return "no fatigue concern: the life exceeds any service life"
        return "fatigue concern: the joint may fail within its service life"

    def text(self) -> str:
        """One line for a terminal or a report."""
        parts = [self.verdict]
        if self.safety_factor is not None:
            parts.append(f"largest equivalent stress amplitude {self.amplitude_Pa / 1e6:.3g} MPa against the "
                         f"endurance limit {self.endurance_limit_Pa / 1e6:.3g} MPa"
                         + (" (below it the curve continues on a second, flatter slope)" if self.damage_below_limit else "")
                         + f": fatigue safety factor {self.safety_factor:.3g}")
        elif self.amplitude_Pa is not None:
            parts.append(f"largest equivalent stress amplitude {self.amplitude_Pa / 1e6:.3g} MPa; the material's "
                         "curve has no endurance limit")
        if self.estimated_data:
            parts.append(f"the material data are estimates ({self.material})")
        return "; ".join(parts)

    def to_dict(self) -> dict:
        finite = {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in asdict(self).items()}
        return {**finite, "verdict": self.verdict, "text": self.text()}


def assess(prognosis: Prognosis, curve: LifeCurve, material_name: str, material_source: str) -> Assessment:
    """Read ``prognosis`` against ``curve``, the life curve its criterion used."""
    k = prognosis.critical_index
    life_h = float(prognosis.life_hours[k])
    amplitude = limit = factor = None
    if prognosis.criterion.name not in STRAIN_CRITERIA:
        searched = prognosis.equivalent_stress[prognosis.searched]
        amplitude = float(np.nanmax(searched)) if np.isfinite(searched).any() else None
        limit = endurance_limit(curve)
        if amplitude is not None and limit is not None:
            factor = limit / amplitude if amplitude > 0 else math.inf
    return Assessment(life_hours=life_h, amplitude_Pa=amplitude, endurance_limit_Pa=limit,
                      damage_below_limit=limit is not None and not curve.infinite_below, safety_factor=factor,
                      no_concern=life_h > SERVICE_LIFE_HOURS, estimated_data="estimate" in material_source.lower(),
                      material=material_name)
