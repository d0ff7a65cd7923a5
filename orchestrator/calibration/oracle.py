"""The oracle calibration: a calibration that knows the asset's truth.

Built from an emulated rig's parameter file (``drilltwin emulate --rig``) instead of from its
measurement, it estimates what a calibration of the condition would (the scenario's operating point,
every parameter the emulator shifts, the cam step, the segment count) at the rig's true values,
with a small posterior spread. The twin run on it measures what the twin's machinery and its model
form allow: the ceiling for any calibration. The scenario's draws of the initial state
(:data:`INITIAL_STATE`) are not estimated: statistics of a long record do not determine where it
started, though they do tell which attractor it settled on, so the twin weights its ensemble of
initial states by them (:mod:`orchestrator.twin.attractors`), as for a calibrated rig.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from fmus.errors import InputError

from .result import WEIGHT, Calibration, Estimate, Prior

#: Half-width of the oracle's prior around the nominal value, relative: wider than the emulator's
#: largest shift (15 %), so that the truth lies inside it.
PRIOR_HALF_WIDTH = 0.25

#: Values a scenario draws that set the initial state (the bit's angle on its lobe, the string's
#: initial lateral offset), not a property of the rig.
INITIAL_STATE = ("drillstring.cam_phase", "drillstring.lateral_disturbance")


def calibrated_names(scenario) -> list[str]:
    """What a calibration in ``scenario`` estimates: the values its scenario sets but the initial
    state, the emulator's shifted parameters and the cam step, as ``component.parameter``."""
    from orchestrator.experiments.emulate import SHIFTED

    names = dict.fromkeys(list(scenario.operating) + list(scenario.variation) + [f"{c}.{p}" for c, p in SHIFTED]
                          + ["drillstring.cam_step"])
    return [n for n in names if n not in INITIAL_STATE]


def nominal_value(scenario, name: str) -> float:
    """The training model's value of ``name`` in ``scenario``: its operating value, the middle of a
    uniform draw, or the FMU's default."""
    from fmus.physics import ports

    if name in scenario.operating:
        return float(scenario.operating[name])
    spec = scenario.variation.get(name, {})
    if "uniform" in spec:
        return float(np.mean(spec["uniform"]))
    comp, _, param = name.partition(".")
    defaults = {c.instance: {p.name: p.default for p in c.parameters} for c in ports.COMPONENTS}
    return float(defaults[comp][param])


def oracle_calibration(rig: dict, condition: str, spread: float = 0.02, n: int = 200, seed: int = 0) -> Calibration:
    """A :class:`Calibration` in ``condition`` centred on the ``rig``'s true values.

    Parameters
    ----------
    rig : dict
        ``{"component.parameter": value}`` as ``drilltwin emulate --rig`` writes it.
    condition : str
        The scenario the rig was run in.
    spread : float
        Relative standard deviation of the posterior ensemble about each true value.
    n : int
        Size of the posterior ensemble (equal weights). Each parameter's draws are the normal
        distribution's quantiles about its truth, in an order of their own: the median is the truth.
    """
    from scipy.stats import norm

    from fmus.physics import ports

    from orchestrator.experiments.scenarios import get_scenario

    if not 0.0 <= spread < PRIOR_HALF_WIDTH:
        raise InputError(f"the oracle's spread must be in [0, {PRIOR_HALF_WIDTH}), got {spread}")
    scenario = get_scenario(condition)
    missing = [name for name in calibrated_names(scenario) if name not in rig]
    if missing or "drillstring.n_segments" not in rig:
        raise InputError(f"the rig file lacks {', '.join(missing or ['drillstring.n_segments'])}: "
                         f"not a rig emulated in {condition}")
    units = ports.units()
    rng = np.random.default_rng([seed, 0x0AC])
    z = norm.ppf((np.arange(n) + 0.5) / n)
    estimates, columns = [], {}
    for name in calibrated_names(scenario):
        truth, nominal = float(rig[name]), nominal_value(scenario, name)
        if truth == nominal == 0.0:  # a value the rig shares with the model exactly (no cam): nothing to estimate
            continue
        half = max(PRIOR_HALF_WIDTH * abs(nominal), 1.2 * abs(truth - nominal))
        prior = Prior(nominal, nominal - half, nominal + half)
        draws = np.clip(truth * (1.0 + spread * rng.permutation(z)), prior.low, prior.high)
        columns[name] = draws
        estimates.append(Estimate(name, units.get(name, "1"), prior, float(np.median(draws)),
                                  float(np.quantile(draws, 0.05)), float(np.quantile(draws, 0.95)), True))
    samples = pd.DataFrame({**columns, WEIGHT: np.full(n, 1.0 / n)})
    return Calibration(condition, tuple(estimates), samples, fit={}, n_segments=int(rig["drillstring.n_segments"]),
                       source={"oracle": True, "spread": spread})
