"""A measurement whose rig changes bit friction mid-file, made with the real simulator and DAQ model.

The FMUs' friction coefficients are fixed for a run, so the file joins two runs of one scenario
sample (same seed, same operating point): the first run until the change, the second from the same
instant on, with ``drillstring.bit_mu_c`` and ``bit_mu_brk`` scaled by ``factor``.  Both halves are
recorded through one DAQ chain (one gain, offset and noise draw), as one rig's logger would.

The second run starts from a shifted cam phase (stick-slip and bounce scenarios) or a slightly
different lateral disturbance (whirl), so its trajectory is not the first run's: the join is a
jump of the chaotic state in both the drift file and its control (``factor = 1``), and a detector
that fires on the join fires on the control too.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from classifiers.daq import DAQSettings, acquire
from fmus.signals import TIME

BIT_FRICTION = ("bit_mu_c", "bit_mu_brk")


def friction_step(scenario_name: str, seed: int, change_s: float, after_s: float, factor: float,
                  settle: float = 2.0) -> pd.DataFrame:
    """The DAQ record of ``change_s`` s of the nominal rig then ``after_s`` s with bit friction x ``factor``.

    Time starts at 0 after the start-up ``settle`` (left out: a rig already running); the change
    is at ``change_s``.
    """
    from orchestrator.experiments.run import run_scenario
    from orchestrator.experiments.scenarios import get_scenario

    scenario = get_scenario(scenario_name)
    values = scenario.sample(seed)["drillstring"]
    first = run_scenario(scenario, seed, settle + change_s).measurements
    changed = {p: values[p] * factor for p in BIT_FRICTION}
    if "cam_phase" in values:
        changed["cam_phase"] = (values["cam_phase"] + 0.7) % 2.0
    else:
        changed["lateral_disturbance"] = values["lateral_disturbance"] * 1.07
    second = run_scenario(scenario, seed, settle + change_s + after_s, overrides={"drillstring": changed}).measurements
    t1, t2 = first[TIME.name].to_numpy(), second[TIME.name].to_numpy()
    ideal = pd.concat([first[(t1 >= settle) & (t1 < settle + change_s - 1e-9)],
                       second[t2 >= settle + change_s - 1e-9]], ignore_index=True)
    ideal[TIME.name] = np.round(ideal[TIME.name].to_numpy() - settle, 9)
    return acquire(ideal, DAQSettings(), np.random.default_rng([seed, 0xF51C]))
