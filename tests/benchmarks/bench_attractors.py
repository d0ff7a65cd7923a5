"""Coexisting attractors of an emulated rig (issue 16, "Twin against the asset"): does the surface
measurement tell which one the rig is on?

The rig's true parameters (its ``rig.json``, as the oracle calibration takes them) are run from
``--states`` initial states (the scenario's seed draws the cam phase and the lateral offset, the
values no calibration estimates). For each run: the 20 calibration statistics of its four surface
channels (:mod:`orchestrator.calibration.statistics`) over the whole record and over its two halves,
the bit-joint load stds and the equivalent stress on the critical plane.

Printed per statistic:

* ``r(Fz)``, ``r(stress)``: its correlation with the Fz std and the equivalent stress across states;
* ``halves r``: the correlation of its first half's value with its second's across states: a
  statistic the attractor sets persists from one half to the other, chaos noise does not;
* ``spread/noise``: its spread across states over its within-record noise (the half-to-half
  difference, scaled to the whole record's length), beyond 1 where the states differ by more
  than the record's own noise.

Then the leave-one-out test of attractor selection: each state's Fz std and stress predicted from
the others, weighted by :func:`orchestrator.twin.attractors.member_weights` on its statistics, against
the unweighted ensemble's median; and where the rig's own measurement (``meas.csv``) falls.

    python tests/benchmarks/bench_attractors.py --rig /tmp/t16/bench_oracle/SS-M --case SS-M --states 16
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT)]


def member(case: str, rig_dir: str, seed: int, duration: float, fatigue: bool = True, own: bool = False) -> dict:
    """One initial state's run at the rig's true parameters: statistics, halves, loads and (with
    ``fatigue``) stress and life (a worker's job). ``own`` runs the rig's own initial state (its
    rig.json's cam phase and lateral offset) instead of ``seed``'s."""
    from orchestrator.calibration.oracle import INITIAL_STATE, oracle_calibration
    from orchestrator.calibration.statistics import DrillstringStatistics
    from orchestrator.experiments.emulate import read_rig
    from orchestrator.experiments.run import run_scenario
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.twin.twin import TwinSettings, joint_life

    scenario = get_scenario(case)
    rig = read_rig(Path(rig_dir) / "rig.json")
    values = oracle_calibration(rig, case).values()
    if own:
        for name in INITIAL_STATE:
            comp, _, param = name.partition(".")
            values.setdefault(comp, {})[param] = rig[name]
    run = run_scenario(scenario, seed, duration, overrides=values)
    meas, settle = run.measurements, scenario.settle
    t = meas["time"].to_numpy()
    middle = settle + 0.5 * (duration - settle)
    # The halves start a hundredth of a second early so that each spans the statistics' minimum.
    halves = [DrillstringStatistics(0.0)(meas[(t >= a - 0.01) & (t <= b)].reset_index(drop=True))
              for a, b in ((settle, middle), (middle, duration))]
    loads = run.loads[run.loads["time"] >= settle].reset_index(drop=True)
    life = (joint_life(loads, float(meas["rotary_speed"][t >= settle].mean()), TwinSettings(duration=duration))
            if fatigue else {"equivalent_stress_Pa": None, "min_life_s": None})
    return {"seed": seed, "label": run.label, "statistics": DrillstringStatistics(settle)(meas), "halves": halves,
            "amplitudes": amplitudes(loads), "equivalent_stress_Pa": life["equivalent_stress_Pa"],
            "min_life_s": life["min_life_s"]}


def amplitudes(loads) -> dict:
    """Std of Fz [N], Mz [N.m] and the bending moment |(Mx, My)| [N.m]."""
    return {"Fz": float(np.std(loads["Fz"], ddof=1)), "Mz": float(np.std(loads["Mz"], ddof=1)),
            "bending": float(np.std(np.hypot(loads["Mx"], loads["My"]), ddof=1))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rig", type=Path, required=True, help="folder with the rig's rig.json, meas.csv and loads.csv")
    ap.add_argument("--case", required=True, help="condition the rig was emulated in")
    ap.add_argument("--states", type=int, default=16, help="initial states run (seeds 0..N-1)")
    ap.add_argument("--duration", type=float, default=12.0, help="length of each run [s] (the rig's, default 12)")
    ap.add_argument("--no-fatigue", action="store_true",
                    help="loads and statistics only (about 1.4 CPU-s a 12 s run): no stress or life per state")
    ap.add_argument("--workers", type=int, default=2, help="local processes")
    ap.add_argument("--out", type=Path, default=None,
                    help="JSON of the members (default RIG/attractors.json); reused when it has the states asked")
    args = ap.parse_args(argv)
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    import pandas as pd

    from orchestrator.calibration.statistics import DrillstringStatistics, STATISTICS
    from orchestrator.experiments.io import write_json
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.twin.attractors import ensemble_prognosis, member_weights, weighted_quantiles

    fatigue = not args.no_fatigue
    out = args.out or args.rig / "attractors.json"
    doc = json.loads(out.read_text()) if out.exists() else None
    if doc is None or len(doc["members"]) < args.states or doc["duration"] != args.duration \
            or (fatigue and not doc.get("fatigue", True)):
        n = args.states
        with ProcessPoolExecutor(max_workers=args.workers, mp_context=mp.get_context("spawn")) as pool:
            own = pool.submit(member, args.case, str(args.rig), 0, args.duration, fatigue, True)
            members = list(pool.map(member, [args.case] * n, [str(args.rig)] * n, range(n), [args.duration] * n,
                                    [fatigue] * n))
            doc = {"case": args.case, "duration": args.duration, "fatigue": fatigue, "members": members,
                   "own": own.result()}
        write_json(doc, out)
    members = doc["members"][: args.states]
    fatigue = all(m["equivalent_stress_Pa"] is not None for m in members)
    names = [s.name for s in STATISTICS]
    y = np.array([[m["statistics"][s] for s in names] for m in members])
    h1 = np.array([[m["halves"][0][s] for s in names] for m in members])
    h2 = np.array([[m["halves"][1][s] for s in names] for m in members])
    fz = np.array([m["amplitudes"]["Fz"] for m in members])
    stress = np.array([m["equivalent_stress_Pa"] or np.nan for m in members], float) / 1e6
    # A half's noise is sqrt(2) times the whole record's (half the length); the difference of two halves sqrt(2) again.
    noise = np.sqrt(np.mean((h1 - h2) ** 2, axis=0) / 2) / np.sqrt(2)
    spread = y.std(axis=0, ddof=1)
    print(f"{args.case}: {len(members)} initial states at the rig's true parameters, {args.duration:g} s runs")
    print("| seed | label | Fz std [N] | Mz std [N.m] | equivalent stress [MPa] |")
    print("|---|---|---|---|---|")
    for m, s in zip(members, stress):
        print(f"| {m['seed']} | {m['label']} | {m['amplitudes']['Fz']:.3g} | {m['amplitudes']['Mz']:.3g} | {s:.3g} |")
    print()
    print("| statistic | r(Fz) | r(stress) | halves r | spread/noise |")
    print("|---|---|---|---|---|")

    def r(a, b):
        return float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 0 else float("nan")

    for j, s in enumerate(names):
        print(f"| {s} | {r(y[:, j], fz):+.2f} | {r(y[:, j], stress):+.2f} | {r(h1[:, j], h2[:, j]):+.2f} | "
              f"{spread[j] / noise[j]:.2f} |")
    print(f"Fz std over the states [N]: quantiles 5/25/50/75/95 % "
          f"{np.round(np.quantile(fz, [0.05, 0.25, 0.5, 0.75, 0.95]), 2).tolist()}")
    # leave-one-out: weight the others by their statistics' distance to the held-out state's
    scale = np.sqrt(spread**2 + np.array([max(s.floor, s.relative * abs(v)) for s, v in zip(STATISTICS,
                                                                                           np.median(y, 0))]) ** 2)
    keys = ("Fz", "stress") if fatigue else ("Fz",)
    err_w, err_u, err_a = ({k: [] for k in keys} for _ in range(3))
    figures = [{"surface_statistics": m["statistics"], **m["amplitudes"],
                "equivalent_stress_Pa": m["equivalent_stress_Pa"] or 1.0, "min_life_s": m["min_life_s"] or 1.0}
               for m in members]
    for i in range(len(members)):
        rest = [k for k in range(len(members)) if k != i]
        w = member_weights(y[rest], y[i], scale)
        adjusted = ensemble_prognosis([figures[k] for k in rest], members[i]["statistics"],
                                      dict(zip(names, scale)))
        for key, v in (("Fz", fz), ("stress", stress))[: len(keys)]:
            err_w[key].append(weighted_quantiles(v[rest], w, [0.5])[0] / v[i] - 1)
            err_u[key].append(np.median(v[rest]) / v[i] - 1)
        err_a["Fz"].append(adjusted["Fz"]["median"] / fz[i] - 1)

    def rms(e):
        return f"{100 * np.sqrt(np.mean(np.square(e))):.1f} %" if e else "n/a"

    for key in keys:
        print(f"leave-one-out {key}: rms error weighted {rms(err_w[key])}, unweighted {rms(err_u[key])}"
              + (f", weighted and regression-adjusted {rms(err_a[key])}" if key == "Fz" else ""))
    rig_dir = args.rig
    if (rig_dir / "meas.csv").exists():
        settle = get_scenario(args.case).settle
        meas = pd.read_csv(rig_dir / "meas.csv")
        obs = DrillstringStatistics(settle)(meas)
        y_obs = np.array([obs[s] for s in names])
        true_loads = pd.read_csv(rig_dir / "loads.csv")
        truth = amplitudes(true_loads[true_loads["time"] >= settle])
        w = member_weights(y, y_obs, scale)
        d = np.sqrt(np.mean(((y - y_obs) / scale) ** 2, axis=1))
        adjusted = ensemble_prognosis(figures, obs, dict(zip(names, scale)))
        near = np.abs(fz / truth["Fz"] - 1) <= 0.1
        print(f"rig: true Fz std {truth['Fz']:.3g} N; {int(near.sum())} of {len(fz)} states within 10 % of it "
              f"(seeds {np.flatnonzero(near).tolist()}); members' rms distance to its statistics "
              f"{np.round(np.sort(d), 2)[:10].tolist()}...; weighted median Fz {weighted_quantiles(fz, w, [0.5])[0]:.3g} N, "
              f"regression-adjusted {adjusted['Fz']['median']:.3g} N, unweighted {np.median(fz):.3g} N; "
              f"effective members {1 / np.sum(w ** 2):.1f}")
        if "own" in doc:
            own = doc["own"]["amplitudes"]
            print(f"rig's own initial state (its cam phase and lateral offset) at its true parameters: Fz std "
                  f"{own['Fz']:.6g} N over {args.duration:g} s against the rig's {amplitudes(true_loads[(true_loads['time'] >= settle) & (true_loads['time'] <= args.duration)])['Fz']:.6g} N "
                  "over the same span (the emulator's other draws, the DAQ's gain, offset and noise, do not feed back)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
