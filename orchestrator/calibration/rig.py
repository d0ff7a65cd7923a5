"""The drillstring rig as a calibration problem: its priors, its nuisance and its model.

What a rig is uncertain about, by default (:func:`rig_parameters`):

* its operating point: every value the condition's scenario sets and varies (supply voltage,
  weight on bit, cam step), uniform over the scenario's variation (three standard deviations, or
  its ``uniform`` range);
* its physical parameters: those the emulator shifts (:data:`orchestrator.experiments.emulate.SHIFTED`
  and the cam step), uniform over +-:data:`SHIFT` of their value, as the emulator draws them; a
  parameter the scenario also varies gets the hull of both ranges.

The scenario's other variation (the cam phase, the initial lateral disturbance) is the run's
nuisance: drawn per evaluation from its seed, as the chaos a measurement cannot pin down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fmus.errors import InputError

from .calibrate import Parameter
from .evaluation import Model
from .result import Prior, split_name
from .statistics import DEFAULT_ACQUISITION, DrillstringStatistics, statistics_table

#: Relative prior half-width of a physical parameter (the emulator's largest shift).
SHIFT = 0.15
#: Prior half-width of a scenario's normal or relative variation, in its standard deviations.
VARIATION_SIGMAS = 3.0


@dataclass(frozen=True)
class _Settable:
    name: str
    default: float
    unit: str


def _defaults() -> dict:
    """Every parameter and system input of the built-in rig, by ``component.parameter``."""
    from fmus.physics import ports
    from fmus.signals import INPUTS

    out = {f"{c.instance}.{p.name}": _Settable(p.name, p.default, p.unit) for c in ports.COMPONENTS
           for p in c.parameters}
    out.update({".".join(s.source): _Settable(s.source[1], 0.0, s.unit) for s in INPUTS})
    return out


def shifted_names() -> tuple:
    """``component.parameter`` of every parameter the emulator shifts, the cam step last."""
    from orchestrator.experiments.emulate import SHIFTED

    return tuple(f"{c}.{p}" for c, p in SHIFTED) + ("drillstring.cam_step",)


#: Bounds a parameter cannot leave whatever a prior's width asks: a gear efficiency is at most 1.
PHYSICAL_LIMITS = {"motor.eta": (0.0, 1.0)}


def within_physical_limits(name: str, low: float, high: float) -> tuple[float, float]:
    """``(low, high)`` cut to :data:`PHYSICAL_LIMITS` of ``name``."""
    floor, ceiling = PHYSICAL_LIMITS.get(name, (-math.inf, math.inf))
    return max(low, floor), min(high, ceiling)


def parameter_prior(scenario, name: str) -> Prior | None:
    """The prior of ``name`` in ``scenario``'s condition; None when its value is zero (no relative
    range: the parameter is not calibrated, e.g. the cam step on a flat base)."""
    defaults = _defaults()
    spec = scenario.variation.get(name)
    base = scenario.operating.get(name, defaults[name].default if name in defaults else None)
    lows, highs = [], []
    if spec is not None:
        (kind, arg), = spec.items()
        if kind == "normal":
            lows.append(base - VARIATION_SIGMAS * float(arg)), highs.append(base + VARIATION_SIGMAS * float(arg))
        elif kind == "relative":
            half = VARIATION_SIGMAS * float(arg) * abs(base)
            lows.append(base - half), highs.append(base + half)
        else:
            lows.append(float(arg[0])), highs.append(float(arg[1]))
    if spec is None or name in shifted_names():
        ref = [base] if spec is None else [lows[0], highs[0]]
        lows.append(min(ref) - SHIFT * abs(min(ref))), highs.append(max(ref) + SHIFT * abs(max(ref)))
    low, high = within_physical_limits(name, min(lows), max(highs))
    if not high > low:
        return None
    nominal = base if spec is None or "uniform" not in spec else 0.5 * (float(spec["uniform"][0]) + float(spec["uniform"][1]))
    return Prior(float(nominal), float(low), float(high))


def parameter_names(text: str | None) -> list[str] | None:
    """The names of a ``--parameters`` list, ``a.b,c.d``; None when none was given."""
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise InputError("--parameters names no parameter")
    return names


def rig_parameters(scenario, names=None) -> tuple[list, list]:
    """The parameters to calibrate in ``scenario``'s condition and the names left out (zero value).

    ``names`` (``component.parameter`` strings) replaces the default list: the scenario's varied
    operating values, then :func:`shifted_names`.  An unknown name is an InputError listing close ones.
    """
    from .calibrate import check_parameters

    defaults = _defaults()
    if names is None:
        operating = [k for k in scenario.operating if k in scenario.variation]
        names = operating + [n for n in shifted_names() if n not in operating]
    else:
        for n in names:
            split_name(n)
        check_parameters(names, list(defaults))
        if any(defaults[n].name == "n_segments" for n in names):
            raise InputError("drillstring.n_segments is the model's form, not a calibrated parameter")
    out, left = [], []
    for n in names:
        prior = parameter_prior(scenario, n)
        if prior is None:
            left.append(n)
        else:
            out.append(Parameter(n, prior, defaults[n].unit))
    return out, left


@dataclass(frozen=True)
class ScenarioNuisance:
    """The run-to-run variation of ``scenario`` outside the calibrated ``parameters``, from a seed."""

    scenario: object
    parameters: tuple

    def __call__(self, seed: int) -> dict:
        from .result import nested

        flat = {f"{c}.{p}": v for c, vals in self.scenario.sample(seed).items() for p, v in vals.items()}
        return nested({k: v for k, v in flat.items() if k in self.scenario.variation and k not in self.parameters})


def rig_model(system, scenario, parameters: list, duration: float, n_segments: int | None = None,
              acquisition: str = DEFAULT_ACQUISITION) -> Model:
    """The drillstring model of ``scenario``'s condition: its surface measurements recorded for
    ``duration`` [s] and reduced by :class:`DrillstringStatistics` with the floors of the
    measurement's ``acquisition`` chain, the scenario's operating values under the calibrated ones
    (``n_segments`` sets the model's form)."""
    from fmus.signals import MEASUREMENTS

    from .result import nested

    values = nested(scenario.operating)
    if n_segments is not None:
        values.setdefault("drillstring", {})["n_segments"] = int(n_segments)
    record = tuple(s.name if s.name in system.outputs else s.source for s in MEASUREMENTS)
    return Model(system, record, DrillstringStatistics(scenario.settle, acquisition), float(duration), values,
                 ScenarioNuisance(scenario, tuple(p.name for p in parameters)),
                 columns=tuple(s.name for s in MEASUREMENTS))


def score_forms(table_statistics: dict, scenario, system, parameters: list, duration: float, candidates: tuple,
                cache=None, workers: int | None = None, scheduler: str | None = None, seed: int = 0,
                progress: bool = False, acquisition: str = DEFAULT_ACQUISITION):
    """Simulate each of ``candidates`` (segment counts) :data:`FORM_SEEDS` times at ``parameters``'
    nominal values and choose among them (:func:`.form.choose_form`): returns the
    :class:`.form.FormChoice` and the number of runs simulated (not read from the cache)."""
    from .evaluation import Evaluator
    from .form import FORM_SEEDS, choose_form, form_distances

    names = list(table_statistics)
    y_obs = np.array([table_statistics[n] for n in names], float)
    nominal = {p.name: p.prior.nominal for p in parameters}
    # unseen by the calibration's seeds (10**6 and up) and by scenario runs
    seeds = [int(s) for s in np.random.default_rng([seed, 0xF02]).permutation(10**6)[:FORM_SEEDS] + 2 * 10**6]
    simulated, runs = {}, 0
    for n in candidates:
        model = rig_model(system, scenario, parameters, duration, n, acquisition)
        with Evaluator(model, cache=cache, workers=workers, scheduler=scheduler, progress=progress,
                       budget=FORM_SEEDS) as ev:
            simulated[n] = ev([nominal] * FORM_SEEDS, seeds)[names].to_numpy(float)
            runs += ev.simulated
    return choose_form(form_distances(y_obs, simulated, statistics_table(acquisition), seed)), runs


#: Default evaluations of a rig's calibration (about 10 CPU-minutes for a 30 s measurement).
DEFAULT_BUDGET = 240


def calibrate_rig(table, scenario, system=None, names=None, budget: int = DEFAULT_BUDGET,
                  duration: float | None = None, workers: int | None = None, scheduler: str | None = None,
                  seed: int = 0, progress: bool = False, cache=None, n_segments=None,
                  source: dict | None = None, priors: dict | None = None, acquisition: str = DEFAULT_ACQUISITION):
    """Calibrate the rig that measured ``table`` (a checked measurement table) in ``scenario``'s condition.

    ``names`` chooses the parameters (default :func:`rig_parameters`), ``priors``
    (``{"component.parameter": Prior}``) replaces the condition's prior of some of them (a
    recalibration after a drift searches around the rig's values before it); each evaluation
    simulates ``duration`` [s] (default: the measurement's span).  ``n_segments`` is the model's form: None
    (the system's), a segment count, or a tuple of candidate counts the measurement chooses among
    (:mod:`.form`), whose evaluations are spent of ``budget``.  ``acquisition`` names the chain the
    measurement went through (:data:`.statistics.ACQUISITIONS`), whose floors the statistics, the
    measurement's and every evaluation's, take; the calibration records it.  Returns (calibration, study, model);
    the model's ``values`` are the condition's operating point the calibration starts from, and
    ``study["form"]`` is the :class:`~.form.FormChoice` when candidates were given.
    """
    from orchestrator.system.spec import builtin_system

    from .calibrate import calibrate, minimum_budget, plan
    from .evaluation import Evaluator, default_cache
    from .form import form_cost

    system = system or builtin_system()
    statistics = DrillstringStatistics(scenario.settle, acquisition)  # an unknown chain fails here
    observed = statistics(table)  # a table too short fails here, before any run
    parameters, left = rig_parameters(scenario, names)
    if priors:
        from dataclasses import replace

        parameters = [replace(p, prior=priors.get(p.name, p.prior)) for p in parameters]
    candidates = tuple(n_segments) if isinstance(n_segments, (tuple, list)) else None
    spent_on_form = form_cost(candidates)
    least = minimum_budget(len(parameters), True) + spent_on_form
    if spent_on_form and budget < least:
        raise InputError(f"a budget of {budget} evaluations is too small for {len(parameters)} parameters and "
                         f"{len(candidates)} candidate forms: at least {least} are needed (--budget)")
    plan(budget - spent_on_form, len(parameters), True)
    if duration is None:
        t = table["time"].to_numpy(float)
        duration = float(round(t[-1] - t[0], 6))
    cache = default_cache() if cache is None else cache
    choice, form_simulated = None, 0
    if candidates is not None and len(candidates) == 1:
        n_segments = candidates[0]
    elif candidates is not None:
        choice, form_simulated = score_forms(observed, scenario, system, parameters, duration, candidates, cache,
                                             workers, scheduler, seed, progress, acquisition)
        n_segments = choice.n_segments
    model = rig_model(system, scenario, parameters, duration, n_segments, acquisition)
    with Evaluator(model, cache=cache, workers=workers, scheduler=scheduler,
                   progress=progress, budget=budget - spent_on_form) as ev:
        calibration, study = calibrate(model, parameters, observed, budget - spent_on_form,
                                       statistics_table(acquisition), ev, seed, scenario.name, source)
    study["not_calibrated"] = left
    study["evaluations"] += spent_on_form
    study["simulated_runs"] += form_simulated
    study["form"] = choice
    from dataclasses import replace

    calibration = replace(calibration, acquisition=acquisition)
    if n_segments is not None:
        calibration = replace(calibration, n_segments=int(n_segments))
    return calibration, study, model
