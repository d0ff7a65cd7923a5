"""One process per run, for FMUs that declare ``canBeInstantiatedOnlyOncePerProcess``.

Such an FMU (often generated embedded code with process-global state) may be instantiated once in
a process's lifetime; the master refuses a second instance. :func:`run_isolated` runs a whole
master in a fresh ``spawn`` process (a clean interpreter: nothing inherited from this one's loaded
libraries) and returns its result. The high-level run (:func:`orchestrator.experiments.run.run_values`) does
so automatically when :func:`needs_isolation` says a component requires it.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from fmus.errors import SimulationError

from .fmu import load_fmu
from .master import Result, SolverSettings


def needs_isolation(spec) -> bool:
    """True when a component of ``spec`` (a SystemSpec) declares canBeInstantiatedOnlyOncePerProcess."""
    return any(load_fmu(path).once_per_process for path in spec.components.values())


def _run_here(spec, stop_time: float, values: dict, record, settings: SolverSettings | None) -> Result:
    with spec.master(settings) as master:
        return master.run(stop_time, values, record)


def run_isolated(spec, stop_time: float, values: dict | None = None, record=(), settings: SolverSettings | None = None) -> Result:
    """Run a master over ``spec`` (a SystemSpec) in a fresh spawned process and return its result.

    Parameters as :meth:`orchestrator.cosim.master.Master.run`; ``values`` default to the system's
    values and ``settings`` to its default experiment. A :class:`~fmus.errors.DrillTwinError`
    raised in the child is raised here unchanged; a child that dies (a crash in an FMU's native
    code) gives a SimulationError.
    """
    values = spec.values if values is None else values
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        try:
            return pool.submit(_run_here, spec, stop_time, values, tuple(record), settings).result()
        except BrokenProcessPool:
            raise SimulationError("the isolated simulation process died (an FMU crashed in its native code?)") from None

