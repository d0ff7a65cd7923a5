"""Benchmark: how a calibration's evaluations scale with Dask workers (issue 16, speed: "on a local
Dask cluster with more workers the time scales with them").

One fixed batch of evaluations (the drillstring rig of ``--condition`` at its nominal values,
``--evaluations`` distinct seeds, ``--duration`` seconds each, no cache) is run through
:class:`orchestrator.calibration.evaluation.Evaluator`:

* on a Dask ``LocalCluster`` on loopback with 1 worker, then with 2 (1 thread each, in processes:
  what ``--scheduler tcp://HOST:PORT`` gets from ``dask worker``);
* in the default local processes (one per core).

Each back end first runs one evaluation per worker (master built, FMUs extracted, compiled physics
loaded) outside the timing, as a calibration does once per worker over hundreds of evaluations.
Printed: evaluations per second of each, the speed-up of 2 workers over 1, and the load average
before and after (the figure means little on a machine that is busy with other work).  The
batch's statistics must be the same on every back end (checked).

    python tests/benchmarks/bench_calibration_scaling.py [--evaluations 24] [--duration 10]
        [--workers 1,2] [--condition SS-M]
"""

from __future__ import annotations

import argparse
import logging
import os
import time

#: Seeds of the batch: far from those of scenario runs, tests and calibrations.
SEED_BASE = 917_000


def load() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def timed(evaluator, thetas: list, seeds: list, warm: int) -> tuple:
    """(evaluations per second of the batch, its statistics) after ``warm`` warm-up evaluations."""
    evaluator(thetas[:1] * warm, [SEED_BASE - 1 - k for k in range(warm)])
    start = time.perf_counter()
    table = evaluator(thetas, seeds)
    return len(thetas) / (time.perf_counter() - start), table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--evaluations", type=int, default=24, help="evaluations in the batch (default 24)")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time of each [s] (default 10)")
    parser.add_argument("--workers", default="1,2", help="Dask worker counts to run (default 1,2)")
    parser.add_argument("--condition", default="SS-M", help="scenario whose rig is evaluated (default SS-M)")
    args = parser.parse_args(argv)

    import pandas as pd
    from distributed import LocalCluster

    from orchestrator.calibration.evaluation import Evaluator
    from orchestrator.calibration.rig import rig_model, rig_parameters
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    scenario = get_scenario(args.condition)
    parameters, _ = rig_parameters(scenario, ["drillstring.bit_mu_c"])
    model = rig_model(builtin_system(), scenario, parameters, args.duration)
    thetas = [{p.name: p.prior.nominal for p in parameters}] * args.evaluations
    seeds = [SEED_BASE + k for k in range(args.evaluations)]
    print(f"{args.evaluations} evaluations of {args.duration:g} s of {scenario.name}, {os.cpu_count()} cores; "
          f"load average before: {load()}")

    rates, tables = {}, {}
    for n in [int(w) for w in args.workers.split(",")]:
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None, silence_logs=logging.ERROR) as cluster:
            with Evaluator(model, scheduler=cluster.scheduler_address) as ev:
                rates[f"dask {n}"], tables[f"dask {n}"] = timed(ev, thetas, seeds, n)
        print(f"  Dask LocalCluster, {n} worker(s) x 1 thread: {rates[f'dask {n}']:.3f} evaluations/s", flush=True)
    with Evaluator(model) as ev:
        rates["local"], tables["local"] = timed(ev, thetas, seeds, os.cpu_count())
    print(f"  local processes ({os.cpu_count()}):            {rates['local']:.3f} evaluations/s")

    first = next(iter(tables.values()))
    for name, table in tables.items():
        pd.testing.assert_frame_equal(table, first, obj=f"the statistics on {name}")
    if "dask 1" in rates:
        for name, rate in rates.items():
            if name != "dask 1":
                print(f"  speed-up of {name} over 1 Dask worker: {rate / rates['dask 1']:.2f}x")
    print(f"load average after: {load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
