"""Real-time factor of the three-FMU co-simulation through fmpy, against the same physics run
monolithically in-process, and the convergence of the surface signals in the internal step.

    python tests/benchmarks/bench_fmu_realtime.py [--duration 20] [--step 1e-3]

Case: the 9-segment drillstring at about 100 rpm with wall contact active (the WH-M
scenario's forward whirl against the wall), stepped
through fmpy at a 1 ms communication step. Prints the real-time factors, the FMI overhead ratio,
the wall-contact duty (to show the contact really is active) and the RMS change when the internal
step is halved.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fmus.physics.drillstring import Drillstring
from orchestrator.cosim.master import SolverSettings
from orchestrator.experiments.monolithic import run_monolithic
from orchestrator.system.spec import builtin_master

SURFACE = [("motor", "i"), ("drillstring", "platform.a"), ("drillstring", "top.w"), ("drillstring", "top.a_lat")]
CONTACT = [("drillstring", f"segment[{j}].wall_force") for j in range(1, 10)]
def case(seed=0):
    """The WH-M scenario (forward whirl against a smooth wall, in contact most of the time) with
    the supply voltage lowered to about 100 rpm at the string top."""
    from orchestrator.experiments.scenarios import get_scenario

    values = get_scenario("WH-M").sample(seed)
    values["motor"]["v"] = 11.2
    return values


CASE = case()


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs of each, the best counts")
    ap.add_argument("--seeds", type=int, default=10,
                    help="runs (seeds of the scenario) for the convergence check: whirl against a wall is "
                         "sensitive to the last digit, so the internal step is judged on the mean over runs")
    args = ap.parse_args()
    rec = SURFACE + CONTACT

    # Both runs record the same signals at every 1 ms step (the co-simulation reads them through
    # fmi2GetReal, the monolithic run copies them out of the kernel's output vector). Wall and CPU
    # time of each (best of --repeat): CPU time is what the process used, wall time includes
    # waiting for a core on a shared machine.
    master = builtin_master(SolverSettings(step_size=args.step))
    master.run(0.01, values=CASE, record=rec)  # warm: extraction, numba caches, instantiation
    run_monolithic(CASE, 0.01, args.step, record=rec)
    wall, cpu = {"cosim": [], "mono": []}, {"cosim": [], "mono": []}
    for _ in range(args.repeat):  # interleaved, so that a change of load hits both alike
        for kind in ("cosim", "mono"):
            t0, c0 = time.perf_counter(), time.process_time()
            if kind == "cosim":
                cosim = master.run(args.duration, values=CASE, record=rec)
            else:
                mono = run_monolithic(CASE, args.duration, args.step, record=rec)
            wall[kind].append(time.perf_counter() - t0)
            cpu[kind].append(time.process_time() - c0)
    master.close()
    t_cosim, t_mono = min(wall["cosim"]), min(wall["mono"])
    c_cosim, c_mono = min(cpu["cosim"]), min(cpu["mono"])

    dt = Drillstring(CASE["drillstring"]).dt_max
    coarse_rms, fine_rms = [], []
    for seed in range(args.seeds):
        values = case(seed)
        step = Drillstring(values["drillstring"]).dt_max
        fine = {"motor": values["motor"], "drillstring": dict(values["drillstring"], max_step=step / 2)}
        a = run_monolithic(values, args.duration, args.step, record=SURFACE)
        b = run_monolithic(fine, args.duration, args.step, record=SURFACE)
        coarse_rms.append([rms(a[k][int(round(1.0 / args.step)):]) for k in SURFACE])
        fine_rms.append([rms(b[k][int(round(1.0 / args.step)):]) for k in SURFACE])
    coarse_rms, fine_rms = np.array(coarse_rms), np.array(fine_rms)

    skip = int(round(1.0 / args.step))  # leave out the first second (start-up from rest)
    contact = np.array([cosim[k][skip:] for k in CONTACT])
    duty = float(np.mean(contact.max(axis=0) > 0))
    print(f"case: 9 segments, mean rotary speed {np.mean(cosim[('drillstring', 'top.w')][skip:]) * 30 / np.pi:.1f} rpm, "
          f"wall contact in {100 * duty:.0f} % of the samples, internal step {dt * 1e6:.1f} us")
    print(f"three-FMU co-simulation through fmpy : {t_cosim:.2f} s wall ({c_cosim:.2f} s CPU) for {args.duration:g} s -> "
          f"real-time factor {args.duration / t_cosim:.1f}x")
    print(f"monolithic, in-process               : {t_mono:.2f} s wall ({c_mono:.2f} s CPU) -> real-time factor "
          f"{args.duration / t_mono:.1f}x")
    steps = args.duration / args.step
    print(f"FMI overhead ratio (co-sim / monolithic): {t_cosim / t_mono:.2f} wall, {c_cosim / c_mono:.2f} CPU "
          f"(the boundaries cost {1e6 * (c_cosim - c_mono) / steps:.1f} us CPU per step; target <= 1.3)")
    print("surface RMS     co-sim     monolithic  |co-sim - mono|")
    for k in SURFACE:
        a, b = rms(cosim[k][skip:]), rms(mono[k][skip:])
        print(f"{k[1]:<14} {a:10.5g} {b:12.5g}   {100 * abs(a - b) / b:9.2f} %")
    print(f"convergence in the internal step over {args.seeds} runs: mean RMS at dt and dt/2, the change of "
          "the mean, and the run-to-run spread of single-run changes")
    for j, k in enumerate(SURFACE):
        c, f = coarse_rms[:, j].mean(), fine_rms[:, j].mean()
        single = 100 * np.abs(fine_rms[:, j] - coarse_rms[:, j]) / coarse_rms[:, j]
        print(f"{k[1]:<14} {c:10.5g} {f:10.5g}   mean change {100 * abs(f - c) / c:6.2f} %   "
              f"single runs {single.min():.2f}..{single.max():.2f} %")


if __name__ == "__main__":
    main()
