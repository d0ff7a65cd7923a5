"""``drilltwin train``, ``drilltwin classify`` and ``drilltwin evaluate``.

Imports that cost start-up time (numpy and all that needs it, tqdm) stay inside the handlers, so
that ``drilltwin`` starts, and answers ``--help``, without them.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from classifiers import DEFAULT_WINDOW_S
from fmus.errors import InputError
from fmus.files import check_output_dir, file_sha256

log = logging.getLogger(__name__)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return value


def register(subparsers, settle_of=None) -> None:
    """Add the classifier sub-commands to the ``drilltwin`` parser; ``settle_of`` gives a scenario's
    settling time for a manifest without a settle column (:func:`classifiers.measurements.read_manifest`)."""
    train = subparsers.add_parser(
        "train", help="train the HMM bank on a training-set directory",
        description="Train one Gaussian hidden Markov model per class (hmmlearn) on the windowed surface "
                    "signals of a training set from `drilltwin dataset`, labelled by downhole truth; "
                    "calibrate the posteriors and the UNKNOWN rejection, and write the model directory.")
    train.add_argument("--data", required=True, type=Path, help="training-set directory (manifest.csv + runs)")
    train.add_argument("--out", required=True, type=Path, help="model directory to write")
    train.add_argument("--states", type=int, default=4, help="hidden states per class model (default 4)")
    train.add_argument("--mix", type=int, default=2, help="Gaussian mixtures per state (default 2)")
    train.add_argument("--covariance", default="diag", choices=("diag", "full", "spherical", "tied"),
                       help="covariance type (default diag)")
    train.add_argument("--iter", type=int, default=50, help="maximum EM iterations per restart (default 50)")
    train.add_argument("--restarts", type=int, default=3, help="EM restarts per class, best kept (default 3)")
    train.add_argument("--window", type=_positive, default=DEFAULT_WINDOW_S,
                       help=f"classification window, s (default {DEFAULT_WINDOW_S:g}; every run must hold one after "
                            "its start-up)")
    train.add_argument("--frame", type=_positive, default=0.25, help="feature frame, s (default 0.25)")
    train.add_argument("--daq-copies", type=int, default=2,
                       help="also train on N copies of every run, each recorded through an acquisition chain drawn at "
                            "random across the DAQ envelope (default 2; 0: the runs as they are)")
    train.add_argument("--daq-envelope", type=Path, metavar="FILE.toml",
                       help="the acquisition envelope (sample rates, anti-alias filters, gains, noise, quantisation, "
                            "offsets) the model must not depend on (default: classifiers/daq_envelope.toml); kept in "
                            "the model directory")
    train.add_argument("--calibration-data", type=Path, metavar="DIR",
                       help="labelled set of rig (or emulator) runs, disjoint from any evaluation set, on which the "
                            "posterior temperature and floor are fitted (default: the training runs' out-of-fold scores)")
    train.add_argument("--jobs", type=int, default=2, help="parallel processes (default 2)")
    train.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")
    train.set_defaults(handler=train_command, settle_of=settle_of)

    classify = subparsers.add_parser(
        "classify", help="classify a measurement CSV window by window",
        description="Score each window of a measurement (time, motor_current [A], axial_acceleration "
                    "[m/s2], rotary_speed [rad/s], lateral_acceleration [m/s2]) under every class model "
                    "and print the most likely condition with its posterior, or UNKNOWN when no model "
                    "explains the window or a sensor looks faulty.")
    classify.add_argument("--model", required=True, type=Path, help="model directory from `drilltwin train`")
    classify.add_argument("--input", required=True, type=Path, help="measurement CSV (or Parquet)")
    classify.add_argument("--window", type=_positive, help="window, s (default: the model's)")
    classify.add_argument("--hop", type=_positive, help="hop between windows, s (default: a quarter window)")
    classify.add_argument("--json", action="store_true", help="print JSON instead of a table")
    classify.set_defaults(handler=classify_command)

    evaluate = subparsers.add_parser(
        "evaluate", help="evaluate a model on a held-out training-set directory",
        description="Classify every window of a set of unseen runs and write the confusion matrix, "
                    "per-class recall, mechanism accuracy, calibration (ECE, reliability diagram) and "
                    "rejection rates.")
    evaluate.add_argument("--model", required=True, type=Path, help="model directory from `drilltwin train`")
    evaluate.add_argument("--data", required=True, type=Path, help="training-set directory of unseen runs")
    evaluate.add_argument("--out", type=Path, default=Path("evaluation"),
                          help="directory for report.json and the confusion PNGs (default ./evaluation)")
    evaluate.add_argument("--window", type=_positive, help="window, s (default: the model's)")
    evaluate.add_argument("--hop", type=_positive, help="hop between windows, s (default: one window)")
    evaluate.add_argument("--seed", type=int, default=0, help="seed of the fault injection and the chains (default 0)")
    evaluate.add_argument("--without", action="append", default=[], metavar="CHANNEL",
                          help="remove this channel from every run (repeatable), e.g. lateral_acceleration for the "
                               "paper's three-channel rig")
    evaluate.add_argument("--random-chains", action="store_true",
                          help="record every run through an acquisition chain drawn across the model's DAQ envelope")
    evaluate.add_argument("--json", action="store_true", help="print the report as JSON")
    evaluate.set_defaults(handler=evaluate_command, settle_of=settle_of)


def train_command(args: argparse.Namespace) -> int:
    """Train a bank on ``--data`` and write it to ``--out``."""
    print(train(args.data, args.out, settle_of=args.settle_of, states=args.states, mix=args.mix,
                covariance=args.covariance, n_iter=args.iter, restarts=args.restarts, window=args.window,
                frame=args.frame, daq_copies=args.daq_copies, daq_envelope=args.daq_envelope,
                calibration_data=args.calibration_data, jobs=args.jobs, seed=args.seed))
    return 0


def train(data: Path, out: Path, *, settle_of=None, states: int = 4, mix: int = 2, covariance: str = "diag",
          n_iter: int = 50, restarts: int = 3, window: float = DEFAULT_WINDOW_S, frame: float = 0.25,
          daq_copies: int = 2, daq_envelope: Path | None = None, calibration_data: Path | None = None,
          jobs: int = 2, seed: int = 0) -> str:
    """Train a bank on the training set ``data`` (the options of ``drilltwin train``), write it to
    ``out`` and return the line that says what was trained."""
    from tqdm import tqdm

    from classifiers.envelope import load_envelope
    from classifiers.hmm_bank import HMMBank, RunsTooShort
    from classifiers.measurements import drop_settle, read_manifest, read_measurements
    from classifiers.plots import plot_training_curves

    started = time.perf_counter()
    envelope = load_envelope(daq_envelope)
    runs = read_manifest(data, settle_of)
    check_output_dir(out)  # before the training, not after it
    # Each run's start-up transient (its scenario's settle time) is left out, as in evaluation.
    tables = [drop_settle(read_measurements(r.path), r.settle)
              for r in tqdm(list(runs.itertuples()), desc="reading", unit="run", disable=None)]
    names = [f"{r.path} (after its {r.settle:g} s start-up)" if r.settle else str(r.path) for r in runs.itertuples()]
    try:
        bank = HMMBank(n_states=states, n_mix=mix, covariance_type=covariance, n_iter=n_iter,
                       n_restarts=restarts, window_s=window, frame_s=frame, daq_copies=daq_copies, n_jobs=jobs,
                       random_state=seed, envelope=envelope)
        bank.fit(tables, list(runs["label"]), run_names=names, progress=sys.stderr.isatty())
    except RunsTooShort as exc:
        longest_settle = float(runs["settle"].max())
        raise InputError(f"{exc}; train with --window {exc.available_s:g}, or generate the set again with "
                         f"--duration {longest_settle + exc.window_s:g}") from exc
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(str(exc)) from exc
    metadata = {"data": str(data.resolve()), "training_runs": _run_list(runs),
                "daq_envelope_file": str(daq_envelope.resolve()) if daq_envelope else "shipped"}
    if calibration_data is not None:
        cal = read_manifest(calibration_data, settle_of)
        cal_tables = [drop_settle(read_measurements(r.path), r.settle) for r in cal.itertuples()]
        try:
            windows = bank.calibrate(cal_tables, list(cal["label"]), run_names=[str(r.path) for r in cal.itertuples()])
        except ValueError as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(str(exc)) from exc
        metadata.update(calibration_data=str(calibration_data.resolve()), calibration_runs=_run_list(cal),
                        calibration_windows=windows)
    bank.save(out, metadata=metadata)
    plot_training_curves(bank.history_, bank.fit_frames_, out / "training_curves.png")
    return (f"trained {len(bank.classes_)} class models ({', '.join(bank.classes_)}) on {len(runs)} runs "
            f"in {time.perf_counter() - started:.1f} s; held-out accuracy {bank.heldout_accuracy_:.3f} "
            f"on {bank.heldout_windows_} windows; posterior temperature {bank.temperature_:.3g}, floor "
            f"{bank.posterior_floor_:.3g} from "
            + (f"{metadata['calibration_windows']} calibration windows" if calibration_data is not None
               else "the out-of-fold scores") + f"; model written to {out}")


def _run_list(runs) -> list[dict]:
    """Run id, label, file and content SHA-256 of every run of a manifest (kept in the model)."""
    return [{"run_id": str(r.run_id), "label": r.label, "file": str(r.file), "sha256": file_sha256(r.path)}
            for r in runs.itertuples()]


def classify_command(args: argparse.Namespace) -> int:
    """Classify ``--input`` window by window and print labels, scores and the timeline."""
    from classifiers.hmm_bank import HMMBank
    from classifiers.measurements import CHANNELS, read_measurements

    bank = HMMBank.load(args.model)
    table = read_measurements(args.input)
    result = bank.classify_frame(table, window_s=args.window, hop_s=args.hop, source=str(args.input))
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
        return 0
    print(f"acquisition, estimated from the measurement ({result.sample_rate_hz:.6g} Hz):")
    for entry in result.acquisition:
        offset = f", offset {entry['offset']:.3g} {entry['unit']}" if entry["offset"] is not None else ""
        clipped = f", {100 * entry['clipped_share']:.2g} % of samples on its extremes" if entry["clipped_share"] > 1e-3 else ""
        verdict = f"  OUTSIDE THE ENVELOPE: {entry['outside']}" if "outside" in entry else ""
        print(f"  {entry['channel']:<22} noise {entry['noise_rms']:.3g} {entry['unit']} rms{offset}{clipped}{verdict}")
    for channel in CHANNELS:
        if all(channel not in used for used in result.channels):
            state = "missing" if all(e["channel"] != channel for e in result.acquisition) else "flat-lined throughout"
            print(f"  {channel:<22} {state}: classified on the other channels (marginalised), with the confidence "
                  "of a model without it")
    print(f"{'start_s':>8} {'end_s':>8}  {'label':<8} {'p':>6}  {'best avg log-lik':>16}  reason")
    for i, label in enumerate(result.labels):
        j = bank.classes_.index(result.best[i])
        print(f"{result.start_s[i]:8.2f} {result.end_s[i]:8.2f}  {label:<8} {result.posterior[i, j]:6.3f}  "
              f"{result.avg_ll[i, j]:16.4g}  {result.reasons[i]}")
    print("timeline:")
    for segment in result.timeline:
        print(f"  {segment.start_s:8.2f} - {segment.end_s:8.2f} s  {segment.label}")
    return 0


def format_confusion(confusion: dict, indent: int = 0) -> str:
    """Text table of a report's confusion matrix: rows true classes, columns answers."""
    columns = [c if c != "UNKNOWN" else "UNK" for c in confusion["columns"]]
    width = max(6, *(len(c) for c in columns)) + 1
    pad = " " * indent
    lines = [pad + "true \\ answer".ljust(14) + "".join(c.rjust(width) for c in columns)]
    for row, counts in zip(confusion["rows"], confusion["counts"]):
        lines.append(pad + row.ljust(14) + "".join((str(n) if n else ".").rjust(width) for n in counts))
    return "\n".join(lines)


def evaluate_command(args: argparse.Namespace) -> int:
    """Evaluate a model on ``--data``; write report.json and confusion PNGs to ``--out``."""
    from classifiers.evaluation import evaluate_bank
    from classifiers.hmm_bank import HMMBank
    from classifiers.measurements import CHANNELS, read_manifest
    from classifiers.plots import plot_confusion

    bank = HMMBank.load(args.model)
    runs = read_manifest(args.data, args.settle_of)
    check_output_dir(args.out)
    unknown = [c for c in args.without if c not in CHANNELS]
    if unknown:
        raise InputError(f"--without {unknown[0]}: not a channel; channels are {', '.join(CHANNELS)}")
    report = evaluate_bank(bank, runs, window_s=args.window, hop_s=args.hop, seed=args.seed,
                           progress=sys.stderr.isatty(), absent=tuple(args.without), random_chains=args.random_chains)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    for name in ("hmm", "baseline"):
        if name in report:
            confusion = report[name]["confusion"]
            plot_confusion(confusion["counts"], confusion["rows"], confusion["columns"],
                           f"{name}: accuracy {report[name]['accuracy']:.3f}", args.out / f"confusion_{name}.png")
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"runs used {report['runs']['used']}, skipped (trained on) {report['runs']['skipped_trained_on']}")
    for name in ("hmm", "baseline"):
        if name in report:
            r = report[name]
            spread, hit = r["expected_calibration_error_bootstrap"], r["accuracy_bootstrap"]
            print(f"{name:>8}: accuracy {r['accuracy']:.3f} (run bootstrap 5-95 % {hit['p5']:.3f}-{hit['p95']:.3f}), "
                  f"mechanism {r['mechanism_accuracy']:.3f}, "
                  f"ECE {r['expected_calibration_error']:.3f} (run bootstrap 5-95 % {spread['p5']:.3f}-{spread['p95']:.3f}) "
                  f"over {r['windows']} windows")
            print("          recall " + ", ".join(f"{c} {v:.2f}" for c, v in r["per_class_recall"].items()))
            print(format_confusion(r["confusion"], indent=10))
    rejection = dict(report.get("rejection", {}))
    by_kind = rejection.pop("fault_windows_by_kind", {})
    print("rejected as UNKNOWN (fault windows: UNKNOWN or the faulty channel named): "
          + ", ".join(f"{k} {v:.3f}" for k, v in rejection.items())
          + "".join(f", fault {k} {v:.3f}" for k, v in by_kind.items()))
    print(f"report and confusion PNGs written to {args.out}")
    return 0
