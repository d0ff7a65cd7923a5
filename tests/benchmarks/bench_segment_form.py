"""Does the drillstring's segment count show in the calibration's surface statistics, and does it
matter for the bit-joint loads?  (issue 16 §1: the calibrated twin may choose its own form.)

For each case, the emulated rig's files (``WORK/CASE/meas.csv``, ``loads.csv``, ``rig.json``, as
``bench_calibration.py --work`` keeps them) are re-simulated at the rig's true parameter values in
each segment count of ``--forms``, ``--seeds`` times (the seed draws the cam phase and initial
bow; the same seeds for every form), without the DAQ.  Printed per form:

* ``D``: the calibration's distance of the form's median statistics to the rig's measurement, on
  one scale for all forms (their pooled seed spread in quadrature with each statistic's floor), with
  its bootstrap standard error over the seeds;
* ``vs 9``: the rms over statistics of the form's medians against the system form's (9), in the
  same scale units: what the form alone moves, beside the seed noise of a median difference;
* the std of Fz, Mz and the bending moment after the start-up against the rig's true loads.

Then, per case, the choice ``drilltwin calibrate --segments`` makes among ``--forms`` at the
condition's nominal values (:func:`orchestrator.calibration.rig.score_forms`).

    python tests/benchmarks/bench_segment_form.py --work /tmp/bench-cal [--cases SS-M,BB-M]
        [--forms 6,9,12,15,18] [--seeds 5] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT)]

#: The rig's run-to-run draws, left to the seed; its segment count is the form under study.
NOT_SET = ("drillstring.cam_phase", "drillstring.lateral_disturbance", "drillstring.n_segments")
#: First seed of the re-simulations: unseen by tests, datasets and the calibration's evaluations.
SEED_BASE = 7000


def cpu_seconds() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def load_stds(loads, settle: float) -> dict:
    late = loads[loads["time"] >= settle]
    return {"Fz": float(np.std(late["Fz"], ddof=1)), "Mz": float(np.std(late["Mz"], ddof=1)),
            "bending": float(np.std(np.hypot(late["Mx"], late["My"]), ddof=1))}


def rerun(case: str, rig: dict, form: int, seed: int, duration: float) -> dict:
    """The rig at its true values in ``form`` segments, from ``seed``: its statistics and load stds."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from orchestrator.calibration.result import nested
    from orchestrator.calibration.statistics import DrillstringStatistics
    from orchestrator.experiments.run import run_scenario
    from orchestrator.experiments.scenarios import get_scenario

    scenario = get_scenario(case)
    values = nested({k: v for k, v in rig.items() if k not in NOT_SET})
    values["drillstring"]["n_segments"] = int(form)
    run = run_scenario(scenario, seed, duration, overrides=values)
    return {"stats": DrillstringStatistics(scenario.settle)(run.measurements),
            "loads": load_stds(run.loads, scenario.settle), "label": run.label}


def study(case: str, folder: Path, forms: list, seeds: int, workers: int) -> list:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    import pandas as pd

    from orchestrator.calibration.form import RESAMPLES
    from orchestrator.calibration.statistics import STATISTICS, DrillstringStatistics, scales
    from orchestrator.experiments.scenarios import get_scenario

    settle = get_scenario(case).settle
    meas = pd.read_csv(folder / "meas.csv")
    duration = float(round(meas["time"].iloc[-1] - meas["time"].iloc[0], 6))
    names = [s.name for s in STATISTICS]
    obs = DrillstringStatistics(settle)(meas)
    y_obs = np.array([obs[n] for n in names])
    truth = load_stds(pd.read_csv(folder / "loads.csv"), settle)
    rig = json.loads((folder / "rig.json").read_text())
    jobs = [(case, rig, f, SEED_BASE + s, duration) for f in forms for s in range(seeds)]
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
        runs = list(pool.map(rerun, *zip(*jobs)))
    y = {f: np.array([[r["stats"][n] for n in names] for (_, _, g, _, _), r in zip(jobs, runs) if g == f])
         for f in forms}
    loads = {f: [r["loads"] for (_, _, g, _, _), r in zip(jobs, runs) if g == f] for f in forms}
    labels = {f: sorted({r["label"] for (_, _, g, _, _), r in zip(jobs, runs) if g == f}) for f in forms}
    pooled = np.sqrt(np.mean([y[f].var(axis=0, ddof=1) for f in forms], axis=0))
    scale = scales(STATISTICS, pooled, np.median(np.vstack(list(y.values())), axis=0))
    rng = np.random.default_rng(0)
    rows = []
    for f in forms:
        dist = lambda a: float(np.sqrt(np.mean(((np.median(a, axis=0) - y_obs) / scale) ** 2)))
        boot = [dist(y[f][rng.integers(0, seeds, seeds)]) for _ in range(RESAMPLES)]
        ref = y[9] if 9 in y else y[forms[0]]
        moved = (np.median(y[f], axis=0) - np.median(ref, axis=0)) / scale
        top = sorted(zip(np.abs(moved), names))[-2:][::-1]
        rows.append({"case": case, "form": f, "distance": dist(y[f]), "error": float(np.std(boot, ddof=1)),
                     "vs_9": float(np.sqrt(np.mean(moved**2))), "moved_most": [[n, float(v)] for v, n in top],
                     "labels": labels[f],
                     **{f"{k}_error": float(np.mean([l[k] for l in loads[f]]) / truth[k] - 1) for k in truth},
                     **{f"{k}_spread": float(np.std([l[k] for l in loads[f]], ddof=1) / truth[k]) for k in truth}})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, required=True, help="folder of the cases: WORK/CASE/{meas.csv, loads.csv, rig.json}")
    ap.add_argument("--cases", default="SS-M,BB-M", help="conditions, comma-separated (default SS-M,BB-M)")
    ap.add_argument("--forms", default="6,9,12,15,18", help="segment counts to compare (default 6,9,12,15,18)")
    ap.add_argument("--seeds", type=int, default=5, help="re-simulations per form (default 5)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--no-choice", action="store_true", help="skip the choice among the forms at nominal values")
    args = ap.parse_args(argv)
    from orchestrator.calibration.rig import score_forms
    from orchestrator.calibration.rig import rig_parameters
    from orchestrator.calibration.statistics import DrillstringStatistics
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    import pandas as pd

    forms = [int(f) for f in args.forms.split(",")]
    print("| rig | segments | distance to the measurement | vs 9 segments (noise of a median difference "
          f"~{1.25 * np.sqrt(2 / args.seeds):.2f}) | moved most | Fz std | Mz std | bending std |")
    print("|---|---|---|---|---|---|---|---|")
    choices = []
    for case in args.cases.split(","):
        folder = args.work / case
        wall, cpu = time.time(), cpu_seconds()
        for r in study(case, folder, forms, args.seeds, args.workers):
            cells = [f"{100 * r[f'{k}_error']:+.0f} % (+-{100 * r[f'{k}_spread']:.0f})" for k in ("Fz", "Mz", "bending")]
            moved = ", ".join(f"{n} {v:.1f}" for n, v in r["moved_most"])
            print(f"| {case} | {r['form']} | {r['distance']:.2f} +- {r['error']:.2f} | {r['vs_9']:.2f} | {moved} | "
                  + " | ".join(cells) + " |", flush=True)
        print(f"<!-- {case}: {len(forms) * args.seeds} runs, {time.time() - wall:.0f} s wall, "
              f"{cpu_seconds() - cpu:.0f} CPU-s -->", flush=True)
        if not args.no_choice:
            scenario = get_scenario(case)
            meas = pd.read_csv(folder / "meas.csv")
            parameters, _ = rig_parameters(scenario)
            duration = float(round(meas["time"].iloc[-1] - meas["time"].iloc[0], 6))
            choice, _ = score_forms(DrillstringStatistics(scenario.settle)(meas), scenario, builtin_system(),
                                    parameters, duration, tuple(forms), workers=args.workers)
            choices.append(f"{case}: {choice.summary()}")
    print()
    for line in choices:
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
