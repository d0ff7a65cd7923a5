"""Evaluation of a trained bank on a held-out training-set directory (``drilltwin evaluate``).

Every run is cut into windows (by default non-overlapping, of the model's window length) after its
start-up transient (the manifest's ``settle`` time, dropped the same way in ``drilltwin train``), so
the split is by run: the evaluation set's runs are different simulations, and a run the model was
trained or calibrated on (same file content, by SHA-256) is left out and counted.

Reported for the HMM bank and, beside it, the logistic-regression baseline on the same windows:
confusion matrix, accuracy (an ``UNKNOWN`` answer counts as wrong), per-class recall,
mechanism-level accuracy (SS / BB / WH / NORMAL), expected calibration error of the top
posterior.  For the bank also: the share of valid windows rejected, and the share of
sensor-fault windows flagged (:mod:`classifiers.faults`, one fault per window on a random
channel, kinds in turn), per fault kind: answered ``UNKNOWN``, or, for a stuck or dropped
channel, classified on the other channels with the fault named (the bank marginalises a dead
channel).  Windows of a class the bank was never trained on are reported as their rejection rate only.

Two options make the set harder the way a rig would: ``absent`` channels are removed from every
run (the paper's rig had no lateral accelerometer), and ``random_chains`` records every run
through an acquisition chain drawn across the bank's DAQ envelope (seeded by ``seed`` and the run).
"""

from __future__ import annotations

import zlib

import numpy as np
import pandas as pd
from tqdm import tqdm

from fmus.errors import InputError
from fmus.files import file_sha256

from classifiers.calibration import expected_calibration_error
from classifiers.faults import FAULT_KINDS, inject_fault
from classifiers.features import FrameSettings, frame_features
from classifiers.hmm_bank import HMMBank
from classifiers.labels import UNKNOWN, mechanism_of
from classifiers.measurements import CHANNELS, check_measurements, drop_settle, read_measurements, sample_rate


#: Resamples of the run bootstrap of the calibration error.
ECE_BOOTSTRAP = 1000


def run_spread(statistic, runs: np.ndarray, seed: int = 0) -> dict:
    """5th, 50th and 95th percentile of ``statistic(pick)`` over bootstrap resamples of the runs.

    Windows of one run are not independent, so whole runs are drawn with replacement
    (:data:`ECE_BOOTSTRAP` times); ``pick`` indexes the windows of one resample.  The spread says how
    far a figure of this many runs can be trusted.
    """
    run_ids, index = np.unique(np.asarray(runs), return_inverse=True)
    members = [np.flatnonzero(index == k) for k in range(len(run_ids))]
    rng = np.random.default_rng(seed)
    values = [statistic(np.concatenate([members[k] for k in rng.integers(len(members), size=len(members))]))
              for _ in range(ECE_BOOTSTRAP)]
    p5, p50, p95 = np.percentile(values, [5, 50, 95])
    return {"p5": float(p5), "median": float(p50), "p95": float(p95), "resamples": ECE_BOOTSTRAP, "runs": len(run_ids)}


def ece_spread(confidence: np.ndarray, correct: np.ndarray, runs: np.ndarray, seed: int = 0) -> dict:
    """Run-bootstrap spread (:func:`run_spread`) of the expected calibration error."""
    return run_spread(lambda pick: expected_calibration_error(confidence[pick], correct[pick]), runs, seed)


def _scores(true: list[str], answer: list[str], confidence: np.ndarray, best: list[str], classes: tuple[str, ...],
            runs: list[str]) -> dict:
    true_a, answer_a, best_a = (np.array(v, dtype=object) for v in (true, answer, best))
    columns = list(classes) + [UNKNOWN]
    matrix = np.zeros((len(classes), len(columns)), dtype=int)
    for t, a in zip(true_a, answer_a):
        matrix[classes.index(t), columns.index(a)] += 1
    recall = {c: float(np.mean(answer_a[true_a == c] == c)) for c in classes if np.any(true_a == c)}
    mech_true = np.array([mechanism_of(t) for t in true_a])
    mech_answer = np.array([mechanism_of(a) for a in answer_a])
    return {
        "windows": int(len(true_a)),
        "accuracy": float(np.mean(answer_a == true_a)),
        "accuracy_bootstrap": run_spread(lambda pick: np.mean(answer_a[pick] == true_a[pick]), np.array(runs)),
        "mechanism_accuracy": float(np.mean(mech_answer == mech_true)),
        "per_class_recall": recall,
        "expected_calibration_error": expected_calibration_error(confidence, best_a == true_a),
        "expected_calibration_error_bootstrap": ece_spread(confidence, best_a == true_a, np.array(runs)),
        "confusion": {"rows": list(classes), "columns": columns, "counts": matrix.tolist()},
    }


def evaluate_bank(bank: HMMBank, runs: pd.DataFrame, window_s: float | None = None, hop_s: float | None = None,
                  seed: int = 0, progress: bool = False, absent: tuple[str, ...] = (),
                  random_chains: bool = False) -> dict:
    """Evaluate ``bank`` on the runs of a manifest.

    Parameters
    ----------
    bank : HMMBank
        Fitted bank.
    runs : pandas.DataFrame
        Usable runs from :func:`classifiers.measurements.read_manifest`.
    window_s, hop_s : float, optional
        Window and hop in s (default: the model's window, non-overlapping).
    seed : int
        Seed of the fault injection.
    progress : bool
        Show a progress bar.
    absent : tuple of str
        Channels removed from every run.
    random_chains : bool
        Record every run through a chain drawn across the bank's envelope first.

    Returns
    -------
    dict
        JSON-ready report (see the module docstring), keys ``hmm``, ``baseline``, ``rejection``,
        ``runs``.
    """
    window_s = bank.window_s if window_s is None else window_s
    hop_s = window_s if hop_s is None else hop_s
    meta = getattr(bank, "metadata_", {})
    # a run the bank was trained or calibrated on is no evaluation run
    trained_on = {r.get("sha256") for r in meta.get("training_runs", []) + meta.get("calibration_runs", [])}
    rng = np.random.default_rng(seed)
    settings = FrameSettings(bank.frame_s)
    true, answer, best, confidence, base_answer, base_conf, window_run = [], [], [], [], [], [], []
    untrained_answers, fault_rejected = [], {kind: [] for kind in FAULT_KINDS}
    skipped, used, label_mismatch = 0, 0, 0
    fault_turn = 0
    for row in tqdm(list(runs.itertuples()), desc="evaluate", disable=not progress, unit="run"):
        if file_sha256(row.path) in trained_on:
            skipped += 1
            continue
        used += 1
        label_mismatch += int(not row.label_ok)
        table = read_measurements(row.path)
        if random_chains:
            # The whole run, start-up included, goes through the chain (a clipped start-up current).
            chain_rng = np.random.default_rng([seed, zlib.crc32(str(row.run_id).encode())])
            table = check_measurements(bank.envelope_.record(table, chain_rng), str(row.path))
        table = drop_settle(table, row.settle).assign(**{c: np.nan for c in absent})
        result = bank.classify_frame(table, window_s=window_s, hop_s=hop_s, source=str(row.path))
        if row.label not in bank.classes_:
            untrained_answers.extend(result.labels)
            continue
        # The baseline has no marginal form: an absent channel's scaled features sit at their mean.
        frames = np.nan_to_num(bank.scale_frames(frame_features(table, settings, bank.floor_)))
        fs = sample_rate(table)
        spf = settings.samples_per_frame(fs)
        t0 = float(table["time"].iloc[0])
        window_frames = int(round((result.end_s[0] - result.start_s[0]) * fs / spf))
        for i in range(len(result.labels)):
            true.append(row.label)
            window_run.append(str(row.run_id))
            answer.append(result.labels[i])
            best.append(result.best[i])
            confidence.append(float(result.posterior[i].max()))
            first = int(round((result.start_s[i] - t0) * fs / spf))
            p = bank.baseline_predict_proba(frames[first : first + window_frames])
            base_answer.append(bank.classes_[int(p.argmax())])
            base_conf.append(float(p.max()))
            kind = FAULT_KINDS[fault_turn % len(FAULT_KINDS)]
            fault_turn += 1
            piece = table.iloc[first * spf : (first + window_frames) * spf].reset_index(drop=True)
            present = [c for c in CHANNELS if c not in absent]
            channel = present[rng.integers(len(present))]
            scored = bank.classify_whole([inject_fault(piece, kind, channel, rng)])[0]
            fault_rejected[kind].append(scored.labels[0] == UNKNOWN or channel in scored.reasons[0])
    if not true and not untrained_answers:
        raise InputError(f"no evaluation run left: all {skipped} run(s) were used to train or calibrate the model")
    report = {"runs": {"used": used, "skipped_trained_on": skipped, "label_ok_false": label_mismatch}}
    if true:
        report["hmm"] = _scores(true, answer, np.array(confidence), best, bank.classes_, window_run)
        report["baseline"] = _scores(true, base_answer, np.array(base_conf), base_answer, bank.classes_, window_run)
        all_faults = [v for values in fault_rejected.values() for v in values]
        report["rejection"] = {
            "valid_windows": float(np.mean(np.array(answer) == UNKNOWN)),
            "fault_windows": float(np.mean(all_faults)),
            "fault_windows_by_kind": {k: float(np.mean(v)) for k, v in fault_rejected.items() if v},
        }
    if untrained_answers:
        report.setdefault("rejection", {})["untrained_class_windows"] = float(np.mean(np.array(untrained_answers) == UNKNOWN))
    return report
