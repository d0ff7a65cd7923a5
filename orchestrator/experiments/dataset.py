"""Synthetic training sets: many seeded runs per class, in parallel, resumable, with a manifest.

Layout of a dataset folder::

    DIR/runs/<run_id>.parquet   measurements of one run (time + the surface signals, SI units)
    DIR/runs/<run_id>.json      the run's record: scenario, seed, every value, truth metrics,
                                label by truth, status, error, package version, FMU checksums
    DIR/manifest.csv            one row per run (rebuilt from the records), the classifier's index

Three kinds of set share this layout:

* a training set: the scenarios on the training model as they are;
* a domain-randomised training set (``model_variation > 0``): the physical parameters the
  emulator shifts (:data:`orchestrator.experiments.emulate.SHIFTED` and the cam step) are also spread by up to
  ``model_variation`` per run, on the training model's own form (its segment count) and a seed
  stream of its own, so a classifier learns each class over a range of rigs;
* an emulated set (``emulate``): every run on the physical-twin emulator
  (:func:`orchestrator.experiments.emulate.emulate`: ``segments``, ``max_shift``, ``cam_shift``, the DAQ model),
  the "measured" data to evaluate on.  The label is the downhole truth of the emulated run, and
  ``label_ok`` is false where it contradicts the scenario.

A class is what the downhole truth says, so a scenario's runs may land in other classes (a
scenario near a severity band's edge, under model variation, often does).  With ``fill`` a training
set runs further seeds of a scenario until the class of its name holds ``runs_per_class`` runs by
truth (at most ``FILL_LIMIT * runs_per_class`` runs of one scenario); the extra runs keep their own
labels.

Every file is written to a temporary name and renamed, so a killed job leaves no partial file; the
same command run again skips the runs whose record says ``ok`` (relabelling them from their stored
truth metrics if the truth rule changed since, :func:`relabel`) and redoes the rest. A failing run
is recorded with its error and does not stop the others. Runs go to local worker processes by
default, or to a Dask distributed cluster (``scheduler="tcp://host:port"``; the workers must see
DIR, as on one machine or a shared file system). A killed Dask worker's runs are redone elsewhere.
"""

from __future__ import annotations

import json
import logging
import os
import traceback
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from fmus.errors import InputError

from .io import write_json, write_table
from fmus.version import package_version

log = logging.getLogger(__name__)


#: With ``fill``: rounds of top-up runs, and the most runs of one scenario, in runs_per_class.
FILL_ROUNDS = 4
FILL_LIMIT = 5


@dataclass(frozen=True)
class DatasetSpec:
    """What to generate: classes x runs per class, each ``duration`` seconds."""

    out: str
    classes: tuple
    runs_per_class: int
    duration: float
    first_seed: int = 0
    file_format: str = "parquet"
    loads: bool = False
    model_variation: float = 0.0
    emulate: bool = False
    segments: int = 12
    max_shift: float = 0.15
    cam_shift: float = 0.15
    fill: bool = False

    def __post_init__(self):
        if self.runs_per_class < 1:
            raise InputError(f"--runs-per-class must be at least 1, got {self.runs_per_class}")
        if not self.duration > 0:
            raise InputError(f"--duration must be positive, got {self.duration}")
        if self.first_seed < 0:
            raise InputError(f"--first-seed must be a non-negative integer, got {self.first_seed}")
        if self.file_format not in ("parquet", "csv"):
            raise InputError(f"--format must be parquet or csv, got {self.file_format!r}")
        if not 0.0 <= self.model_variation < 1.0:
            raise InputError(f"--model-variation must be in [0, 1), got {self.model_variation}")
        if self.emulate and self.model_variation:
            raise InputError("--model-variation is for training sets; an emulated set has its own rig differences")
        if self.emulate and self.fill:
            raise InputError("--fill is for training sets; an emulated evaluation set keeps the labels its seeds give")
        if self.emulate:
            self.perturbation()  # checks the emulator's settings before any work

    def perturbation(self):
        """The emulated rig's differences (:class:`orchestrator.experiments.emulate.Perturbation`)."""
        from .emulate import Perturbation

        return Perturbation(n_segments=self.segments, max_shift=self.max_shift, cam_shift=self.cam_shift)

    def jobs(self) -> list:
        return [(name, self.first_seed + k) for name in self.classes for k in range(self.runs_per_class)]


def run_id(scenario: str, seed: int) -> str:
    return f"{scenario}_{seed:04d}"


# A worker process keeps one system (FMUs extracted, instances reused between runs).
_WORKER: dict = {}


def _worker_master():
    from orchestrator.system.spec import builtin_system

    if "master" not in _WORKER:
        system = builtin_system()
        _WORKER["system"] = system
        _WORKER["master"] = system.master()
        from orchestrator.cosim.fmu import file_sha256

        _WORKER["checksums"] = {n: file_sha256(p) for n, p in system.components.items()}
    return _WORKER["system"], _WORKER["master"], _WORKER["checksums"]


def run_one(spec_dict: dict, scenario: str, seed: int) -> dict:
    """Run one job and write its files; returns its record. Never raises for a failed run."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from .scenarios import get_scenario

    spec = DatasetSpec(**{**spec_dict, "classes": tuple(spec_dict["classes"])})
    name = get_scenario(scenario).name
    rid = run_id(name, seed)
    runs = Path(spec.out) / "runs"
    data_file = runs / f"{rid}.{spec.file_format}"
    record = {"run_id": rid, "scenario": name, "seed": seed, "duration": spec.duration,
              "settle": get_scenario(scenario).settle,
              "file": str(data_file.relative_to(spec.out)), "package_version": package_version()}
    try:
        from .run import run_scenario

        system, master, checksums = _worker_master()
        record["fmu_sha256"] = checksums
        record["emulated"] = spec.emulate
        if spec.emulate:
            from .emulate import emulate

            measured, result = emulate(get_scenario(scenario), seed, spec.duration, spec.perturbation(),
                                       system=system, master=master)
        else:
            overrides = None
            if spec.model_variation:
                from .emulate import randomised_training_values

                overrides = randomised_training_values(get_scenario(scenario).sample(seed), seed, spec.model_variation)
            result = run_scenario(get_scenario(scenario), seed, spec.duration, overrides=overrides, system=system,
                                  master=master)
            measured = result.measurements
        meta = {k: v for k, v in record.items()}
        meta.update(values=result.values, label=result.label)
        write_table(measured, data_file, metadata=meta)
        if spec.loads:
            write_table(result.loads, runs / f"{rid}_loads.{spec.file_format}")
        record.update(status="ok", label=result.label, label_ok=result.label_ok, values=result.values,
                      metrics=result.metrics, error="")
    except Exception as exc:  # recorded, the batch goes on
        _WORKER.pop("master", None)  # a failed instance is not reused
        record.update(status="failed", label="", label_ok=False, values={}, metrics={},
                      error=f"{type(exc).__name__}: {exc}")
        log.debug("run %s failed:\n%s", rid, traceback.format_exc())
    write_json(record, runs / f"{rid}.json")
    return record


def done_ids(out: Path) -> set:
    ok = set()
    for f in (Path(out) / "runs").glob("*.json"):
        try:
            if json.loads(f.read_text()).get("status") == "ok":
                ok.add(f.stem)
        except (OSError, json.JSONDecodeError):
            continue  # an unreadable record is redone
    return ok


def write_manifest(out: Path) -> pd.DataFrame:
    """Rebuild DIR/manifest.csv from the run records (flat columns: values and metrics expanded)."""
    rows = []
    for f in sorted((Path(out) / "runs").glob("*.json")):
        rec = json.loads(f.read_text())
        row = {k: v for k, v in rec.items() if k not in ("values", "metrics", "fmu_sha256")}
        for comp, vals in rec.get("values", {}).items():
            row.update({f"{comp}.{k}": v for k, v in vals.items()})
        row.update({f"truth.{k}": v for k, v in rec.get("metrics", {}).items()})
        row.update({f"fmu_sha256.{k}": v for k, v in rec.get("fmu_sha256", {}).items()})
        rows.append(row)
    df = pd.DataFrame(rows)
    write_table(df, Path(out) / "manifest.csv")
    return df


def relabel(out: Path) -> int:
    """Relabel the finished runs of DIR from their stored truth metrics by the current truth rule.

    The label is a function of the truth metrics (:func:`orchestrator.experiments.truth.label_from_truth`), so
    a change of the rule or its thresholds needs no new simulation: each ok record whose label
    differs from the rule's is rewritten (``label`` and ``label_ok``), and the manifest follows.
    The label in a run file's own metadata stays the one it was generated with.  Returns the
    number of records changed.
    """
    from .truth import label_from_truth

    changed = 0
    for f in sorted((Path(out) / "runs").glob("*.json")):
        try:
            rec = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # an unreadable record is redone by generate
        if rec.get("status") != "ok" or not rec.get("metrics"):
            continue
        label = label_from_truth(rec["metrics"])
        if label != rec.get("label"):
            log.info("%s: relabelled %s -> %s by the current truth rule", rec["run_id"], rec.get("label"), label)
            rec.update(label=label, label_ok=label == rec["scenario"])
            write_json(rec, f)
            changed += 1
    return changed


def _records(out: Path) -> list:
    records = []
    for f in sorted((Path(out) / "runs").glob("*.json")):
        try:
            records.append(json.loads(f.read_text()))
        except (OSError, json.JSONDecodeError):
            continue
    return records


def _run_jobs(spec_dict: dict, names: dict, jobs: list, out: Path, workers, scheduler, progress) -> tuple:
    """Run the jobs not yet done; returns (failed, ran)."""
    finished = done_ids(out)
    todo = [(s, k) for s, k in jobs if run_id(names[s], k) not in finished]
    log.info("%d runs in the set, %d already done, %d to run", len(jobs), len(jobs) - len(todo), len(todo))
    from tqdm import tqdm

    bar = tqdm(total=len(todo), desc="dataset", unit="run", disable=not progress)
    failed = 0
    try:
        if scheduler:
            from distributed import Client, as_completed

            with Client(scheduler) as client:
                futures = [client.submit(run_one, spec_dict, s, k, key=f"drilltwin-{run_id(names[s], k)}", retries=2,
                                         pure=False) for s, k in todo]
                for fut in as_completed(futures):
                    failed += fut.result()["status"] != "ok"
                    bar.update()
        elif (workers or 0) == 1 or len(todo) <= 1:
            for s, k in todo:
                failed += run_one(spec_dict, s, k)["status"] != "ok"
                bar.update()
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor, as_completed as done

            with ProcessPoolExecutor(max_workers=workers or os.cpu_count(),
                                     mp_context=mp.get_context("spawn")) as pool:
                futures = [pool.submit(run_one, spec_dict, s, k) for s, k in todo]
                for fut in done(futures):
                    failed += fut.result()["status"] != "ok"
                    bar.update()
    finally:
        bar.close()
        write_manifest(out)
    return failed, len(todo)


#: The settings every run of a set is made with: a set is only completed with the same ones (the
#: classes, runs per class, first seed and ``fill`` may change: they choose which runs there are).
RUN_SETTINGS = ("duration", "file_format", "loads", "model_variation", "emulate", "segments", "max_shift",
                "cam_shift")


def check_resumable(spec: DatasetSpec, out: Path) -> None:
    """Refuse to add runs to ``out`` when its finished runs were made with other run settings."""
    info = out / "dataset.json"
    if not info.exists() or not any((out / "runs").glob("*.json")):
        return
    try:
        old = json.loads(info.read_text())["spec"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{info}: cannot read the set's settings ({exc}); give another --out") from None
    new = asdict(spec)
    default = {f.name: f.default for f in fields(DatasetSpec)}  # a setting added since the set was made
    differ = [f"{k} {old.get(k, default[k])!r} (asked: {new[k]!r})" for k in RUN_SETTINGS
              if old.get(k, default[k]) != new[k]]
    if differ:
        raise InputError(f"{out} holds runs made with other settings: {', '.join(differ)}; "
                         "give the same settings to complete it, or another --out")


def warn_short_for_training(duration: float, settle: float, window: float | None = None) -> None:
    """Warn when runs of ``duration`` s hold less than the training window after their ``settle`` s
    start-up (which train leaves out): the set would be made, then refused.  ``window`` is the one
    the set will be trained with, if the caller knows it; else ``drilltwin train``'s default."""
    from classifiers import DEFAULT_WINDOW_S

    usable = duration - settle
    if window is not None:
        if usable < window:
            log.warning("runs of %g s hold %g s after their %g s start-up, shorter than the %g s training window",
                        duration, usable, settle, window)
    elif usable < DEFAULT_WINDOW_S:
        log.warning("runs of %g s hold %g s after their %g s start-up, shorter than the %g s window `drilltwin train` "
                    "uses by default: train with --window %g, or use --duration %g", duration, usable, settle,
                    DEFAULT_WINDOW_S, usable, settle + DEFAULT_WINDOW_S)


def generate(spec: DatasetSpec, workers: int | None = None, scheduler: str | None = None,
             progress: bool = True, train_window: float | None = None) -> pd.DataFrame:
    """Generate (or complete) the dataset ``spec``; returns the manifest.  ``train_window`` [s] is the
    window the set will be trained with, when known (default: ``drilltwin train``'s)."""
    from .run import check_duration
    from .scenarios import get_scenario

    scenarios = {c: get_scenario(c) for c in spec.classes}  # unknown names fail before any work
    for s in scenarios.values():
        check_duration(s, spec.duration)
    warn_short_for_training(spec.duration, max(s.settle for s in scenarios.values()), train_window)
    names = {c: s.name for c, s in scenarios.items()}
    out = Path(spec.out)
    check_resumable(spec, out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    write_json({"spec": asdict(spec), "package_version": package_version()}, out / "dataset.json")
    spec_dict = asdict(spec)
    jobs = spec.jobs()
    relabelled = relabel(out)
    if relabelled:
        log.warning("%d finished run(s) relabelled by the current truth rule", relabelled)
    failed, ran = _run_jobs(spec_dict, names, jobs, out, workers, scheduler, progress)
    if spec.fill:
        # Top up the classes that hold fewer than runs_per_class runs by downhole truth, with the
        # next seeds of the scenario of that name, in rounds sized by the scenario's hit rate so far.
        seeds = {s: spec.runs_per_class for s in spec.classes}
        for _ in range(FILL_ROUNDS):
            labels = {r["run_id"]: r["label"] for r in _records(out) if r.get("status") == "ok"}
            counts = pd.Series([labels.get(run_id(names[s], k), "") for s, k in jobs]).value_counts()
            extra = []
            for sc in spec.classes:
                deficit = spec.runs_per_class - int(counts.get(names[sc], 0))
                budget = FILL_LIMIT * spec.runs_per_class - seeds[sc]
                if deficit <= 0 or budget <= 0:
                    continue
                own = [labels.get(run_id(names[sc], spec.first_seed + k), "") for k in range(seeds[sc])]
                hit_rate = max(own.count(names[sc]) / len(own), 0.1)
                n = min(budget, int(np.ceil(deficit / hit_rate)))
                extra += [(sc, spec.first_seed + seeds[sc] + k) for k in range(n)]
                seeds[sc] += n
            if not extra:
                break
            jobs = jobs + extra
            more_failed, more_ran = _run_jobs(spec_dict, names, extra, out, workers, scheduler, progress)
            failed, ran = failed + more_failed, ran + more_ran
        labels = {r["run_id"]: r["label"] for r in _records(out) if r.get("status") == "ok"}
        counts = pd.Series([labels.get(run_id(names[s], k), "") for s, k in jobs]).value_counts()
        short = {names[c]: int(counts.get(names[c], 0)) for c in spec.classes if counts.get(names[c], 0) < spec.runs_per_class}
        if short:
            log.warning("after %d runs of a scenario at most, classes still short of %d runs by truth: %s",
                        FILL_LIMIT * spec.runs_per_class, spec.runs_per_class, short)
    manifest = write_manifest(out)
    if failed:
        log.warning("%d of %d runs failed; their errors are in the manifest", failed, ran)
    return manifest
