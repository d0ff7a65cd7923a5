"""Benchmark of ``drilltwin twin --follow``: the cost of following a file that grows all day, and the
false-alarm rate of its drift test.

Target (issue 16, section 3): a 2-hour file appended at 1 kHz is followed with a constant cost per
new row, within 10 % of one core in real time.

    python tests/benchmarks/bench_follow.py                        # 2 h, synthetic bank and signals
    python tests/benchmarks/bench_follow.py --model MODEL --run R.parquet   # a trained bank, a run tiled
    python tests/benchmarks/bench_follow.py --realtime --hours 0.1  # appended at the wall clock's pace
    python tests/benchmarks/bench_follow.py --false-alarms S1.parquet S2.parquet ... --model MODEL

The writer appends one poll's worth of rows (``--poll`` s of data, 0.5 s by default, what a poll
of ``follow`` finds at 1 kHz in real time) to a CSV file, then one :meth:`Follower.poll` reads and
classifies them; only the poll is timed (CPU time of this process, ``time.process_time``), so the
figure is the follower's CPU seconds per second of data, whatever pace the rows come at (faster than
real time unless ``--realtime``).  It prints that figure over the first and the last 10 minutes, and
the share of one core real time needs.  For comparison it times what one poll cost before (the whole
file re-read and re-classified) on the first 600 s.

``--false-alarms`` runs the drift monitor on stationary recordings (one condition, parameters
fixed) and prints the alarms per hour of monitored data and the largest CUSUM statistic reached,
against the decision interval ``DriftSettings.threshold`` (set from ``bench_drift.py``'s controls and
friction rises).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "classifiers"))

SEED = 31337  # of the synthetic bank and signals


def synthetic_bank(work: Path) -> Path:
    from vibration_synthetic import write_dataset

    from orchestrator.cli import main

    data = write_dataset(work / "train", seed=SEED, runs_per_class=6)
    model = work / "bank"
    assert main(["train", "--data", str(data), "--out", str(model), "--iter", "10", "--restarts", "1",
                 "--jobs", "2", "--seed", str(SEED)]) == 0
    return model


def signal(hours: float, run: Path | None) -> pd.DataFrame:
    """``hours`` of 1 kHz measurements: ``run`` tiled, or synthetic SS-M runs of 10 minutes each."""
    if run is not None:
        piece = pd.read_parquet(run) if run.suffix == ".parquet" else pd.read_csv(run)
        pieces = [piece] * int(np.ceil(hours * 3600 / (piece["time"].iloc[-1] - piece["time"].iloc[0])))
    else:
        from vibration_synthetic import synthetic_run

        pieces = [synthetic_run("SS-M", SEED + k, 600.0) for k in range(int(np.ceil(hours * 6)))]
    table = pd.concat(pieces, ignore_index=True)
    step = float(pieces[0]["time"].iloc[1] - pieces[0]["time"].iloc[0])
    table["time"] = np.round(np.arange(len(table)) * step, 9)
    return table.iloc[: int(round(hours * 3600 / step))]


def old_poll_cost(bank, table: pd.DataFrame, path: Path) -> tuple[float, float]:
    """CPU s of one poll as follow() made it before: the whole file read, then classified from its start."""
    import io

    table.to_csv(path, index=False)
    t0 = time.process_time()
    rows = pd.read_csv(io.StringIO(path.read_text()))
    t1 = time.process_time()
    bank.classify_frame(rows)
    return t1 - t0, time.process_time() - t1


def cost(args) -> None:
    from classifiers.hmm_bank import HMMBank

    from orchestrator.twin.follow import Follower

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        model = Path(args.model) if args.model else synthetic_bank(work)
        bank = HMMBank.load(model)
        table = signal(args.hours, Path(args.run) if args.run else None)
        fs = 1.0 / float(table["time"].iloc[1] - table["time"].iloc[0])
        per_poll = int(round(args.poll * fs))
        path = work / "live.csv"
        path.write_text(",".join(table.columns) + "\n")
        follower = Follower(path, bank)
        ends, cpu, events = [], [], []
        started = time.monotonic()
        for start in range(0, len(table), per_poll):
            chunk = table.iloc[start:start + per_poll]
            with path.open("a") as f:
                chunk.to_csv(f, header=False, index=False)
            if args.realtime:
                time.sleep(max(0.0, started + float(chunk["time"].iloc[-1]) - time.monotonic()))
            t0 = time.process_time()
            _, found = follower.poll()
            cpu.append(time.process_time() - t0)
            ends.append(float(chunk["time"].iloc[-1]))
            events += found
        ends, cpu = np.array(ends), np.array(cpu)
        span = 600.0
        first = cpu[ends <= span].sum() / span
        last = cpu[ends > ends[-1] - span].sum() / span
        print(f"followed {ends[-1] / 3600:.2f} h of {fs:g} Hz data in {len(cpu)} polls of {args.poll:g} s; "
              f"{follower.windows_seen} windows, {len(events)} events "
              f"({', '.join(sorted({e.kind for e in events}))})")
        print(f"CPU per second of data: first 10 min {first * 1e3:.2f} ms/s, last 10 min {last * 1e3:.2f} ms/s "
              f"(ratio {last / first:.2f}); real time needs {100 * max(first, last):.2f} % of one core (target <= 10 %)")
        print(f"per poll: median {np.median(cpu) * 1e3:.2f} ms, 99th percentile {np.percentile(cpu, 99) * 1e3:.2f} ms, "
              f"largest {cpu.max() * 1e3:.1f} ms")
        read, classify = old_poll_cost(bank, table.iloc[: int(600 * fs)], work / "old.csv")
        print(f"before (whole file re-read and re-classified), one poll at 600 s of data: {read + classify:.2f} s "
              f"({read:.2f} s to read, {classify:.2f} s to classify), growing with the file")


def false_alarms(args) -> None:
    from classifiers.drift import DriftMonitor, DriftSettings
    from classifiers.features import FEATURE_NAMES
    from classifiers.hmm_bank import HMMBank
    from classifiers.streaming import StreamingClassifier

    bank = HMMBank.load(Path(args.model))
    settings = DriftSettings()
    monitored, alarms = 0.0, 0
    for name in args.false_alarms:
        table = pd.read_parquet(name) if name.endswith(".parquet") else pd.read_csv(name)
        stream = StreamingClassifier(bank)
        monitor = DriftMonitor(FEATURE_NAMES, bank.scaler_mean_, bank.scaler_scale_, bank.frame_s, bank.window_s,
                               settings)
        peak, kinds, labels, tested = 0.0, [], set(), 0
        for start in range(0, len(table), 5000):
            windows, times, frames = stream.push(table.iloc[start:start + 5000])
            monitor.add_frames(times, frames)
            for w in windows:
                labels.add(w.label)
                kinds += [e.kind for e in monitor.add_window(w)]
                if monitor.reference_ready:
                    tested += 1
                    peak = max(peak, float(np.maximum(monitor._up, monitor._down).max()))
        hours = tested * stream.hop_frames * bank.frame_s / 3600
        monitored += hours
        alarms += kinds.count("drift")
        print(f"{Path(name).name}: labels {sorted(labels)}, {60 * hours:.1f} min monitored after the reference, "
              f"{kinds.count('drift')} drift alarms, largest CUSUM {peak:.2f} (threshold {settings.threshold:g}), "
              f"other events {[k for k in kinds if k != 'drift']}")
    print(f"false alarms: {alarms} in {monitored:.2f} h of stationary data "
          f"({alarms / monitored if monitored else float('nan'):.2g} per hour)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="a trained bank (default: one trained on synthetic runs)")
    parser.add_argument("--run", help="a measurement to tile into the followed file (default: synthetic SS-M)")
    parser.add_argument("--hours", type=float, default=2.0, help="length of the followed file [h] (default 2)")
    parser.add_argument("--poll", type=float, default=0.5, help="data appended between polls [s] (default 0.5)")
    parser.add_argument("--realtime", action="store_true", help="append at the wall clock's pace")
    parser.add_argument("--false-alarms", nargs="+", metavar="FILE", help="stationary recordings to run the drift test on")
    args = parser.parse_args()
    if args.false_alarms:
        if not args.model:
            parser.error("--false-alarms needs --model")
        false_alarms(args)
    else:
        cost(args)


if __name__ == "__main__":
    main()
