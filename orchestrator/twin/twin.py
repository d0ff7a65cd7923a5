"""The digital twin end to end (paper Fig. 2): measurements -> vibration condition -> reconfigured
simulation -> bit-joint load history -> remaining fatigue life, with a report.

1. The measured surface signals are classified window by window by the HMM bank (label,
   per-class average log-likelihoods, calibrated posteriors, a smoothed condition timeline).
   If the measurement is out of distribution (most windows ``UNKNOWN``), the prognosis stops and
   says so instead of guessing.
2. For every condition with a posterior of at least ``min_posterior``, the bond-graph system is
   run in that condition's parameter set (paper Section VIII-C) to get the bit-joint load history:
   the nominal one, or with a calibration (``drilltwin calibrate``) the calibrated rig's (its
   posterior medians and segment count over the scenario). Histories are kept in a database keyed
   by system, values, duration and package version, and reused when they match (the paper's
   "database for a rapid fatigue prognosis").
3. Each history goes through the fatigue model; the report gives the life of the identified
   condition, the posterior-weighted life (damage rates weighted by the posteriors) and the worst
   plausible life (the shortest among the plausible conditions). On a calibrated rig, also the
   identified condition's life on the nominal rig and the 5-95 % life interval over an ensemble:
   ``life_draws`` posterior parameter sets and an attractor search of ``attractor_states`` initial
   states at the posterior medians, each run in parallel processes for its loads and surface
   statistics, weighted by how well those match the measurement's; the fatigue is run only for the
   members that carry the weight (:func:`calibrated_ensemble`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from classifiers.labels import UNKNOWN
from fmus.errors import InputError
from fmus.files import file_sha256
from fmus.physics.jit import cache_root
from fmus.signals import BIT_JOINT_LOADS, TIME

from orchestrator.calibration.statistics import ACQUISITIONS, DEFAULT_ACQUISITION, check_acquisition
from orchestrator.experiments.io import read_table, write_json, write_table

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TwinSettings:
    """Options of a twin run."""

    window_s: float | None = None
    hop_s: float | None = None
    duration: float = 10.0        # reconfigured simulation [s]
    settle: float = 2.0           # start-up left out of the load history [s]
    min_posterior: float = 0.05   # a condition at least this probable is prognosed
    max_unknown: float = 0.5      # above this fraction of UNKNOWN windows, no prognosis
    seed: int = 0
    geometry: str | None = None
    material: str | None = None
    calibration: str | None = None   # calibration directory: prognose the calibrated rig
    calibrate: bool = False       # calibrate the rig on the measurement first (into the report's calibration/)
    budget: int | None = None     # co-simulations of that calibration (default: calibrate's)
    life_draws: int = 15          # posterior parameter sets in the weighted ensemble (0: none)
    attractor_states: int = 48    # initial states searched at the posterior medians for the rig's attractor (loads only; 0: none)
    workers: int | None = None    # local processes for the life interval (default: one per core)
    acquisition: str = DEFAULT_ACQUISITION  # the measurement's chain (its calibration's), whose floors every surface statistic takes

    def __post_init__(self):
        if not self.duration > self.settle >= 0:
            raise InputError(f"the reconfigured run ({self.duration} s) must outlast its settling time ({self.settle} s)")
        if not 0 < self.min_posterior < 1:
            raise InputError(f"min_posterior must be in (0, 1), got {self.min_posterior}")
        if self.calibrate and self.calibration is not None:
            raise InputError("--calibrate makes a calibration; --calibration DIR uses one: give one of them")
        if self.life_draws < 0 or self.life_draws == 1:
            raise InputError(f"--life-draws must be 0 (no interval) or at least 2, got {self.life_draws}")
        if self.attractor_states < 0:
            raise InputError(f"--attractor-states must be at least 0, got {self.attractor_states}")
        if self.workers is not None and self.workers < 1:
            raise InputError(f"--workers must be at least 1, got {self.workers}")
        check_acquisition(self.acquisition)


# ---------------------------------------------------------------------------------------------
# 1. classification
# ---------------------------------------------------------------------------------------------
def overall_condition(result, max_unknown: float) -> tuple[str, dict, float]:
    """The measurement's condition, mean posterior per class over accepted windows, UNKNOWN share."""
    labels = np.array(result.labels)
    unknown = float(np.mean(labels == UNKNOWN))
    accepted = labels != UNKNOWN
    if unknown > max_unknown or not accepted.any():
        return UNKNOWN, {c: 0.0 for c in result.classes}, unknown
    post = result.posterior[accepted].mean(axis=0)
    posterior = {c: float(p) for c, p in zip(result.classes, post)}
    return max(posterior, key=posterior.get), posterior, unknown


# ---------------------------------------------------------------------------------------------
# 2. reconfigured simulation with its load-history database
# ---------------------------------------------------------------------------------------------
def load_database() -> Path:
    return cache_root() / "load_histories"


def load_history(condition: str, settings: TwinSettings, progress=None,
                 overrides: dict | None = None) -> tuple[pd.DataFrame, dict, bool]:
    """Bit-joint loads of ``condition`` run in its parameter set, with ``overrides`` (``{component:
    {parameter: value}}``, a calibrated rig's values) over it: (loads, record, reused)."""
    from fmus.version import package_version
    from orchestrator.experiments.run import run_scenario
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    scenario = get_scenario(condition)
    system = builtin_system()
    values = scenario.sample(settings.seed)
    for comp, vals in (overrides or {}).items():
        values.setdefault(comp, {}).update(vals)
    key_data = {"system": {n: file_sha256(p) for n, p in system.components.items()}, "values": values,
                "duration": settings.duration, "version": package_version(), "scenario": condition}
    key = hashlib.sha256(json.dumps(key_data, sort_keys=True, default=float).encode()).hexdigest()[:24]
    db = load_database()
    path = db / f"{condition}_{key}.parquet"
    if path.exists():
        record = json.loads(path.with_suffix(".json").read_text())
        if statistics_key(settings.acquisition) in record:  # one kept without them is run again below
            return read_table(path), record, True
    run = run_scenario(scenario, settings.seed, settings.duration, overrides=overrides, system=system, progress=progress)
    loads = run.loads[run.loads[TIME.name] >= settings.settle].reset_index(drop=True)
    record = {**key_data, "label_by_truth": run.label, "metrics": run.metrics,
              "mean_rotary_speed": float(run.measurements["rotary_speed"][run.measurements[TIME.name] >= settings.settle].mean()),
              **{statistics_key(a): surface_statistics(run.measurements, scenario.settle, a) for a in ACQUISITIONS}}
    write_table(loads, path)
    write_json(record, path.with_suffix(".json"))
    return loads, record, False


def statistics_key(acquisition: str) -> str:
    """The load-history record's entry of the surface statistics under ``acquisition``'s floors."""
    # The DAQ's keeps the name records had before chains were named, so the database stays valid.
    return "surface_statistics" if acquisition == DEFAULT_ACQUISITION else f"surface_statistics_{acquisition}"


def surface_statistics(measurements: pd.DataFrame, settle: float, acquisition: str = DEFAULT_ACQUISITION) -> dict | None:
    """The calibration's statistics of a run's or a measurement's four surface channels, with the
    floors of ``acquisition``'s chain (:class:`~orchestrator.calibration.statistics.DrillstringStatistics`),
    which weigh the twin's ensemble members (:mod:`.attractors`); None for a record too short for them."""
    from orchestrator.calibration.statistics import MIN_SECONDS, DrillstringStatistics

    t = measurements[TIME.name].to_numpy(float)
    if len(t) < 2 or t[-1] - t[0] - settle < MIN_SECONDS:
        return None
    return DrillstringStatistics(settle, acquisition)(measurements)


# ---------------------------------------------------------------------------------------------
# 2b. the calibrated rig
# ---------------------------------------------------------------------------------------------
def rig_calibration(settings: TwinSettings, measurement, condition: str, out_dir: Path | None = None):
    """The calibration of the rig that produced ``measurement``, whose condition is ``condition``: the
    one in ``settings.calibration``, checked against the system; with ``settings.calibrate``, one made
    now from the measurement (:func:`orchestrator.calibration.rig.calibrate_rig`, written to
    ``out_dir/calibration``); else None, to prognose the nominal rig.
    """
    from orchestrator.calibration.result import read_calibration
    from orchestrator.experiments.run import check_values
    from orchestrator.system.spec import builtin_system

    if settings.calibrate:
        from classifiers.measurements import read_measurements
        from orchestrator.calibration.files import write_calibration
        from orchestrator.calibration.rig import DEFAULT_BUDGET, calibrate_rig
        from orchestrator.experiments.scenarios import get_scenario

        system = builtin_system()
        budget = DEFAULT_BUDGET if settings.budget is None else settings.budget
        calibration, study, model = calibrate_rig(read_measurements(Path(measurement)), get_scenario(condition),
                                                  system, budget=budget, workers=settings.workers,
                                                  seed=settings.seed, source={"path": str(measurement)})
        directory = write_calibration(Path(out_dir) / "calibration", calibration, system, model.values,
                                      study.get("sensitivity"))
        return read_calibration(directory)
    if settings.calibration is None:
        return None
    calibration = read_calibration(settings.calibration)
    try:
        check_values(builtin_system(), calibration.values())
    except InputError as exc:
        raise InputError(f"{settings.calibration}: {exc}") from None
    return calibration


def _scenario_keys(condition: str) -> set:
    """``component.parameter`` names the library scenario ``condition`` sets (none for another name)."""
    from orchestrator.experiments.scenarios import library

    scenario = library().get(condition)
    return set(scenario.operating) | set(scenario.variation) if scenario else set()


def applicable(values: dict, calibrated_in: str, condition: str) -> dict:
    """The part of a calibration's ``values`` (made in ``calibrated_in``) that holds in ``condition``.

    In its own condition, all of it. In another, the rig's parameters only: stiffness, friction and
    motor constants belong to the rig whatever it drills, while the operating point a calibration
    estimates (supply voltage, weight on bit, cam step...) belongs to the condition it was made in, so
    whatever either scenario sets is left at ``condition``'s own values.
    """
    if condition == calibrated_in:
        return values
    set_by = _scenario_keys(calibrated_in) | _scenario_keys(condition)
    kept = {comp: {p: v for p, v in vals.items() if f"{comp}.{p}" not in set_by} for comp, vals in values.items()}
    return {comp: vals for comp, vals in kept.items() if vals}


def parameter_table(calibration) -> list[dict]:
    """The calibration's parameters as the report shows them: prior, posterior median and 5-95 %, identifiable."""
    return [{"name": e.name, "unit": e.unit, "prior_nominal": e.prior.nominal, "prior_low": e.prior.low,
             "prior_high": e.prior.high, "median": e.median, "q05": e.q05, "q95": e.q95,
             "identifiable": e.identifiable} for e in calibration.estimates]


def _prognose(condition: str, settings: TwinSettings, overrides: dict | None, scales: dict | None = None) -> dict:
    """One reconfigured run and its life (a worker's job: module level, so a process pool can run it);
    with ``scales`` (``{channel: factor}``, :func:`~.attractors.load_scales`), the fatigue is run on
    its loads scaled by them (:func:`~.attractors.scaled_history`), its amplitudes are its run's."""
    from .attractors import member_figures, scaled_history

    loads, record, reused = load_history(condition, settings, overrides=overrides)
    life = joint_life(scaled_history(loads, scales or {}), record["mean_rotary_speed"], settings)
    return {**life, **member_figures(loads, life), "load_history_reused": reused, "load_scale": scales or {},
            "label_by_truth": record["label_by_truth"], "surface_statistics": record[statistics_key(settings.acquisition)]}


def _search(condition: str, settings: TwinSettings, overrides: dict | None) -> dict:
    """One reconfigured run without its fatigue: its load amplitudes and surface statistics, what an
    attractor search weighs (a worker's job, as :func:`_prognose`)."""
    from .attractors import load_figures

    loads, record, reused = load_history(condition, settings, overrides=overrides)
    return {**load_figures(loads), "load_history_reused": reused, "label_by_truth": record["label_by_truth"],
            "surface_statistics": record[statistics_key(settings.acquisition)]}


def run_many(condition: str, jobs: list) -> list[dict]:
    """Each ``(job, settings, overrides, *args)`` of ``jobs`` (``job`` :func:`_prognose`, or
    :func:`_search` for no fatigue), in local processes (the first job's ``workers``, default one per
    core) when there are several; in order."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    if not jobs:
        return []
    workers = min(jobs[0][1].workers or os.cpu_count() or 1, len(jobs))
    if workers <= 1:
        return [job(condition, settings, *rest) for job, settings, *rest in jobs]
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futures = [pool.submit(job, condition, settings, *rest) for job, settings, *rest in jobs]
        return [f.result() for f in futures]


# ---------------------------------------------------------------------------------------------
# 3. fatigue
# ---------------------------------------------------------------------------------------------
def joint_life(loads: pd.DataFrame, rotary_speed: float, settings: TwinSettings, out_dir: Path | None = None,
               progress: bool = False) -> dict:
    """Fatigue prognosis of one load history; writes the fatigue outputs into ``out_dir`` if given."""
    from fatigue.api import bit_joint_life
    from fatigue.geometry import load_joint
    from fatigue.materials import load_material

    geometry, mesh_settings = load_joint(settings.geometry)
    material = load_material(settings.material)
    t = loads[TIME.name].to_numpy()
    x = loads[[s.name for s in BIT_JOINT_LOADS]].to_numpy()
    run = bit_joint_life(t, x, geometry, mesh_settings, material, rotary_speed=abs(rotary_speed) or 1e-9,
                         progress=progress)
    prog = run.prognosis
    k = prog.critical_index
    life = float(prog.life_seconds[k])
    summary = {
        "min_life_s": life,
        "min_life_hours": life / 3600.0,
        "critical_mesh_node": int(prog.nodes[k]),
        "critical_point_m": [float(v) for v in run.model.mesh.points[prog.nodes[k]]],
        "critical_normal": [float(v) for v in prog.normal[k]],
        "equivalent_stress_Pa": float(prog.equivalent_stress[k]),
        "criterion": prog.criterion.name,
        "assessment": run.assessment().to_dict(),
    }
    if out_dir is not None:
        from fatigue.outputs import write_outputs

        written = write_outputs(out_dir, run.model, prog, t, x, {**run.metadata(), "assessment": summary["assessment"]})
        summary["files"] = {k: str(Path(v).name) for k, v in (written or {}).items()}
    return summary


def combine_lives(lives: dict, posterior: dict) -> dict:
    """Posterior-weighted life (damage rates weighted by the posteriors) and the worst plausible life."""
    weight = sum(posterior[c] for c in lives)
    rate = sum(posterior[c] / lives[c] for c in lives) / weight
    worst = min(lives, key=lives.get)
    return {"weighted_life_s": float(1.0 / rate) if rate > 0 else float("inf"),
            "worst_condition": worst, "worst_life_s": float(lives[worst])}


# ---------------------------------------------------------------------------------------------
# the whole twin
# ---------------------------------------------------------------------------------------------
def run_twin(input_path, model_dir, out_dir, settings: TwinSettings = TwinSettings(), progress: bool = False) -> dict:
    """Classify ``input_path``, prognose the plausible conditions, write report.json and report.html.

    ``progress`` draws bars for the reconfigured runs and the fatigue stages on a terminal.
    """
    from classifiers.hmm_bank import HMMBank

    from orchestrator.experiments.run import progress_bar

    out = Path(out_dir)
    bank = HMMBank.load(Path(model_dir))
    meas = read_table(input_path)
    result = bank.classify_frame(meas, settings.window_s, settings.hop_s, source=str(input_path))
    condition, posterior, unknown = overall_condition(result, settings.max_unknown)
    out.mkdir(parents=True, exist_ok=True)
    report = {
        "input": str(input_path), "model": str(model_dir), "settings": asdict(settings),
        "classification": result.to_dict(), "condition": condition, "posterior": posterior,
        "unknown_fraction": unknown, "prognosis": None,
    }
    if condition == UNKNOWN:
        report["statement"] = (f"{100 * unknown:.0f} % of the windows are out of distribution (sensor fault or a "
                               "condition never trained): no prognosis is made rather than a guess.")
        # the loads and life field a previous run left in this folder are not this report's
        (out / "loads.csv").unlink(missing_ok=True)
        shutil.rmtree(out / "fatigue", ignore_errors=True)
    else:
        calibration = rig_calibration(settings, input_path, condition, out)
        if settings.calibrate:  # the report names the calibration made now as it names a given one
            settings = replace(settings, calibration=str(out / "calibration"), calibrate=False)
        if calibration is not None:  # the members' statistics take the floors the calibration's took
            settings = replace(settings, acquisition=calibration.acquisition or DEFAULT_ACQUISITION)
        from .attractors import member_figures

        plausible = [c for c, p in sorted(posterior.items(), key=lambda kv: -kv[1]) if p >= settings.min_posterior]
        lives, details, identified = {}, {}, None
        for c in plausible:
            bar = progress_bar(f"re-running {c}") if progress else None
            overrides = applicable(calibration.values(), calibration.condition, c) if calibration else None
            loads, record, reused = load_history(c, settings, bar, overrides=overrides)
            target = out / "fatigue" if c == condition else None
            life = joint_life(loads, record["mean_rotary_speed"], settings, target, progress=progress)
            lives[c] = life["min_life_s"]
            details[c] = {**life, "posterior": posterior[c], "load_history_reused": reused,
                          "label_by_truth": record["label_by_truth"],
                          "rig": "nominal" if calibration is None else
                                 "calibrated" if c == calibration.condition else "calibrated, rig parameters only"}
            if c == condition:
                write_table(loads, out / "loads.csv")
                identified = {**member_figures(loads, life), "surface_statistics": record[statistics_key(settings.acquisition)],
                              "label_by_truth": record["label_by_truth"]}
        calibrated = {"nominal_life_s": lives[condition], "calibration": None}
        if calibration is not None:
            calibrated = calibrated_prognosis(calibration, condition, settings, out, meas, identified)
            if calibrated["life_interval"]:  # the calibrated rig's life is its ensemble's weighted median
                lives[condition] = calibrated["life_interval"]["median_s"]
        report["prognosis"] = {"identified": condition, "identified_life_s": lives[condition],
                               "identified_life_hours": lives[condition] / 3600.0, **combine_lives(lives, posterior),
                               "conditions": details,
                               "rig": "nominal" if calibration is None else "calibrated", **calibrated}
    from .report import write_report

    write_report(report, meas, result, bank, Path(model_dir), out)
    return report


def posterior_jobs(calibration, condition: str, settings: TwinSettings) -> list:
    """``settings.life_draws`` ``(settings, overrides)`` pairs for :func:`calibrated_ensemble`:
    posterior draws of the calibrated rig in ``condition``, each from an initial state of its own (seeds after ``settings.seed``)."""
    if not settings.life_draws:
        return []
    return [(replace(settings, seed=settings.seed + 1 + i), applicable(d, calibration.condition, condition))
            for i, d in enumerate(calibration.draws(settings.life_draws, seed=settings.seed))]


def attractor_jobs(calibration, condition: str, settings: TwinSettings) -> list:
    """``settings.attractor_states`` ``(settings, overrides)`` pairs for :func:`calibrated_ensemble`:
    the calibrated rig in ``condition`` at its posterior medians, each from an initial state of its own (the seeds after the posterior
    draws')."""
    values = applicable(calibration.values(), calibration.condition, condition)
    first = settings.seed + 1 + settings.life_draws
    return [(replace(settings, seed=first + i), values) for i in range(settings.attractor_states)]


def observed_statistics(calibration, condition: str, measurement: pd.DataFrame | None) -> tuple:
    """What the calibrated rig's ensemble is weighed against: ``measurement``'s surface statistics and
    their scales (the calibration's; None for the members' own spread, in a calibration that keeps
    none). None for both when the members cannot be weighed: no measurement, one too short for the
    statistics, or a calibration made in another condition (its scales and operating point are
    another measurement's)."""
    from orchestrator.experiments.scenarios import get_scenario

    if measurement is None or calibration.condition != condition:
        return None, None
    observed = surface_statistics(measurement, get_scenario(condition).settle, calibration.acquisition or DEFAULT_ACQUISITION)
    if observed is None:
        return None, None
    scale = {k: v["scale"] for k, v in calibration.fit.items() if isinstance(v, dict) and "scale" in v}
    return observed, (scale if set(observed) <= set(scale) else None)


def calibrated_ensemble(calibration, condition: str, settings: TwinSettings, measurement: pd.DataFrame | None,
                        identified: dict | None, extra: list = ()) -> tuple[dict | None, list]:
    """The calibrated rig's weighted ensemble, and the results of ``extra`` jobs run in its pool.

    Its members: ``identified`` (the run at the posterior medians from ``settings.seed``, already
    prognosed: its :data:`~.attractors.FIGURES` and surface statistics), ``settings.life_draws``
    posterior draws and, when the members can be weighed (:func:`observed_statistics`, and runs
    long enough for the statistics), an attractor search of ``settings.attractor_states`` initial
    states at the posterior medians; each from an initial state of its own. Every member is first
    run for its loads and surface statistics only and weighted against the measurement's
    (:func:`~.attractors.ensemble_weights`), and its load amplitudes regression-adjusted to the
    measurement where the adjustment's guard finds it helps (:func:`~.attractors.channel_adjustments`);
    only the heaviest, holding :data:`~.attractors.CARRIED` of the weight, get a fatigue prognosis
    (:func:`~.attractors.carrying`), of their loads scaled by their adjustments
    (:func:`~.attractors.load_scales`), so that stress and life follow the adjusted amplitudes.
    The intervals (:func:`~.attractors.ensemble_figures`) take the rig's record noise at the
    twin's run over the measurement's length. ``extra`` (``(job, settings, overrides)``, e.g. the
    nominal rig's prognosis) shares the first pool.

    Returns
    -------
    (dict or None, list)
        The ensemble (None when it has no member beside ``identified``): ``"members"`` (each one's
        figures, stress and life None where it got no fatigue prognosis, ``"load_scale"`` of the
        loads its fatigue was run on, ``"halves"``, ``"seed"``, ``"kind"``: medians, draw or
        search, ``"label_by_truth"``), the weights (:func:`~.attractors.ensemble_weights`), the
        figures (:func:`~.attractors.ensemble_figures`) with the ``"record_ratio"`` and
        ``"section"`` they were read with, ``"draws"``, ``"searched"``,
        ``"prognosed"`` (members with a fatigue prognosis) and ``"prognosed_weight"`` (their share
        of the weight); and the ``extra`` results.
    """
    from fatigue.geometry import load_joint
    from orchestrator.calibration.statistics import MIN_SECONDS
    from orchestrator.experiments.scenarios import get_scenario

    from .attractors import (CHANNELS, FATIGUE_FIGURES, MAX_PROGNOSED, carrying, channel_adjustments,
                             ensemble_figures, ensemble_weights, load_scales, section_stresses)

    observed, scale = observed_statistics(calibration, condition, measurement)
    weighable = observed is not None and settings.duration - get_scenario(condition).settle >= MIN_SECONDS
    draws = posterior_jobs(calibration, condition, settings)
    search = attractor_jobs(calibration, condition, settings) if weighable else []
    jobs = draws + search
    results = run_many(condition, list(extra) + [(_search, st, o) for st, o in jobs])
    extras, runs = results[: len(extra)], results[len(extra):]
    if not jobs:
        return None, extras
    kinds = ["draw"] * len(draws) + ["search"] * len(search)
    kept = (*CHANNELS, "halves", "surface_statistics", "label_by_truth")
    members = [{**{k: r[k] for k in kept}, **dict.fromkeys(FATIGUE_FIGURES), "seed": st.seed, "kind": kind}
               for r, (st, _), kind in zip(runs, jobs, kinds)]
    if identified:
        members.insert(0, {**{k: identified.get(k) for k in (*kept, *FATIGUE_FIGURES)},
                           "load_scale": identified.get("load_scale", {}), "seed": settings.seed, "kind": "medians"})
        jobs.insert(0, (settings, applicable(calibration.values(), calibration.condition, condition)))
    weights = ensemble_weights(members, observed if weighable else None, scale)
    # the fatigue follows the adjusted amplitudes: each carried member's loads are scaled by its
    # adjustment first; a member prognosed on other loads (the medians' run, unscaled) is redone
    scales = load_scales(members, channel_adjustments(members, weights["weights"], weights["differences"]))
    carried = carrying(weights["weights"], most=max(MAX_PROGNOSED, 1 + len(draws)))
    for i, m in enumerate(members):
        if m["min_life_s"] is not None and m.get("load_scale") != scales[i]:
            m.update(dict.fromkeys(FATIGUE_FIGURES))
    todo = [i for i in carried if members[i]["min_life_s"] is None]
    for i, r in zip(todo, run_many(condition, [(_prognose, *jobs[i], scales[i]) for i in todo])):
        members[i].update({f: r[f] for f in FATIGUE_FIGURES}, load_scale=r["load_scale"])
    prognosed = [i for i, m in enumerate(members) if m["min_life_s"] is not None]
    record_ratio = 1.0
    if measurement is not None:
        t = measurement[TIME.name].to_numpy(float)
        record_ratio = (settings.duration - settings.settle) / max(t[-1] - t[0] - settings.settle, 1e-9)
    section = section_stresses(load_joint(settings.geometry)[0].string_diameter)
    figures = ensemble_figures(members, weights["weights"], weights["differences"], record_ratio, section)
    return ({"members": members, **weights, **figures, "record_ratio": record_ratio, "section": section,
             "draws": len(draws), "searched": len(search), "prognosed": len(prognosed), "fatigued_here": len(todo),
             "prognosed_weight": float(sum(weights["weights"][i] for i in prognosed))}, extras)


def calibrated_prognosis(calibration, condition: str, settings: TwinSettings, out: Path,
                         measurement: pd.DataFrame | None = None, identified: dict | None = None) -> dict:
    """What a calibrated twin adds to the prognosis: the life on the nominal rig, the ensemble's
    life interval, the parameter table and the fit figure (copied into ``out``).

    The ensemble (:func:`calibrated_ensemble`) is ``identified`` (the run at the posterior medians,
    as :func:`run_twin` prognosed it), ``settings.life_draws`` posterior draws and an attractor
    search of ``settings.attractor_states`` initial states at the medians, weighted by how well each
    member's surface statistics match ``measurement``'s (on the calibration's scales); the life is
    the weighted median and the interval the weighted 5-95 %.
    """
    import time

    from orchestrator.calibration.result import FIT_FIGURE

    from .attractors import FIGURES

    warning = None
    if calibration.condition != condition:
        warning = (f"the calibration was made in {calibration.condition}, the measurement is {condition}: only the "
                   f"rig's parameters are used, not its operating point; calibrate in {condition} for the rest")
        log.warning("%s", warning)
    # The rig's motion has coexisting attractors, which no calibration of parameters determines: at
    # SS-M's true parameters the std of Fz ranges over 8.8-21 N across initial states (cam phase,
    # lateral offset), for as long as the runs last, but the surface statistics tell them apart (the
    # current's log std correlates with it at r = 0.99, tests/benchmarks/bench_attractors.py). So the
    # twin searches many initial states cheaply (loads only), the weights choose, and the fatigue,
    # the costly part, is run only for the members that carry the weight. The nominal rig's run
    # shares the first pool.
    t0 = time.monotonic()
    ensemble, (nominal,) = calibrated_ensemble(calibration, condition, settings, measurement, identified,
                                               extra=[(_prognose, settings, None)])
    interval = None
    if ensemble is not None:
        life = ensemble["min_life_s"]
        interval = {"q05_s": life["q05"], "median_s": life["median"], "q95_s": life["q95"],
                    "draws": ensemble["draws"], "searched": ensemble["searched"],
                    "members": len(ensemble["members"]), "prognosed": ensemble["prognosed"],
                    "prognosed_weight": ensemble["prognosed_weight"],
                    "lives_s": [m["min_life_s"] for m in ensemble["members"]],
                    "label_by_truth": [m["label_by_truth"] for m in ensemble["members"]],
                    "weighted": ensemble["weighted"], "weights": ensemble["weights"],
                    "effective_members": ensemble["effective_members"], "distances": ensemble["distances"],
                    "figures": {f: ensemble[f] for f in FIGURES}}
    cost = {"prognoses": 1 + (ensemble["fatigued_here"] if ensemble else 0),
            "runs": 1 + (ensemble["draws"] + ensemble["searched"] if ensemble else 0),
            "wall_time_s": time.monotonic() - t0}
    fit = Path(settings.calibration) / FIT_FIGURE
    if fit.is_file():
        shutil.copyfile(fit, out / "calibration_fit.png")
    else:
        (out / "calibration_fit.png").unlink(missing_ok=True)
    return {"nominal_life_s": nominal["min_life_s"], "nominal": nominal,
            "life_interval": interval, "nominal_and_interval_cost": cost,
            "calibration": {"directory": str(settings.calibration), "condition": calibration.condition,
                            "n_segments": calibration.n_segments, "warning": warning,
                            "parameters": parameter_table(calibration),
                            "fit_distance": calibration.fit.get("distance"), "source": calibration.source,
                            "fit_figure": "calibration_fit.png" if fit.is_file() else None}}


def summary_lines(report: dict) -> list[str]:
    """What the user reads at the end of a twin run: the condition, the UNKNOWN share, the life and what
    it means; the last line names the condition and the life."""
    from classifiers.labels import spelled_out

    from .report import ensemble_words, unknown_share

    condition = report["condition"]
    share = unknown_share([w["label"] for w in report["classification"]["windows"]])
    if not report["prognosis"]:
        return [f"{share}", f"condition {spelled_out(condition)}: {report['statement']}"]
    p = report["prognosis"]
    reading = p["conditions"][condition]["assessment"]
    rig = []
    if p["calibration"]:
        band = p["life_interval"]
        rig = [f"calibrated rig ({p['calibration']['directory']}): life {p['identified_life_hours']:.4g} h"
               + (f", 5-95 % {band['q05_s'] / 3600:.4g} to {band['q95_s'] / 3600:.4g} h over {ensemble_words(band)}"
                  if band else "") + f"; on the nominal rig {p['nominal_life_s'] / 3600:.4g} h"]
        if p["calibration"]["warning"]:
            rig.append(f"warning: {p['calibration']['warning']}")
    return rig + [f"{share}; posterior-weighted life {p['weighted_life_s'] / 3600:.4g} h, worst plausible "
            f"{p['worst_life_s'] / 3600:.4g} h ({p['worst_condition']})",
            f"what the life means: {reading['text']}",
            f"condition {spelled_out(condition)} (posterior {report['posterior'][condition]:.2f}); remaining life "
            f"of the bit joint {p['identified_life_hours']:.4g} h: {reading['verdict']}"]
