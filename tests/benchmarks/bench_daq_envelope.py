"""Acceptance of issue 14: classification across the declared acquisition envelope.

    python tests/benchmarks/bench_daq_envelope.py --train TRAIN --eval EVAL [EVAL2 ...] --emulated EMU [EMU2 ...] --work WORK

``TRAIN`` is a training set (``drilltwin dataset --runs-per-class 20 --duration 22
--model-variation 0.15 --fill``), ``EVAL`` sets on seeds no test or calibration uses (``--first-seed
900 --runs-per-class 3 --duration 22``, and to decide the targets ``--first-seed 903 --runs-per-class 6``),
``EMU`` emulated sets (``--emulate --first-seed 950 --runs-per-class 3``, then ``--first-seed 953
--runs-per-class 6``).  Several sets are scored as one (their runs numbered in turn, so the first
set's runs keep their chains), the first set's figures printed beside.
The bank is trained as ``drilltwin train`` trains it by default (chains drawn across
``classifiers/daq_envelope.toml``; with ``--calibration CAL``, an emulated set on seeds 700-702, its
posteriors fitted there as ``--calibration-data`` does) unless ``WORK/model`` exists.  Printed, with their targets,
every figure with the 5-95 % spread of its bootstrap over the evaluation runs (windows of one run share
its physics; 30 runs know an ECE to a few hundredths), and at the end the decision on each target: the point
estimate against it, "sure" when the whole interval lies on the same side:

* every ``EVAL`` run recorded through ``--chains`` chains drawn at random across the envelope
  (seeds ``[CHAIN_SEED, run, k]``, used nowhere else), one 20 s window each after the 2 s start-up:
  ten-class accuracy (>= 0.90), mechanism (>= 0.97), ECE (<= 0.05), UNKNOWN share; with four
  channels and with the paper's three (no lateral accelerometer);
* the emulator sets scored as ``drilltwin evaluate`` scores them (>= 0.94 ten-class);
* sensor-fault windows flagged on the chain-recorded set (>= 0.95), per kind;
* out of the envelope: each channel in turn with white noise of 10 times the envelope's upper end:
  the share answered UNKNOWN with that channel named, and any confident (p > 0.5) wrong class;
* classifying one 20 s window (median of 30, <= 50 ms) and the training time (<= 180 s for 200 runs);
* chains the features were not designed around (the independent check): noise added before the
  anti-alias filter, a Chebyshev type-I anti-alias filter with 1 dB ripple, a quadratic
  accelerometer nonlinearity (1 % of a +-50 g full scale), and 1/f current noise.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import cheby1, sosfilt

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT)]

from classifiers.calibration import expected_calibration_error  # noqa: E402
from classifiers.daq import DAQSettings, acquire  # noqa: E402
from classifiers.evaluation import ece_spread, evaluate_bank, run_spread  # noqa: E402
from classifiers.hmm_bank import HMMBank  # noqa: E402
from classifiers.labels import UNKNOWN, mechanism_of  # noqa: E402
from classifiers.measurements import CHANNELS, check_measurements, drop_settle, read_manifest, read_measurements  # noqa: E402

#: Seed of the benchmark's chains; no test, training or calibration draws from it.
CHAIN_SEED = 1414


def _cpu_s() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _score(bank: HMMBank, tables: list[tuple[str, pd.DataFrame, int]], absent: tuple[str, ...] = (),
           first: int | None = None) -> dict:
    """Figures of the windows of ``(label, table, run)`` triples; ``run`` (the source run's index)
    groups the windows the run bootstrap draws together.  With ``first``, the same figures of the
    runs numbered below it (the set the benchmark had before it was enlarged) under ``"first"``."""
    true, answer, best, confidence, reasons, runs = [], [], [], [], [], []
    for label, table, run in tables:
        result = bank.classify_frame(table.assign(**{c: np.nan for c in absent}), hop_s=bank.window_s)
        for i in range(len(result.labels)):
            runs.append(run)
            true.append(label)
            answer.append(result.labels[i])
            best.append(result.best[i])
            confidence.append(float(result.posterior[i].max()))
            reasons.append(result.reasons[i])
    windows = {"true": np.array(true, dtype=object), "answer": np.array(answer, dtype=object),
               "best": np.array(best, dtype=object), "confidence": np.array(confidence), "run": np.array(runs)}
    figures = _figures(windows)
    figures["reasons"] = reasons
    if first is not None and np.any(windows["run"] >= first):
        figures["first"] = _figures({k: v[windows["run"] < first] for k, v in windows.items()})
    return figures


def _figures(w: dict) -> dict:
    """Accuracy, mechanism accuracy and ECE of windows ``w`` (arrays by window), each with the 5-95 %
    spread of its bootstrap over the runs: windows of one run share its physics."""
    right = w["answer"] == w["true"]
    mechanism = np.array([mechanism_of(a) == mechanism_of(t) for a, t in zip(w["answer"], w["true"])])
    best_right = w["best"] == w["true"]
    return {
        "windows": int(len(right)),
        "runs": int(len(np.unique(w["run"]))),
        "accuracy": float(np.mean(right)),
        "accuracy_bootstrap": run_spread(lambda pick: np.mean(right[pick]), w["run"], seed=CHAIN_SEED),
        "mechanism_accuracy": float(np.mean(mechanism)),
        "mechanism_bootstrap": run_spread(lambda pick: np.mean(mechanism[pick]), w["run"], seed=CHAIN_SEED),
        "ece": expected_calibration_error(w["confidence"], best_right),
        "ece_bootstrap": ece_spread(w["confidence"], best_right, w["run"], seed=CHAIN_SEED),
        "unknown": float(np.mean(w["answer"] == UNKNOWN)),
        "confident_wrong": int(np.sum((w["answer"] != UNKNOWN) & ~right & (w["confidence"] > 0.5))),
        "wrong": sorted({f"{t}->{a}" for t, a in zip(w["true"], w["answer"]) if t != a}),
    }


def _interval(s: dict, key: str) -> str:
    spread = s[f"{key}_bootstrap"]
    return f"{s[key]:.3f} ({spread['p5']:.3f}-{spread['p95']:.3f})"


#: The issue's targets: figure, ``>=`` or ``<=``, bound.
TARGETS = {"accuracy": (">=", 0.90), "mechanism": (">=", 0.97), "ece": ("<=", 0.05)}


def _verdict(s: dict, key: str, target: tuple[str, float]) -> str:
    """Decided on the point estimate; the run-bootstrap interval says how sure: ``sure`` when all of
    it lies on the estimate's side of the target, ``unsure`` when it straddles the target."""
    sense, bound = target
    value, spread = s[key if key != "mechanism" else "mechanism_accuracy"], s[f"{key}_bootstrap"]
    met = value >= bound if sense == ">=" else value <= bound
    inside = [p >= bound if sense == ">=" else p <= bound for p in (spread["p5"], spread["p95"])]
    return f"{'met' if met else 'NOT met'} ({'sure' if inside[0] == inside[1] else 'unsure'})"


def _print(name: str, s: dict) -> None:
    mech = dict(s, mechanism=s["mechanism_accuracy"])
    print(f"  {name:<44} accuracy {_interval(s, 'accuracy')}, mechanism {_interval(mech, 'mechanism')}, "
          f"ECE {_interval(s, 'ece')} [run bootstrap 5-95 %], UNKNOWN {s['unknown']:.3f} "
          f"({s['runs']} runs, {s['windows']} windows)" + (f"; wrong: {', '.join(s['wrong'][:8])}" if s["wrong"] else ""),
          flush=True)
    if "first" in s:
        f = dict(s["first"], mechanism=s["first"]["mechanism_accuracy"])
        print(f"  {'  of which the first set':<44} accuracy {_interval(f, 'accuracy')}, mechanism {_interval(f, 'mechanism')}, "
              f"ECE {_interval(f, 'ece')} ({f['runs']} runs)", flush=True)


def _decide(name: str, s: dict, targets: dict) -> None:
    print(f"  {name}: " + "; ".join(f"{key} {_verdict(s, key, t)}" for key, t in targets.items()), flush=True)


def _ideal(eval_dirs: list[Path]) -> list[tuple[str, pd.DataFrame, float, int]]:
    """``(label, table, settle, index)`` of every run of the sets in turn, numbered across them."""
    runs = pd.concat([read_manifest(d) for d in eval_dirs], ignore_index=True)
    return [(r.label, read_measurements(r.path), float(r.settle), i) for i, r in enumerate(runs.itertuples())]


def _recorded(bank: HMMBank, ideal, chains: int) -> list[tuple[str, pd.DataFrame, int]]:
    out = []
    for label, table, settle, i in ideal:
        for k in range(chains):
            rng = np.random.default_rng([CHAIN_SEED, i, k])
            out.append((label, drop_settle(check_measurements(bank.envelope_.record(table, rng)), settle), i))
    return out


def _noise_before_filter(table: pd.DataFrame, rng: np.random.Generator, bank: HMMBank) -> pd.DataFrame:
    """Sensor noise at the envelope's upper end added before a 4th-order anti-alias filter at 0.35 of a
    5 kHz rate (the noise is band-limited, not white, when sampled)."""
    noisy = table.copy()
    for j, c in enumerate(CHANNELS):
        noisy[c] = table[c] + bank.envelope_.channels[j].max_noise * rng.standard_normal(len(table))
    settings = DAQSettings(sample_rate_hz=5000.0, anti_alias_order=4, anti_alias_cutoff=0.35, bits=16,
                           ranges=((-20.0, 20.0), (-500.0, 500.0), (-100.0, 100.0), (-500.0, 500.0)),
                           noise_std=(0.0, 0.0, 0.0, 0.0), adc_noise_lsb=0.0, gain_error_std=0.0, offset_error_lsb=0.0)
    return acquire(noisy, settings, rng)


def _chebyshev(table: pd.DataFrame, rng: np.random.Generator, bank: HMMBank) -> pd.DataFrame:
    """A 6th-order Chebyshev type-I low-pass (1 dB ripple) at 100 Hz on a 500 Hz chain, 12 bits."""
    filtered = table.copy()
    fs_in = (len(table) - 1) / (table["time"].iloc[-1] - table["time"].iloc[0])
    sos = cheby1(6, 1.0, 100.0, fs=fs_in, output="sos")
    for c in CHANNELS:
        x = table[c].to_numpy()
        filtered[c] = sosfilt(sos, x - x[0]) + x[0]
    return acquire(filtered, DAQSettings(sample_rate_hz=500.0, anti_alias_order=0, gain_error_std=0.0), rng)


def _nonlinear(table: pd.DataFrame, rng: np.random.Generator, bank: HMMBank) -> pd.DataFrame:
    """Accelerometers with a quadratic nonlinearity of 1 % of a +-50 g full scale (a data-sheet
    figure), read at +-50 g on 12 bits (the envelope's coarsest step)."""
    full_scale = 50 * 9.80665
    bent = table.copy()
    for c in ("axial_acceleration", "lateral_acceleration"):
        x = table[c].to_numpy()
        bent[c] = x + 0.01 / full_scale * x**2
    ranges = ((-5.0, 5.0), (-full_scale, full_scale), (-50.0, 50.0), (-full_scale, full_scale))
    return acquire(bent, DAQSettings(ranges=ranges), rng)


def _pink_current(table: pd.DataFrame, rng: np.random.Generator, bank: HMMBank) -> pd.DataFrame:
    """1/f noise of 10 mA rms on the current (the envelope's white upper end, as flicker)."""
    n = len(table)
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n)
    spectrum[1:] /= np.sqrt(f[1:])
    spectrum[0] = 0.0
    pink = np.fft.irfft(spectrum, n)
    out = table.copy()
    out["motor_current"] = table["motor_current"] + 0.010 * pink / pink.std()
    return acquire(out, DAQSettings(), rng)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=Path, required=True)
    parser.add_argument("--eval", type=Path, nargs="+", required=True,
                        help="evaluation sets (several: one set of their runs, the first's figures printed beside)")
    parser.add_argument("--emulated", type=Path, nargs="+", help="emulated sets, as --eval")
    parser.add_argument("--calibration", type=Path, help="labelled rig (emulator) runs the posteriors are fitted on, "
                                                         "as `drilltwin train --calibration-data`")
    parser.add_argument("--work", type=Path, required=True)
    parser.add_argument("--chains", type=int, default=3, help="chains per evaluation run (default 3)")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    model = args.work / "model"
    figures = {}
    if not (model / "model.json").is_file():
        runs = read_manifest(args.train)
        tables = [drop_settle(read_measurements(r.path), r.settle) for r in runs.itertuples()]
        bank = HMMBank(n_jobs=args.jobs)
        started, cpu = time.perf_counter(), _cpu_s()
        bank.fit(tables, list(runs["label"]), run_names=[str(r.path) for r in runs.itertuples()])
        figures["train_s"] = time.perf_counter() - started
        # CPU seconds of this process and its workers: the wall time on a shared machine is not the figure.
        figures["train_cpu_s"] = _cpu_s() - cpu
        figures["train_runs"] = len(tables)
        metadata = {"data": str(args.train)}
        if args.calibration:
            cal = read_manifest(args.calibration)
            windows = bank.calibrate([drop_settle(read_measurements(r.path), r.settle) for r in cal.itertuples()],
                                     list(cal["label"]))
            metadata["calibration_windows"] = windows
            print(f"posteriors calibrated on {windows} windows of {args.calibration}", flush=True)
        bank.save(model, metadata=metadata)
        print(f"training (drilltwin train defaults: {bank.daq_copies} chain copies per run, {args.jobs} processes): "
              f"{len(tables)} runs in {figures['train_s']:.1f} s wall, {figures['train_cpu_s']:.1f} CPU s; "
              "target <= 180 s for 200 runs", flush=True)
    bank = HMMBank.load(model)

    ideal = _ideal(args.eval)
    first = len(read_manifest(args.eval[0])) if len(args.eval) > 1 else None
    recorded = _recorded(bank, ideal, args.chains)
    print(f"random chains across the envelope, {len(ideal)} unseen runs x {args.chains} chains "
          "(targets: accuracy >= 0.90, mechanism >= 0.97, ECE <= 0.05; each figure with its run bootstrap 5-95 %):")
    channel_sets = (("four channels", ()), ("three channels (no lateral_acceleration)", ("lateral_acceleration",)))
    for name, absent in channel_sets:
        figures[name] = _score(bank, recorded, absent, first)
        _print(name, figures[name])
    figures["ideal"] = _score(bank, [(label, drop_settle(t, settle), i) for label, t, settle, i in ideal], first=first)
    _print("the same runs as simulated (no chain)", figures["ideal"])

    print("out of the envelope: one channel at 10 x the envelope's noise (target: UNKNOWN, channel named):")
    for j, channel in enumerate(CHANNELS):
        noisy = []
        for label, table, _settle, i in ideal:
            rng = np.random.default_rng([CHAIN_SEED, i, 99, j])
            loud = drop_settle(check_measurements(bank.envelope_.record(table, rng)), _settle)
            sigma = 10 * bank.envelope_.max_white_noise()[j]
            noisy.append((label, loud.assign(**{channel: loud[channel] + sigma * rng.standard_normal(len(loud))}), i))
        s = _score(bank, noisy)
        named = float(np.mean([channel in r and "outside the DAQ envelope" in r for r in s["reasons"]]))
        figures[f"outside {channel}"] = {"unknown": s["unknown"], "named": named, "confident_wrong": s["confident_wrong"]}
        print(f"  {channel:<22} UNKNOWN {s['unknown']:.3f}, channel named {named:.3f}, confident wrong {s['confident_wrong']}",
              flush=True)

    print("chains the features were not designed around (independent check):")
    for name, chain in (("noise before the anti-alias filter", _noise_before_filter), ("Chebyshev-I 1 dB anti-alias", _chebyshev),
                        ("quadratic accelerometer nonlinearity, 50 g", _nonlinear), ("1/f current noise", _pink_current)):
        tables = [(label, drop_settle(check_measurements(chain(t, np.random.default_rng([CHAIN_SEED, i, 7]), bank)), s), i)
                  for label, t, s, i in ideal]
        figures[name] = _score(bank, tables)
        _print(name, figures[name])

    label, table, settle, _ = ideal[0]
    window = drop_settle(table, settle).iloc[: int(round(bank.window_s * 1000))]
    bank.classify_frame(window)
    times = []
    for _ in range(30):
        started = time.perf_counter()
        bank.classify_frame(window)
        times.append(time.perf_counter() - started)
    figures["classify_ms"] = {"median": 1e3 * float(np.median(times)), "max": 1e3 * float(np.max(times))}
    print(f"classify one 20 s window at 1 kHz: median {figures['classify_ms']['median']:.1f} ms, max "
          f"{figures['classify_ms']['max']:.1f} ms; target <= 50 ms", flush=True)

    runs = pd.concat([read_manifest(d) for d in args.eval], ignore_index=True)
    report = evaluate_bank(bank, runs, seed=CHAIN_SEED, random_chains=True)
    figures["faults"] = report["rejection"]
    kinds = ", ".join(f"{k} {v:.2f}" for k, v in report["rejection"]["fault_windows_by_kind"].items())
    print(f"sensor-fault windows flagged on chain-recorded runs: {report['rejection']['fault_windows']:.3f} ({kinds}); "
          "target >= 0.95", flush=True)
    if args.emulated:
        emulated = _ideal(args.emulated)
        first_emulated = len(read_manifest(args.emulated[0])) if len(args.emulated) > 1 else None
        figures["emulator"] = _score(bank, [(label, drop_settle(t, settle), i) for label, t, settle, i in emulated],
                                     first=first_emulated)
        print("emulator (target: accuracy >= 0.94):")
        _print("emulated runs as `drilltwin evaluate` scores them", figures["emulator"])
    print("decisions, on the point estimate of the whole set; sure when its run-bootstrap 5-95 % interval lies on "
          "the same side of the target:")
    for name, _absent in channel_sets:
        _decide(name, figures[name], TARGETS)
    if args.emulated:
        _decide("emulator", figures["emulator"], {"accuracy": (">=", 0.94)})
    for s in figures.values():
        if isinstance(s, dict):
            s.pop("reasons", None)
    (args.work / "figures.json").write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
