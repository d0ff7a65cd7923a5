"""The same physics run monolithically in one process: motor, coupling and drillstring integrated
together at the drillstring's internal step (no FMI boundary, no communication-step coupling).

It is the reference for the co-simulation's accuracy and the baseline of its overhead. How far the
reference itself determines a run's RMS values is measured with two variants of the run's values:
the drillstring's internal step halved (``at_half_step``) and the supply voltage or the initial
bow changed by a rounding-level fraction of itself (``perturbed``).
"""

from __future__ import annotations

import numpy as np

from fmus.physics import coupling, drillstring, drillstring_kernels, motor, ports
from fmus.physics.params import validate

from orchestrator.cosim.master import Result

#: Signals the monolithic run can record, as (component, variable) like the FMU outputs.
MOTOR_SIGNALS = {"i": drillstring_kernels.MONO_I, "flange.w": drillstring_kernels.MONO_W,
                 "flange.phi": drillstring_kernels.MONO_PHI}
#: The drillstring's outputs are the kernel's output vector, in port order.
DRILLSTRING_SIGNALS = {p.name: k for k, p in enumerate(ports.DRILLSTRING.outputs)}


def run_monolithic(values: dict, stop_time: float, step_size: float = 1e-3, record=()) -> Result:
    """Simulate the built-in system from rest for ``stop_time`` [s], sampling every ``step_size``.

    ``values`` holds parameters per component (``motor``, ``coupling``, ``drillstring``) and the
    motor's supply voltage ``v`` [V].
    """
    mv = dict(values.get("motor", {}))
    v = float(mv.pop("v", 12.0))
    mp = validate(motor.PARAMETERS, mv)
    cp = validate(coupling.PARAMETERS, values.get("coupling", {}))
    model = drillstring.Drillstring(values.get("drillstring", {}))
    mono = np.zeros(drillstring_kernels.N_MONO_STATE)
    mono[drillstring_kernels.MONO_V] = v
    mono_prm = drillstring_kernels.monolithic_parameters(mp, cp)
    n = int(round(stop_time / step_size))
    for comp, var in record:
        if not (comp == "motor" and var in MOTOR_SIGNALS or comp == "drillstring" and var in DRILLSTRING_SIGNALS):
            raise KeyError(f"monolithic run records motor and drillstring signals, not {comp}.{var}")
    # one indexing per source and sample, as the co-simulation master copies its read buffers
    motor_cols = [j for j, (comp, _) in enumerate(record) if comp == "motor"]
    motor_idx = np.array([MOTOR_SIGNALS[record[j][1]] for j in motor_cols], dtype=np.intp)
    string_cols = [j for j, (comp, _) in enumerate(record) if comp == "drillstring"]
    string_idx = np.array([DRILLSTRING_SIGNALS[record[j][1]] for j in string_cols], dtype=np.intp)
    motor_rows = np.empty((n + 1, len(motor_cols)))
    string_rows = np.empty((n + 1, len(string_cols)))
    u = np.zeros(drillstring.N_U)
    model.step(u, 0.0, mono, mono_prm)
    motor_rows[0] = mono[motor_idx]
    string_rows[0] = model.out[string_idx]
    for k in range(1, n + 1):
        model.step(u, step_size, mono, mono_prm)
        motor_rows[k] = mono[motor_idx]
        string_rows[k] = model.out[string_idx]
    signals = {record[j]: motor_rows[:, c].copy() for c, j in enumerate(motor_cols)}
    signals.update({record[j]: string_rows[:, c].copy() for c, j in enumerate(string_cols)})
    return Result(np.arange(n + 1) * step_size, {key: signals[key] for key in record})


#: Relative perturbation of ``perturbed``: 1.2 uV in 12 V, far below any interface error.
PERTURBATION = 1e-7

#: An RMS value of a run is determinate when the run moves it by less than this (relative) both
#: at half its internal step and under ``perturbed``: half the co-simulation's 1 % accuracy target,
#: so that the reference is a number to better than the tolerance it is judged with.
DETERMINATE_BELOW = 0.005


def at_half_step(values: dict) -> dict:
    """The run's ``values`` with the drillstring's internal step at half its default (or set) one."""
    ds = dict(values.get("drillstring", {}))
    ds["max_step"] = drillstring.Drillstring(ds).dt_max / 2
    return dict(values, drillstring=ds)


def perturbed(values: dict, eps: float = PERTURBATION) -> list:
    """The run's ``values`` with the supply voltage, and separately the initial lateral bow (when
    the run has one), scaled by 1 + ``eps``."""
    mv = dict(values.get("motor", {}))
    mv["v"] = mv.get("v", 12.0) * (1.0 + eps)
    out = [dict(values, motor=mv)]
    ds = dict(values.get("drillstring", {}))
    if ds.get("lateral_disturbance", 0.0) > 0.0:
        ds["lateral_disturbance"] *= 1.0 + eps
        out.append(dict(values, drillstring=ds))
    return out
