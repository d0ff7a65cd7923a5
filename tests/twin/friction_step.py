"""A measurement whose rig changes bit friction mid-file, made with the real simulator and DAQ model.

The FMUs' friction coefficients are fixed for a run, so the file joins two runs of one scenario
sample (same seed, same operating point, same start): the nominal run until the change, then the
run with ``drillstring.bit_mu_c`` and ``bit_mu_brk`` scaled by ``factor`` from ``skip_s`` after
the same instant on.  Both halves are recorded through one DAQ chain (one gain, offset and noise
draw), as one rig's logger would.

The skipped ``skip_s`` make the join a jump of the state in the drift file and in its control
(``factor = 1``: the nominal run joined to itself ``skip_s`` later), so a detector that fired on the
join would fire on the control too.  (A second run from another cam phase is no control: the
stick-slip orbit it settles on has other statistics, a change of the rig in its own right.)
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from classifiers.daq import DAQSettings, acquire
from fmus.signals import TIME

BIT_FRICTION = ("bit_mu_c", "bit_mu_brk")


def friction_step(scenario_name: str, seed: int, change_s: float, after_s: float, factor: float,
                  skip_s: float = 0.37, settle: float = 2.0) -> pd.DataFrame:
    """The DAQ record of ``change_s`` s of the nominal rig then ``after_s`` s with bit friction x ``factor``.

    Time starts at 0 after the start-up ``settle`` (left out: a rig already running); the change
    is at ``change_s``.
    """
    from fmus.physics import ports
    from orchestrator.experiments.run import run_scenario
    from orchestrator.experiments.scenarios import get_scenario

    scenario = get_scenario(scenario_name)
    defaults = {p.name: p.default for c in ports.COMPONENTS if c.instance == "drillstring" for p in c.parameters}
    values = scenario.sample(seed)["drillstring"]
    end = settle + change_s + skip_s + after_s
    first = run_scenario(scenario, seed, end if factor == 1 else settle + change_s).measurements
    if factor == 1:
        second = first
    else:
        changed = {p: values.get(p, defaults[p]) * factor for p in BIT_FRICTION}
        second = run_scenario(scenario, seed, end, overrides={"drillstring": changed}).measurements
    t1, t2 = first[TIME.name].to_numpy(), second[TIME.name].to_numpy()
    before = first[(t1 >= settle - 1e-9) & (t1 < settle + change_s - 1e-9)]
    after = second[t2 >= settle + change_s + skip_s - 1e-9].copy()
    ideal = pd.concat([before, after], ignore_index=True)
    step = float(t1[1] - t1[0])
    ideal[TIME.name] = np.arange(len(ideal)) * step
    return acquire(ideal, DAQSettings(), np.random.default_rng([seed, 0xF51C]))
