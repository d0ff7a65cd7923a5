"""Co-simulation accuracy (issue 3, section 1): the three-FMU co-simulation against the same physics
run monolithically in one process, RMS of each surface signal, every scenario.

    python tests/benchmarks/bench_cosim_accuracy.py [--duration 5] [--seed 0] [--skip 1] [--method gauss-seidel]
                                                    [--half-step] [--sensitivity] [--seeds N]
                                                    [--determinacy N [--determinate-below PERCENT] [--out F.csv]]

Prints, per scenario and surface signal, the relative difference of the RMS values
|RMS(co-sim) - RMS(monolithic)| / RMS(monolithic) [%] over the run after ``--skip`` seconds (the
start-up from rest), and the worst over all scenarios. Target: <= 1 % for every entry.

``--half-step`` adds, per entry, the same difference between the monolithic run and the monolithic
run with the drillstring's internal step halved: how far the reference itself moves with its
discretisation.

``--sensitivity`` adds, per entry, how far the monolithic run moves when its supply voltage is
changed by 1e-7 of itself (1.2 uV in 12 V) and, separately, its initial lateral bow by 1e-7 of
itself (the larger of the two). Both are far below any interface error: an entry that moves by
about 1 % under them is decided by the trajectory's sensitivity (impacts, grazing wall contact,
stick-slip transitions), and no co-simulation short of a bit-identical replay of the monolithic
run can match its single-run RMS to 1 %.

``--seeds N`` compares instead, per scenario and signal, the mean RMS over seeds 0..N-1 of the
co-simulation with that of the monolithic run (signed relative difference), with a bootstrap 95 %
interval (runs resampled) of that difference (with ``--half-step``, a second row does the same for
the monolithic run at half its internal step: the reference's own ensemble spread), and the range of the single-run differences: the ensemble the
training sets are drawn from, and the comparison that stays meaningful for sensitive runs.

``--determinacy N`` applies the 1 % target to single runs where it can be decided: for seeds
0..N-1 of each scenario it measures, per signal, how well the monolithic run determines its own
RMS (the larger of its change at half its internal step and under the 1e-7 perturbation). An entry
is *determinate* when that change is below ``--determinate-below`` (default 0.5 %, half the
target): the reference is then a number to better than the tolerance, and the co-simulation must
match it within 1 %. The other entries are counted, not judged: their reference is not defined to
1 %. ``--out FILE.csv`` writes every entry (scenario, seed, signal, the three differences [%]).
"""

from __future__ import annotations

import argparse
import csv

import numpy as np

from fmus.errors import InputError
from fmus.signals import MEASUREMENTS
from orchestrator.cosim.master import SolverSettings
from orchestrator.experiments.monolithic import DETERMINATE_BELOW, PERTURBATION, at_half_step, perturbed, run_monolithic
from orchestrator.experiments.scenarios import get_scenario, library
from orchestrator.system.spec import builtin_master

SURFACE = [s.source for s in MEASUREMENTS]


def rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def scenarios(args) -> list:
    names = [n.strip() for n in args.scenarios.split(",") if n.strip()] or list(library())
    for n in names:
        get_scenario(n)  # an unknown name is refused with the library's list
    return names


def compare(master, values: dict, duration: float, step: float, skip: float, half_step: bool = False,
            sensitivity: bool = False, eps: float = PERTURBATION) -> dict:
    """{signal name: (RMS co-sim, RMS monolithic, relative difference[, relative difference of the
    monolithic run at half the internal step][, largest relative difference of the perturbed
    monolithic runs])} for one run."""
    cosim = master.run(duration, values=values, record=SURFACE)
    mono = run_monolithic(values, duration, step, record=SURFACE)
    k = int(round(skip / step))
    extra = []
    if half_step:
        extra.append([run_monolithic(at_half_step(values), duration, step, record=SURFACE)])
    if sensitivity:
        extra.append([run_monolithic(v, duration, step, record=SURFACE) for v in perturbed(values, eps)])
    out = {"half-step RMS": {}}
    for sig in MEASUREMENTS:
        a, b = rms(cosim[sig.source][k:]), rms(mono[sig.source][k:])
        out[sig.name] = (a, b, abs(a - b) / b) + tuple(
            max(abs(rms(r[sig.source][k:]) - b) / b for r in runs) for runs in extra)
        if half_step:
            out["half-step RMS"][sig.name] = rms(extra[0][0][sig.source][k:])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated time [s]")
    ap.add_argument("--seed", type=int, default=0, help="seed of each scenario's run-to-run variation")
    ap.add_argument("--skip", type=float, default=1.0, help="start-up left out of the RMS [s]")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--method", default="gauss-seidel", choices=("gauss-seidel", "jacobi"))
    ap.add_argument("--half-step", action="store_true",
                    help="also print the monolithic run against itself at half the internal step")
    ap.add_argument("--perturbation", type=float, default=PERTURBATION,
                    help="relative perturbation of --sensitivity and --determinacy (default %(default)g)")
    ap.add_argument("--sensitivity", action="store_true",
                    help="also print how far the monolithic run moves when its supply voltage or initial bow "
                         f"changes by {PERTURBATION:g} of itself")
    ap.add_argument("--scenarios", default="", help="comma-separated scenario names (default: every scenario)")
    ap.add_argument("--seeds", type=int, default=0,
                    help="compare mean RMS values over seeds 0..N-1 instead of one run per scenario")
    ap.add_argument("--determinacy", type=int, default=0, metavar="N",
                    help="judge single runs of seeds 0..N-1 wherever the monolithic reference determines its own RMS")
    ap.add_argument("--determinate-below", type=float, default=100 * DETERMINATE_BELOW, metavar="PERCENT",
                    help="largest change of the reference under its half step and the perturbation for an "
                         "entry to be judged (default %(default)g %%)")
    ap.add_argument("--out", default="", help="with --determinacy: CSV file of every entry")
    args = ap.parse_args()
    try:
        scenarios(args)
    except InputError as exc:
        ap.error(str(exc))  # one line and exit status 2
    names = [s.name for s in MEASUREMENTS]
    if args.seeds and args.determinacy:
        ap.error("--seeds and --determinacy are two different comparisons; give one")
    if args.seeds:
        return over_seeds(args, names)
    if args.determinacy:
        return determinacy(args, names)
    print(f"co-simulation ({args.method}, {args.step * 1e3:g} ms step) vs monolithic, {args.duration:g} s runs, "
          f"seed {args.seed}, RMS after {args.skip:g} s: relative difference [%]")
    if args.half_step:
        print("in brackets: monolithic vs monolithic at half the internal step [%] (the reference's own spread)")
    if args.sensitivity:
        print(f"in braces: monolithic vs monolithic with the supply voltage or the initial bow changed by "
              f"{args.perturbation:g} of itself [%] (the run's sensitivity)")
    width = 22 + 9 * args.half_step + 9 * args.sensitivity
    print(f"{'scenario':<9}" + "".join(f"{n:>{width}}" for n in names))
    worst = {n: (0.0, "") for n in names}
    with builtin_master(SolverSettings(step_size=args.step, method=args.method)) as master:
        for scen in scenarios(args):
            values = get_scenario(scen).sample(args.seed)
            res = compare(master, values, args.duration, args.step, args.skip, args.half_step, args.sensitivity,
                          args.perturbation)

            def cell(r):
                text = f"{100 * r[2]:.3f}"
                if args.half_step:
                    text += f" ({100 * r[3]:6.3f})"
                if args.sensitivity:
                    text += f" {{{100 * r[-1]:6.3f}}}"
                return f"{text:>{width}}"
            print(f"{scen:<9}" + "".join(cell(res[n]) for n in names), flush=True)
            for n in names:
                if res[n][2] > worst[n][0]:
                    worst[n] = (res[n][2], scen)
    print(f"{'worst':<9}" + "".join(f"{100 * worst[n][0]:16.3f} {worst[n][1]:>5}" for n in names))
    missed = [f"{n} ({worst[n][1]}, {100 * worst[n][0]:.2f} %)" for n in names if worst[n][0] > 0.01]
    print("target <= 1 %: " + ("met for every scenario and signal" if not missed else "missed: " + ", ".join(missed)))


def over_seeds(args, names) -> None:
    print(f"co-simulation ({args.method}, {args.step * 1e3:g} ms step) vs monolithic, {args.duration:g} s runs, "
          f"seeds 0..{args.seeds - 1}: mean RMS co-sim / mean RMS monolithic - 1 [%], "
          "its bootstrap 95 % interval (signed, runs resampled) and the largest single-run difference [%]")
    print(f"{'scenario':<9}" + "".join(f"{n:>34}" for n in names))
    rng = np.random.default_rng(0)
    worst = {n: (0.0, "") for n in names}
    means = []  # (scenario, signal, mean RMS co-sim / mean RMS monolithic - 1 [%])
    with builtin_master(SolverSettings(step_size=args.step, method=args.method)) as master:
        for scen in scenarios(args):
            runs = [compare(master, get_scenario(scen).sample(seed), args.duration, args.step, args.skip,
                            args.half_step) for seed in range(args.seeds)]
            pick = rng.integers(0, len(runs), size=(2000, len(runs)))
            rows = [("co-sim", 0)] + ([("mono dt/2", 1)] if args.half_step else [])
            for label, col in rows:
                cells = []
                for n in names:
                    b = np.array([r[n][1] for r in runs])
                    if col == 0:
                        a = np.array([r[n][0] for r in runs])
                    else:
                        a = np.array([r["half-step RMS"][n] for r in runs])
                    boot = 100 * (a[pick].mean(axis=1) / b[pick].mean(axis=1) - 1.0)
                    lo, hi = np.percentile(boot, [2.5, 97.5])
                    diff = 100 * (a.mean() / b.mean() - 1.0)
                    bound = max(abs(lo), abs(hi))
                    if col == 0:
                        means.append((scen, n, diff))
                        if bound > worst[n][0]:
                            worst[n] = (bound, scen)
                    cells.append(f"{diff:+6.2f} [{lo:+6.2f},{hi:+6.2f}] {np.max(100 * np.abs(a - b) / b):6.2f}")
                print(f"{scen if col == 0 else '  ' + label:<9}" + "".join(f"{c:>34}" for c in cells), flush=True)
    print("largest |end| of the 95 % interval: " + ", ".join(f"{n} {worst[n][0]:.2f} % ({worst[n][1]})" for n in names))
    missed = [f"{scen} {n} {diff:+.2f} %" for scen, n, diff in means if abs(diff) > 1.0]
    print(f"target: every {args.seeds}-seed mean within 1 %: " + ("met" if not missed else "missed on " + ", ".join(missed))
          + f" (largest {max(means, key=lambda m: abs(m[2]))[2]:+.2f} %)")


def determinacy(args, names) -> None:
    limit = args.determinate_below / 100
    print(f"co-simulation ({args.method}, {args.step * 1e3:g} ms step) vs monolithic, {args.duration:g} s runs, "
          f"seeds 0..{args.determinacy - 1}, RMS after {args.skip:g} s. An entry (run, signal) is determinate when "
          f"the monolithic run moves by less than {args.determinate_below:g} % at half its internal step and under "
          f"a {args.perturbation:g} perturbation; the target (<= 1 %) is judged on those.")
    print(f"{'scenario':<9}{'entries':>9}{'determinate':>13}{'of them <= 1 %':>16}{'largest [%]':>13}"
          f"{'others <= 1 %':>15}")
    rows, total = [], [0, 0, 0, 0, 0]
    worst = (0.0, "")
    with builtin_master(SolverSettings(step_size=args.step, method=args.method)) as master:
        for scen in scenarios(args):
            count = [0, 0, 0, 0, 0]  # entries, determinate, determinate within 1 %, others, others within 1 %
            largest = 0.0
            for seed in range(args.determinacy):
                res = compare(master, get_scenario(scen).sample(seed), args.duration, args.step, args.skip,
                              half_step=True, sensitivity=True, eps=args.perturbation)
                for n in names:
                    diff, half, moved = res[n][2:]
                    rows.append((scen, seed, n, 100 * diff, 100 * half, 100 * moved))
                    count[0] += 1
                    if max(half, moved) < limit:
                        count[1] += 1
                        count[2] += diff <= 0.01
                        largest = max(largest, diff)
                        if diff > worst[0]:
                            worst = (diff, f"{scen} seed {seed} {n}")
                    else:
                        count[3] += 1
                        count[4] += diff <= 0.01
            total = [t + c for t, c in zip(total, count)]
            print(f"{scen:<9}{count[0]:>9}{count[1]:>13}{count[2]:>16}{100 * largest:>13.3f}"
                  f"{f'{count[4]} of {count[3]}':>15}", flush=True)
    print(f"{'all':<9}{total[0]:>9}{total[1]:>13}{total[2]:>16}{100 * worst[0]:>13.3f}"
          f"{f'{total[4]} of {total[3]}':>15}")
    if args.out:
        with open(args.out, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["scenario", "seed", "signal", "cosim_difference_pct", "half_step_difference_pct",
                        "perturbed_difference_pct"])
            w.writerows((s, k, n, f"{a:.6g}", f"{b:.6g}", f"{c:.6g}") for s, k, n, a, b, c in rows)
    missed = total[1] - total[2]
    print(f"target <= 1 % on the {total[1]} determinate entries: "
          + ("met" if not missed else f"missed on {missed}") + f" (largest {100 * worst[0]:.3f} %, {worst[1]})")


if __name__ == "__main__":
    main()
