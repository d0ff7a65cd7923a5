"""FMI 3.0 FMUs in the master: thin adapters over fmpy's FMU3Slave and FMU3Model with the
interface of the FMI 2.0 :class:`~orchestrator.cosim.slave.Slave` and
:class:`~orchestrator.cosim.me_slave.MESlave`, so the master, the vendor map and SSP reading take either.

What FMI 3.0 changes, and how it is bridged here:

* instantiation: ``fmi3InstantiateCoSimulation`` / ``fmi3InstantiateModelExchange``, with a log
  callback that takes no varargs and no instance name (each instance gets its own callback, which
  names it to the master's message sink);
* initialisation: no ``setupExperiment``, the start time goes to ``fmi3EnterInitializationMode``;
* values: ``fmi3GetFloat64`` / ``fmi3SetFloat64`` also take the number of values (scalar
  variables only: one value per reference); FMI 3.0's types (Float64, Int32, ...) for FMI 2.0's;
* ``fmi3DoStep`` reports termination through out-arguments (the FMU is instantiated without
  event mode and early return, so it handles its own events inside the step);
* model exchange: ``fmi3UpdateDiscreteStates`` and ``fmi3GetContinuousStateDerivatives`` in
  place of ``fmi2NewDiscreteStates`` and ``fmi2GetDerivatives``.
"""

from __future__ import annotations

import ctypes

from fmus.errors import InputError

from .fmu import FmuInfo
from .slave import Slave, hot_library
from .me_slave import MESlave

#: fmpy's setter and the Python type it takes, per FMI 3.0 variable type.
_SETTERS = {
    "Float64": ("setFloat64", float), "Float32": ("setFloat32", float),
    "Int8": ("setInt8", int), "UInt8": ("setUInt8", int), "Int16": ("setInt16", int),
    "UInt16": ("setUInt16", int), "Int32": ("setInt32", int), "UInt32": ("setUInt32", int),
    "Int64": ("setInt64", int), "UInt64": ("setUInt64", int), "Enumeration": ("setInt64", int),
    "Boolean": ("setBoolean", bool), "String": ("setString", str),
}


def slave_class(info: FmuInfo) -> type:
    """The class that runs ``info`` in the master: by FMI version and interface."""
    three = info.fmi_version == "3.0"
    if info.kind == "me":
        return MESlave3 if three else MESlave
    return Slave3 if three else Slave


def _with_value_count(f):
    """An FMI 3.0 get/set of scalar variables called with FMI 2.0's arguments (instance,
    references, count, values): the number of values is the number of references."""

    def call(instance, references, count, values):
        return f(instance, references, count, values, count)

    return call


class _Fmi3:
    """What FMI 3.0 changes in both interfaces (mixed in before Slave or MESlave)."""

    def _instantiate3(self, fmpy_class, interface, **options) -> None:
        md = self.info.model_description
        self.fmu = fmpy_class(guid=md.guid, unzipDirectory=str(self.info.unzipdir),
                              modelIdentifier=interface.modelIdentifier, instanceName=self.name)
        name, sink = self.name.encode(), self.messages

        def log_message(environment, status, category, message):
            sink(environment, name, status, category, message)

        self._environment = None  # no shared logger router: the callback is this instance's own
        self._call("instantiate", lambda: self.fmu.instantiate(loggingOn=True, logMessage=log_message, **options))

    def _bind_values(self, dll) -> None:
        get = dll["fmi3GetFloat64"]
        set_ = dll["fmi3SetFloat64"]
        for f in (get, set_):
            # values as a plain address, as for FMI 2.0: the master passes its numpy buffers' addresses
            f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.c_void_p,
                          ctypes.c_size_t]
            f.restype = ctypes.c_int
        self._get_real, self._set_real = _with_value_count(get), _with_value_count(set_)
        self._raw = (self._get_real, self._set_real)

    def real_buffers(self, names):
        for x in names:
            if self.info.variables.get(x) is not None and self.info.variables[x].dimensions:
                raise InputError(f"{self.name}: {self.info.path.name}'s {x!r} is an array: only scalar variables "
                                 "can be connected or recorded")
        return super().real_buffers(names)

    def _setter(self, vtype: str) -> tuple:
        if vtype not in _SETTERS:
            raise InputError(f"{self.name}: variables of FMI 3.0 type {vtype} cannot be given a value")
        method, kind = _SETTERS[vtype]
        return getattr(self.fmu, method), kind

    def _enter_initialization(self, start_time: float, values: dict) -> None:
        self.set_values(values)
        self._call("enterInitializationMode", self.fmu.enterInitializationMode, None, start_time)

    def _free_instance(self) -> None:
        self.fmu.fmi3FreeInstance(self.fmu.component)


class Slave3(_Fmi3, Slave):
    """One co-simulation instance of an FMI 3.0 FMU over fmpy's FMU3Slave."""

    def __init__(self, name: str, info: FmuInfo, messages):
        from fmpy.fmi3 import FMU3Slave

        if info.kind != "cs":
            raise InputError(f"{info.path.name}: model exchange FMUs need the ME wrapper")
        self.name, self.info, self.messages = name, info, messages
        self._instantiate3(FMU3Slave, info.model_description.coSimulation, eventModeUsed=False,
                           earlyReturnAllowed=False)
        self.instantiated = True
        dll = hot_library(self.fmu.dll, info)
        step = dll["fmi3DoStep"]
        # current time, step, noSetFMUStatePriorToCurrentPoint, then the four out-arguments by address
        step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool] + [ctypes.c_void_p] * 4
        step.restype = ctypes.c_int
        flags = [ctypes.c_bool() for _ in range(3)]  # event handling needed, terminate, early return
        last_time = ctypes.c_double()
        # The FMU writes through these addresses on every step: the cells live as long as the
        # instance (a cell freed after __init__ has its memory reused, and the FMU's write of
        # fmi3False then lands in whatever object took it).
        self._step_cells = (*flags, last_time)
        out = [ctypes.addressof(x) for x in self._step_cells]
        terminate, instance_name = flags[1], name.encode()

        def do_step(instance, t, h, no_set_prior_state):
            status = step(instance, t, h, bool(no_set_prior_state), *out)
            if status <= 1 and terminate.value:
                messages(None, instance_name, 3, b"logStatusError",
                         f"the FMU asked to terminate at t = {last_time.value:.6g} s".encode())
                return 3
            return status

        self._do_step = do_step
        self._bind_values(dll)


class MESlave3(_Fmi3, MESlave):
    """One model exchange instance of an FMI 3.0 FMU over fmpy's FMU3Model, integrated as
    :class:`MESlave` integrates FMI 2.0 ones."""

    _INTEGRATOR_CALLS = ("fmi3SetTime", "fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives")

    def _open(self) -> None:
        from fmpy.fmi3 import FMU3Model

        self._instantiate3(FMU3Model, self.info.model_description.modelExchange)

    def _update_discrete_states(self) -> tuple:
        return self._call("updateDiscreteStates", self.fmu.updateDiscreteStates)
