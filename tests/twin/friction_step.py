"""Measurements whose rig changes mid-file, made with the real simulator and DAQ model.

The FMUs' parameters are fixed for a run, so a file splices two runs: the first until the change,
then the second.  :func:`friction_step` splices two runs of one scenario sample (same seed,
operating point and start), the second with ``drillstring.bit_mu_c`` and ``bit_mu_brk`` scaled by
``factor``: a drift of the rig, not a change of condition.  :func:`condition_step` splices runs of
two scenarios: a real change of vibration condition, to check that what is told apart from the
drift is still reported.  The second run is entered at the instant, at least ``skip_s`` after the
change time, whose last 50 ms of measured signals come closest to the first run's last 50 ms before
the change (in each channel's standard deviations), so the splice is as small a jump of the state
as the two runs allow.  The control (``factor = 1``) splices the nominal run to itself the same
way: the same kind of seam with no change of the rig.  Both halves are recorded through one DAQ
chain (one gain, offset and noise draw), as one rig's logger would.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from classifiers.daq import DAQSettings, acquire
from fmus.signals import MEASUREMENTS, TIME

BIT_FRICTION = ("bit_mu_c", "bit_mu_brk")
#: Signals matched at the splice, s.
MATCH_S = 0.05
#: Where the second run is searched for the splice: this long from ``skip_s`` on, s.
SEARCH_S = 3.0


def splice_index(before: np.ndarray, after: np.ndarray, first: int, n: int) -> int:
    """Index ``j >= first`` of ``after`` whose preceding ``n`` rows are nearest to ``before``'s last ``n``."""
    scale = before.std(axis=0) + 1e-12
    target = before[-n:] / scale
    stop = min(len(after), first + int(SEARCH_S / MATCH_S * n))
    windows = np.lib.stride_tricks.sliding_window_view(after[first - n:stop] / scale, n, axis=0)
    cost = ((windows - target.T[None]) ** 2).sum(axis=(1, 2))
    return first + int(np.argmin(cost))


def _splice(nominal, changed, seed: int, change_s: float, after_s: float, skip_s: float,
            settle: float) -> tuple[pd.DataFrame, dict]:
    first, second = nominal.measurements, changed.measurements
    channels = [s.name for s in MEASUREMENTS]
    t = first[TIME.name].to_numpy()
    step = float(t[1] - t[0])
    start, cut = int(round(settle / step)), int(round((settle + change_s) / step))
    n = int(round(MATCH_S / step))
    j = splice_index(first[channels].to_numpy()[start:cut], second[channels].to_numpy(), cut + int(round(skip_s / step)), n)
    ideal = pd.concat([first.iloc[start:cut], second.iloc[j: j + int(round(after_s / step))]], ignore_index=True)
    ideal[TIME.name] = np.arange(len(ideal)) * step
    info = {"label_before": nominal.label, "label_after": changed.label, "spliced_at_s": float(t[j] - settle)}
    return acquire(ideal, DAQSettings(), np.random.default_rng([seed, 0xF51C])), info


def friction_step(scenario_name: str, seed: int, change_s: float, after_s: float, factor: float,
                  skip_s: float = 1.0, settle: float = 2.0) -> tuple[pd.DataFrame, dict]:
    """The DAQ record of ``change_s`` s of the nominal rig then ``after_s`` s with bit friction x ``factor``.

    Time starts at 0 after the start-up ``settle`` (left out: a rig already running); the change
    is at ``change_s``.  Also returns the downhole-truth labels of both runs and where they were spliced.
    """
    from fmus.physics import ports
    from orchestrator.experiments.run import run_scenario
    from orchestrator.experiments.scenarios import get_scenario

    scenario = get_scenario(scenario_name)
    defaults = {p.name: p.default for c in ports.COMPONENTS if c.instance == "drillstring" for p in c.parameters}
    values = scenario.sample(seed)["drillstring"]
    end = settle + change_s + skip_s + SEARCH_S + after_s
    nominal = run_scenario(scenario, seed, end)
    changed = nominal
    if factor != 1:
        overrides = {p: values.get(p, defaults[p]) * factor for p in BIT_FRICTION}
        changed = run_scenario(scenario, seed, end, overrides={"drillstring": overrides})
    return _splice(nominal, changed, seed, change_s, after_s, skip_s, settle)


def condition_step(before: str, after: str, seed: int, change_s: float, after_s: float,
                   skip_s: float = 1.0, settle: float = 2.0) -> tuple[pd.DataFrame, dict]:
    """The DAQ record of ``change_s`` s of scenario ``before`` then ``after_s`` s of scenario ``after``
    (both sampled with ``seed``), as :func:`friction_step`: a change of vibration condition at ``change_s``."""
    from orchestrator.experiments.run import run_scenario
    from orchestrator.experiments.scenarios import get_scenario

    end = settle + change_s + skip_s + SEARCH_S + after_s
    first = run_scenario(get_scenario(before), seed, end)
    second = run_scenario(get_scenario(after), seed, end)
    return _splice(first, second, seed, change_s, after_s, skip_s, settle)
