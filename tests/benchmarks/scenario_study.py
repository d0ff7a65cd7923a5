"""Scenario study: every class of the library over seeds, labelled from downhole truth.

    python tests/benchmarks/scenario_study.py [--seeds 20] [--duration 10] [--workers 2] [--only SS-H,BB-L]

Each run is the monolithic reference (same physics as the three-FMU co-simulation) of one
scenario's sample for one seed. Per class it prints the range (min/max over seeds) of the class's
severity metric and of every mechanism indicator, the label agreement (runs labelled as their own
class), and the surface statistics a classifier sees: mean and standard deviation (RMS about the
mean) of the motor current, platform axial acceleration, rotary speed and lateral acceleration.
At the end: whether the severities of each mechanism are ordered by their metric with gaps.
"""

from __future__ import annotations

import argparse
import time
from multiprocessing import Pool

import numpy as np

from orchestrator.experiments.scenarios import library
from orchestrator.experiments.truth import SURFACE_SIGNALS, monolithic_truth, thresholds

INDICATORS = ("stick_slip_index", "stick_fraction", "liftoff_fraction", "load_fluctuation",
              "wall_contact_duty", "lateral_ratio", "whirl_ratio")
SHORT = {"motor_current": "I [A]", "axial_acceleration": "a_ax [m/s2]", "rotary_speed": "w_top [rad/s]",
         "lateral_acceleration": "a_lat [m/s2]"}
MECH_KEY = {"stick-slip": "SS", "bit-bounce": "BB", "whirl": "WH"}


def run_one(job):
    name, seed, duration = job
    scenario = library()[name]
    metrics, surface = monolithic_truth(scenario.sample(seed), duration, scenario.settle)
    stats = {k: (float(np.mean(x)), float(np.std(x))) for k, x in surface.items()}
    return name, seed, metrics, stats


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 per class")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time per run [s]")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument("--only", default="", help="comma-separated class names (default: all)")
    args = ap.parse_args(argv)
    lib = library()
    names = [n for n in lib if not args.only or n in args.only.split(",")]
    jobs = [(n, s, args.duration) for n in names for s in range(args.seeds)]
    t0 = time.perf_counter()
    with Pool(args.workers) as pool:
        results = pool.map(run_one, jobs, chunksize=1)
    wall = time.perf_counter() - t0
    th = thresholds()
    by_class = {n: [r for r in results if r[0] == n] for n in names}
    print(f"{len(jobs)} runs of {args.duration:g} s (settle dropped) in {wall:.0f} s wall, {args.workers} workers\n")
    print("truth indicators, min..max over seeds")
    print(f"{'class':7s} {'agree':>6s} " + " ".join(f"{k[:16]:>17s}" for k in INDICATORS) + "  wrong labels")
    for n, rs in by_class.items():
        agree = sum(r[2]["label"] == n for r in rs)
        cells = []
        for k in INDICATORS:
            v = np.array([r[2][k] for r in rs])
            cells.append(f"{v.min():7.3g}..{v.max():<8.3g}")
        wrong = ", ".join(f"{r[1]}:{r[2]['label']}" for r in rs if r[2]["label"] != n)
        print(f"{n:7s} {agree:3d}/{len(rs):<2d} " + " ".join(f"{c:>17s}" for c in cells) + f"  {wrong}")
    print("\nsurface signals, mean over seeds of the run mean / run std (min..max of the run std)")
    print(f"{'class':7s} " + " ".join(f"{SHORT[k]:>30s}" for k in SURFACE_SIGNALS))
    for n, rs in by_class.items():
        cells = []
        for k in SURFACE_SIGNALS:
            mu = np.array([r[3][k][0] for r in rs])
            sd = np.array([r[3][k][1] for r in rs])
            cells.append(f"{mu.mean():7.3g} / {sd.mean():<7.3g}({sd.min():.2g}..{sd.max():.2g})")
        print(f"{n:7s} " + " ".join(f"{c:>30s}" for c in cells))
    print("\nseverity ordering (metric min..max per severity, gap = next lower min - this max)")
    for mech, key in MECH_KEY.items():
        metric = th[mech]["severity_metric"]
        ranges = {}
        for sev in ("H", "M", "L"):
            rs = by_class.get(f"{key}-{sev}")
            if rs:
                v = np.array([r[2][metric] for r in rs])
                ranges[sev] = (v.min(), v.max())
        if not ranges:
            continue
        text = "  ".join(f"{s}: {lo:.3g}..{hi:.3g}" for s, (lo, hi) in ranges.items())
        gaps = []
        for hi_s, lo_s in (("H", "M"), ("M", "L")):
            if hi_s in ranges and lo_s in ranges:
                gaps.append(f"{hi_s}-{lo_s} gap {ranges[hi_s][0] - ranges[lo_s][1]:+.3g}")
        print(f"{key} by {metric}: {text}   {'; '.join(gaps)}")
    total = sum(r[2]["label"] == r[0] for r in results)
    print(f"\nlabel agreement {total}/{len(results)}")
    return 0 if total == len(results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
