"""Parameters that act only together: the posterior carries the one the screening finds weak.

The C DC motor's steady current is ``T_load / (efficiency gear Kt)`` and its steady speed about
``U_supply / (Kt gear)``, so the statistics of a steady run determine ``Kt * efficiency`` and
``U_supply / Kt`` but none of the three alone.  Measured through a current sensor of 8 % gain
uncertainty, the efficiency moves no statistic by the screening's threshold, so Morris screens it
out.  Left out of the surrogate (its effect in the residual, shared by every current statistic yet
counted as independent in each), it pins ``Kt`` and ``U_supply`` at its nominal value with narrow
intervals that miss the truth; carried into the posterior, the pair slides along its ridge: the
intervals cover the truth, the three are reported undetermined, and the ensemble keeps the ratio
the speed does determine.
"""

import importlib.util
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.calibration.calibrate import Parameter, calibrate
from orchestrator.calibration.evaluation import Evaluator, Model
from orchestrator.calibration.result import Prior
from orchestrator.calibration.statistics import Statistic
from orchestrator.cosim.master import SolverSettings
from orchestrator.system.spec import SystemSpec

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("vendor_motor_build", HERE.parent / "vendor_motor" / "build.py")
vendor_build = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(vendor_build)

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed: cannot build the C vendor motor")

#: The rig: its efficiency near the low end of its prior, far from the nominal 0.875.
TRUE = {"motor.U_supply": 12.5, "motor.Kt": 0.041, "motor.efficiency": 0.79}
PRIORS = {"motor.U_supply": Prior(12.0, 10.2, 13.8), "motor.Kt": Prior(0.04, 0.034, 0.046),
          "motor.efficiency": Prior(0.875, 0.75, 1.0)}
QUANTILES = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
#: Scale floors: the current sensor's 8 % gain uncertainty, the speed encoder's 0.4 %.
FLOORS = tuple(Statistic(f"current.q{round(100 * q):02d}", "A", 1e-6, 0.08) for q in QUANTILES) + \
    tuple(Statistic(f"speed.q{round(100 * q):02d}", "rpm", 1e-6, 0.004) for q in QUANTILES)


def steady_state(table: pd.DataFrame) -> dict:
    """Quantiles of the current [A] and speed [rpm] over the last fifth of the run (settled)."""
    t = table["time"].to_numpy()
    late = t >= 0.8 * t[-1]
    out = {}
    for column, name in (("motor.I_armature", "current"), ("motor.omega_rpm", "speed")):
        values = np.quantile(table[column].to_numpy()[late], QUANTILES)
        out.update({f"{name}.q{round(100 * q):02d}": float(v) for q, v in zip(QUANTILES, values)})
    return out


def test_parameters_acting_as_a_product_are_not_identified_alone(tmp_path):
    fmu = vendor_build.build_vendor_motor(tmp_path, "cs")
    system = SystemSpec(components={"motor": fmu}, connections=(),
                        values={"motor": {"U_supply": 12.0, "T_load": 0.5}},
                        settings=SolverSettings(step_size=1e-4), stop_time=0.1)
    model = Model(system, (("motor", "omega_rpm"), ("motor", "I_armature")), steady_state, duration=0.08)
    measured = model.simulate(TRUE, seed=0)
    parameters = [Parameter(n, p) for n, p in PRIORS.items()]
    with Evaluator(model, cache=tmp_path / "cache", workers=1) as ev:
        cal, study = calibrate(model, parameters, measured, budget=60, statistics=FLOORS, evaluator=ev, seed=5)
    print("screened", study["mu_star"].screened, "strength", study["sensitivity"]["strength"])
    print("sampler", study["sampler"][-1])
    est = {e.name: e for e in cal.estimates}
    for e in cal.estimates:
        print(e.name, TRUE[e.name], e.median, e.q05, e.q95, e.identifiable)
    # the efficiency moves the statistics too little on its own to be screened
    assert study["mu_star"].screened == ("motor.U_supply", "motor.Kt")
    draws = cal.samples
    for name in PRIORS:
        q05, q95 = np.quantile(draws[name], [0.05, 0.95])
        assert q05 <= TRUE[name] <= q95, name  # the posterior ensemble covers the rig
        assert not est[name].identifiable, name
    # what the speed does determine, the ensemble keeps: its draws' U_supply / Kt is the rig's
    ratio = draws["motor.U_supply"] / draws["motor.Kt"]
    assert abs(np.median(ratio) / (TRUE["motor.U_supply"] / TRUE["motor.Kt"]) - 1) < 0.01
    assert np.quantile(ratio, 0.95) / np.quantile(ratio, 0.05) - 1 < 0.02
    # and so does the current's Kt * efficiency
    product = draws["motor.Kt"] * draws["motor.efficiency"]
    assert abs(np.median(product) / (TRUE["motor.Kt"] * TRUE["motor.efficiency"]) - 1) < 0.05
