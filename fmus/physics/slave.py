"""The FMI 2.0 co-simulation wrapper shared by the three FMUs (the only module here using pythonfmu).

A :class:`PhysicsSlave` registers its component's parameters and ports from its table (a
:class:`~.contract.Component`, declared beside the physics) and delegates everything else to a small physics adapter: the FMU classes in
``fmus/wrappers`` are a few lines each.
"""

from __future__ import annotations

import _ctypes
import ctypes
import functools
import json
import os
import sys
import traceback

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from .jit import HAVE_NUMBA
from .params import validate
from .slave_checks import SlaveChecks
from .contract import Component

VERSION = "0.1.0"


class PhysicsSlave(SlaveChecks, Fmi2Slave):
    """Base FMU: parameters and ports from a :class:`~.contract.Component`, physics from ``make_model``.

    Subclasses set ``component`` and implement ``make_model(params)``, ``step(t, h)`` (or,
    instead, ``step_outputs(t, h)``: the step and its outputs in one call), ``output_array()`` (the
    values of the outputs, in port order), ``get_state()`` and ``set_state()``.
    """

    component: Component
    error_status = Fmi2Status.error
    author = "drilltwin"
    version = VERSION
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=5.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        comp = self.component
        self.modelName = comp.model_identifier
        self.description = comp.description
        self.params = {p.name: p.default for p in comp.parameters}
        self.inputs = np.array([p.start for p in comp.inputs], dtype=float)
        self.outputs = np.zeros(len(comp.outputs))
        self.model = None
        self.time = 0.0
        # outputs stale (inputs changed since they were computed): an array, so that the FMU's C
        # layer can read and set it too (see _attach_zero_copy)
        self._stale_flag = np.ones(1)
        self._feedthrough = self.feedthrough()
        self._finite_probe = np.zeros(len(comp.outputs))
        for p in comp.parameters:
            kind = Integer if p.integer else Real
            self.register_variable(
                kind(
                    p.name,
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.fixed,
                    description=p.description,
                    getter=(lambda n=p.name: self.params[n]),
                    setter=(lambda v, n=p.name: self._set_parameter(n, v)),
                ),
                nested=False,
            )
        for k, port in enumerate(comp.inputs):
            self.register_variable(
                Real(
                    port.name,
                    causality=Fmi2Causality.input,
                    variability=Fmi2Variability.continuous,
                    description=port.description,
                    getter=(lambda k=k: float(self.inputs[k])),
                    setter=(lambda v, k=k: self._set_input(k, v)),
                ),
                nested=False,
            )
        for k, port in enumerate(comp.outputs):
            self.register_variable(
                Real(
                    port.name,
                    causality=Fmi2Causality.output,
                    variability=Fmi2Variability.continuous,
                    description=port.description,
                    getter=self._output_getter(k),
                ),
                nested=False,
            )
        # Value reference -> port position, for the batched fast paths of get_real / set_real
        # (pythonfmu's own loop looks every reference up and calls a getter per value).
        by_name = {v.name: vr for vr, v in self.vars.items()}
        self._output_pos = {by_name[port.name]: k for k, port in enumerate(comp.outputs)}
        self._input_pos = {by_name[port.name]: k for k, port in enumerate(comp.inputs)}
        self._get_plans = {}
        self._set_plans = {}
        self.zero_copy = self._attach_zero_copy()
        if self.zero_copy:
            self.log("zero-copy inputs and outputs: the FMU's C layer reads and writes them without entering Python")
        if not HAVE_NUMBA:
            self.log("numba is not installed: the physics runs as plain Python, about 100x slower",
                     Fmi2Status.warning)

    # -- the physics adapter (subclasses) ---------------------------------------------------
    def make_model(self, params: dict):
        raise NotImplementedError

    def step(self, t: float, h: float) -> None:
        raise NotImplementedError

    def step_outputs(self, t: float, h: float) -> bool:
        """Advance by ``h`` and write the outputs into ``self.outputs``; False, outputs untouched,
        when one of them is not finite. Subclasses may do all of it in one compiled call."""
        self.step(t, h)
        out = self.output_array()
        # 0 * x is 0 for every finite x and NaN for NaN or inf: one dot product tests them all.
        if out.dot(self._finite_probe) != 0.0:
            return False
        self.outputs[:] = out
        return True

    def output_array(self) -> np.ndarray:
        raise NotImplementedError

    def get_state(self):
        raise NotImplementedError

    def set_state(self, state) -> None:
        raise NotImplementedError

    def feedthrough(self) -> bool:
        """True when outputs depend directly on inputs (recomputed on every input change)."""
        return False

    # -- variable access ---------------------------------------------------------------------
    @property
    def _stale(self) -> bool:
        return self._stale_flag[0] != 0.0

    @_stale.setter
    def _stale(self, value: bool) -> None:
        self._stale_flag[0] = 1.0 if value else 0.0

    def _attach_zero_copy(self) -> bool:
        """Give the FMU's C layer (``fmus/status_shim.c``) the addresses of the input and output
        vectors and of the stale flag, so that fmi2GetReal of outputs and fmi2SetReal of inputs
        never enter Python. False (every call through pythonfmu, as before) when the FMU has no such
        layer (built without a C compiler), on another platform, or with
        ``DRILLTWIN_FMU_ZERO_COPY=0``. The arrays are this instance's for its whole life and only
        ever written in place."""
        if os.environ.get("DRILLTWIN_FMU_ZERO_COPY", "1") == "0" or not sys.platform.startswith("linux"):
            return False
        if not self.resources:
            return False
        library = os.path.join(os.path.dirname(os.path.abspath(self.resources)), "binaries", "linux64",
                               self.component.model_identifier + ".so")
        try:  # the library that is running this instance: already loaded, never load another
            shim = ctypes.CDLL(library, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        except OSError:
            return False
        try:
            return self._attach(shim.drilltwin_attach)
        except AttributeError:
            return False
        finally:
            # ctypes never lets a library go: give back the reference this lookup took, so that the
            # library unloads when its importer unloads it (status_shim.c finalises Python then)
            _ctypes.dlclose(shim._handle)

    def _attach(self, attach) -> bool:
        ins = sorted(self._input_pos, key=self._input_pos.get)
        outs = sorted(self._output_pos, key=self._output_pos.get)
        for vrs in (ins, outs):
            if vrs and vrs != list(range(vrs[0], vrs[0] + len(vrs))):
                return False  # the C layer maps consecutive references only
        attach.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint, ctypes.c_void_p, ctypes.c_uint,
                           ctypes.c_uint, ctypes.c_void_p]
        attach.restype = ctypes.c_int
        return bool(attach(self.inputs.ctypes.data, ins[0] if ins else 0, len(ins), self.outputs.ctypes.data,
                           outs[0] if outs else 0, len(outs), self._stale_flag.ctypes.data))

    @staticmethod
    def _plan(vrs: tuple, positions: dict):
        """Positions of the references ``vrs`` among the ports in ``positions`` (a slice when they
        are consecutive), or None when one of them is not such a port."""
        try:
            pos = [positions[vr] for vr in vrs]
        except KeyError:
            return None
        if pos and pos == list(range(pos[0], pos[0] + len(pos))):
            return slice(pos[0], pos[0] + len(pos))
        return np.array(pos, dtype=np.intp)

    def get_real(self, vrs):
        """Batched read of outputs (one indexing of the output vector); anything else through
        pythonfmu's per-variable getters."""
        try:
            key = tuple(vrs)
            plan = self._get_plans.get(key, False)
            if plan is False:
                plan = self._get_plans[key] = self._plan(key, self._output_pos)
            if plan is None:
                return super().get_real(vrs)
            if self._stale and self._feedthrough and self.model is not None:
                self.outputs[:] = self.output_array()
                self._stale = False
            return self.outputs[plan].tolist()
        except BaseException:  # see _balance_references (inline: this is the hot path)
            self._balance_references()
            raise

    def set_real(self, vrs, values):
        """Batched write of inputs (one finiteness test, one assignment); parameters and anything
        else through pythonfmu's per-variable setters, which check them."""
        try:
            key = tuple(vrs)
            plan = self._set_plans.get(key, False)
            if plan is False:
                plan = self._set_plans[key] = self._plan(key, self._input_pos)
            total = sum(values) if plan is not None else 0.0
            if plan is None or total - total != 0.0:  # not all inputs, or a NaN/inf (or overflow) among them
                return super().set_real(vrs, values)
            self.inputs[plan] = values
            self._stale = True
        except BaseException:  # see _balance_references (inline: this is the hot path)
            self._balance_references()
            raise

    def _output_getter(self, k):
        if self.feedthrough():
            return lambda: self._fresh_output(k)
        return lambda: float(self.outputs[k])

    def _fresh_output(self, k):
        # Outputs that follow the inputs are recomputed once after a batch of input changes.
        if self._stale and self.model is not None:
            self.outputs[:] = self.output_array()
            self._stale = False
        return float(self.outputs[k])

    # -- FMI calls ---------------------------------------------------------------------------
    def exit_initialization_mode(self):
        self._initialise()

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            self._checked_step(current_time, step_size)
            self._stale_flag[0] = 0.0
            self.time = current_time + step_size
            return True
        except BaseException:  # see _balance_references (inline: this is the hot path)
            self._balance_references()
            raise

    # -- FMU state: registered variables plus the physics' internal (integrator) state ------
    def _get_fmu_state(self):
        return {
            "params": dict(self.params),
            "inputs": self.inputs.tolist(),
            "outputs": self.outputs.tolist(),
            "time": self.time,
            "physics": _to_plain(self.get_state()) if self.model is not None else None,
        }

    def _set_fmu_state(self, state):
        try:
            self.params.update(state["params"])
            self.inputs[:] = state["inputs"]
            self.outputs[:] = state["outputs"]
            self.time = state["time"]
            if "unreadable" in state:
                raise ValueError(f"serialized state is unreadable ({state['unreadable']})")
            if state["physics"] is not None:
                if self.model is None:
                    self.model = self.make_model(validate(self.component.parameters, self.params))
                self.set_state(state["physics"])
        except Exception as exc:  # an importer hands back a state we cannot use
            self._fail(f"{self.instance_name}: cannot restore FMU state: {exc}\n{traceback.format_exc()}")

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        # An exception here would reach pythonfmu with no instance to balance its references
        # (see _keep_references_balanced): a broken state fails later, in fmi2SetFMUstate.
        try:
            return json.loads(state.decode("utf-8"))
        except Exception as exc:
            return {"unreadable": f"{type(exc).__name__}: {exc}"}

    def _balance_references(self):
        """pythonfmu (<= 0.7.0) releases its references to the instance, its class and its log
        queue twice when a call raised: once when it turns the Python exception into fmi2Fatal
        (PySlaveInstance::handle_py_exception calls cleanPyObject) and again in fmi2FreeInstance
        (the destructor calls cleanPyObject once more, the pointers not reset). The log queue
        then dies while the instance still holds it, and a later garbage collection of the
        importing process reads freed memory and crashes. Taking one reference to each of the
        three before the exception leaves keeps the counts balanced."""
        for obj in (self, type(self), self.log_queue):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


#: The methods pythonfmu's export library calls on an instance; an exception leaving any of them
#: goes through handle_py_exception (see PhysicsSlave._balance_references). do_step, get_real and
#: set_real, called every step, balance the references inline instead.
FMI_CALLBACKS = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode",
                 "terminate", "get_integer", "set_integer", "get_boolean",
                 "set_boolean", "get_string", "set_string", "_get_fmu_state", "_set_fmu_state")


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
    setattr(PhysicsSlave, _name, _keep_references_balanced(getattr(PhysicsSlave, _name)))


def _to_plain(obj):
    """Arrays to nested lists, recursively, so a state is JSON-serialisable and a deep copy."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (tuple, list)):
        return [_to_plain(x) for x in obj]
    if isinstance(obj, dict):
        return {k: _to_plain(v) for k, v in obj.items()}
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
