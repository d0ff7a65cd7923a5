"""What limits the recovery test: where each identifiable parameter's posterior width comes from.

The recovery test (``bench_calibration.py --recovery``) asks identifiable parameters within 1 %.
This benchmark takes a recovery case that ``bench_calibration.py --work DIR`` kept (its
``meas.csv`` and true ``rig.json``), calibrates it again (its evaluations are cache hits) and
simulates the truth on ``--seeds`` more seeds.  From the last round's surrogate ``f`` (on ``u``,
the parameters scaled over their priors) and its Jacobian ``J`` at the truth it prints, per
identifiable parameter, the posterior standard deviation the linearised model gives, in % of the
true value:

* **alone**: every other parameter fixed at its truth, under the calibration's scales (statistic
  floors, chaos spread at nominal, surrogate residual, in quadrature); then under the chaos spread
  at the truth alone (a perfect surrogate, no floors), chaos and floors, chaos and the surrogate's
  residual: which of the three sets the width;
* **with one other free**: the parameter whose joint freedom widens it most (a pair acting through
  a product shares a ridge that only the prior's walls cut);
* **bias**: the shift of its estimate the surrogate's error at the truth causes (``f(u_true)`` against
  the mean of the truth's simulations), alone, and the shift the measurement's own chaos draw causes.

The recovery case is simulated with no acquisition chain, and calibrated so (``--acquisition none``,
as ``bench_calibration.py`` does); ``--acquisition daq`` shows what the DAQ chain's floors cost it.

    python tests/benchmarks/bench_recovery_width.py --work /tmp/bench-cal/WH-L-recovery --case WH-L
        [--seed 916100] [--seeds 10] [--workers 2] [--acquisition none]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd


def jacobian(surrogate, u: np.ndarray, eps: float = 1e-3) -> np.ndarray:
    """d f / d u at ``u``, shape (n_statistics, n_parameters), by central differences."""
    steps = eps * np.eye(len(u))
    return np.array([(surrogate.predict(u + e)[0] - surrogate.predict(u - e)[0]) / (2 * eps) for e in steps]).T


def sd_alone(J: np.ndarray, sigma: np.ndarray, i: int, free=()) -> float:
    """Linearised posterior sd of ``u[i]`` with ``free`` others released, the rest fixed."""
    cols = [i, *free]
    Jn = J[:, cols] / sigma[:, None]
    return float(np.sqrt(np.linalg.pinv(Jn.T @ Jn)[0, 0]))


def shift_alone(J: np.ndarray, sigma: np.ndarray, i: int, error: np.ndarray) -> float:
    """Linearised shift of ``u[i]`` (others fixed) an error ``error`` of the statistics causes."""
    w = J[:, i] / sigma**2
    return float(w @ error / (w @ J[:, i]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, required=True, help="a recovery case's folder from bench_calibration.py --work")
    parser.add_argument("--case", default="WH-L", help="its condition (default WH-L)")
    parser.add_argument("--seed", type=int, default=916_100, help="its seed in bench_calibration.py (default 916100)")
    parser.add_argument("--duration", type=float, default=30.0, help="measurement length [s] (default 30)")
    parser.add_argument("--seeds", type=int, default=10, help="simulations of the truth (default 10)")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    parser.add_argument("--acquisition", default="none", help="the chain the calibration assumes: none (default) or daq")
    args = parser.parse_args(argv)

    from orchestrator.calibration.evaluation import Evaluator, default_cache
    from orchestrator.calibration.rig import calibrate_rig, rig_model, rig_parameters
    from orchestrator.calibration.statistics import statistics_table
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    scenario = get_scenario(args.case)
    table = pd.read_csv(args.work / "meas.csv")
    truth = json.loads((args.work / "rig.json").read_text())
    cal, study, _ = calibrate_rig(table, scenario, builtin_system(), None, duration=args.duration,
                                  workers=args.workers, seed=args.seed, acquisition=args.acquisition)
    params, _ = rig_parameters(scenario)
    names = [p.name for p in params]
    model = rig_model(builtin_system(), scenario, params, args.duration, acquisition=args.acquisition)
    with Evaluator(model, cache=default_cache(), workers=args.workers) as ev:
        at_truth = ev([truth] * args.seeds, list(range(3_000_000, 3_000_000 + args.seeds)))
    table_floors = statistics_table(args.acquisition)
    stats = [s.name for s in table_floors]
    sims = at_truth[stats].to_numpy(float)
    mean, chaos = sims.mean(axis=0), np.maximum(sims.std(axis=0, ddof=1), 1e-12)
    floor = np.array([max(s.floor, s.relative * abs(m)) for s, m in zip(table_floors, mean)])

    lo = np.array([p.prior.low for p in params])
    hi = np.array([p.prior.high for p in params])
    u_true = (np.array([truth[n] for n in names]) - lo) / (hi - lo)
    surrogate, sigma, observed = study["surrogate"], study["sigma"], study["observed"]
    J = jacobian(surrogate, u_true)
    residual = surrogate.residual_
    variants = {"calibration's scales": sigma, "chaos at truth": chaos,
                "chaos + floors": np.hypot(chaos, floor), "chaos + residual": np.hypot(chaos, residual)}
    bias = surrogate.predict(u_true)[0] - mean

    print(f"{args.case} recovery: posterior sd of each identifiable parameter in % of its truth (linearised at the truth)")
    for e in cal.estimates:
        if not e.identifiable:
            continue
        i = names.index(e.name)
        to_pct = 100 * (hi[i] - lo[i]) / abs(truth[e.name])
        alone = {k: to_pct * sd_alone(J, s, i) for k, s in variants.items()}
        pairs = sorted(((to_pct * sd_alone(J, sigma, i, (k,)), names[k]) for k in range(len(names)) if k != i),
                       reverse=True)[:2]
        error = 100 * (e.median / truth[e.name] - 1)
        half = 50 * (e.q95 - e.q05) / abs(e.median)
        print(f"\n{e.name}: error {error:+.2f} %, 90 % half-width {half:.2f} %")
        print("  alone: " + ", ".join(f"{k} {v:.2f}" for k, v in alone.items()))
        print("  with one other free (calibration's scales): " + ", ".join(f"{n} {v:.2f}" for v, n in pairs))
        print(f"  shift alone from the surrogate's error at the truth {to_pct * shift_alone(J, sigma, i, bias):+.2f} %, "
              f"from the measurement's chaos draw {to_pct * shift_alone(J, sigma, i, observed - mean):+.2f} %")
        main_stats = np.argsort(-np.abs(J[:, i] / sigma))[:4]
        for j in main_stats:
            print(f"    {stats[j]:20s} dJ/sigma {J[j, i] / sigma[j]:+7.2f} per prior range | sigma {sigma[j]:.2e} = floor "
                  f"{floor[j]:.2e}, scale {study['scale'][j]:.2e} (nominal chaos with floor), residual {residual[j]:.2e} | chaos at truth "
                  f"{chaos[j]:.2e} | surrogate error at truth {bias[j]:+.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
