"""The drillstring's form chosen from the measurement: its segment count, the paper's "appropriate
complexity".

A rig differs from any model in form, so the calibration may choose the segment count the
measurement supports.  Each candidate form is simulated :data:`FORM_SEEDS` times at the
condition's nominal values (the calibration has not run yet), with the same seeds for every form,
and scored by the calibration's own distance: the root mean square over the statistics of
``(median over seeds - measured) / scale``, the scale being the chaos spread over every form's
seeds in quadrature with the statistic's floor (:func:`.statistics.scales`).  The distance's own
uncertainty is its standard deviation over bootstrap resamples of the seeds.

The rule (:func:`choose_form`): the forms whose distance is within :data:`WITHIN` standard errors of
the best one cannot be told from it by the measurement, and of those the simplest (fewest segments)
is chosen.

What the measurement tells (``tests/benchmarks/bench_segment_form.py``, emulated 12-segment rigs
re-simulated at their true values in 6 to 18 segments, 5 seeds each):

* stick-slip and bit bounce (SS-M, BB-M): the form does not show.  The forms' median statistics
  differ from the 9-segment ones by 0.05-0.21 scale units (rms), where the seed noise of such a
  median difference is 0.8; their distances to the measurement agree within 0.05 (standard errors
  0.1-0.4).  The excited loads do not depend on it either (Fz and Mz std within 4 % across forms),
  only the bending moment, which is not excited there, does (+40 to +264 % at 6 segments, -28 to
  -61 % at 12-18, against 9);
* whirl (WH-L): at the condition's nominal values the lateral band powers and kurtosis move by 1-3
  scale units between forms (4 seeds), and the loads with them (Fz std -52 % at 6 segments, +40 %
  at 15, against 9); yet the emulated 12-segment rig, re-simulated at its true values, is not
  singled out (distance 1.03 +- 0.07 in 9 segments, 1.10 +- 0.07 in 12, 1.12 +- 0.09 in 15: half
  of its seeds fall out of whirl), and at nominal values the score mixes the form with the rig's
  parameter offsets (15 segments chosen for it among 6-15).

Hence forms coarser than the system's are no candidates of ``auto`` (:data:`AUTO`): where the
statistics cannot tell them apart the rule would pick them, and their bending loads are far from a
finer string's.  And the calibration keeps the system's form unless asked (``--segments``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from fmus.errors import InputError

#: Evaluations per candidate form (the same seeds for every form).
FORM_SEEDS = 4
#: A form is told apart from the best when its distance exceeds the best's by this many standard errors.
WITHIN = 2.0
#: Candidates of ``--segments auto``, as multiples of the system's own segment count.
AUTO = (1.0, 4.0 / 3.0, 5.0 / 3.0)
#: Bootstrap resamples of the seeds for a distance's standard error.
RESAMPLES = 400


def _segments_parameter():
    from fmus.physics import ports

    return next(p for c in ports.COMPONENTS if c.instance == "drillstring" for p in c.parameters
                if p.name == "n_segments")


def system_segments(system) -> int:
    """``system``'s own drillstring segment count: its value, else the FMU's default."""
    return int(system.values.get("drillstring", {}).get("n_segments", _segments_parameter().default))


def parse_segments(text: str | None, default: int) -> tuple[int, ...] | None:
    """``--segments``: None (the system's form), ``N``, a candidate list ``N,M,...`` or ``auto``
    (:data:`AUTO` times ``default``, the system's count); a bad one is one InputError line."""
    if text is None:
        return None
    low, high = int(_segments_parameter().low), int(_segments_parameter().high)
    if text.strip() == "auto":
        return tuple(sorted({int(round(a * default)) for a in AUTO if low <= round(a * default) <= high}))
    out = []
    for item in text.split(","):
        try:
            n = int(item)
        except ValueError:
            raise InputError(f"--segments {text!r}: give a segment count, a list N,M,... or auto") from None
        if not low <= n <= high:
            raise InputError(f"--segments {text!r}: a segment count is in [{low}, {high}], got {n}")
        out.append(n)
    if len(set(out)) != len(out):
        raise InputError(f"--segments {text!r} names a form twice")
    return tuple(sorted(out))


def form_cost(candidates: tuple | None) -> int:
    """Evaluations the form choice spends of the budget (none for one given form)."""
    return FORM_SEEDS * len(candidates) if candidates and len(candidates) > 1 else 0


@dataclass(frozen=True)
class FormScore:
    """One candidate form's score: its distance to the measurement and that distance's standard error."""

    n_segments: int
    distance: float
    error: float
    evaluations: int


@dataclass(frozen=True)
class FormChoice:
    """The form chosen and every candidate's score."""

    n_segments: int
    scores: tuple
    rule: str

    def to_json(self) -> dict:
        return {"n_segments": self.n_segments, "rule": self.rule,
                "candidates": {str(s.n_segments): {k: v for k, v in asdict(s).items() if k != "n_segments"}
                               for s in self.scores}}

    def summary(self) -> str:
        """One line: the choice and each candidate's distance."""
        scores = ", ".join(f"{s.n_segments}: {s.distance:.2f} +- {s.error:.2f}" for s in self.scores)
        return f"form: {self.n_segments} segments (distance per segment count {scores}; {self.rule})"


def form_distances(y_obs: np.ndarray, simulated: dict, statistics: tuple, seed: int = 0) -> list[FormScore]:
    """Each form's distance to ``y_obs`` (n_stats,) from its seeds' statistics ``simulated``
    (``{n_segments: array (n_seeds, n_stats)}``), on one scale for all forms."""
    from .statistics import scales

    forms = sorted(simulated)
    stacked = np.vstack([simulated[f] for f in forms])
    pooled = np.sqrt(np.mean([simulated[f].var(axis=0, ddof=1) for f in forms], axis=0))
    scale = scales(statistics, pooled, np.median(stacked, axis=0))
    rng = np.random.default_rng([seed, 0xF0F])

    def distance(y):
        return float(np.sqrt(np.mean(((np.median(y, axis=0) - y_obs) / scale) ** 2)))

    out = []
    for f in forms:
        y = simulated[f]
        boot = [distance(y[rng.integers(0, len(y), len(y))]) for _ in range(RESAMPLES)]
        out.append(FormScore(int(f), distance(y), float(np.std(boot, ddof=1)), len(y)))
    return out


def choose_form(scores: list) -> FormChoice:
    """The simplest form whose distance is within :data:`WITHIN` standard errors of the best one's."""
    best = min(scores, key=lambda s: s.distance)
    close = [s for s in scores if s.distance - best.distance <= WITHIN * np.hypot(s.error, best.error)]
    chosen = min(close, key=lambda s: s.n_segments)
    if chosen is best:
        rule = "the best distance" if len(close) == 1 else \
            f"the best distance and the simplest of those within {WITHIN:g} standard errors of it"
    else:
        rule = (f"the simplest of the forms within {WITHIN:g} standard errors of the best "
                f"({best.n_segments} segments): the measurement does not tell them apart")
    return FormChoice(chosen.n_segments, tuple(scores), rule)
