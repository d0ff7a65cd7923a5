"""Evaluations of a calibration: one parameter set simulated through the co-simulation master and
reduced to its statistics, in parallel, cached on disk.

An evaluation is keyed by the system's hash (its FMUs' checksums, connections and values), the
values set, the duration and the seed, so a calibration that is interrupted resumes where it
stopped and two calibrations of one measurement share their runs.  Evaluations run in local
processes (``workers``) by default, on a Dask cluster with ``scheduler="tcp://host:port"`` (the
workers must see the same files, as for ``drilltwin dataset``).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pandas as pd

from fmus.errors import InputError
from orchestrator.cosim.master import SolverSettings
from orchestrator.system.spec import SystemSpec


@dataclass(frozen=True)
class Model:
    """What one evaluation simulates and how it is reduced.

    Attributes
    ----------
    system : SystemSpec
        The co-simulated system (any SSP's).
    record : tuple
        Signals to record: a system output's name or ``(component, variable)``; the statistics'
        table has one column per item (a pair as ``"component.variable"``) after ``time`` [s].
    statistics : callable
        ``statistics(table) -> {name: value}``, the same names in the same order for every table;
        a picklable object (a module-level function or a frozen dataclass) for worker processes.
    duration : float
        Simulated time of an evaluation [s].
    values : dict
        Values every evaluation sets, ``{component: {parameter: value}}``, under the calibrated ones.
    nuisance : callable or None
        ``nuisance(seed) -> {component: {parameter: value}}``: run-to-run variation that is not
        calibrated (initial conditions of a chaotic system), drawn per evaluation from its seed.
    settings : SolverSettings or None
        Communication step and output interval (the system's own when None).
    columns : tuple of str or None
        The table's column of each ``record`` item (default: its name, a pair joined by ``.``).
    """

    system: SystemSpec
    record: tuple
    statistics: Callable
    duration: float
    values: dict = field(default_factory=dict)
    nuisance: Callable | None = None
    settings: SolverSettings | None = None
    columns: tuple | None = None

    def names(self) -> list:
        """The table's column of each recorded signal."""
        return list(self.columns or (k if isinstance(k, str) else ".".join(k) for k in self.record))

    def run_values(self, theta: dict, seed: int) -> dict:
        """Values of the evaluation of ``theta`` (``{"component.parameter": value}``) with ``seed``."""
        from .result import nested

        out = {k: dict(v) for k, v in self.values.items()}
        for comp, vals in (self.nuisance(seed) if self.nuisance else {}).items():
            out.setdefault(comp, {}).update(vals)
        for comp, vals in nested(theta).items():
            out.setdefault(comp, {}).update(vals)
        return out

    def simulate(self, theta: dict, seed: int, master=None) -> pd.DataFrame:
        """The recorded table of one evaluation (``master`` reuses a built master of this system)."""
        from orchestrator.cosim.isolation import needs_isolation, run_isolated

        values = self.system.with_values(self.run_values(theta, seed)).values
        settings = self.settings or self.system.settings
        if master is None and needs_isolation(self.system):
            result = run_isolated(self.system, self.duration, values, list(self.record), settings)
        else:
            own = master is None
            master = master or self.system.master(settings)
            try:
                result = master.run(self.duration, values=values, record=list(self.record))
            finally:
                if own:
                    master.close()
        return pd.DataFrame({"time": result.time, **{c: result[k] for c, k in zip(self.names(), self.record)}})

    def key(self) -> str:
        """Hash of everything but the parameters and seed that decides an evaluation's result."""
        from fmus.files import file_sha256

        s = self.system
        doc = {"fmus": {n: file_sha256(p) for n, p in sorted(s.components.items())},
               "connections": [repr(c) for c in s.connections], "values": s.values,
               "aliases": repr(s.aliases), "outputs": repr(s.outputs), "inputs": repr(s.inputs),
               "record": [repr(k) for k in self.record], "columns": self.names(), "statistics": repr(self.statistics),
               "duration": self.duration, "fixed": self.values, "nuisance": repr(self.nuisance),
               "settings": repr(self.settings or s.settings)}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:20]


# A worker process keeps one master per model (FMUs extracted and instances reused between runs).
_MASTERS: dict = {}


def evaluate_one(model: Model, theta: dict, seed: int) -> dict:
    """Statistics of one evaluation, ``{name: value}`` (run in a worker)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from orchestrator.cosim.isolation import needs_isolation

    master = None
    if not needs_isolation(model.system):
        mk = model.key()
        if mk not in _MASTERS:
            for old in _MASTERS.values():
                old.close()
            _MASTERS.clear()
            _MASTERS[mk] = model.system.master(model.settings or model.system.settings)
        master = _MASTERS[mk]
    return model.statistics(model.simulate(theta, seed, master))


def _job_key(model_key: str, theta: dict, seed: int) -> str:
    doc = json.dumps({"model": model_key, "theta": {k: float(v).hex() for k, v in sorted(theta.items())},
                      "seed": int(seed)}, sort_keys=True)
    return hashlib.sha256(doc.encode()).hexdigest()[:32]


#: How long a scheduler's address is tried before it is refused, s.
SCHEDULER_TIMEOUT_S = 5.0


def check_scheduler(address: str) -> None:
    """Refuse a Dask scheduler address that does not answer within :data:`SCHEDULER_TIMEOUT_S`.

    Called before any work, so that a run that calibrates late (``twin --follow --recalibrate`` at
    its first drift) is not started with a cluster it would fail on hours later.
    """
    from distributed import Client

    try:
        Client(address, timeout=f"{SCHEDULER_TIMEOUT_S}s", set_as_default=False).close()
    except (OSError, ValueError, TypeError) as exc:
        raise InputError(f"--scheduler {address}: no Dask scheduler answers there "
                         f"({str(exc).splitlines()[0]})") from exc


class Evaluator:
    """Runs evaluations of one model in parallel, caching each result on disk.

    Parameters
    ----------
    model : Model
    cache : Path or None
        Folder of the cached evaluations (one JSON file each); None keeps nothing on disk.
    workers : int or None
        Local worker processes (None: one per core; 1 runs in this process).
    scheduler : str or None
        A Dask scheduler's address; evaluations run on its cluster instead.
    progress : bool
        Draw a bar over the calibration's budget on stderr.
    budget : int
        The bar's total: evaluations the calibration will ask for.
    """

    def __init__(self, model: Model, cache: Path | None = None, workers: int | None = None,
                 scheduler: str | None = None, progress: bool = False, budget: int = 0):
        self.model = model
        self.workers = workers
        self.scheduler = scheduler
        self.cache = Path(cache) / model.key() if cache is not None else None
        if self.cache is not None:
            self.cache.mkdir(parents=True, exist_ok=True)
        self.count = 0     # evaluations asked for
        self.simulated = 0  # of which simulated (not found in the cache)
        from tqdm import tqdm

        self._bar = tqdm(total=budget, desc="calibrate", unit="run", disable=not progress)
        self._pool = None
        self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self._bar.close()
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def _read(self, key: str):
        if self.cache is None:
            return None
        path = self.cache / f"{key}.json"
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return None

    def _write(self, key: str, stats: dict) -> None:
        if self.cache is None:
            return
        path = self.cache / f"{key}.json"
        tmp = path.with_name(f"{path.name}.{os.getpid()}.part")
        tmp.write_text(json.dumps(stats))
        tmp.replace(path)

    def __call__(self, thetas: list, seeds) -> pd.DataFrame:
        """Statistics of each ``(theta, seed)``: a table with one row per evaluation, in order."""
        mk = self.model.key() if self.cache is None else self.cache.name
        keys = [_job_key(mk, th, s) for th, s in zip(thetas, seeds)]
        rows: list = [self._read(k) for k in keys]
        todo = [i for i, r in enumerate(rows) if r is None]
        self._bar.update(len(thetas) - len(todo))
        for i, stats in self._run([(thetas[i], int(seeds[i])) for i in todo], todo):
            rows[i] = stats
            self._write(keys[i], stats)
            self._bar.update()
        self.count += len(thetas)
        self.simulated += len(todo)
        return pd.DataFrame(rows)

    def _run(self, jobs: list, index: list):
        """Yield ``(index, statistics)`` as jobs finish."""
        if not jobs:
            return
        if self.scheduler:
            from distributed import Client, as_completed

            if self._client is None:
                self._client = Client(self.scheduler)
            futures = {self._client.submit(evaluate_one, self.model, th, s, pure=False, retries=1): i
                       for (th, s), i in zip(jobs, index)}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        elif self.workers == 1 or len(jobs) == 1:
            for (th, s), i in zip(jobs, index):
                yield i, evaluate_one(self.model, th, s)
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor, as_completed

            if self._pool is None:
                self._pool = ProcessPoolExecutor(max_workers=self.workers or os.cpu_count(),
                                                 mp_context=mp.get_context("spawn"))
            futures = {self._pool.submit(evaluate_one, self.model, th, s): i for (th, s), i in zip(jobs, index)}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()


def default_cache() -> Path:
    """``$DRILLTWIN_CACHE/calibration``: the evaluations of every calibration."""
    from fmus.physics.jit import cache_root

    return cache_root() / "calibration"

