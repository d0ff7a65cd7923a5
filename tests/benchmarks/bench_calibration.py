"""Benchmark of `drilltwin calibrate` against assets whose truth is known (issue 16, acceptance).

For each case, an emulated rig (:func:`orchestrator.experiments.emulate.emulate`: 12 segments
against the model's 9, every shifted parameter and the cam step off by up to 15 %, the paper's DAQ)
on a seed no test or training set uses is measured for ``--duration`` seconds and calibrated with
the default budget.  Printed, per case and parameter: the calibrated median against the emulator's
true value and whether the 5-95 % interval covers it; then the error of every identifiable
parameter (target <= 5 %) and the half-width of its 90 % interval (what the posterior can
resolve), the coverage over all (case, parameter) pairs (target >= 90 %), and the
wall and CPU time per calibration (target <= 10 min on 2 cores; CPU is the process's and its
workers').  ``--recovery`` adds the recovery test: data simulated by the calibrated model itself
(its own form, no DAQ, so calibrated with the acquisition chain ``none``) at parameters drawn from
the priors, identifiable ones recovered within 1 %.  ``--cases ''`` runs the recovery cases alone.

``--work DIR`` keeps, per case, ``DIR/<case>/meas.csv`` (the measurement), ``loads.csv`` (the
emulated rig's true bit-joint loads), ``rig.json`` (its true ``{"component.parameter": value}``)
and ``calibration/`` (the calibration directory), for the twin's end-to-end check to reuse.

    python tests/benchmarks/bench_calibration.py --work /tmp/bench-cal [--cases SS-M,BB-M,WH-L]
        [--duration 30] [--budget 240] [--workers 2] [--recovery SS-M] [--jobs 1]
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

#: First seed of the benchmark's emulated rigs: far above the seeds tests and datasets use.
SEED_BASE = 916_000


def cpu_seconds() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def flat(values: dict) -> dict:
    return {f"{c}.{p}": float(v) for c, vals in values.items() for p, v in vals.items()}


def run_case(name: str, seed: int, table, truth: dict, args, work: Path | None, recovery: bool):
    from orchestrator.calibration.files import write_calibration
    from orchestrator.calibration.rig import calibrate_rig
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    scenario = get_scenario(name)
    system = builtin_system()
    wall, cpu = time.time(), cpu_seconds()
    cal, study, model = calibrate_rig(table, scenario, system, None, args.budget, args.duration, args.workers,
                                      args.scheduler, seed=seed, progress=args.progress,
                                      source={"case": name, "seed": seed, "recovery": recovery},
                                      acquisition="none" if recovery else "daq")
    wall, cpu = time.time() - wall, cpu_seconds() - cpu
    rows = []
    for e in cal.estimates:
        true = truth[e.name]
        rows.append({"case": name + (" (recovery)" if recovery else ""), "parameter": e.name,
                     "identifiable": e.identifiable, "true": true, "median": e.median, "q05": e.q05,
                     "q95": e.q95, "error": e.median / true - 1.0, "covered": bool(e.q05 <= true <= e.q95),
                     "half_width": 0.5 * (e.q95 - e.q05) / abs(e.median),
                     "strength": study["sensitivity"]["strength"][e.name]})
    info = {"case": name, "recovery": recovery, "wall_s": wall, "cpu_s": cpu, "evaluations": study["evaluations"],
            "simulated": study["simulated_runs"], "distance": cal.fit["distance"],
            "acceptance": study["sampler"][-1]["acceptance"], "autocorrelation": study["sampler"][-1]["autocorrelation"],
            "walkers": study["sampler"][-1]["walkers"], "steps": study["sampler"][-1]["steps"],
            "chain_taus": study["sampler"][-1]["chain_taus"]}
    if work is not None:  # each case as it ends: an interrupted benchmark keeps the cases it finished
        write_calibration(work / "calibration", cal, system, model.values,
                          {**study["sensitivity"], "evaluations": study["evaluations"]})
        (work / "result.json").write_text(json.dumps({"rows": rows, "run": info}, indent=2))
    return rows, info


def run_job(job: tuple, args):
    """One case, ``(condition, seed, recovery)``: its measurement made (emulated, or simulated by the
    model itself for the recovery test), kept under ``--work`` and calibrated; returns ``run_case``'s."""
    from orchestrator.calibration.rig import rig_model, rig_parameters
    from orchestrator.experiments.emulate import emulate
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    name, seed, recovery = job
    scenario = get_scenario(name)
    work = args.work / (f"{name}-recovery" if recovery else name) if args.work else None
    if recovery:
        params, _ = rig_parameters(scenario)
        rng = np.random.default_rng(seed)
        truth = {p.name: float(rng.uniform(p.prior.low, p.prior.high)) for p in params}
        table = rig_model(builtin_system(), scenario, params, args.duration).simulate(truth, seed)
    else:
        table, run = emulate(scenario, seed, args.duration)
        truth = flat(run.values)
    if work is not None:
        work.mkdir(parents=True, exist_ok=True)
        table.to_csv(work / "meas.csv", index=False)
        if not recovery:
            run.loads.to_csv(work / "loads.csv", index=False)
        (work / "rig.json").write_text(json.dumps(truth, indent=2))
    return run_case(name, seed, table, truth, args, work, recovery)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", default="SS-M,BB-M,WH-L",
                        help="conditions of emulated rigs, comma-separated (default the issue's three; '' for none)")
    parser.add_argument("--duration", type=float, default=30.0, help="measurement length [s] (default 30)")
    parser.add_argument("--budget", type=int, default=None, help="evaluations per calibration (default: calibrate's)")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    parser.add_argument("--scheduler", default=None, help="a Dask scheduler's address instead of local workers")
    parser.add_argument("--recovery", default="", help="conditions of the recovery test (simulated, no DAQ), comma-separated")
    parser.add_argument("--work", type=Path, default=None, help="keep every case's measurement, truth and calibration here")
    parser.add_argument("--progress", action="store_true", help="draw the budget's progress bar")
    parser.add_argument("--jobs", type=int, default=1,
                        help="cases calibrated at once, each in its own process with --workers workers (default 1)")
    args = parser.parse_args(argv)

    from orchestrator.calibration.rig import DEFAULT_BUDGET

    args.budget = args.budget or DEFAULT_BUDGET
    jobs = [(name, SEED_BASE + k, False) for k, name in enumerate(c for c in args.cases.split(",") if c)]
    jobs += [(name, SEED_BASE + 100 + k, True) for k, name in enumerate(c for c in args.recovery.split(",") if c)]
    rows, runs = [], []
    if args.jobs > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("spawn")) as pool:
            done = list(pool.map(run_job, jobs, [args] * len(jobs)))
    else:
        done = (run_job(job, args) for job in jobs)
    for r, info in done:
        rows += r
        runs.append(info)
        print(json.dumps(info), flush=True)

    print(f"\n{'case':18s} {'parameter':36s} {'id':>3s} {'true':>11s} {'median':>11s} {'5 %':>11s} {'95 %':>11s} "
          f"{'error':>7s} {'half':>6s} cover")
    for r in rows:
        print(f"{r['case']:18s} {r['parameter']:36s} {'yes' if r['identifiable'] else 'no':>3s} {r['true']:11.4g} "
              f"{r['median']:11.4g} {r['q05']:11.4g} {r['q95']:11.4g} {100 * r['error']:+6.1f}% {100 * r['half_width']:5.1f}% "
              f"{'yes' if r['covered'] else 'NO'}")
    emulated = [r for r in rows if "recovery" not in r["case"]]
    recovered = [r for r in rows if "recovery" in r["case"]]
    for label, group, target in (("emulated rigs", emulated, 0.05), ("recovery (no DAQ)", recovered, 0.01)):
        if not group:
            continue
        ident = [r for r in group if r["identifiable"]]
        worst = max((abs(r["error"]) for r in ident), default=float("nan"))
        within = sum(abs(r["error"]) <= target for r in ident)
        resolved = sum(r["half_width"] <= target for r in ident)
        coverage = np.mean([r["covered"] for r in group])
        print(f"\n{label}: {len(ident)} identifiable (case, parameter) pairs of {len(group)}; {within} within "
              f"{100 * target:.0f} % (largest error {100 * worst:.1f} %), {resolved} with a 90 % interval as narrow "
              f"(half-width <= {100 * target:.0f} %); 90 % intervals cover the truth in {100 * coverage:.0f} % of the pairs")
    for info in runs:
        print(f"{info['case']:8s}{' recovery' if info['recovery'] else '         '} wall {info['wall_s'] / 60:5.1f} min, "
              f"CPU {info['cpu_s'] / 60:5.1f} min, {info['evaluations']} evaluations ({info['simulated']} simulated), "
              f"fit distance {info['distance']:.2f}; emcee {info['walkers']} walkers x {info['steps']} steps, "
              f"acceptance {info['acceptance']:.2f}, autocorrelation {info['autocorrelation']:.0f} steps "
              f"(kept chain {info['chain_taus']:.0f} of them)")
    if args.work:
        (args.work / "benchmark.json").write_text(json.dumps({"rows": rows, "runs": runs}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
