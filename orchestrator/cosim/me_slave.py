"""Model Exchange FMUs in a co-simulation slot: the master integrates them.

Many Modelica tools export Model Exchange only. :class:`MESlave` makes such an FMU look like a
co-simulation :class:`~orchestrator.cosim.slave.Slave`: over each communication step its inputs are
held (as a co-simulation slave holds them) and its continuous states advance by fixed-step
classical RK4 (Hairer, Norsett & Wanner, Solving ODEs I, Sec. II.1) on the FMU's derivatives.
"""

from __future__ import annotations

import ctypes
import logging
import math

import numpy as np

from fmus.errors import InputError, SimulationError

from .fmu import FmuInfo
from .slave import Messages, Slave, instantiate_routed

log = logging.getLogger(__name__)

#: RK4 substep [s] when the FMU's DefaultExperiment gives no stepSize.
DEFAULT_MAX_STEP = 1e-4

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class MESlave(Slave):
    """One Model Exchange instance over fmpy's FMU2Model, with :class:`Slave`'s interface (FMI 3.0:
    :class:`orchestrator.cosim.fmi3.MESlave3`).

    Parameters
    ----------
    name : str
        Instance (component) name.
    info : FmuInfo
        A loaded FMU of kind ``"me"``.
    messages : Messages
        The master's log sink.
    max_step : float, optional
        Largest RK4 substep [s]; default: the FMU's DefaultExperiment stepSize, else 1e-4 s.
        Fixed-step RK4 is stable for h |lambda| < 2.78: the substep must resolve the model's
        fastest eigenvalue (for the DC motor, R/L = 1250 1/s, so 1e-4 s is ample).

    Notes
    -----
    Events are handled minimally: the event iteration after initialisation, and whenever
    ``fmi2CompletedIntegratorStep`` asks for one or a time event falls due, at the end of the
    substep. State events are not located: an FMU with event indicators runs with a warning.
    """

    #: The library's names of the integrator's hot calls: set time, set states, get derivatives.
    _INTEGRATOR_CALLS = ("fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives")

    def __init__(self, name: str, info: FmuInfo, messages: Messages, max_step: float | None = None):
        if info.kind != "me":
            raise InputError(f"{info.path.name}: MESlave needs a model exchange FMU, this one is used as {info.kind}")
        md = info.model_description
        de = md.defaultExperiment
        self.max_step = float(max_step or (de.stepSize if de is not None and de.stepSize else DEFAULT_MAX_STEP))
        if not (self.max_step > 0.0):
            raise InputError(f"{name}: max_step must be positive, got {self.max_step}")
        if md.numberOfEventIndicators:
            log.warning("%s: %s has %d event indicators; state events are not located by this master",
                        name, info.path.name, md.numberOfEventIndicators)
        self.name = name
        self.info = info
        self.messages = messages
        self._open()
        self.instantiated = True
        self.nx = md.numberOfContinuousStates
        self.needs_completed_step = bool(md.modelExchange.needsCompletedIntegratorStep)
        self.x = np.zeros(self.nx)
        self._y = np.zeros(self.nx)
        self._k = np.zeros((4, self.nx))
        self._px, self._py = (a.ctypes.data_as(_DOUBLE_P) for a in (self.x, self._y))
        self._pk = [self._k[j].ctypes.data_as(_DOUBLE_P) for j in range(4)]
        self.next_event_time = math.inf
        dll = self.fmu.dll
        self._bind_values(dll)  # values by address, as in Slave
        # The hot calls of the integrator, straight to the library.
        self._set_time, self._set_states, self._get_derivatives = (dll[f] for f in self._INTEGRATOR_CALLS)
        self._set_time.argtypes = [ctypes.c_void_p, ctypes.c_double]
        for f in (self._set_states, self._get_derivatives, self._set_time):
            f.restype = ctypes.c_int
        self._set_states.argtypes = self._get_derivatives.argtypes = [ctypes.c_void_p, _DOUBLE_P, ctypes.c_size_t]

    def _open(self) -> None:
        """Instantiate the FMU as ``self.fmu`` (fmpy's FMU2Model), its messages to the master's sink."""
        from fmpy.fmi2 import FMU2Model

        self.fmu = FMU2Model(
            guid=self.info.model_description.guid,
            unzipDirectory=str(self.info.unzipdir),
            modelIdentifier=self.info.model_description.modelExchange.modelIdentifier,
            instanceName=self.name,
        )
        self._callbacks, self._environment = instantiate_routed(self.fmu, self.messages)

    def _update_discrete_states(self) -> tuple:
        """(update needed, terminate, nominals changed, values changed, next event time defined, its time)."""
        return self._call("newDiscreteStates", self.fmu.newDiscreteStates)

    def initialize(self, start_time: float, values: dict) -> None:
        self._enter_initialization(start_time, values)
        self._call("exitInitializationMode", self.fmu.exitInitializationMode)
        self.time = start_time
        self._event_iteration()

    def _event_iteration(self) -> None:
        """In event mode: iterate to a fixed point, then back to continuous time with fresh states."""
        while True:
            needed, terminate, _, _, time_defined, time = self._update_discrete_states()
            if terminate:
                raise SimulationError(f"{self.name}: the FMU asked to terminate at t = {self.time:.6g} s: "
                                      f"{self.messages.last(self.name)}")
            if not needed:
                break
        self.next_event_time = time if time_defined else math.inf
        self._call("enterContinuousTimeMode", self.fmu.enterContinuousTimeMode)
        if self.nx:
            self._call("getContinuousStates", self.fmu.getContinuousStates, self._px, self.nx)

    def _check(self, status: int, what: str, t: float) -> None:
        if status > 1:
            raise SimulationError(f"{self.name}: {what} at t = {t:.6g} s failed: {self.messages.last(self.name)}")

    def _derivatives(self, t: float, x_ptr, out: int) -> None:
        c, nx = self.fmu.component, self.nx
        self._check(self._set_time(c, t), "setTime", t)
        self._check(self._set_states(c, x_ptr, nx), "setContinuousStates", t)
        self._check(self._get_derivatives(c, self._pk[out], nx), "getDerivatives", t)

    def hot_calls(self) -> tuple:
        """As :meth:`Slave.hot_calls`, with this integrator in place of fmi2DoStep (it raises on failure)."""

        def do_step(component, t, h, no_set_prior_state):
            self.do_step(t, h)
            return 0

        return self.fmu.component, self._get_real, self._set_real, do_step

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` [s] with the inputs set before the call held."""
        c, nx = self.fmu.component, self.nx
        n = max(1, math.ceil(h / self.max_step - 1e-9))
        dt = h / n
        x, y, k = self.x, self._y, self._k
        for s in range(n):
            ts = t + s * dt
            if nx:
                # The FMU is at (ts, x): the previous substep ended there, inputs may have changed.
                self._check(self._get_derivatives(c, self._pk[0], nx), "getDerivatives", ts)
                np.multiply(k[0], 0.5 * dt, out=y)
                y += x
                self._derivatives(ts + 0.5 * dt, self._py, 1)
                np.multiply(k[1], 0.5 * dt, out=y)
                y += x
                self._derivatives(ts + 0.5 * dt, self._py, 2)
                np.multiply(k[2], dt, out=y)
                y += x
                self._derivatives(ts + dt, self._py, 3)
                x += (dt / 6.0) * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3])
                if not np.all(np.isfinite(x)):
                    raise SimulationError(f"{self.name}: states diverged at t = {ts + dt:.6g} s: {x.tolist()}")
            t_end = t + (s + 1) * dt
            self._check(self._set_time(c, t_end), "setTime", t_end)
            if nx:
                self._check(self._set_states(c, self._px, nx), "setContinuousStates", t_end)
            self.time = t_end
            step_event = False
            if self.needs_completed_step:
                step_event, terminate = self._call("completedIntegratorStep", self.fmu.completedIntegratorStep)
                if terminate:
                    raise SimulationError(f"{self.name}: the FMU asked to terminate at t = {t_end:.6g} s: "
                                          f"{self.messages.last(self.name)}")
            if step_event or t_end >= self.next_event_time - 1e-12 * max(1.0, abs(t_end)):
                self._call("enterEventMode", self.fmu.enterEventMode)
                self._event_iteration()
