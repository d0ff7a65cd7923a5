"""The calibrator is generic: a hand-written C DC motor (not a drillstring, not pythonfmu), alone in
its own system, has its resistance, torque constant and rotor inertia recovered within 1 % from its
simulated step response, through the same API the drillstring uses."""

import importlib.util
import shutil
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.calibration.calibrate import Parameter, calibrate
from orchestrator.calibration.evaluation import Evaluator, Model
from orchestrator.calibration.result import Prior
from orchestrator.cosim.master import SolverSettings
from orchestrator.system.spec import SystemSpec

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("vendor_motor_build", HERE.parent / "vendor_motor" / "build.py")
vendor_build = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(vendor_build)

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed: cannot build the C vendor motor")

#: The motor's true parameters (its FMU defaults are 1 ohm, 0.04 N.m/A, 1e-5 kg.m2).
TRUE = {"motor.Ra": 1.12, "motor.Kt": 0.0372, "motor.Jrotor": 1.09e-5}
RECORD = (("motor", "omega_rpm"), ("motor", "I_armature"))


def step_response(table: pd.DataFrame) -> dict:
    """Steady speed and current, and the speed and current early in the start-up (set by the inertia
    and the electrical time constant)."""
    t = table["time"].to_numpy()
    w, i = table["motor.omega_rpm"].to_numpy(), table["motor.I_armature"].to_numpy()
    late = t >= 0.8 * t[-1]
    at = [np.searchsorted(t, x) for x in (0.002, 0.005, 0.01)]
    return {"speed": float(w[late].mean()), "current": float(i[late].mean()),
            **{f"speed_{k}": float(w[j]) for k, j in enumerate(at)},
            **{f"current_{k}": float(i[j]) for k, j in enumerate(at)}}


def test_motor_parameters_recovered_within_one_percent(tmp_path):
    fmu = vendor_build.build_vendor_motor(tmp_path, "cs")
    system = SystemSpec(components={"motor": fmu}, connections=(),
                        values={"motor": {"U_supply": 12.0, "T_load": 0.5}},
                        settings=SolverSettings(step_size=1e-4), stop_time=0.1)
    model = Model(system, RECORD, step_response, duration=0.08)
    truth = model.simulate(TRUE, seed=0)
    parameters = [Parameter(n, Prior(v, 0.85 * v, 1.15 * v)) for n, v in
                  {"motor.Ra": 1.0, "motor.Kt": 0.04, "motor.Jrotor": 1e-5}.items()]
    start = time.process_time()
    with Evaluator(model, cache=tmp_path / "cache", workers=1) as ev:
        cal, study = calibrate(model, parameters, truth, budget=40, evaluator=ev, seed=3)
    print(f"calibration: {study['evaluations']} evaluations, {time.process_time() - start:.1f} s CPU")
    for e in cal.estimates:
        print(e.name, e.median, TRUE[e.name], e.q05, e.q95, e.identifiable)
        assert e.identifiable
        assert abs(e.median / TRUE[e.name] - 1) < 0.01
        assert e.q05 <= TRUE[e.name] <= e.q95


@pytest.fixture(scope="module")
def motor_model(tmp_path_factory):
    fmu = vendor_build.build_vendor_motor(tmp_path_factory.mktemp("motor"), "cs")
    system = SystemSpec(components={"motor": fmu}, connections=(),
                        values={"motor": {"U_supply": 12.0, "T_load": 0.5}},
                        settings=SolverSettings(step_size=1e-4), stop_time=0.1)
    return Model(system, RECORD, step_response, duration=0.03)


def test_evaluations_are_cached_and_resume(motor_model, tmp_path):
    thetas = [{"motor.Ra": r} for r in (0.9, 1.0, 1.1)]
    with Evaluator(motor_model, cache=tmp_path, workers=1) as ev:
        first = ev(thetas[:2], [0, 0])
        assert ev.simulated == 2
        both = ev(thetas, [0, 0, 0])  # an interrupted calibration asks again: only the new one runs
        assert ev.simulated == 3 and ev.count == 5
    pd.testing.assert_frame_equal(both.iloc[:2], first)
    assert both["speed"].is_monotonic_decreasing  # more armature resistance, less speed at the same load


def test_dask_scheduler_gives_the_local_results(motor_model, tmp_path):
    from distributed import LocalCluster

    thetas = [{"motor.Kt": k} for k in (0.036, 0.04, 0.044)]
    local = Evaluator(motor_model, workers=1)(thetas, [0, 0, 0])
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with Evaluator(motor_model, scheduler=cluster.scheduler_address) as ev:
            remote = ev(thetas, [0, 0, 0])
    pd.testing.assert_frame_equal(local, remote)
