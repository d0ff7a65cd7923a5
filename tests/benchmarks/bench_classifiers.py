"""Benchmark of the HMM bank: training time, time to classify one 20 s window, and (``--full``)
every accuracy figure of docs/benchmarks.md from scratch.

Targets: training all ten models on 10 classes x 20 runs x 20 s in at most 3 minutes on
2 cores; classifying one 20 s window in at most 50 ms; held-out simulated runs >= 98 %; emulator
data >= 90 % over the ten classes, >= 97 % on mechanism, expected calibration error <= 0.05;
sensor-fault windows >= 95 % UNKNOWN while <= 5 % of valid emulator windows are.

    python tests/benchmarks/bench_classifiers.py                 # synthetic test data
    python tests/benchmarks/bench_classifiers.py --data DIR      # a real training set
    python tests/benchmarks/bench_classifiers.py --full WORK     # the whole measurement (~60 min)

``--full WORK`` runs, through the ``drilltwin`` command line (each step resumable; a second call
reuses the sets already in WORK, relabelling them if the truth rule changed)::

    drilltwin dataset --out WORK/train --runs-per-class 20 --duration 22 --model-variation 0.15 --fill
    drilltwin dataset --out WORK/held --runs-per-class 5 --duration 22 --first-seed 100
    drilltwin dataset --out WORK/calibration --runs-per-class 5 --duration 22 --first-seed 700 --emulate
    drilltwin dataset --out WORK/emulated --runs-per-class 15 --duration 22 --first-seed 500 --emulate
    drilltwin train --data WORK/train --out WORK/model --daq-copies 1 --calibration-data WORK/calibration
    drilltwin evaluate --model WORK/model --data WORK/held --out WORK/eval_held
    drilltwin evaluate --model WORK/model --data WORK/emulated --out WORK/eval_emulated

Runs last 22 s: train and evaluate leave out each run's 2 s start-up (its scenario's ``settle``,
which the downhole-truth label leaves out too), so every run gives one 20 s window.

The training set is domain-randomised (the rig's uncertain parameters spread by up to 15 % per
run, on the training model's own nine segments; classes topped up to 20 runs by downhole truth);
the held-out set is the nominal model on unseen seeds; the emulated sets are the physical-twin
emulator (twelve segments, its own parameter shifts and cam step, the DAQ model) on seeds no
training run used, labelled by each emulated run's downhole truth: the calibration set (seeds
700-704), on which only the posterior temperature and floor are fitted, stands for a few labelled
recordings of the rig; the evaluation set (seeds 500-514, 150 windows) shares no run with it.

Training time is that of ``HMMBank.fit`` as ``drilltwin train`` runs it, cross-fitting included
(``calibration_folds + 1`` fits per class); reading the files is timed apart.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "classifiers")]

from classifiers.hmm_bank import HMMBank  # noqa: E402
from classifiers.measurements import drop_settle, read_manifest, read_measurements  # noqa: E402
from vibration_synthetic import SEED  # noqa: E402


def _cli(*argv: str) -> None:
    from orchestrator.cli import main as cli

    print("$ drilltwin " + " ".join(argv), flush=True)
    code = cli(list(argv))
    if code not in (0, 1):
        raise SystemExit(f"drilltwin {argv[0]} exited with {code}")


def full(work: Path, jobs: int, workers: int) -> int:
    """Generate the three sets, train, evaluate: every figure of the issue's section 4."""
    import json

    work.mkdir(parents=True, exist_ok=True)
    w = ["--workers", str(workers)]
    _cli("dataset", "--out", str(work / "train"), "--runs-per-class", "20", "--duration", "22",
         "--model-variation", "0.15", "--fill", *w)
    _cli("dataset", "--out", str(work / "held"), "--runs-per-class", "5", "--duration", "22", "--first-seed", "100", *w)
    _cli("dataset", "--out", str(work / "calibration"), "--runs-per-class", "5", "--duration", "22",
         "--first-seed", "700", "--emulate", *w)
    _cli("dataset", "--out", str(work / "emulated"), "--runs-per-class", "15", "--duration", "22",
         "--first-seed", "500", "--emulate", *w)
    started = time.perf_counter()
    _cli("train", "--data", str(work / "train"), "--out", str(work / "model"), "--daq-copies", "1", "--jobs", str(jobs),
         "--calibration-data", str(work / "calibration"))
    train_s = time.perf_counter() - started
    reports = {}
    for name in ("held", "emulated"):
        _cli("evaluate", "--model", str(work / "model"), "--data", str(work / name), "--out", str(work / f"eval_{name}"))
        reports[name] = json.loads((work / f"eval_{name}" / "report.json").read_text())
    n_train = len(read_manifest(work / "train"))
    print(f"\nsummary ({work}):")
    print(f"  train command ({n_train} runs, DAQ copies 1, {jobs} processes): {train_s:.1f} s; target <= 180 s "
          f"(for 200 runs)")
    for name, target in (("held", "held-out simulated"), ("emulated", "emulator")):
        r = reports[name]
        for model in ("hmm", "baseline"):
            m = r[model]
            spread = m["expected_calibration_error_bootstrap"]
            print(f"  {target:>18} {model:>8}: accuracy {m['accuracy']:.3f}, mechanism {m['mechanism_accuracy']:.3f}, "
                  f"ECE {m['expected_calibration_error']:.3f} (run bootstrap 5-95 % {spread['p5']:.3f}-"
                  f"{spread['p95']:.3f}) ({m['windows']} windows)")
        rej = r["rejection"]
        kinds = ", ".join(f"{k} {v:.2f}" for k, v in rej["fault_windows_by_kind"].items())
        print(f"  {target:>18} rejected: valid windows {rej['valid_windows']:.3f}, fault windows {rej['fault_windows']:.3f} "
              f"({kinds})")
    print("  targets: held-out >= 0.98; emulator >= 0.90, mechanism >= 0.97, ECE <= 0.05; "
          "faults >= 0.95 UNKNOWN with valid emulator windows <= 0.05")
    bank = HMMBank.load(work / "model")
    first = read_manifest(work / "emulated").iloc[0]
    table = drop_settle(read_measurements(first["path"]), first["settle"])
    _time_classify(bank, table, 30)
    return 0


def _time_classify(bank: HMMBank, table, repeats: int) -> None:
    fs = (len(table) - 1) / (table["time"].iloc[-1] - table["time"].iloc[0])
    window = table.iloc[: int(round(bank.window_s * fs))]
    bank.classify_frame(window)
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        bank.classify_frame(window)
        times.append(time.perf_counter() - started)
    print(f"classify one {bank.window_s:.0f} s window ({len(window)} samples, checks and features included): "
          f"median {1e3 * np.median(times):.1f} ms, max {1e3 * np.max(times):.1f} ms; target <= 50 ms")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, help="training-set directory (default: synthetic 10 x 20 x 20 s)")
    parser.add_argument("--full", type=Path, metavar="WORK", help="the whole measurement in directory WORK")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2, help="with --full: dataset worker processes")
    parser.add_argument("--daq-copies", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=30, help="classifications timed")
    args = parser.parse_args()
    if args.full:
        return full(args.full, args.jobs, args.workers)
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if data is None:
            from vibration_synthetic import write_dataset

            data = write_dataset(Path(tmp), seed=SEED, runs_per_class=20, duration=20.0)
        started = time.perf_counter()
        runs = read_manifest(data)
        tables = [drop_settle(read_measurements(r.path), r.settle) for r in runs.itertuples()]
        read_s = time.perf_counter() - started
        seconds = sum(float(t["time"].iloc[-1] - t["time"].iloc[0]) for t in tables)
        print(f"data: {data} ({len(tables)} runs, {seconds:.0f} s of measurements, read in {read_s:.1f} s)")
        bank = HMMBank(n_jobs=args.jobs, daq_copies=args.daq_copies, random_state=SEED)
        started = time.perf_counter()
        bank.fit(tables, list(runs["label"]))
        train_s = time.perf_counter() - started
        fits = (bank.calibration_folds + 1) * len(bank.classes_)
        print(f"training: {train_s:.1f} s for {len(bank.classes_)} class models "
              f"({fits} fits with cross-fitting, {bank.n_restarts} restarts each, {args.jobs} processes); target <= 180 s")
        _time_classify(bank, tables[0], args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
