"""The streaming classifier against the whole-file one, and the drift monitor's three answers."""

import numpy as np
import pandas as pd
import pytest

from vibration_synthetic import synthetic_run

from classifiers.drift import DriftMonitor, DriftSettings
from classifiers.features import FEATURE_NAMES
from classifiers.hmm_bank import HMMBank
from classifiers.streaming import MARGIN_FRAMES, StreamingClassifier

#: Seeds of these tests' runs, used by no other test.
STREAM_SEEDS = (424242, 424243, 424244)


@pytest.fixture(scope="module")
def bank(model_dir):
    return HMMBank.load(model_dir)


@pytest.fixture(scope="module")
def stream():
    """60 s of SS-M then 60 s of WH-H: a change of condition in the middle."""
    a, b = synthetic_run("SS-M", STREAM_SEEDS[0], 60.0), synthetic_run("WH-H", STREAM_SEEDS[1], 60.0)
    b["time"] += a["time"].iloc[-1] + 1e-3
    return pd.concat([a, b], ignore_index=True)


def _follow(bank, table, cuts):
    classifier, windows, start = StreamingClassifier(bank), [], 0
    for stop in list(cuts) + [len(table)]:
        windows += classifier.push(table.iloc[start:stop])[0]
        start = stop
    return windows + classifier.flush()[0], classifier


def test_streaming_gives_the_whole_file_labels_and_likelihoods(bank, stream):
    rng = np.random.default_rng(STREAM_SEEDS[2])
    cuts = np.sort(rng.choice(np.arange(1, len(stream)), size=300, replace=False))
    windows, _ = _follow(bank, stream, cuts)
    batch = bank.classify_frame(stream)
    assert [w.label for w in windows] == batch.labels
    np.testing.assert_allclose([w.start_s for w in windows], batch.start_s, atol=1e-9)
    ll = np.array([w.avg_ll for w in windows])
    rows = np.arange(len(windows))
    best = batch.avg_ll.argmax(axis=1)
    error = np.abs(ll[rows, best] - batch.avg_ll[rows, best])
    # Measured: within 0.03 nats/frame away from the join, 0.31 in windows over the jump from SS-M
    # to WH-H (the band limit rings on it, over a segment's margin rather than the whole file),
    # the differences coming from the noise estimate of the samples so far against the whole file's.
    across = (batch.start_s < 60.0) & (batch.end_s > 60.0)
    print(f"best-class log-likelihood error: {error[~across].max():.3g} away from the join, "
          f"{error[across].max():.3g} across it (nats/frame)")
    assert error[~across].max() < 0.06
    assert error.max() < 0.5
    np.testing.assert_allclose([w.posterior for w in windows], batch.posterior, atol=3e-3)


def test_how_the_stream_is_cut_changes_nothing(bank, stream):
    one, _ = _follow(bank, stream, range(250, len(stream), 250))
    other, _ = _follow(bank, stream, [1700, 1701, 9000, 33333, 60001, 99000])
    assert len(one) == len(other) > 0
    for a, b in zip(one, other):
        assert a.label == b.label and a.start_s == b.start_s
        np.testing.assert_array_equal(a.avg_ll, b.avg_ll)


def test_memory_of_a_long_stream_stays_one_window_and_its_margins(bank):
    table = synthetic_run("NORMAL", STREAM_SEEDS[2], 300.0)
    windows, classifier = _follow(bank, table.iloc[:-1], range(1000, len(table) - 1, 1000))
    assert len(windows) == int((300 - 20) / 5)  # a complete window every hop
    buffered = len(classifier._columns["time"])
    # the window being scored, plus one hop and the feature margins on either side
    assert buffered <= (20 + 5 + 2 * MARGIN_FRAMES * bank.frame_s) * 1000, buffered


def _monitor(bank):
    return DriftMonitor(FEATURE_NAMES, bank.scaler_mean_, bank.scaler_scale_, bank.frame_s, bank.window_s,
                        DriftSettings())


def _events(bank, table):
    classifier, monitor, events = StreamingClassifier(bank), _monitor(bank), []
    for start in range(0, len(table), 2000):
        windows, times, frames = classifier.push(table.iloc[start:start + 2000])
        monitor.add_frames(times, frames)
        for w in windows:
            events += monitor.add_window(w)
    return events


def test_a_shift_of_the_current_level_is_a_drift_a_stationary_run_is_not(bank):
    table = synthetic_run("SS-M", STREAM_SEEDS[0] + 10, 180.0)
    assert [e.kind for e in _events(bank, table)] == ["condition"]
    shifted = table.copy()
    late = shifted["time"] >= 100.0
    shifted.loc[late, "motor_current"] *= 1.08  # more torque at the bit for the same speed
    events = _events(bank, shifted)
    kinds = [e.kind for e in events]
    assert kinds == ["condition", "drift"], [e.to_dict() for e in events]
    drift = events[1]
    assert drift.condition == "SS-M" and 95.0 <= drift.time_s <= 110.0 and drift.detected_s <= 130.0
    assert drift.statistics[0]["statistic"] == "motor_current.mean"
    assert drift.statistics[0]["now"] / drift.statistics[0]["reference"] == pytest.approx(1.08, abs=0.02)


def test_a_spiking_sensor_is_a_sensor_fault_and_no_drift(bank):
    table = synthetic_run("SS-M", STREAM_SEEDS[0] + 11, 180.0)
    rng = np.random.default_rng(STREAM_SEEDS[0] + 11)
    hits = rng.choice(np.flatnonzero(table["time"] >= 100.0), size=400, replace=False)
    table.loc[hits, "motor_current"] += 40 * table["motor_current"].std()
    events = _events(bank, table)
    kinds = [e.kind for e in events]
    assert kinds[:2] == ["condition", "sensor fault"] and "drift" not in kinds, [e.to_dict() for e in events]
    assert "motor_current spikes" in events[1].reason


def test_a_change_of_condition_is_not_a_drift(bank, stream):
    events = _events(bank, stream)
    kinds = [e.kind for e in events]
    assert "drift" not in kinds and kinds[0] == "condition", [e.to_dict() for e in events]
    assert events[-1].condition == "WH-H" and 45.0 <= events[-1].time_s <= 70.0
