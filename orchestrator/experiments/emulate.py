"""The physical-twin emulator: a stand-in for measured data, different from the training model the
way a real rig differs from its simulation.

* model form: more segments than the training model (12 instead of 9 by default);
* parameters: stiffness, damping, friction and motor constants each shifted by a factor drawn
  uniformly in [1 - max_shift, 1 + max_shift] (15 % by default), and the cam step by up to
  ``cam_shift``, per run;
* the acquisition chain of the paper's DAQ (:mod:`classifiers.daq`): anti-alias filter, sampling,
  12-bit quantisation over the sensor ranges, sensor noise, gain and offset error.

Everything is drawn from the run's seed, independently of the scenario's own variation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fmus.errors import InputError

#: Parameters shifted by the emulator, as (component, parameter).
SHIFTED = (
    ("drillstring", "E"), ("drillstring", "G"), ("drillstring", "damping_ratio"),
    ("drillstring", "wall_mu_brk"), ("drillstring", "wall_mu_c"), ("drillstring", "rubber_mu_brk"),
    ("drillstring", "rubber_mu_c"), ("drillstring", "bit_mu_brk"), ("drillstring", "bit_mu_c"),
    ("drillstring", "cam_lock_stiffness"), ("drillstring", "coupling_axial_stiffness"),
    ("drillstring", "platform_stiffness"), ("drillstring", "fluid_damping"),
    ("motor", "R"), ("motor", "k"), ("motor", "J"), ("motor", "eta"), ("coupling", "c_t"),
)


@dataclass(frozen=True)
class Perturbation:
    """How the emulated rig differs from the training model."""

    n_segments: int = 12
    max_shift: float = 0.15
    cam_shift: float = 0.15

    def __post_init__(self):
        if not 2 <= self.n_segments <= 60:
            raise InputError(f"--segments must be in [2, 60], got {self.n_segments}")
        if not 0.0 <= self.max_shift < 1.0 or not 0.0 <= self.cam_shift < 1.0:
            raise InputError("--max-shift and --cam-shift must be in [0, 1)")

    def apply(self, values: dict, seed: int) -> dict:
        """``values`` (a scenario sample) with this rig's differences applied."""
        out = shift_parameters(values, np.random.default_rng([seed, 0x7A1]), self.max_shift, self.cam_shift)
        out["drillstring"]["n_segments"] = self.n_segments
        return out


def shift_parameters(values: dict, rng: np.random.Generator, max_shift: float, cam_shift: float) -> dict:
    """Copy of ``values`` with every :data:`SHIFTED` parameter and the cam step scaled.

    Each factor is drawn uniformly in ``[1 - max_shift, 1 + max_shift]`` (the cam step's in
    ``[1 - cam_shift, 1 + cam_shift]``) from ``rng``, in :data:`SHIFTED` order; a parameter the
    scenario does not set is shifted from its FMU default.  Motor efficiency stays at most 1.
    """
    from fmus.physics import ports

    defaults = {c.instance: {p.name: p.default for p in c.parameters} for c in ports.COMPONENTS}
    out = {k: dict(v) for k, v in values.items()}
    for comp, name in SHIFTED:
        base = out.get(comp, {}).get(name, defaults[comp][name])
        value = base * rng.uniform(1.0 - max_shift, 1.0 + max_shift)
        if name == "eta":
            value = min(value, 1.0)
        out.setdefault(comp, {})[name] = value
    ds = out.setdefault("drillstring", {})
    ds["cam_step"] = ds.get("cam_step", defaults["drillstring"]["cam_step"]) * rng.uniform(1.0 - cam_shift, 1.0 + cam_shift)
    return out


def randomised_training_values(values: dict, seed: int, variation: float) -> dict:
    """Domain randomisation of a training run: ``values`` with the same physical parameters as the
    emulator shifts (:data:`SHIFTED` and the cam step) scaled by factors in ``[1 - variation,
    1 + variation]``, drawn from the run's seed on a stream of its own (not the emulator's).

    The training model keeps its own form (the built-in segment count): only the parameters a rig
    is uncertain about are spread, so the classifier learns the classes over a range of rigs
    instead of one nominal model.
    """
    if not 0.0 <= variation < 1.0:
        raise InputError(f"--model-variation must be in [0, 1), got {variation}")
    return shift_parameters(values, np.random.default_rng([seed, 0xD0A]), variation, variation)


def emulate(scenario, seed: int, duration: float | None = None, perturbation: Perturbation = Perturbation(),
            daq=None, progress=None, system=None, master=None):
    """A "measured" table of ``scenario``: the perturbed rig, recorded through the DAQ model.

    Returns (measurements, run) with run the underlying :class:`~orchestrator.experiments.run.RunResult`; its
    label is the downhole truth of the emulated rig (which may differ from the scenario's name).
    ``system`` and ``master`` reuse a built system and its master between runs.
    """
    from classifiers.daq import DAQSettings, acquire

    from .run import run_scenario

    values = perturbation.apply(scenario.sample(seed), seed)
    run = run_scenario(scenario, seed, duration, overrides=values, system=system, master=master, progress=progress)
    measured = acquire(run.measurements, daq or DAQSettings(), np.random.default_rng([seed, 0xDA0]))
    return measured, run


def rig_parameters(values: dict) -> dict:
    """The emulated rig's parameter values as ``{"component.parameter": value}``: everything its run was
    given (the scenario's operating point and run-to-run draws, every :data:`SHIFTED` parameter, the cam
    step and ``drillstring.n_segments``), the truth a calibration of its measurement is judged against."""
    return {f"{comp}.{name}": (int(v) if name == "n_segments" else float(v))
            for comp, vals in sorted(values.items()) for name, v in sorted(vals.items())}


def read_rig(path) -> dict:
    """The ``{"component.parameter": value}`` file ``drilltwin emulate --rig`` writes, checked; one
    :class:`InputError` line for a missing or malformed one."""
    import json
    import math
    from pathlib import Path

    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a rig file ({exc})") from None
    if not isinstance(data, dict) or not data:
        raise InputError(f"{path}: a rig file maps component.parameter to its value")
    for name, value in data.items():
        comp, _, param = name.partition(".")
        if not comp or not param or isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise InputError(f"{path}: {name!r}: {value!r} is not a component.parameter with a finite value")
    return data
