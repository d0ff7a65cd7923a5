"""The FMI 2.0 co-simulation slave the master steps, and the routing of every FMU's log messages to
the instance that sent them (the ME and FMI 3.0 slaves build on both)."""

from __future__ import annotations

import ctypes
import logging
from collections import deque

import numpy as np

from fmus.errors import InputError, SimulationError

from .fmu import FmuInfo

log = logging.getLogger(__name__)


class Messages:
    """FMU log messages, kept per instance for error reports."""

    def __init__(self):
        self.by_instance: dict[str, deque] = {}

    def __call__(self, env, instance, status, category, message):
        name = instance.decode("utf-8", "replace") if instance else "?"
        text = message.decode("utf-8", "replace") if message else ""
        self.by_instance.setdefault(name, deque(maxlen=20)).append(text)
        # A call that fails raises a SimulationError carrying the FMU's last message (Slave.fail), the
        # one line the user reads; logged here as well, an error would be said two or three times
        # (pythonfmu adds "Fatal py exception encountered ... unknown error"). --debug shows them all.
        log.debug("[%s] %s", name, text)

    def last(self, name: str) -> str:
        """The FMU's own last message (pythonfmu's generic exception line passed over)."""
        for text in reversed(self.by_instance.get(name, ())):
            if not text.startswith("Fatal py exception"):
                return text
        return ""


# fmpy's logger proxy (fmpy.logging.addLoggerProxy, which formats printf-style messages: ctypes
# callbacks cannot take C varargs) forwards every FMU's messages to ONE process-wide callback, the
# last one registered. So every instance registers the same callback, alive as long as the process,
# and it hands each message to the sink of the instance it came from, found by the
# componentEnvironment that instance was given. (A callback per instance would leave the proxy
# pointing at a freed one after its instance is gone, and the next message from any FMU would
# crash the process; it would also send one instance's messages to another's sink.)
_SINKS: dict = {}  # componentEnvironment -> sink(env, instance, status, category, message)
_ROUTER = None
_NEXT_ENVIRONMENT = iter(range(1, 1 << 62))


def _route(env, instance, status, category, message):
    sink = _SINKS.get(env)
    if sink is not None:
        sink(env, instance, status, category, message)


def _callback_types():
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    return fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE


def _router():
    global _ROUTER
    if _ROUTER is None:
        from fmpy.fmi1 import calloc, free

        _, logger_type, allocate_type, free_type = _callback_types()
        _ROUTER = (logger_type(_route), allocate_type(calloc), free_type(free))
    return _ROUTER


def claim_logger_proxy(cb=None) -> None:
    """Point fmpy's process-wide logger proxy at the router (again: fmpy's own simulate functions
    register callbacks of theirs, which die when they return)."""
    functions_type = _callback_types()[0]
    if cb is None:
        cb = functions_type()
        cb.logger = _router()[0]
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(cb))
    except Exception:  # without the proxy, printf-style messages stay raw
        pass


def _callbacks(sink):
    """Callbacks for one instance: its messages go to ``sink``. Returns (callbacks, environment);
    pass the environment to :func:`_release_callbacks` after the instance is freed."""
    functions_type = _callback_types()[0]
    logger, allocate, release = _router()
    env = next(_NEXT_ENVIRONMENT)
    _SINKS[env] = sink
    cb = functions_type()
    cb.logger = logger
    cb.allocateMemory = allocate
    cb.freeMemory = release
    cb.componentEnvironment = env
    claim_logger_proxy(cb)
    return cb, env


def _release_callbacks(env) -> None:
    _SINKS.pop(env, None)


def instantiate_routed(fmu, sink) -> tuple:
    """Instantiate fmpy's ``fmu`` (FMU2Slave or FMU2Model) with its messages going to ``sink``;
    returns (callbacks, environment) as :func:`_callbacks` does."""
    callbacks, env = _callbacks(sink)
    try:
        fmu.instantiate(callbacks=callbacks, loggingOn=True)
    except Exception:
        _release_callbacks(env)
        raise
    return callbacks, env

def _raw_calls(dll) -> tuple:
    """fmi2GetReal and fmi2SetReal as new function objects (item access does not share fmpy's)
    without argtypes: the Gauss-Seidel loop passes prebuilt ctypes objects (instance, count and
    buffer address as c_void_p / c_size_t, references as a c_uint array), which ctypes hands on
    without the per-call conversion argtypes costs (measured about 0.3 us of the 0.5-0.8 us per
    call)."""
    calls = []
    for name in ("fmi2GetReal", "fmi2SetReal"):
        f = dll[name]
        f.restype = ctypes.c_int
        calls.append(f)
    return tuple(calls)


def hot_library(dll, info: FmuInfo):
    """The library to take the per-step calls from. A pythonfmu FMU runs Python in this interpreter
    and takes the GIL for all its work, so its calls keep the GIL (PyDLL, the same loaded library)
    instead of releasing it for the FMU to take straight back; any other FMU's native code runs
    with the GIL released, as fmpy loads it."""
    tool = info.model_description.generationTool or ""
    if tool.startswith("PythonFMU"):
        return ctypes.PyDLL(dll._name)
    return dll


class Slave:
    """One co-simulation instance of an FMU over fmpy's FMU2Slave, with preallocated buffers."""

    def __init__(self, name: str, info: FmuInfo, messages: Messages):
        from fmpy.fmi2 import FMU2Slave

        if info.kind != "cs":
            raise InputError(f"{info.path.name}: model exchange FMUs need the ME wrapper")
        self.name = name
        self.info = info
        self.messages = messages
        self.fmu = FMU2Slave(
            guid=info.model_description.guid,
            unzipDirectory=str(info.unzipdir),
            modelIdentifier=info.model_description.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self._callbacks, self._environment = instantiate_routed(self.fmu, messages)
        self.instantiated = True
        # The hot calls go straight to the library (fmpy's wrappers add a Python layer per call).
        dll = hot_library(self.fmu.dll, info)
        self._do_step = dll.fmi2DoStep
        self._do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        self._do_step.restype = ctypes.c_int
        self._bind_values(dll)

    def _bind_values(self, dll) -> None:
        """The per-step value calls, straight from the library ``dll``: with argument conversion
        (``_get_real``, ``_set_real``) and without (``_raw``, see :func:`_raw_calls`)."""
        self._get_real = dll.fmi2GetReal
        self._set_real = dll.fmi2SetReal
        for f in (self._get_real, self._set_real):
            # values as a plain address: the master passes the address of its numpy buffers
            f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.c_void_p]
            f.restype = ctypes.c_int
        self._raw = _raw_calls(dll)

    def _call(self, what: str, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:
            detail = self.messages.last(self.name)
            raise SimulationError(f"{self.name}: {what} failed{': ' + detail if detail else ''} ({exc})") from None

    def _setter(self, vtype: str) -> tuple:
        """(fmpy's setter, the Python type it takes) for a variable of FMI type ``vtype``."""
        if vtype == "Real":
            return self.fmu.setReal, float
        if vtype in ("Integer", "Enumeration"):
            return self.fmu.setInteger, int
        if vtype == "Boolean":
            return self.fmu.setBoolean, bool
        return self.fmu.setString, bytes

    def set_values(self, values: dict) -> None:
        """Set parameters or inputs by name, each with the call its type needs."""
        variables = self.info.variables
        for name, value in values.items():
            if name not in variables:
                self.info.vr(name)  # raises with close names
            v = variables[name]
            setter, kind = self._setter(v.type)
            if kind is int:
                if float(value) != int(float(value)):
                    raise InputError(f"{self.name}.{name} must be an integer, got {value}")
                value = int(float(value))
            elif kind is bytes:
                value = str(value).encode()
            else:
                value = kind(value)
            self._call(f"setting {name} = {value}", setter, [v.valueReference], [value])

    def _enter_initialization(self, start_time: float, values: dict) -> None:
        """From instantiated to initialisation mode with ``values`` set (FMI 2.0's sequence)."""
        self._call("setupExperiment", self.fmu.setupExperiment, None, start_time)
        self.set_values(values)
        self._call("enterInitializationMode", self.fmu.enterInitializationMode)

    def initialize(self, start_time: float, values: dict) -> None:
        self._enter_initialization(start_time, values)
        self._call("exitInitializationMode", self.fmu.exitInitializationMode)

    def real_buffers(self, names):
        """(value references, values, count) for reading or writing the Real variables ``names``:
        a ctypes array of references and a numpy array of values (its address goes to the FMU)."""
        n = len(names)
        vrs = (ctypes.c_uint * n)(*[self.info.vr(x) for x in names])
        return vrs, np.zeros(n), n

    def get_into(self, buf, n: int | None = None) -> None:
        """Read the first ``n`` (default all) variables of ``buf`` in one fmi2GetReal."""
        vrs, vals, count = buf
        if self._get_real(self.fmu.component, vrs, count if n is None else n, vals.ctypes.data) > 1:
            self.fail("getReal")

    def set_from(self, buf) -> None:
        vrs, vals, n = buf
        if self._set_real(self.fmu.component, vrs, n, vals.ctypes.data) > 1:
            self.fail("setReal")

    def do_step(self, t: float, h: float) -> None:
        status = self._do_step(self.fmu.component, t, h, 1)
        if status > 1:
            self.fail("doStep", t, status)

    def hot_calls(self) -> tuple:
        """(instance, fmi2GetReal, fmi2SetReal, fmi2DoStep) for the master's stepping loop."""
        return self.fmu.component, self._get_real, self._set_real, self._do_step

    def raw_calls(self) -> tuple:
        """(fmi2GetReal, fmi2SetReal) without argument conversion: every argument must be a
        prebuilt ctypes object (see :func:`_raw_calls`)."""
        return self._raw

    def fail(self, what: str, t: float | None = None, status: int = 3):
        """Raise the error of a failed call, with the FMU's own last message."""
        at = f" at t = {t:.6g} s" if t is not None else ""
        verb = "discarded" if status == 2 else "failed"  # fmi2Discard: the FMU could not take the step
        raise SimulationError(f"{self.name}: {what}{at} {verb}: {self.messages.last(self.name)}")

    def reset(self) -> None:
        self._call("reset", self.fmu.reset)

    def free(self) -> None:
        """Terminate and free the instance. The shared library stays loaded: unloading a library
        that embeds Python (pythonfmu) while objects it created are alive crashes the process
        later, and the library is reused by the next instance of the same FMU anyway."""
        if self.instantiated:
            self.instantiated = False
            try:
                self.fmu.terminate()
            except Exception:
                pass  # a failed instance may refuse terminate; freeing is what matters
            self._free_instance()
            _release_callbacks(self._environment)

    def _free_instance(self) -> None:
        self.fmu.fmi2FreeInstance(self.fmu.component)
