"""Running one scenario: sample its values, co-simulate the system, label the run by downhole truth.

The high-level layer over :class:`~orchestrator.cosim.master.Master` (as fmpy's ``simulate_fmu`` is over
its ``FMU2Slave``).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from fmus.errors import InputError
from fmus.physics import ports
from fmus.physics.drillstring_layout import CP_CLEARANCE, MAX_SEGMENTS, PARAMETERS, contact_table
from fmus.physics.params import validate
from fmus.signals import BIT_JOINT_LOADS, MEASUREMENTS, TIME, TRUTH, segment_truth

from orchestrator.cosim.isolation import needs_isolation, run_isolated
from orchestrator.cosim.master import SolverSettings
from .scenarios import Scenario, split_key
from orchestrator.system.spec import SystemSpec, builtin_system
from .truth import label_from_truth, truth_metrics

_BUILTIN_TABLES = {c.instance: c for c in ports.COMPONENTS}


@dataclass
class RunResult:
    """One run: its inputs, the three tables written to disk, and its truth verdict."""

    scenario: str
    seed: int
    values: dict
    measurements: pd.DataFrame
    loads: pd.DataFrame
    truth: pd.DataFrame
    metrics: dict = field(default_factory=dict)
    label: str = ""

    @property
    def label_ok(self) -> bool:
        return self.label == self.scenario


def parse_assignments(items) -> dict:
    """``["drillstring.n_segments=18", ...]`` -> {"drillstring": {"n_segments": 18.0}}."""
    values: dict = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        if not sep:
            raise InputError(f"--set {item!r}: expected COMPONENT.PARAMETER=VALUE")
        comp, var = split_key(key.strip())
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"--set {item!r}: {text!r} is not a number") from None
        values.setdefault(comp, {})[var] = value
    return values


def check_values(system: SystemSpec, values: dict) -> None:
    """Reject unknown components or variables (listing close names) and out-of-range parameters."""
    from orchestrator.cosim.fmu import load_fmu

    for comp, vals in values.items():
        if comp not in system.components:
            raise InputError(f"no component {comp!r} in the system (components: {', '.join(system.components)})")
        names = {n: v for n, v in load_fmu(system.components[comp]).variables.items()
                 if v.causality in ("parameter", "input")}
        names.update(system.aliases.get(comp, {}))  # our contract's names on a vendor component
        names.update({var: None for var in vals if system.routed_input(comp, var)})  # a system input's built-in name
        table = _BUILTIN_TABLES.get(comp)
        specs = {p.name: p for p in table.parameters} if table else {}
        for var, value in vals.items():
            if var not in names:
                near = ([n for n in names if n.lower() == var.lower()]  # motor.r for motor.R
                        or difflib.get_close_matches(var, list(names), n=3, cutoff=0.5))
                hint = f"; did you mean {', '.join(comp + '.' + n for n in near)}?" if near else ""
                raise InputError(f"{comp} has no parameter or input {var!r}{hint}")
            if var in specs:
                reason = specs[var].check(value)
                if reason:
                    raise InputError(f"{comp}.{reason}")
            elif not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise InputError(f"{comp}.{var} = {value!r} is not a finite number")


def _record_list(system: SystemSpec, n_segments: int):
    """The signals of a run and what to record for each: a measurement through the system output
    of its name when the system has one, else (and every other signal) from its source."""
    signals = MEASUREMENTS + BIT_JOINT_LOADS + TRUTH + segment_truth(n_segments)
    return signals, [s.name if s.name in system.outputs else s.source for s in signals]


def run_values(system: SystemSpec, values: dict, duration: float, settings: SolverSettings | None = None,
               master=None, progress=None):
    """Co-simulate ``system`` with ``values`` and return (measurements, loads, truth) tables."""
    settings = settings or system.settings
    n_seg = int(values.get("drillstring", {}).get("n_segments",
                system.values.get("drillstring", {}).get("n_segments", 9)))
    if not 2 <= n_seg <= MAX_SEGMENTS:
        raise InputError(f"drillstring.n_segments = {n_seg} is outside [2, {MAX_SEGMENTS}]")
    signals, record = _record_list(system, n_seg)
    own = master is None
    merged = system.with_values(values).values
    if own and needs_isolation(system):  # an FMU that may be instantiated once per process
        result = run_isolated(system, duration, merged, record, settings)
    else:
        master = master or system.master(settings)
        try:
            result = master.run(duration, values=merged, record=record, progress=progress)
        finally:
            if own:
                master.close()
    cols = {s.name: result[key] for s, key in zip(signals, record)}

    def table(group):
        return pd.DataFrame({TIME.name: result.time, **{s.name: cols[s.name] for s in group}})

    return table(MEASUREMENTS), table(BIT_JOINT_LOADS), table(TRUTH + segment_truth(n_seg))


def clearances(values: dict, n_segments: int) -> np.ndarray:
    """Radial clearance at each segment's lower end [m]: the drillstring model's contact table.
    ``values`` may also hold start values of the drillstring's inputs: only its parameters count."""
    ds = values.get("drillstring", {})
    p = validate(PARAMETERS, {q.name: ds[q.name] for q in PARAMETERS if q.name in ds} | {"n_segments": n_segments})
    return contact_table(p)[:, CP_CLEARANCE]


def assess(truth: pd.DataFrame, values: dict, settle: float) -> tuple[dict, str]:
    """Truth metrics after the settling time and the label they decide."""
    t = truth[TIME.name].to_numpy()
    keep = t >= settle
    n_seg = sum(1 for c in truth.columns if c.endswith("_wall_force"))
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    m = truth_metrics({c: truth[c].to_numpy()[keep] for c in truth.columns}, dt, clearances(values, n_seg))
    return m, label_from_truth(m)


def check_duration(scenario: Scenario, duration: float | None, labelled: bool = True) -> float:
    """The run's duration [s]: the scenario's when None, else ``duration``, a positive finite number of
    seconds; for a run ``labelled`` by its downhole truth, longer than the scenario's settling time
    (the truth metrics start after it)."""
    if duration is None:
        return scenario.duration
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"the duration must be a positive number of seconds, got {duration:g}")
    if labelled and duration <= scenario.settle:
        raise InputError(f"the duration ({duration:g} s) must exceed {scenario.name}'s settling time of "
                         f"{scenario.settle:g} s, after which the downhole truth is measured")
    return duration


def progress_bar(label: str):
    """A simulation's progress callback ``update(k, n)`` drawing a bar on a terminal's stderr (none in a log)."""
    import sys

    from tqdm import tqdm

    bar = tqdm(total=100, desc=label, unit="%", file=sys.stderr, disable=not sys.stderr.isatty(),
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}")

    def update(k, n):
        bar.n = int(100 * k / n)
        bar.refresh()
        if k == n:
            bar.close()

    return update


def run_scenario(scenario: Scenario, seed: int, duration: float | None = None, overrides: dict | None = None,
                 system: SystemSpec | None = None, settings: SolverSettings | None = None, master=None,
                 progress=None) -> RunResult:
    """Sample ``scenario`` with ``seed``, apply ``overrides``, co-simulate, label by truth."""
    system = system or builtin_system()
    values = scenario.sample(seed)
    for comp, vals in (overrides or {}).items():
        values.setdefault(comp, {}).update(vals)
    check_values(system, values)
    duration = check_duration(scenario, duration, labelled=False)
    meas, loads, truth = run_values(system, values, duration, settings, master, progress)
    if duration > scenario.settle:
        metrics, label = assess(truth, values, scenario.settle)
    else:  # the run ends before its downhole truth is measured: no label
        metrics, label = {}, ""
    return RunResult(scenario.name, seed, values, meas, loads, truth, metrics, label)
