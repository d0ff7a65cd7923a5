"""The FMI 3.0 co-simulation wrapper (pythonfmu3), for ``drilltwin fmus build --fmi-version 3.0``.

:class:`PhysicsSlave3` registers a component's parameters and ports from the tables in
:mod:`.ports`, with their units, and runs the same physics adapter as the FMI 2.0
:class:`.slave.PhysicsSlave` (``make_model``, ``step`` or ``step_outputs``, ``output_array``,
``feedthrough``): the component classes in ``fmus/wrappers`` run unchanged on either, the FMI 3.0
build importing this class in their place. It offers no FMU state (canGetAndSetFMUState false),
and pythonfmu3 reports every Python exception, a bad parameter included, as fmi3Fatal (the FMI 2.0
build's status shim makes them fmi2Error; the FMI 3.0 build's, ``fmus/exit_shim3.c``, changes no
status, it only lets a non-Python importer's process exit cleanly).
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np
from pythonfmu3 import DefaultExperiment, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Float64, Int32, Unit

from .slave_checks import SlaveChecks
from .ports import Component
from .units import BASE, UNITS


class PhysicsSlave3(SlaveChecks, Fmi3Slave):
    """Base FMI 3.0 FMU: parameters and ports from a :class:`~.ports.Component`, physics from the
    subclass (the adapter of :class:`.slave.PhysicsSlave`)."""

    component: Component
    error_status = Fmi3Status.error

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        comp = self.component
        self.modelName = comp.model_identifier
        self.description = comp.description
        self.author, self.license = "drilltwin", "MIT"
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=5.0, step_size=1e-3)
        self.params = {p.name: p.default for p in comp.parameters}
        self.inputs = np.array([p.start for p in comp.inputs], dtype=float)
        self.outputs = np.zeros(len(comp.outputs))
        self.model = None
        self.time = 0.0
        self._stale = True
        self._finite_probe = np.zeros(len(comp.outputs))
        used = {"s"} | {p.unit for p in comp.parameters} | {p.unit for p in comp.ports}
        self.register_units([Unit(u, **dict(zip(BASE, UNITS[u]))) for u in sorted(used)])
        # FMI 3.0 requires the independent variable (pythonfmu3 does not add it)
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, unit="s",
                                       description="simulation time", getter=lambda: self.time), nested=False)
        for p in comp.parameters:
            kind = Int32 if p.integer else Float64
            extra = {} if p.integer else {"unit": p.unit}
            self.register_variable(
                kind(p.name, causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed,
                     start=p.default, description=p.description,
                     getter=(lambda n=p.name: self.params[n]),
                     setter=(lambda v, n=p.name: self._set_parameter(n, v)), **extra),
                nested=False)
        for k, port in enumerate(comp.inputs):
            self.register_variable(
                Float64(port.name, causality=Fmi3Causality.input, variability=Fmi3Variability.continuous,
                        start=port.start, unit=port.unit, description=port.description,
                        getter=(lambda k=k: float(self.inputs[k])),
                        setter=(lambda v, k=k: self._set_input(k, v))),
                nested=False)
        for k, port in enumerate(comp.outputs):
            self.register_variable(
                Float64(port.name, causality=Fmi3Causality.output, variability=Fmi3Variability.continuous,
                        unit=port.unit, description=port.description, getter=(lambda k=k: self._output(k))),
                nested=False)

    # -- the physics adapter: as PhysicsSlave's ------------------------------------------------
    def feedthrough(self) -> bool:
        return False

    def step_outputs(self, t: float, h: float) -> bool:
        self.step(t, h)
        out = self.output_array()
        if out.dot(self._finite_probe) != 0.0:  # NaN or inf among them
            return False
        self.outputs[:] = out
        return True

    # -- variable access -----------------------------------------------------------------------
    def _output(self, k: int) -> float:
        if self._stale and self.model is not None and self.feedthrough():
            self.outputs[:] = self.output_array()
            self._stale = False
        return float(self.outputs[k])

    # -- FMI calls -----------------------------------------------------------------------------
    def exit_initialization_mode(self):
        self._initialise()
        self._stale = False

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._checked_step(current_time, step_size)
        self._stale = False
        self.time = current_time + step_size
        return True

    def _balance_references(self):
        """pythonfmu3 (0.3.4), as pythonfmu, releases its references to the instance, its class and
        its log queue twice when a call raised (PySlaveInstance::handle_py_exception, then the
        destructor: cleanPyObject, the pointers not reset); a later garbage collection in the
        importer's process then reads freed memory. One reference to each, taken before the
        exception leaves, keeps the counts balanced (see PhysicsSlave._balance_references)."""
        for obj in (self, type(self), self.log_queue):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


#: The methods pythonfmu3's export library calls that a co-simulation FMU of this class can make raise.
FMI_CALLBACKS = ("enter_initialization_mode", "exit_initialization_mode", "do_step", "terminate",
                 "get_float64", "set_float64", "get_int32", "set_int32")


def _keep_references_balanced(method):
    @functools.wraps(method)
    def call(self, *args):
        try:
            return method(self, *args)
        except BaseException:
            self._balance_references()
            raise

    return call


for _name in FMI_CALLBACKS:
    setattr(PhysicsSlave3, _name, _keep_references_balanced(getattr(PhysicsSlave3, _name)))
