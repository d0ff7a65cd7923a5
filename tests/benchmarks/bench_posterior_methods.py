"""Benchmark of the posterior method: drilltwin's surrogate calibration against pyabc's ABC-SMC (issue 16).

Both methods calibrate the same problems with the same statistics, uniform priors and evaluations
(:func:`orchestrator.calibration.evaluation.evaluate_one`, the master simulating the FMU system):

* ``calibrate``: :func:`orchestrator.calibration.calibrate.calibrate` (Morris screening, a ridge
  surrogate refitted in rounds, emcee), its estimates as ``drilltwin calibrate`` reports them;
* ``abc-smc``: ``pyabc.ABCSMC`` with a fixed population per generation (a tenth of the budget,
  20 to 200 particles), an adaptive p-norm distance (each statistic scaled by its median absolute
  deviation, refitted every generation), a median-quantile epsilon and pyabc's default multivariate
  normal kernel, stopped once it has spent its budget (it ends the generation it is in, so it may
  spend a little more: the table shows what each spent).  Its posterior is the last population's
  weighted particles.

Problems:

* ``motor``: the C DC motor of ``tests/orchestrator/test_calibrate_generic.py`` (its step-response
  statistics, resistance, torque constant and rotor inertia with priors +-15 % around the FMU's
  defaults), deterministic;
* ``motor-noisy``: the same with its load torque jittered by ``--noise`` (relative standard
  deviation) per evaluation and in the measurement, so the posterior has a width of its own;
* with ``--drillstring SS-M``, the drillstring rig's recovery problem (its own form, no DAQ, every
  default parameter drawn from its prior, as ``bench_calibration.py --recovery``), each method with
  ``--ds-budget`` evaluations.

For each problem and method, ``--truths`` parameter sets drawn from the priors are calibrated.
Printed per (problem, method, budget): evaluations spent, wall and CPU per calibration, each
parameter's mean absolute error of the posterior median against the truth and mean 90 % interval
width (both relative to the truth), and the coverage of the truths by the 90 % intervals.  Then the
drillstring's measured CPU cost of one evaluation (``--cost-runs`` evaluations of ``--duration``
seconds) and what the ABC budget that matched calibrate's accuracy on the motor would cost there.

pyabc is an optional extra: ``pip install -e ".[abc]"``.

    python tests/benchmarks/bench_posterior_methods.py [--truths 3] [--budget 40]
        [--abc-budgets 40,400,4000] [--noise 0.02] [--workers 1] [--drillstring SS-M --ds-budget 240]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "orchestrator"))  # the motor problem of test_calibrate_generic

from bench_calibration import SEED_BASE, cpu_seconds  # noqa: E402

#: The motor FMU's defaults, the priors' centres.
MOTOR_NOMINAL = {"motor.Ra": 1.0, "motor.Kt": 0.04, "motor.Jrotor": 1e-5}
#: The motor's load torque [N.m], which ``motor-noisy`` jitters.
MOTOR_LOAD = 0.5
#: Offset of this benchmark's seeds from bench_calibration's, so neither reuses the other's runs.
SEED_OFFSET = 300


@dataclass(frozen=True)
class LoadJitter:
    """The motor's load torque drawn per evaluation, ``relative`` standard deviation around its value."""

    relative: float

    def __call__(self, seed: int) -> dict:
        rng = np.random.default_rng(seed)
        return {"motor": {"T_load": MOTOR_LOAD * (1.0 + self.relative * float(rng.standard_normal()))}}


@dataclass(frozen=True)
class Problem:
    """A calibration problem: the model, its parameters and the measurement's statistics per truth."""

    name: str
    model: object
    parameters: list
    truths: list       # {"component.parameter": value} per case
    observed: list     # {statistic: value} per case
    statistics: tuple | None = None


def motor_problem(name: str, folder: Path, noise: float, n_truths: int) -> Problem:
    from test_calibrate_generic import RECORD, step_response, vendor_build

    from orchestrator.calibration.calibrate import Parameter
    from orchestrator.calibration.evaluation import Model
    from orchestrator.calibration.result import Prior
    from orchestrator.cosim.master import SolverSettings
    from orchestrator.system.spec import SystemSpec

    fmu = vendor_build.build_vendor_motor(folder, "cs")
    system = SystemSpec(components={"motor": fmu}, connections=(),
                        values={"motor": {"U_supply": 12.0, "T_load": MOTOR_LOAD}},
                        settings=SolverSettings(step_size=1e-4), stop_time=0.1)
    model = Model(system, RECORD, step_response, duration=0.08, nuisance=LoadJitter(noise) if noise else None)
    parameters = [Parameter(n, Prior(v, 0.85 * v, 1.15 * v)) for n, v in MOTOR_NOMINAL.items()]
    rng = np.random.default_rng(SEED_BASE + SEED_OFFSET + (1 if noise else 0))
    truths = [{p.name: float(rng.uniform(p.prior.low, p.prior.high)) for p in parameters} for _ in range(n_truths)]
    observed = [step_response(model.simulate(t, seed=SEED_BASE + SEED_OFFSET + k)) for k, t in enumerate(truths)]
    return Problem(name, model, parameters, truths, observed)


def drillstring_problem(condition: str, duration: float) -> Problem:
    from orchestrator.calibration.rig import rig_model, rig_parameters
    from orchestrator.calibration.statistics import STATISTICS
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    scenario = get_scenario(condition)
    parameters, _ = rig_parameters(scenario)
    model = rig_model(builtin_system(), scenario, parameters, duration)
    seed = SEED_BASE + SEED_OFFSET + 10
    rng = np.random.default_rng(seed)
    truth = {p.name: float(rng.uniform(p.prior.low, p.prior.high)) for p in parameters}
    observed = dict(model.statistics(model.simulate(truth, seed)))
    return Problem(f"{condition} recovery", model, parameters, [truth], [observed], STATISTICS)


def run_calibrate(problem: Problem, k: int, budget: int, workers: int) -> tuple[list, int]:
    """(estimates as (median, q05, q95) per parameter, evaluations spent) of drilltwin's calibrate."""
    from orchestrator.calibration.calibrate import calibrate
    from orchestrator.calibration.evaluation import Evaluator

    with Evaluator(problem.model, workers=workers) as ev:
        cal, study = calibrate(problem.model, problem.parameters, problem.observed[k], budget, problem.statistics,
                               ev, seed=k)
    return [(e.median, e.q05, e.q95) for e in cal.estimates], study["evaluations"]


def run_abc(problem: Problem, k: int, budget: int, workers: int, folder: Path) -> tuple[list, int]:
    """(estimates as (median, q05, q95) per parameter, evaluations spent) of pyabc's ABC-SMC."""
    import pyabc
    from pyabc.weighted_statistics import weighted_quantile

    from orchestrator.calibration.evaluation import evaluate_one

    params = problem.parameters
    keys = [f"u{i}" for i in range(len(params))]  # the unit cube over the priors: pyabc sees O(1) values
    lo = np.array([p.prior.low for p in params])
    hi = np.array([p.prior.high for p in params])

    def simulate(u: dict) -> dict:
        theta = {p.name: float(lo[i] + u[key] * (hi[i] - lo[i])) for i, (p, key) in enumerate(zip(params, keys))}
        seed = int(np.random.randint(10**6)) + 10**6  # pyabc reseeds np.random in each worker process
        return evaluate_one(problem.model, theta, seed)

    prior = pyabc.Distribution(**{key: pyabc.RV("uniform", 0.0, 1.0) for key in keys})
    population = int(np.clip(budget // 10, 20, 200))
    sampler = pyabc.SingleCoreSampler() if workers == 1 else pyabc.MulticoreEvalParallelSampler(n_procs=workers)
    abc = pyabc.ABCSMC(simulate, prior, pyabc.AdaptivePNormDistance(p=2), population_size=population,
                       eps=pyabc.QuantileEpsilon(alpha=0.5), sampler=sampler)
    np.random.seed(SEED_BASE + k)
    abc.new(f"sqlite:///{folder / f'abc-{k}-{budget}.db'}", problem.observed[k])
    history = abc.run(max_total_nr_simulations=budget)
    frame, weights = history.get_distribution(m=0)
    out = []
    for i, key in enumerate(keys):
        q = [weighted_quantile(frame[key].to_numpy(), weights, alpha=a) for a in (0.5, 0.05, 0.95)]
        out.append(tuple(float(lo[i] + v * (hi[i] - lo[i])) for v in q))
    return out, int(history.total_nr_simulations)


def measure(problem: Problem, method: str, budget: int, args, folder: Path) -> dict:
    """Every truth of ``problem`` calibrated by ``method`` with ``budget`` evaluations, summarised."""
    names = [p.name for p in problem.parameters]
    err, width, covered, spent, walls, cpus = [], [], [], [], [], []
    for k, truth in enumerate(problem.truths):
        wall, cpu = time.time(), cpu_seconds()
        if method == "calibrate":
            est, n = run_calibrate(problem, k, budget, args.workers)
        else:
            est, n = run_abc(problem, k, budget, args.workers, folder)
        walls.append(time.time() - wall), cpus.append(cpu_seconds() - cpu), spent.append(n)
        t = np.array([truth[n] for n in names])
        med, q05, q95 = (np.array(c) for c in zip(*est))
        err.append(np.abs(med / t - 1.0)), width.append((q95 - q05) / np.abs(t)), covered.append((q05 <= t) & (t <= q95))
    return {"problem": problem.name, "method": method, "budget": budget, "evaluations": float(np.mean(spent)),
            "wall_s": float(np.mean(walls)), "cpu_s": float(np.mean(cpus)),
            "error": dict(zip(names, np.mean(err, axis=0).tolist())),
            "width": dict(zip(names, np.mean(width, axis=0).tolist())),
            "mean_error": float(np.mean(err)), "max_error": float(np.max(err)), "coverage": float(np.mean(covered)), "pairs": int(np.size(covered))}


def drillstring_cost(condition: str, duration: float, runs: int) -> float:
    """CPU seconds of one drillstring evaluation of ``duration`` [s] (after the first, which builds the master)."""
    from orchestrator.calibration.evaluation import evaluate_one
    from orchestrator.calibration.rig import rig_model, rig_parameters
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    scenario = get_scenario(condition)
    parameters, _ = rig_parameters(scenario)
    model = rig_model(builtin_system(), scenario, parameters, duration)
    nominal = {p.name: p.prior.nominal for p in parameters}
    evaluate_one(model, nominal, SEED_BASE + SEED_OFFSET + 20)
    cpu = cpu_seconds()
    for r in range(runs):
        evaluate_one(model, nominal, SEED_BASE + SEED_OFFSET + 21 + r)
    return (cpu_seconds() - cpu) / runs


def print_table(rows: list) -> None:
    print(f"\n{'problem':16s} {'method':9s} {'budget':>6s} {'evals':>6s} {'wall s':>7s} {'CPU s':>7s}  "
          f"{'parameter':36s} {'|error|':>8s} {'90% width':>9s}  coverage")
    for r in rows:
        for j, name in enumerate(r["error"]):
            head = (f"{r['problem']:16s} {r['method']:9s} {r['budget']:6d} {r['evaluations']:6.0f} "
                    f"{r['wall_s']:7.1f} {r['cpu_s']:7.1f}" if j == 0 else " " * 56)
            tail = f"{100 * r['coverage']:4.0f} % of {r['pairs']}" if j == 0 else ""
            print(f"{head}  {name:36s} {100 * r['error'][name]:7.2g}% {100 * r['width'][name]:8.2g}%  {tail}")


#: The recovery test's target (issue 16): every parameter within 1 % of the truth.
RECOVERY = 0.01


def extrapolate(rows: list, cost: float, condition: str, n_parameters: int) -> None:
    """What the ABC budgets that matched calibrate on each motor problem, or met the recovery
    target, cost at the drillstring's measured price per evaluation."""
    print(f"\ndrillstring ({condition}): {cost:.2f} CPU-s per evaluation, {n_parameters} parameters "
          f"(the motor has 3: what ABC needs there is a lower bound)")
    for problem in sorted({r["problem"] for r in rows if r["problem"].startswith("motor")}):
        abc = sorted((r for r in rows if r["problem"] == problem and r["method"] == "abc-smc"),
                     key=lambda r: r["evaluations"])
        for c in (r for r in rows if r["problem"] == problem and r["method"] == "calibrate"):
            print(f"{problem}: calibrate spent {c['evaluations']:.0f} evaluations (mean |error| "
                  f"{100 * c['mean_error']:.2g} %, largest {100 * c['max_error']:.2g} %) = "
                  f"{c['evaluations'] * cost / 60:.1f} CPU-min at the drillstring's cost")
            for label, key, target in (("calibrate's mean |error|", "mean_error", c["mean_error"]),
                                       (f"the {100 * RECOVERY:.0f} % recovery target", "max_error", RECOVERY)):
                match = next((r for r in abc if r[key] <= target), None)
                if match is None and abc:
                    best = abc[-1]
                    print(f"  ABC-SMC did not reach {label} in {best['evaluations']:.0f} evaluations "
                          f"({100 * best[key]:.2g} %): more than {best['evaluations'] * cost / 3600:.1f} CPU-h "
                          f"at the drillstring's cost")
                elif match is not None:
                    print(f"  ABC-SMC reached {label} with {match['evaluations']:.0f} evaluations "
                          f"({100 * match[key]:.2g} %): {match['evaluations'] * cost / 3600:.1f} CPU-h at the "
                          f"drillstring's cost, {match['evaluations'] / c['evaluations']:.0f}x calibrate's")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--truths", type=int, default=3,
                        help="parameter sets drawn from the priors per motor problem (default 3; 0 skips the motor)")
    parser.add_argument("--budget", type=int, default=40, help="calibrate's evaluations on the motor (default 40)")
    parser.add_argument("--abc-budgets", default="40,400,4000",
                        help="ABC-SMC's evaluations on the motor, comma-separated (default 40,400,4000)")
    parser.add_argument("--noise", type=float, default=0.02,
                        help="relative standard deviation of motor-noisy's load torque (default 0.02; 0 skips it)")
    parser.add_argument("--workers", type=int, default=1,
                        help="local processes of both methods (default 1: a motor evaluation costs milliseconds)")
    parser.add_argument("--drillstring", default="", help="also calibrate this condition's drillstring recovery problem, e.g. SS-M")
    parser.add_argument("--ds-budget", type=int, default=240, help="each method's evaluations on the drillstring (default 240)")
    parser.add_argument("--duration", type=float, default=30.0, help="simulated time of a drillstring evaluation [s] (default 30)")
    parser.add_argument("--cost-runs", type=int, default=2,
                        help="drillstring evaluations timed for the per-evaluation cost (default 2; 0 skips the extrapolation)")
    parser.add_argument("--condition", default="SS-M", help="condition of the timed drillstring evaluations (default SS-M)")
    parser.add_argument("--out", type=Path, default=None, help="write the table as JSON here")
    args = parser.parse_args(argv)
    try:
        import pyabc  # noqa: F401
    except ImportError:
        print("bench_posterior_methods: pyabc is not installed; install the optional extra: pip install -e \".[abc]\"",
              file=sys.stderr)
        return 2
    import logging

    logging.getLogger("ABC").setLevel(logging.WARNING)  # pyabc logs every generation at INFO
    budgets = [int(b) for b in args.abc_budgets.split(",") if b]

    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-posterior-") as tmp:
        folder = Path(tmp)
        problems = []
        if args.truths:
            problems.append(motor_problem("motor", folder / "motor", 0.0, args.truths))
            if args.noise:
                problems.append(motor_problem("motor-noisy", folder / "motor-noisy", args.noise, args.truths))
        runs = [(p, "calibrate", args.budget) for p in problems] + [(p, "abc-smc", b) for p in problems for b in budgets]
        if args.drillstring:
            ds = drillstring_problem(args.drillstring, args.duration)
            runs += [(ds, "calibrate", args.ds_budget), (ds, "abc-smc", args.ds_budget)]
        for problem, method, budget in runs:
            rows.append(measure(problem, method, budget, args, folder))
            print(json.dumps(rows[-1]), flush=True)
    print_table(rows)
    if args.cost_runs:
        from orchestrator.calibration.rig import rig_parameters
        from orchestrator.experiments.scenarios import get_scenario

        cost = drillstring_cost(args.condition, args.duration, args.cost_runs)
        extrapolate(rows, cost, args.condition, len(rig_parameters(get_scenario(args.condition))[0]))
    if args.out:
        args.out.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
