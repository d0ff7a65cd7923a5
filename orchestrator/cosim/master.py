"""Fixed-step co-simulation master on fmpy's low-level FMI 2.0 API (FMI 3.0 through the adapters of
:mod:`orchestrator.cosim.fmi3`).

Each FMU is extracted once and its value references resolved once; instances are reset between
runs and freed on every path. The step order is derived from port causality: a component whose
outputs depend directly on its inputs (the coupling) is stepped after the components feeding it
(Gauss-Seidel); Jacobi steps every component on the previous step's outputs. The time grid is
t0 + k h, never an accumulated sum.
"""

from __future__ import annotations

import ctypes
import logging
from dataclasses import dataclass, field
from graphlib import CycleError, TopologicalSorter

import numpy as np

from fmus.errors import InputError, SimulationError, a_or_an

from .fmi3 import slave_class
from .fmu import FmuInfo
from .slave import Messages, Slave, claim_logger_proxy

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SolverSettings:
    """Master settings: communication step [s], output interval [s] (a multiple of the step), method."""

    step_size: float = 1e-3
    output_interval: float | None = None
    method: str = "gauss-seidel"
    start_time: float = 0.0

    def __post_init__(self):
        if not (self.step_size > 0.0):
            raise InputError(f"step_size must be positive, got {self.step_size}")
        if self.method not in ("gauss-seidel", "jacobi"):
            raise InputError(f"method must be 'gauss-seidel' or 'jacobi', got {self.method!r}")
        ratio = self.output_ratio
        if ratio < 1 or abs(ratio * self.step_size - (self.output_interval or self.step_size)) > 1e-9 * ratio * self.step_size:
            raise InputError(f"output_interval {self.output_interval} is not a whole multiple of step_size {self.step_size}")

    @property
    def output_ratio(self) -> int:
        return int(round((self.output_interval or self.step_size) / self.step_size))


@dataclass(frozen=True)
class Connection:
    """target.var = factor * source.var + offset."""

    source: str
    source_var: str
    target: str
    target_var: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Output:
    """A system output (an SSD system's own output connector): value = factor * component.variable
    + offset, in the output's unit."""

    component: str
    variable: str
    factor: float = 1.0
    offset: float = 0.0



#: Content hashes of the FMUs declaring canBeInstantiatedOnlyOncePerProcess that this process has
#: instantiated: such an FMU may keep process-global state that a second instance (even after the
#: first is freed) would corrupt, so it is refused rather than trusted.
_INSTANTIATED_ONCE: set = set()


def _claim_process(name: str, info: FmuInfo) -> None:
    if not info.once_per_process:
        return
    if info.sha256 in _INSTANTIATED_ONCE:
        raise InputError(f"{name}: {info.path.name} declares canBeInstantiatedOnlyOncePerProcess and was already "
                         "instantiated in this process: run it in a process of its own "
                         "(orchestrator.cosim.isolation.run_isolated)")
    _INSTANTIATED_ONCE.add(info.sha256)


@dataclass
class Result:
    """Recorded signals on the output grid: ``time`` [s] and one array per (component, variable)."""

    time: np.ndarray
    signals: dict = field(default_factory=dict)

    def __getitem__(self, key):
        return self.signals[key]


class _Component:
    """One component's part of a run: its read buffer (the outputs other components consume
    first, read after every step; then the outputs only recorded, read at output points), its
    write buffer (connected inputs, then external inputs u(t)) and the connections into it."""

    def __init__(self, name: str, slave: Slave, connected: list, outputs: list, records: bool):
        self.name = name
        self.slave = slave
        self.records = records
        self.n_conn = len(connected)
        self.read = slave.real_buffers(outputs)
        self.out_buf = self.read[1]
        # a ctypes view of the same memory: element access gives Python floats (the wiring loop)
        self.out_view = (ctypes.c_double * len(outputs)).from_buffer(self.out_buf) if outputs else None
        self.write = None
        self.wiring = []
        self.external = []
        self.direct = 0

    def wire(self, wiring: list, external: list) -> None:
        names = [w[0] for w in wiring] + [var for var, _ in external]
        if names:
            self.write = self.slave.real_buffers(names)
            self.in_view = (ctypes.c_double * len(names)).from_buffer(self.write[1])
        self.wiring = [(k, src, i, fac, off) for k, (_, src, i, fac, off) in enumerate(wiring)]
        self.external = [(len(wiring) + j, f) for j, (_, f) in enumerate(external)]
        # Inputs that are, in order, identity copies of consecutive outputs of one component are
        # set straight from that component's read buffer: no copy loop (Gauss-Seidel only; the
        # buffer holds the source's latest outputs at the moment of the call either way).
        src = {id(w[1]) for w in wiring}
        first = wiring[0][2] if wiring else 0
        if (wiring and not external and len(src) == 1
                and all(fac == 1.0 and off == 0.0 and i == first + k for k, (_, _, i, fac, off) in enumerate(wiring))):
            self.direct = ctypes.addressof(wiring[0][1]) + first * ctypes.sizeof(ctypes.c_double)

    def set_inputs(self, t: float) -> None:
        if self.write is None:
            return
        view = self.in_view
        for k, src, i, fac, off in self.wiring:
            view[k] = fac * src[i] + off
        for k, f in self.external:
            view[k] = f(t)
        self.slave.set_from(self.write)

    def hot(self) -> tuple:
        """What the Gauss-Seidel loop calls, unpacked once per step; get/set take prebuilt ctypes
        arguments (see :func:`_raw_calls`)."""
        comp, _, _, do_step = self.slave.hot_calls()
        get_raw, set_raw = self.slave.raw_calls()
        vr_in, in_buf, n_in = self.write if self.write is not None else (None, None, 0)
        vr_out, out_buf, n_all = self.read
        in_addr = self.direct or (in_buf.ctypes.data if n_in else 0)
        wiring = [] if self.direct else self.wiring
        c_size = ctypes.c_size_t
        return (self.name, comp, ctypes.c_void_p(comp), set_raw, vr_in, ctypes.c_void_p(in_addr), n_in, c_size(n_in),
                wiring, self.external, self.in_view if n_in else None, do_step, get_raw, vr_out,
                ctypes.c_void_p(out_buf.ctypes.data if n_all else 0), self.n_conn, c_size(self.n_conn), n_all,
                c_size(n_all))


class Master:
    """Co-simulates FMUs connected port to port.

    Parameters
    ----------
    fmus : dict of str to FmuInfo
        Component name -> loaded FMU.
    connections : list of Connection
    settings : SolverSettings
    aliases : dict of str to dict, optional
        Per component: a name recorded under our contract -> the FMU's variable and conversion
        (``.vendor``, ``.factor``, ``.offset``), see :attr:`orchestrator.system.spec.SystemSpec.aliases`.
    outputs : dict of str to Output, optional
        The system's outputs, recorded by their name.
    """

    def __init__(self, fmus: dict, connections: list, settings: SolverSettings = SolverSettings(),
                 aliases: dict | None = None, outputs: dict | None = None):
        self.fmus = fmus
        self.aliases = aliases or {}
        self.outputs = outputs or {}
        self.connections = list(connections)
        self.settings = settings
        for name, o in self.outputs.items():
            if o.component not in fmus:
                raise InputError(f"system output {name!r}: no component {o.component!r}")
            v = fmus[o.component].variables.get(o.variable)
            if v is None:
                fmus[o.component].vr(o.variable)
            if v.causality != "output":
                raise InputError(f"system output {name!r} is read from {o.component}.{o.variable}, which is "
                                 f"{a_or_an(v.causality)}, not an output")
        for c in self.connections:
            for comp, var, want in ((c.source, c.source_var, "output"), (c.target, c.target_var, "input")):
                if comp not in fmus:
                    raise InputError(f"connection {c.source}.{c.source_var} -> {c.target}.{c.target_var}: no component {comp!r}")
                v = fmus[comp].variables.get(var)
                if v is None:
                    fmus[comp].vr(var)
                if v.causality != want:
                    raise InputError(f"connection names {comp}.{var}, which is {a_or_an(v.causality)}, not an {want}")
        self.order = self._step_order()
        self.messages = Messages()
        self.slaves: dict[str, Slave] = {}

    def _source(self, key) -> Output:
        """Where a recorded signal is read, and its conversion: a system output by its name, or a
        (component, variable) with our contract's names on a replaced component."""
        if isinstance(key, str):
            if key not in self.outputs:
                raise InputError(f"cannot record {key!r}: the system has no such output"
                                 f" (outputs: {', '.join(self.outputs) or 'none'})")
            return self.outputs[key]
        comp, var = key
        a = self.aliases.get(comp, {}).get(var)
        return Output(comp, a.vendor, a.factor, a.offset) if a else Output(comp, var)

    def _feedthrough_inputs(self, comp: str) -> set:
        """Inputs of ``comp`` on which one of its outputs depends directly."""
        md = self.fmus[comp].model_description
        deps = set()
        for unknown in md.outputs:
            if unknown.dependencies is None:  # undeclared: every input
                deps |= {v.name for v in md.modelVariables if v.causality == "input"}
            else:
                deps |= {d.name for d in unknown.dependencies if d.causality == "input"}
        return deps

    def _step_order(self) -> list:
        graph = {name: set() for name in self.fmus}
        for comp in self.fmus:
            ft = self._feedthrough_inputs(comp)
            for c in self.connections:
                if c.target == comp and c.target_var in ft and c.source != comp:
                    graph[comp].add(c.source)
        try:
            return list(TopologicalSorter(graph).static_order())
        except CycleError as exc:
            raise InputError(f"algebraic loop between {', '.join(exc.args[1])}: break it with a component "
                             "that has integral causality") from None

    def _instantiate(self):
        for name in self.order:
            if name not in self.slaves:
                info = self.fmus[name]
                _claim_process(name, info)
                self.slaves[name] = slave_class(info)(name, info, self.messages)
            else:
                self.slaves[name].reset()

    def close(self) -> None:
        """Free every instance (also after errors)."""
        for s in self.slaves.values():
            s.free()
        self.slaves.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _plan(self, record, inputs):
        """Buffers and wiring of every component, in step order, and where each recorded signal
        is found: (component, position in its read buffer)."""
        # A source's read buffer holds, per consumer in step order, the outputs that consumer takes
        # in its connections' order (an output two consumers take is read twice): every
        # consumer's inputs are then one run of the buffer, set straight from it when they are
        # plain identities (see _Component.wire).
        conn_out = {n: [] for n in self.order}
        position = {}
        for target in self.order:
            for j, c in enumerate(self.connections):
                if c.target == target:
                    position[j] = len(conn_out[c.source])
                    conn_out[c.source].append(c.source_var)
        outs = {n: list(v) for n, v in conn_out.items()}
        recorded = {n: False for n in self.order}
        for comp, var in record:
            if comp not in self.fmus:
                raise InputError(f"cannot record {comp}.{var}: no component {comp!r}")
            self.fmus[comp].vr(var)
            recorded[comp] = True
            if var not in outs[comp]:
                outs[comp].append(var)
        plan = [_Component(n, self.slaves[n], conn_out[n], outs[n], recorded[n]) for n in self.order]
        by_name = {e.name: e for e in plan}
        for e in plan:
            wired = [(j, c) for j, c in enumerate(self.connections) if c.target == e.name]
            external = [(var, f) for (comp, var), f in inputs.items() if comp == e.name]
            e.wire([(c.target_var, by_name[c.source].out_view, position[j], c.factor, c.offset)
                    for j, c in wired], external)
        columns = [(comp, outs[comp].index(var)) for comp, var in record]
        return plan, columns

    def _gauss_seidel(self, plan, rec_rows, n_steps, progress):
        """Each component in turn, on the inputs its predecessors produced in this step."""
        s = self.settings
        t0, h, ratio = s.start_time, s.step_size, s.output_ratio
        hot = [e.hot() for e in plan]
        stride = max(1, n_steps // 200)  # progress reports, not per step
        k_out = 1
        name = ""
        try:
            for k in range(n_steps):
                t = t0 + k * h
                at_output = (k + 1) % ratio == 0
                for name, comp, c_comp, set_real, vr_in, in_addr, n_in, c_n_in, wiring, external, in_view, \
                        do_step, get_real, vr_out, out_addr, n_conn, c_n_conn, n_all, c_n_all in hot:
                    if n_in:
                        for kk, src, i, fac, off in wiring:
                            in_view[kk] = fac * src[i] + off
                        for kk, f in external:
                            in_view[kk] = f(t)
                        if set_real(c_comp, vr_in, c_n_in, in_addr) > 1:
                            self.slaves[name].fail("setReal", t)
                    status = do_step(comp, t, h, 1)
                    if status > 1:
                        self.slaves[name].fail("doStep", t, status)
                    if at_output:
                        if n_all and get_real(c_comp, vr_out, c_n_all, out_addr) > 1:
                            self.slaves[name].fail("getReal", t + h)
                    elif n_conn and get_real(c_comp, vr_out, c_n_conn, out_addr) > 1:
                        self.slaves[name].fail("getReal", t + h)
                if at_output:
                    for r, buf in rec_rows:
                        r[k_out] = buf
                    k_out += 1
                if progress is not None and ((k + 1) % stride == 0 or k + 1 == n_steps):
                    progress(k + 1, n_steps)
        except (SimulationError, InputError, KeyboardInterrupt):
            raise
        except Exception as exc:  # an exception the FMU's Python left behind (a pythonfmu FMU)
            raise SimulationError(f"{name}: step failed: {self.messages.last(name) or exc}") from None

    def _jacobi(self, plan, rec_rows, n_steps, progress):
        """Every component on the outputs of the previous step."""
        s = self.settings
        t0, h, ratio = s.start_time, s.step_size, s.output_ratio
        stride = max(1, n_steps // 200)
        k_out = 1
        for k in range(n_steps):
            t = t0 + k * h
            for e in plan:
                e.set_inputs(t)
            for e in plan:
                e.slave.do_step(t, h)
            at_output = (k + 1) % ratio == 0
            for e in plan:
                n = len(e.out_buf) if at_output else e.n_conn
                if n:
                    e.slave.get_into(e.read, n)
            if at_output:
                for r, buf in rec_rows:
                    r[k_out] = buf
                k_out += 1
            if progress is not None and ((k + 1) % stride == 0 or k + 1 == n_steps):
                progress(k + 1, n_steps)

    def run(self, stop_time: float, values: dict | None = None, record=(), inputs: dict | None = None,
            progress=None) -> Result:
        """Simulate from the settings' start time to ``stop_time`` [s].

        Parameters
        ----------
        values : dict of str to dict
            Parameter and start values per component, set before initialisation.
        record : sequence of (component, variable) or str
            Signals to record on the output grid (the initial point included): a component's
            variable, or a system output by its name. The result is keyed by the same items.
        inputs : dict of (component, variable) to callable
            External inputs u(t) [their unit], set before every step.
        """
        s = self.settings
        values = values or {}
        # System outputs and contract names of a replaced component: record the variable they are
        # read from, convert at the end.
        keys = list(record)
        sources = [self._source(key) for key in keys]
        record = [(o.component, o.variable) for o in sources]
        inputs = inputs or {}
        h = s.step_size
        n_steps = int(round((stop_time - s.start_time) / h))
        if n_steps < 1:
            raise InputError(f"stop time {stop_time} s leaves no step of {h} s")
        claim_logger_proxy()
        self._instantiate()
        try:
            for name in self.order:
                self.slaves[name].initialize(s.start_time, values.get(name, {}))
            plan, columns = self._plan(record, inputs)
            n_out = n_steps // s.output_ratio + 1
            # the recorded components' read buffers, copied whole at every output point
            row_of = {e.name: np.empty((n_out, len(e.out_buf))) for e in plan if e.records}
            rec_rows = [(row_of[e.name], e.out_buf) for e in plan if e.records]
            # Outputs after initialisation, then the inputs at t0 (for the feedthrough components'
            # outputs) and the initial record.
            for e in plan:
                if len(e.out_buf):
                    e.slave.get_into(e.read)
            for e in plan:
                e.set_inputs(s.start_time)
                if len(e.out_buf):
                    e.slave.get_into(e.read)
            for r, buf in rec_rows:
                r[0] = buf
            stepping = self._gauss_seidel if s.method == "gauss-seidel" else self._jacobi
            stepping(plan, rec_rows, n_steps, progress)
            time = s.start_time + np.arange(n_out) * s.output_ratio * h
            signals = {}
            for key, o, (comp, col) in zip(keys, sources, columns):
                x = row_of[comp][:, col]
                signals[key] = x * o.factor + o.offset if (o.factor, o.offset) != (1.0, 0.0) else x.copy()
            return Result(time, signals)
        except BaseException:
            self.close()
            raise
