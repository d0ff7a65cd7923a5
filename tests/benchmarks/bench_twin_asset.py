"""Benchmark of the twin against the asset (issue 16, "Twin against the asset"): emulated rigs on
unseen seeds, whose true bit-joint loads are kept, prognosed by the nominal twin and by the twin on
the calibrated rig.

Targets: on the calibrated rig, the std of Fz, Mz and the bending moment after the start-up (where
the channel is excited) and the equivalent stress on the critical plane within 10 % of those from
the rig's true loads; the remaining life within a factor of 2 of the true loads' life, by the same
fatigue model.

    python tests/benchmarks/bench_twin_asset.py --oracle --work WORK      # the ceiling: true parameters
    python tests/benchmarks/bench_twin_asset.py --work CAL_WORK           # calibrate's benchmark's cases

``--oracle`` calibrates each rig from its own ``drilltwin emulate --rig`` file
(:mod:`orchestrator.calibration.oracle`: its true operating point, shifted parameters, cam step and
segment count, with a 2 % spread); what remains is what the twin's machinery and its model form
allow, the ceiling for any calibration: the twin's run starts from its own initial state (the cam
phase and lateral offset no calibration determines), so it is another realisation of the rig's
motion. Without ``--oracle``, each case's ``WORK/CASE/calibration/`` is the one `drilltwin
calibrate` made from ``WORK/CASE/meas.csv`` (``tests/benchmarks/bench_calibration.py --work WORK``
keeps both, with the rig's ``loads.csv`` and ``rig.json``). The condition is the case's own (every
class was identified right in the issue's table), so no classifier is trained. The rig's true loads
are ``WORK/CASE/loads.csv``; its speed for the fatigue model is the measured one.

The calibrated twin is judged three ways: its run at the posterior medians (one initial state), and
its ensemble as ``drilltwin twin`` makes it (that run, ``--members`` posterior draws and an
attractor search of ``--states`` initial states at the medians, each from an initial state of its
own, run for their loads and surface statistics; :mod:`orchestrator.twin.attractors`): weighted by
how well each member's surface statistics match the rig's measurement, the load amplitudes
regression-adjusted to the measurement's statistics where the adjustment's guard finds it helps,
the fatigue run for the members holding 95 % of the weight on their loads scaled by their
adjustments ("weighted"); the same weights without the adjustment of the amplitudes ("kernel"; its
stress and life are the weighted ones'); weighted alike ("alike"; stress and life over the members
with a fatigue prognosis). An ensemble's figure is its weighted median; the table also says whether
the truth lies inside its 5-95 % interval (:func:`orchestrator.twin.attractors.ensemble_figures`).
Per case it prints the members searched, how many got a fatigue prognosis and the weight they hold,
the heaviest members, what the guard decided per amplitude, the parts of each interval, and the
CPU and wall time of the twin's part. A case's members are kept in ``WORK/CASE/figures_*.json``
(amplitudes, halves, load scales, stress and life, weights, scaled differences), so the readings
are recomputed from them without a run.

Errors are twin / truth - 1; the life ratio is twin / truth. A channel counts as excited when the
nominal stress amplitude it causes in the string (std of 4 Fz / (pi d^2), 16 Mz / (pi d^3),
32 M / (pi d^3) for the joint's string diameter d) is at least ``EXCITED`` of the largest of the
three on the rig: below that it does not matter to the fatigue, and its std is noise.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT)]

#: A channel whose stress amplitude is below this fraction of the largest is "not excited" (the issue's table).
EXCITED = 0.1
CASES = ("SS-M", "BB-M", "WH-L")
CHANNELS = ("Fz", "Mz", "bending")
#: The calibrated ensemble's readings: as the twin makes it, its weights alone, and weighted alike.
ENSEMBLES = ("weighted", "kernel", "alike")
#: What a kept case's figures hold: 2 with the members' halves and load scales (the fatigue of the
#: adjusted amplitudes); a case kept in another is redone.
FORMAT = 2


def amplitudes(loads, settle: float) -> dict:
    """Per channel: std after ``settle`` s (Fz [N], Mz and the bending moment |(Mx, My)| [N.m])."""
    late = loads[loads["time"] >= settle]
    series = {"Fz": late["Fz"], "Mz": late["Mz"], "bending": np.hypot(late["Mx"], late["My"])}
    return {k: float(np.std(v, ddof=1)) for k, v in series.items()}


def excited(truth: dict) -> dict:
    """Whether each channel of the rig's loads is excited, by the nominal stress amplitude it causes."""
    from fatigue.geometry import load_joint
    from orchestrator.twin.attractors import section_stresses

    per_load = section_stresses(load_joint()[0].string_diameter)
    stress = {k: per_load[k] * truth[k] for k in CHANNELS}
    top = max(stress.values())
    return {k: v >= EXCITED * top for k, v in stress.items()}


def life_job(loads, rotary_speed: float, settings) -> dict:
    from orchestrator.twin.twin import joint_life

    return joint_life(loads, rotary_speed, settings)


def rig_of(case: str, seed: int, duration: float, tries: int = 5):
    """The first emulated rig of ``case`` from ``seed`` on (seeds ``seed + 100 j``) whose downhole truth
    is ``case``, as (seed, measurement, run); None when ``tries`` seeds give none. A rig the twin is
    judged on must be in the condition it is prognosed in."""
    from orchestrator.experiments.emulate import emulate
    from orchestrator.experiments.scenarios import get_scenario

    for j in range(tries):
        measured, run = emulate(get_scenario(case), seed + 100 * j, duration)
        if run.label == case:
            return seed + 100 * j, measured, run
        print(f"{case} seed {seed + 100 * j}: the rig's truth is {run.label}, not {case}; next seed", flush=True)
    return None


def make_rig(case: str, seed: int, duration: float, folder: Path) -> bool:
    """``folder``'s rig files, as `drilltwin emulate --out meas.csv --loads loads.csv --rig rig.json` writes
    them (and calibrate's benchmark keeps them): an emulated rig of ``case`` whose truth is ``case``;
    False when :func:`rig_of` finds none."""
    from orchestrator.experiments.emulate import rig_parameters
    from orchestrator.experiments.io import write_tables

    found = rig_of(case, seed, duration)
    if found is None:
        return False
    seed, measured, run = found
    write_tables([(measured, folder / "meas.csv"), (run.loads, folder / "loads.csv")],
                 documents=[(rig_parameters(run.values), folder / "rig.json"), ({"seed": seed, "label": run.label},
                                                                               folder / "seed.json")])
    return True


def prognose_case(case: str, folder: Path, calibration, args) -> dict:
    """One case's figures: the rig's true loads and life (from ``folder``'s rig files), the nominal
    twin's, and the calibrated twin's ensemble as the twin makes it
    (:func:`orchestrator.twin.twin.calibrated_ensemble`: the run at the posterior medians,
    ``args.members`` posterior draws and an attractor search of ``args.states`` initial states,
    weighted by the members' surface statistics against the rig's measurement, the fatigue run for
    the members that carry the weight), and that ensemble weighted alike; with the CPU time."""
    import multiprocessing as mp
    import resource
    from concurrent.futures import ProcessPoolExecutor

    import pandas as pd

    from orchestrator.twin.attractors import FIGURES
    from orchestrator.twin.twin import (TwinSettings, _prognose, applicable, calibrated_ensemble, load_history,
                                        run_many)

    def cpu() -> float:
        return sum(resource.getrusage(who).ru_utime + resource.getrusage(who).ru_stime
                   for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))

    settings = TwinSettings(duration=args.duration, life_draws=args.members, attractor_states=args.states,
                            workers=args.workers)
    meas, true_loads = pd.read_csv(folder / "meas.csv"), pd.read_csv(folder / "loads.csv")
    speed = meas["rotary_speed"][meas["time"] >= settings.settle].mean()  # measured: what the asset's owner has
    nominal, nominal_record, _ = load_history(case, settings)
    t0, c0 = time.monotonic(), cpu()
    medians = applicable(calibration.values(), calibration.condition, case)
    identified, = run_many(case, [(_prognose, settings, medians)])
    ensemble, _ = calibrated_ensemble(calibration, case, settings, meas, identified)
    twin_cost = {"wall_s": time.monotonic() - t0, "cpu_s": cpu() - c0}
    truth = true_loads[true_loads["time"] >= settings.settle].reset_index(drop=True)
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=mp.get_context("spawn")) as pool:
        lives = list(pool.map(life_job, [truth, nominal], [float(speed), nominal_record["mean_rotary_speed"]],
                              [settings] * 2))
    keep = ("min_life_s", "min_life_hours", "equivalent_stress_Pa")
    members = ensemble["members"]
    return {"case": case, "rig_duration": float(true_loads["time"].iloc[-1]), "duration": args.duration,
            "members": args.members, "states": settings.attractor_states, "calibrated_in": calibration.condition,
            "nominal_label": nominal_record["label_by_truth"], "calibrated_label": identified["label_by_truth"],
            "member_labels": [m["label_by_truth"] for m in members],
            "truth": amplitudes(truth, 0.0), "nominal": amplitudes(nominal, 0.0),
            "calibrated": {k: identified[k] for k in CHANNELS},
            **{f"{w}_life": {k: lives[j][k] for k in keep} for j, w in enumerate(("truth", "nominal"))},
            "calibrated_life": {k: identified[k] for k in keep},
            "ensemble_members": [{k: m.get(k) for k in (*FIGURES, "halves", "load_scale", "seed", "kind")}
                                 for m in members],
            "format": FORMAT,
            "weighted": {k: v for k, v in ensemble.items() if k != "members"}, "twin_cost": twin_cost}


def readings(row: dict) -> dict:
    """``row`` with its ensemble's readings (:data:`ENSEMBLES`) computed from its members, weights
    and scaled differences, as the twin computes them (a kept row is read the same way)."""
    from orchestrator.twin.attractors import ensemble_figures

    members, e = row["ensemble_members"], row["weighted"]
    n = len(members)
    options = {"record_ratio": e["record_ratio"], "section": e["section"]}
    return {**row, "weighted": {**e, **ensemble_figures(members, e["weights"], e["differences"], **options)},
            "kernel": {**e, **ensemble_figures(members, e["weights"], **options)},
            "alike": {**e, **ensemble_figures(members, [1.0 / n] * n, **options), "effective_members": float(n)}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, required=True,
                    help="folder of the cases: WORK/CASE/{meas.csv, loads.csv, rig.json} (made with --oracle when "
                         "missing; calibrate's benchmark keeps them with WORK/CASE/calibration/); a case's figures "
                         "are kept there and not redone")
    ap.add_argument("--cases", nargs="+", default=list(CASES), help="conditions of the emulated rigs")
    ap.add_argument("--seed", type=int, default=5001,
                    help="with --oracle, first seed of the rigs made (no test or calibration set uses 5001+); "
                         "case k starts at seed + k")
    ap.add_argument("--rig-duration", type=float, default=30.0,
                    help="with --oracle, length of the rigs' runs made [s] (default 30, calibrate's)")
    ap.add_argument("--duration", type=float, default=10.0,
                    help="length of the twin's reconfigured runs [s] (default 10, the twin's own)")
    ap.add_argument("--oracle", action="store_true",
                    help="calibrate each rig from its true parameters (rig.json); else WORK/CASE/calibration/")
    ap.add_argument("--members", type=int, default=None,
                    help="posterior draws of the calibrated twin's ensemble, beside its run at the medians "
                         "(default: the twin's, TwinSettings.life_draws)")
    ap.add_argument("--states", type=int, default=None,
                    help="initial states of the attractor search at the posterior medians "
                         "(default: the twin's, TwinSettings.attractor_states)")
    ap.add_argument("--workers", type=int, default=2, help="processes for the runs and fatigue prognoses")
    args = ap.parse_args(argv)
    import json

    from orchestrator.twin.twin import TwinSettings

    if args.members is None:
        args.members = TwinSettings().life_draws
    if args.states is None:
        args.states = TwinSettings().attractor_states

    from orchestrator.calibration.oracle import oracle_calibration
    from orchestrator.calibration.result import read_calibration
    from orchestrator.experiments.emulate import read_rig
    from orchestrator.experiments.io import write_json

    how = "oracle" if args.oracle else "calibrated"
    rows = []
    t0 = time.monotonic()
    for k, case in enumerate(args.cases):
        folder = args.work / case
        if not (folder / "rig.json").exists():
            if not args.oracle:
                print(f"{case}: no {folder / 'rig.json'}, left out")
                continue
            if not make_rig(case, args.seed + k, args.rig_duration, folder):
                print(f"{case}: no emulated rig of five seeds is {case} by its downhole truth, left out")
                continue
        calibration = (oracle_calibration(read_rig(folder / "rig.json"), case) if args.oracle
                       else read_calibration(folder / "calibration"))
        done = folder / f"figures_{how}.json"
        row = json.loads(done.read_text()) if done.exists() else None
        if row is None or row["duration"] != args.duration or row.get("members") != args.members \
                or row.get("states") != args.states or row.get("format") != FORMAT:
            row = prognose_case(case, folder, calibration, args)
            write_json(row, done)
        rows.append(readings(row))
        print(f"[{time.monotonic() - t0:5.0f} s] {case} done", flush=True)
    print()
    print_table(rows, how)
    return 0


def _error(twin: float, truth: float) -> str:
    return f"{100 * (twin / truth - 1):+.0f} %"


def _ratio(twin: float, truth: float) -> str:
    r = twin / truth
    return f"{r:.3g}x" if np.isfinite(r) else "inf"


def _figures(row: dict, which: str) -> dict:
    """``which``'s value of each figure (Fz, Mz, bending std, equivalent stress, life), and its 5-95 %
    interval for an ensemble."""
    if which in ENSEMBLES:
        e = row[which]
        return {f: (e[k]["median"], e[k]["q05"], e[k]["q95"]) for f, k in
                zip((*CHANNELS, "stress", "life"), (*CHANNELS, "equivalent_stress_Pa", "min_life_s"))}
    life = row[f"{which}_life"]
    return {**{ch: (row[which][ch], None, None) for ch in CHANNELS},
            "stress": (life["equivalent_stress_Pa"], None, None), "life": (life["min_life_s"], None, None)}


def n_runs(row: dict) -> int:
    """Runs in a case's calibrated ensemble."""
    return len(row["ensemble_members"])


def print_table(rows: list, how: str) -> None:
    print("| emulated rig (unseen seed) | twin | axial force std | torque std | bending std | equivalent stress "
          "on the critical plane | remaining life (twin / truth) |")
    print("|---|---|---|---|---|---|---|")
    kinds = ("nominal", "calibrated", *ENSEMBLES)
    met = {k: [] for k in kinds}
    inside = {k: [] for k in ENSEMBLES}
    for row in rows:
        on = excited(row["truth"])
        truth = _figures(row, "truth")
        for which in kinds:
            if which not in row:
                continue
            figs, cells = _figures(row, which), []
            for f in (*CHANNELS, "stress", "life"):
                value, lo, hi = figs[f]
                true = truth[f][0]
                cell = _ratio(value, true) if f == "life" else _error(value, true)
                if lo is not None:
                    hit = lo <= true <= hi
                    cell += " (in 5-95 %)" if hit else " (truth outside 5-95 %)"
                if f in CHANNELS and not on[f]:
                    cells.append(f"(not excited: {cell})")
                    continue
                cells.append(cell)
                met[which].append(0.5 <= value / true <= 2.0 if f == "life" else abs(value / true - 1) <= 0.10)
                if lo is not None:
                    inside[which].append(hit)
            name = {"nominal": "nominal", "calibrated": f"{how} ({row['calibrated_in']}), run at the medians",
                    "weighted": f"{how}, {n_runs(row)} runs weighted by the surface statistics "
                                f"({row['weighted']['effective_members']:.1f} effective), amplitudes "
                                f"regression-adjusted",
                    "kernel": f"{how}, the same weights, no regression adjustment",
                    "alike": f"{how}, {n_runs(row)} runs weighted alike"}[which]
            print(f"| {row['case']} ({row['rig_duration']:g} s) | {name} | {' | '.join(cells)} |")
    print()
    for row in rows:
        print(f"{row['case']}: true life {row['truth_life']['min_life_hours']:.4g} h, equivalent stress "
              f"{row['truth_life']['equivalent_stress_Pa'] / 1e6:.4g} MPa; true std Fz {row['truth']['Fz']:.4g} N, "
              f"Mz {row['truth']['Mz']:.4g} N.m, bending {row['truth']['bending']:.4g} N.m")
        if "ensemble_members" in row:
            e, members = row["weighted"], row["ensemble_members"]
            heavy = sorted(range(len(members)), key=lambda i: -e["weights"][i])[: e["prognosed"]]
            print(f"  {n_runs(row)} runs (the medians' run, {e['draws']} posterior draws, {e['searched']} initial "
                  f"states searched at the medians), {e['effective_members']:.1f} effective; fatigue for "
                  f"{e['prognosed']} of them, holding {100 * e['prognosed_weight']:.1f} % of the weight; the twin's "
                  f"part {row['twin_cost']['cpu_s']:.0f} CPU-s, {row['twin_cost']['wall_s']:.0f} s wall")
            print("  heaviest members (kind, seed, weight, Fz std [N]): " + "; ".join(
                f"{members[i]['kind']} {members[i]['seed']} {e['weights'][i]:.2f} {members[i]['Fz']:.3g}" for i in heavy))
            print("  regression adjustment (shift of the log amplitude, its standard error): " + "; ".join(
                f"{c} {'applied' if e[c]['adjusted'] else 'declined'} ({e[c]['shift']:+.3f}, {e[c]['shift_se']:.3f})"
                if e[c]["shift"] is not None else f"{c} none" for c in CHANNELS))
            for f in (*CHANNELS, "equivalent_stress_Pa", "min_life_s"):
                if e[f]["sd"]:
                    print(f"  5-95 % of {f}: sd in log " + ", ".join(f"{k} {v:.3f}" for k, v in e[f]["sd"].items())
                          + (f" (life on stress slope {e[f]['slope']:.1f})" if "slope" in e[f] else ""))
    for which, ok in met.items():
        if ok:
            extra = (f"; the truth inside the 5-95 % interval in {sum(inside[which])} of {len(inside[which])}"
                     if which in inside else "")
            print(f"{which} twin: {sum(ok)} of {len(ok)} figures within target (10 % on amplitudes and stress, "
                  f"factor 2 on life){extra}")


if __name__ == "__main__":
    raise SystemExit(main())
