"""Identifiability first: which parameters the statistics determine, by Morris' elementary effects.

SALib's Morris design moves one parameter at a time over a grid of :data:`LEVELS` levels of its
prior; ``mu*`` of a parameter on a statistic is the mean absolute change of the statistic per move
of 2/3 of the prior range.  Each ``mu*`` is measured in the statistic's distance scale (its chaos
spread over seeds, :func:`orchestrator.calibration.statistics.scales`), so it reads as "a move over
the prior shifts this statistic by so many noise widths".  Every evaluation of the design draws its
own seed, so ``mu*`` carries the chaos too: two runs differing by noise alone give about
``2 / sqrt(pi) = 1.13`` scales.  A parameter is screened in when some statistic moves by more than
:data:`THRESHOLD` scales, three times that noise-only level; the others are undetermined by the
measurement, kept at nominal with their prior spread.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Levels of the Morris grid.
LEVELS = 4
#: ``mu*`` (in distance scales) above which a statistic determines a parameter.
THRESHOLD = 3.4


@dataclass(frozen=True)
class Sensitivity:
    """The screening's result.

    Attributes
    ----------
    names : tuple of str
        Parameters, in the design's column order.
    statistics : tuple of str
        Statistics, in the rows' order.
    mu_star : numpy.ndarray, shape (n_statistics, n_parameters)
        Morris ``mu*`` of each parameter on each statistic, in distance scales.
    """

    names: tuple
    statistics: tuple
    mu_star: np.ndarray

    @property
    def strength(self) -> np.ndarray:
        """Largest ``mu*`` of each parameter over the statistics, shape (n_parameters,)."""
        return self.mu_star.max(axis=0)

    @property
    def screened(self) -> tuple:
        """Parameters some statistic determines."""
        return tuple(n for n, s in zip(self.names, self.strength) if s > THRESHOLD)

    def main_statistic(self, name: str) -> str:
        """The statistic that moves most with parameter ``name``."""
        return self.statistics[int(np.argmax(self.mu_star[:, self.names.index(name)]))]


def _problem(names, bounds) -> dict:
    return {"num_vars": len(names), "names": list(names), "bounds": [list(b) for b in bounds]}


def morris_design(names, bounds, trajectories: int, seed: int) -> np.ndarray:
    """SALib's Morris design over ``bounds``: ``trajectories * (len(names) + 1)`` rows of values."""
    from SALib.sample import morris

    return morris.sample(_problem(names, bounds), N=trajectories, num_levels=LEVELS,
                         local_optimization=False, seed=seed)


def morris_screening(names, bounds, design: np.ndarray, statistics: list, outputs: np.ndarray,
                     scale: np.ndarray) -> Sensitivity:
    """``mu*`` of every parameter on every statistic from the design's ``outputs`` (one row per
    design row, one column per statistic), each divided by the statistic's ``scale``."""
    from SALib.analyze import morris

    problem = _problem(names, bounds)
    mu = np.empty((len(statistics), len(names)))
    for j in range(len(statistics)):
        y = outputs[:, j] / scale[j]
        # Each design point's elementary effect is (change / step) with the step in units of the
        # range; times the step (2/3 of the range for 4 levels) it is the change per design move.
        res = morris.analyze(problem, design, y, num_levels=LEVELS, print_to_console=False)
        mu[j] = np.asarray(res["mu_star"]) * (LEVELS / (2.0 * (LEVELS - 1)))
    return Sensitivity(tuple(names), tuple(statistics), mu)
