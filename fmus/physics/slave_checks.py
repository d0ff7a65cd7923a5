"""What the FMI 2.0 and FMI 3.0 wrappers (:mod:`.slave`, :mod:`.slave3`) check alike: parameters
against their table, inputs finite, the model built from validated parameters, a step that
diverges.  Each failure is logged at the importer's error status and raised as :class:`FmuError`.
"""

from __future__ import annotations

import math

import numpy as np

from .params import validate


class FmuError(RuntimeError):
    """An error the FMU reports to its importer (after logging it).  pythonfmu returns fmi2Fatal for
    it; the status shim in front of pythonfmu's library (fmus/status_shim.c) makes that fmi2Error.
    pythonfmu3 returns fmi3Fatal."""


class SlaveChecks:
    """Mixin of a wrapper that has ``component``, ``params``, ``inputs``, ``outputs``, ``model``,
    ``instance_name``, ``log`` and the physics adapter (``make_model``, ``step_outputs``,
    ``output_array``)."""

    #: The status a failure is logged at (the FMI version's ``error``), set by each wrapper.
    error_status = None

    def _fail(self, message: str):
        self.log(message, self.error_status)
        raise FmuError(message)

    def _set_parameter(self, name, value):
        spec = next(p for p in self.component.parameters if p.name == name)
        reason = spec.check(value)
        if reason:
            self._fail(f"{self.instance_name}: non-physical parameter: {reason}")
        if self.model is not None and spec.structural:
            self._fail(f"{self.instance_name}: {name} is structural and cannot change after initialisation")
        self.params[name] = int(value) if spec.integer else float(value)

    def _set_input(self, k, value):
        v = float(value)
        if not math.isfinite(v):
            self._fail(f"{self.instance_name}: input {self.component.inputs[k].name} = {value!r} is not finite")
        self.inputs[k] = v
        self._stale = True

    def _initialise(self) -> None:
        """Build the model from the validated parameters and compute its first outputs."""
        try:
            self.model = self.make_model(validate(self.component.parameters, self.params))
        except ValueError as exc:
            self._fail(f"{self.instance_name}: non-physical parameter: {exc}")
        self.outputs[:] = self.output_array()

    def _checked_step(self, current_time: float, step_size: float) -> None:
        """One step of the physics; a step before initialisation or one that diverges fails."""
        if self.model is None:
            self._fail(f"{self.instance_name}: doStep before initialisation")
        try:
            finite = self.step_outputs(current_time, step_size)
        except FloatingPointError as exc:
            self._fail(f"{self.instance_name}: diverged: {exc} (step from t = {current_time:.6g} s)")
        if not finite:
            bad = self.component.outputs[int(np.flatnonzero(~np.isfinite(self.output_array()))[0])].name
            self._fail(f"{self.instance_name}: diverged at t = {current_time + step_size:.6g} s: "
                       f"output {bad} is not finite")
