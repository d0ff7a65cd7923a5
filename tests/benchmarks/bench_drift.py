"""Benchmark of the follow's drift test on the real simulator: how its statistics wander within one
unchanged rig, and how far a 30 % rise of bit friction moves them.

    python tests/benchmarks/bench_drift.py --model MODEL                  # the default cases below
    python tests/benchmarks/bench_drift.py --model MODEL --scenarios WH-M WH-L --seeds 9101-9106

For every scenario and seed it makes, as ``tests/twin/friction_step.py`` does, 90 s of the rig then
40 s with bit friction x 1.3 (``--factor``), and the control (the same run spliced to itself),
each through the DAQ model; ``--steps`` adds real changes of condition at 90 s.  Each file is
streamed through the bank and the drift monitor (:mod:`classifiers.drift`) with the default
settings, and the script prints, per file, the events, the largest CUSUM sum and its feature, and
for a few statistics the lag-1 autocorrelation of the reference's block means and the shift of
their mean after 92 s in reference standard deviations (the one-block spread, without the long-run
scaling, so that the wandering is seen as it is).  Then the summary the decision interval
``DriftSettings.threshold`` is set against: drifts raised in the controls and the real changes,
the largest sum in the controls, and the smallest that a rise's sums reached before it was known.

The bank is trained as ``tests/twin/test_follow_drift.py`` trains it::

    drilltwin dataset --out D --runs-per-class 4 --duration 24 --model-variation 0.15
    drilltwin train --data D --out MODEL --restarts 1 --iter 20 --daq-copies 1

Every file costs one or two co-simulations of 136 s (about 30 CPU-s each); ``--cache DIR`` keeps
them (Parquet) for the next run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "twin"))

CHANGE_S, AFTER_S = 90.0, 40.0
#: Statistics whose wandering is printed: the levels a friction change moves, and a whirl's lateral spread.
SHOWN = ("motor_current.mean", "rotary_speed.mean", "rotary_speed.log_h2", "lateral_acceleration.log_std")
DEFAULT_SCENARIOS = ("BB-M", "SS-L", "SS-M", "WH-L", "WH-M")
DEFAULT_STEPS = ("SS-M:SS-H", "BB-M:NORMAL", "NORMAL:WH-M")


def seeds_of(text: str) -> list[int]:
    """``9101-9106`` or ``9101,9104``."""
    if "-" in text:
        first, last = (int(v) for v in text.split("-"))
        return list(range(first, last + 1))
    return [int(v) for v in text.split(",")]


def table_of(cache: Path | None, name: str, make) -> pd.DataFrame:
    path = cache / f"{name}.parquet" if cache is not None else None
    if path is not None and path.exists():
        return pd.read_parquet(path)
    table, _ = make()
    if path is not None:
        table.to_parquet(path)
    return table


def monitor_file(bank, table: pd.DataFrame) -> dict:
    """Stream ``table`` through the bank and a drift monitor; what the benchmark prints of it."""
    from classifiers.drift import DriftMonitor, DriftSettings
    from classifiers.features import FEATURE_NAMES
    from classifiers.streaming import StreamingClassifier

    stream = StreamingClassifier(bank)
    monitor = DriftMonitor(FEATURE_NAMES, bank.scaler_mean_, bank.scaler_scale_, bank.frame_s,
                           stream.window_frames * bank.frame_s, DriftSettings())
    blocks, events, sums = [], [], []
    chunks = [(stream.push(table.iloc[i:i + 2000])) for i in range(0, len(table), 2000)] + [None]
    for chunk in chunks:
        windows, times, frames = stream.flush() if chunk is None else chunk
        before = len(monitor._blocks)
        monitor.add_frames(times, frames)
        blocks += monitor._blocks[before:]
        for window in windows:
            events += monitor.add_window(window)
            if monitor.reference_ready:
                sums.append((window.end_s, np.maximum(monitor._up, monitor._down)))
    return {"blocks": blocks, "events": events, "sums": sums}


def wandering(blocks: list, reference: tuple[float, float]) -> dict:
    """Per shown statistic: lag-1 autocorrelation of the reference's block means and the shift of the
    mean after the change, in the reference's one-block standard deviations."""
    from classifiers.features import FEATURE_NAMES

    start = np.array([b[0] for b in blocks])
    means = np.array([b[2] for b in blocks])
    ref = means[(start >= reference[0]) & (start < reference[1])]
    out = {}
    for name in SHOWN:
        j = FEATURE_NAMES.index(name)
        x = ref[:, j] - ref[:, j].mean()
        rho = float((x[1:] * x[:-1]).sum() / (x * x).sum()) if (x * x).sum() > 0 else 0.0
        sd = max(float(ref[:, j].std(ddof=1)), 1e-12)
        out[name] = (rho, float((means[start >= CHANGE_S + 2, j].mean() - ref[:, j].mean()) / sd))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help="a trained bank (see above)")
    parser.add_argument("--scenarios", nargs="+", default=DEFAULT_SCENARIOS, help="scenarios whose rig is followed")
    parser.add_argument("--seeds", default="9101-9103", help="seeds of every scenario, e.g. 9101-9106 (default 9101-9103)")
    parser.add_argument("--factor", type=float, default=1.3, help="bit friction after the change (default 1.3)")
    parser.add_argument("--steps", nargs="*", default=DEFAULT_STEPS, metavar="BEFORE:AFTER",
                        help="real changes of condition at 90 s, on the first seed (default: the drift test's three)")
    parser.add_argument("--cache", type=Path, help="folder keeping the made files for the next run")
    args = parser.parse_args()

    from classifiers.drift import DriftSettings
    from classifiers.features import FEATURE_NAMES
    from classifiers.hmm_bank import HMMBank
    from friction_step import condition_step, friction_step

    bank = HMMBank.load(Path(args.model))
    settings = DriftSettings()
    if args.cache is not None:
        args.cache.mkdir(parents=True, exist_ok=True)
    seeds = seeds_of(args.seeds)
    cases = []
    for scenario in args.scenarios:
        for seed in seeds:
            for factor in (1.0, args.factor):
                name = f"{scenario}_{seed}_{factor:g}"
                cases.append((name, "control" if factor == 1 else "drift", lambda s=scenario, d=seed, f=factor:
                              friction_step(s, d, CHANGE_S, AFTER_S, f)))
    for step in args.steps:
        before, after = step.split(":")
        cases.append((f"step_{before}_{after}_{seeds[0]}", "change", lambda b=before, a=after:
                      condition_step(b, a, seeds[0], CHANGE_S, AFTER_S)))
    reference = (bank.window_s, bank.window_s + settings.reference_s)  # the blocks after the first window
    largest_control, smallest_drift, delays, wrong = 0.0, np.inf, [], []
    print(f"{'file':22s} {'events':44s} {'largest sum':>24s}   " + "  ".join(f"{n.split('.')[0][:5]}.{n.split('.')[1]} rho/shift"
                                                                 for n in SHOWN))
    for name, kind, make in cases:
        seen = monitor_file(bank, table_of(args.cache, name, make))
        peaks = [(float(v.max()), t, FEATURE_NAMES[int(np.argmax(v))]) for t, v in seen["sums"]]
        peak = max(peaks, default=(0.0, 0.0, "-"))
        drifts = [e for e in seen["events"] if e.kind == "drift"]
        if kind == "drift":
            smallest_drift = min(smallest_drift, max((p[0] for p in peaks if p[1] > CHANGE_S), default=0.0))
            if len(drifts) == 1 and CHANGE_S - 5 <= drifts[0].time_s <= CHANGE_S + 10:
                delays.append(drifts[0].detected_s - CHANGE_S)
            else:
                wrong.append(name)
        else:
            if kind == "control":
                largest_control = max(largest_control, peak[0])
            if drifts:
                wrong.append(name)
        told = ", ".join(f"{e.kind[0]}:{e.condition}@{e.time_s:.0f}/{e.detected_s:.0f}" for e in seen["events"])
        shown = wandering(seen["blocks"], reference) if kind != "change" else {}
        print(f"{name:22s} {told:44s} {peak[0]:7.1f} at {peak[1]:4.0f} s {peak[2][:9]:>9s}   "
              + "  ".join(f"{shown[n][0]:+5.2f} {shown[n][1]:+7.1f}" if shown else "" for n in SHOWN), flush=True)
    print(f"largest sum in the controls {largest_control:.1f}; the smallest a rise reached before it was known "
          f"{smallest_drift:.1f} (decision interval {settings.threshold:g})")
    print(f"drifts found at the rise: {len(delays)}, known {min(delays, default=np.nan):.0f}-{max(delays, default=np.nan):.0f} s "
          f"after it; wrong answers: {wrong or 'none'}")


if __name__ == "__main__":
    main()
