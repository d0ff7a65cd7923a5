"""Calibrate any co-simulated system's parameters to the statistics of a measurement.

The budget of evaluations is spent in three steps, each deciding one thing:

1. **Noise.**  Evaluations at the nominal parameters with different seeds: the spread of each
   statistic over them is the chaos noise, the scale of its distance (a deterministic model, one
   without a ``nuisance``, needs one).
2. **Screening.**  A Morris design over the priors (:mod:`.sensitivity`) decides which parameters
   move some statistic by more than the noise on their own (the screened ones, reported as the
   sensitivity study) and so which get quadratic terms in the surrogate; the others get linear
   ones.  The screening does not decide identifiability: a parameter can move the statistics only
   jointly with others.
3. **Posterior.**  Rounds of a surrogate fit and emcee over *every* parameter (:mod:`.posterior`):
   each round simulates joint draws of the current posterior and refits the surrogate around them.
   The last round's draws are the ensemble (``posterior.csv``, keeping the parameters'
   correlations) and their quantiles decide identifiability: a parameter whose 90 % interval stays
   wider than :data:`IDENTIFIED_WIDTH` of its prior's is reported undetermined (at nominal, with
   its prior's quantiles), whether the screening found it weak or it is determined only jointly
   with others (two acting through their product share a ridge).

The distance's scales are widened by the best point's misfit when the model cannot reach the
measurement (:func:`misfit`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from fmus.errors import InputError, close_names

from .evaluation import Evaluator, Model
from .posterior import STEPS, Surrogate, local_weights, sample_posterior
from .result import WEIGHT, Calibration, Estimate, Prior
from .sensitivity import THRESHOLD, morris_design, morris_screening
from .statistics import Statistic, scales

#: A parameter is identified when its 90 % posterior interval is at most this share of its prior's.
IDENTIFIED_WIDTH = 0.5
#: Rounds of posterior refinement the budget left after the screening is split into.
ROUNDS = 3
#: Rows of ``posterior.csv``.
ENSEMBLE = 400
#: emcee steps of a round before the last, whose draws only choose where to simulate next (the
#: last round's, the reported posterior, run :data:`~.posterior.STEPS`).
ROUND_STEPS = 6000
#: Default statistic floor of a generic model: 0.1 % of the statistic's nominal magnitude.
GENERIC_FLOOR = 1e-3


@dataclass(frozen=True)
class Parameter:
    """A parameter to calibrate, ``component.parameter``, with its prior and unit."""

    name: str
    prior: Prior
    unit: str = ""


@dataclass(frozen=True)
class Plan:
    """How a budget is spent: nominal seeds, Morris trajectories, and evaluations per round."""

    replicates: int
    trajectories: int
    per_round: int

    def total(self, n_parameters: int) -> int:
        return self.replicates + self.trajectories * (n_parameters + 1) + ROUNDS * self.per_round


def minimum_budget(n_parameters: int, chaotic: bool) -> int:
    """The smallest budget that calibrates ``n_parameters``: 4 nominal seeds (1 for a deterministic
    model), two Morris trajectories and rounds of ``n_parameters + 2`` draws each (a linear surrogate
    around the posterior)."""
    return (4 if chaotic else 1) + 2 * (n_parameters + 1) + ROUNDS * (n_parameters + 2)


def plan(budget: int, n_parameters: int, chaotic: bool) -> Plan:
    """Split ``budget`` evaluations: about a tenth on seeds, a third on the Morris design, the rest
    on the rounds; a budget below :func:`minimum_budget` is an InputError."""
    least = minimum_budget(n_parameters, chaotic)
    if budget < least:
        raise InputError(f"a budget of {budget} evaluations is too small for {n_parameters} parameters: "
                         f"at least {least} are needed (--budget)")
    replicates = max(4, budget // 12) if chaotic else 1
    trajectories = int(np.clip(round(budget / 3 / (n_parameters + 1)), 2, 8))
    while True:
        per_round = (budget - replicates - trajectories * (n_parameters + 1)) // ROUNDS
        if per_round >= n_parameters + 2 or trajectories == 2:
            return Plan(replicates, trajectories, per_round)
        trajectories -= 1


def check_parameters(names, known) -> None:
    """Every name in ``names`` is one of ``known``, else one InputError line listing close ones."""
    for n in names:
        if n not in known:
            raise InputError(f"unknown parameter {n!r}{close_names(n, known)}")


def _prior_quantile(p: Prior, q: float) -> float:
    return p.low + q * (p.high - p.low)


def misfit(surrogate: Surrogate, observed: np.ndarray, sigma: np.ndarray, draws: np.ndarray | None) -> float:
    """How much wider than ``sigma`` the misfit of the best surrogate point is (at least 1): the
    square root of its chi-square per statistic (Birge's ratio).  A model that cannot reach the
    measurement (its form differs from the rig's) gets correspondingly wider intervals instead of
    confidently wrong ones."""
    rng = np.random.default_rng(0)
    d = surrogate.dim_
    cloud = rng.uniform(size=(4000, d)) if draws is None else np.vstack([draws, rng.uniform(size=(2000, d))])
    chi2 = np.min(np.sum(((surrogate.predict(cloud) - observed) / sigma) ** 2, axis=1))
    return float(max(1.0, np.sqrt(chi2 / len(observed))))


def calibrate(model: Model, parameters: list, observed, budget: int = 240, statistics: tuple | None = None,
              evaluator: Evaluator | None = None, seed: int = 0, condition: str = "",
              source: dict | None = None) -> tuple[Calibration, dict]:
    """Calibrate ``parameters`` of ``model`` to ``observed``.

    Parameters
    ----------
    model : Model
        The system, what to record, the statistics function, duration, fixed values, nuisance.
    parameters : list of Parameter
        What to calibrate, each with its prior.
    observed : pandas.DataFrame or dict
        The measurement (reduced by ``model.statistics``) or its statistics ``{name: value}``.
    budget : int
        Evaluations to spend (see :func:`plan`).
    statistics : tuple of Statistic, optional
        Floors of the distance's scales (default :data:`GENERIC_FLOOR` relative for every statistic).
    evaluator : Evaluator, optional
        Where evaluations run and are cached (default: this process, no cache).
    seed : int
        Seed of the designs, the seeds of the evaluations and the samplers.

    Returns
    -------
    (Calibration, dict)
        The calibration and the study behind it: ``"sensitivity"`` (mu* per parameter and
        statistic), ``"scale"``, ``"evaluations"``, ``"simulated"`` (the last round's statistics
        table), ``"plan"``, ``"sampler"`` (per round: emcee's walkers, steps, acceptance
        fraction, autocorrelation time and the kept chain's length in it, and the surrogate's degree)
        and the last round's ``"surrogate"`` (on ``u``, the parameters scaled to ``[0, 1]`` over
        their priors), ``"sigma"`` (its distance's scales) and ``"observed"`` (the statistics it fits).
    """
    names = [p.name for p in parameters]
    if len(set(names)) != len(names):
        raise InputError(f"a parameter is named twice in {names}")
    if not names:
        raise InputError("no parameter to calibrate")
    obs = dict(model.statistics(observed)) if isinstance(observed, pd.DataFrame) else dict(observed)
    stat_names = list(obs)
    y_obs = np.array([obs[s] for s in stat_names], float)
    if not np.all(np.isfinite(y_obs)):
        bad = [s for s, v in zip(stat_names, y_obs) if not np.isfinite(v)]
        raise InputError(f"the measurement's statistics {bad} are not finite")
    chaotic = model.nuisance is not None
    spent = plan(budget, len(names), chaotic)
    evaluator = evaluator or Evaluator(model, workers=1)
    rng = np.random.default_rng([seed, 0xCA1])
    seeds = iter(rng.permutation(10**6)[: spent.total(len(names)) + 1] + 10**6)  # unseen by scenario runs

    lo = np.array([p.prior.low for p in parameters])
    hi = np.array([p.prior.high for p in parameters])
    nominal = np.array([p.prior.nominal for p in parameters])

    def theta(row) -> dict:
        return dict(zip(names, map(float, row)))

    def run(rows) -> np.ndarray:
        table = evaluator([theta(r) for r in rows], [next(seeds) for _ in rows])
        missing = [s for s in stat_names if s not in table.columns]
        if missing:
            raise InputError(f"the model's statistics lack {missing} the measurement has")
        return table[stat_names].to_numpy(float)

    # 1. the chaos noise at nominal
    y_nom = run([nominal] * spent.replicates)
    spread = y_nom.std(axis=0, ddof=1) if len(y_nom) > 1 else np.zeros(len(stat_names))
    floors = {s.name: s for s in (statistics or ())}
    table = tuple(floors.get(s, Statistic(s, "", 1e-12, GENERIC_FLOOR)) for s in stat_names)
    scale = scales(table, spread, np.median(y_nom, axis=0))

    # 2. the screening: which parameters get quadratic terms
    design = morris_design(names, list(zip(lo, hi)), spent.trajectories, seed)
    y_design = run(design)
    study = morris_screening(names, list(zip(lo, hi)), design, stat_names, y_design, scale)
    active = [i for i, n in enumerate(names) if n in study.screened]

    # 3. posterior rounds on every parameter, quadratic in the screened ones
    x_all = np.vstack([np.tile(nominal, (len(y_nom), 1)), design])
    y_all = np.vstack([y_nom, y_design])

    def unit(x):
        return (x - lo) / (hi - lo)

    # The local weights measure nearness in the screened parameters, where the surrogate is curved.
    near = active or list(range(len(names)))
    draws, sampler = None, []
    y_last, x_last = y_design, design
    for r in range(ROUNDS + 1):
        u = unit(x_all)
        surrogate = Surrogate(quadratic=tuple(active))
        w = None if draws is None else local_weights(u[:, near], draws[:, near], min_points=3 * (len(names) + 1))
        surrogate.fit(u, y_all, w)
        sigma = np.sqrt(scale**2 + surrogate.residual_**2)
        sigma = sigma * misfit(surrogate, y_obs, sigma, draws)
        draws, info = sample_posterior(surrogate, y_obs, sigma, seed + r, start=None if r == 0 else draws[:200],
                                       steps=STEPS if r == ROUNDS else ROUND_STEPS)
        sampler.append({**info, "degree": surrogate.degree_})
        if r == ROUNDS:
            break
        picks = draws[rng.choice(len(draws), size=spent.per_round, replace=False)]
        x_new = lo + picks * (hi - lo)
        y_new = run(x_new)
        x_all, y_all = np.vstack([x_all, x_new]), np.vstack([y_all, y_new])
        x_last, y_last = x_new, y_new

    # the estimates and the ensemble: joint draws of every parameter
    values = lo + draws * (hi - lo)
    samples = pd.DataFrame(values[rng.choice(len(draws), size=ENSEMBLE, replace=True)], columns=names)
    samples[WEIGHT] = 1.0 / ENSEMBLE
    estimates = []
    for i, p in enumerate(parameters):
        prior = p.prior
        q05, med, q95 = np.quantile(values[:, i], [0.05, 0.5, 0.95])
        if (q95 - q05) <= IDENTIFIED_WIDTH * 0.9 * (prior.high - prior.low):
            estimates.append(Estimate(p.name, p.unit, prior, float(med), float(q05), float(q95), True))
        else:
            estimates.append(Estimate(p.name, p.unit, prior, prior.nominal, _prior_quantile(prior, 0.05),
                                      _prior_quantile(prior, 0.95), False))

    units = {s.name: s.unit for s in table}
    fit = {}
    for j, s in enumerate(stat_names):
        q05, med, q95 = np.quantile(y_last[:, j], [0.05, 0.5, 0.95])
        fit[s] = {"measured": float(y_obs[j]), "median": float(med), "q05": float(q05), "q95": float(q95),
                  "scale": float(scale[j]), "unit": units.get(s, "")}
    fit["distance"] = float(np.sqrt(np.mean(((np.median(y_last, axis=0) - y_obs) / scale) ** 2)))
    sensitivity = {"threshold": THRESHOLD,
                   "strength": dict(zip(names, map(float, study.strength))),
                   "main_statistic": {n: study.main_statistic(n) for n in names}}
    calibration = Calibration(condition, tuple(estimates), samples, fit, None, dict(source or {}))
    return calibration, {"sensitivity": sensitivity, "mu_star": study, "scale": scale,
                         "evaluations": evaluator.count, "simulated_runs": evaluator.simulated,
                         "last_round": pd.DataFrame(y_last, columns=stat_names),
                         "last_values": pd.DataFrame(x_last, columns=names), "plan": spent,
                         "sampler": sampler, "surrogate": surrogate, "sigma": sigma, "observed": y_obs}
