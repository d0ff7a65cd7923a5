import numpy as np
import pandas as pd
import pytest
from vibration_synthetic import SEED, synthetic_run

from classifiers.hmm_bank import HMMBank
from classifiers.labels import UNKNOWN
from classifiers.timeline import condition_timeline


def test_transition_dated_between_window_centres_and_blip_smoothed():
    classes = ("BB-M", "NORMAL")
    n, window, hop = 40, 10.0, 1.0
    start = np.arange(n) * hop
    post = np.where(np.arange(n)[:, None] < 25, [0.05, 0.95], [0.9, 0.1])
    post[10] = [0.8, 0.2]  # one odd window inside the normal stretch
    none = np.zeros(n, bool)
    segments = condition_timeline(np.log(post), none, none, classes, start, window, mean_dwell_s=30.0)
    assert [s.label for s in segments] == ["NORMAL", "BB-M"]
    # Last NORMAL window starts at 24 s (centre 29 s), first BB-M at 25 s (centre 30 s).
    assert segments[0].end_s == pytest.approx(29.5)
    assert segments[0].start_s == 0.0 and segments[1].end_s == pytest.approx(49.0)


def test_faulty_stretch_becomes_unknown():
    classes = ("BB-M", "NORMAL")
    n = 30
    post = np.tile([0.1, 0.9], (n, 1))
    faulty = np.zeros(n, bool)
    faulty[10:20] = True
    segments = condition_timeline(np.log(post), faulty, np.zeros(n, bool), classes, np.arange(n) * 2.0, 10.0)
    assert [s.label for s in segments] == ["NORMAL", UNKNOWN, "NORMAL"]


def test_unlikely_windows_bridged_only_as_long_as_a_change():
    # Window 10 s, hop 2 s: a change of condition gives at most ceil(10 / 2) + 1 = 6 unlikely windows.
    classes = ("BB-M", "NORMAL")
    n = 40
    post = np.tile([0.1, 0.9], (n, 1))
    none = np.zeros(n, bool)
    short = none.copy()
    short[10:16] = True
    long = none.copy()
    long[10:17] = True
    start = np.arange(n) * 2.0
    assert [s.label for s in condition_timeline(np.log(post), none, short, classes, start, 10.0)] == ["NORMAL"]
    labels = [s.label for s in condition_timeline(np.log(post), none, long, classes, start, 10.0)]
    assert labels == ["NORMAL", UNKNOWN, "NORMAL"]


def test_every_window_unlikely_is_unknown():
    # The demo's case: a 12 s recording under a 6 s model, hop 1.5 s, five windows all below their
    # thresholds; five is no more than a change's ceil(6 / 1.5) + 1, but there is no condition beside them.
    classes = ("SS-H", "NORMAL")
    n = 5
    post = np.tile([0.7, 0.3], (n, 1))
    unlikely = np.ones(n, bool)
    segments = condition_timeline(np.log(post), np.zeros(n, bool), unlikely, classes, np.arange(n) * 1.5, 6.0)
    assert [(s.start_s, s.end_s, s.label) for s in segments] == [(0.0, 12.0, UNKNOWN)]


def test_short_unlikely_stretch_beside_faults_only_is_unknown():
    classes = ("BB-M", "NORMAL")
    n = 12
    post = np.tile([0.1, 0.9], (n, 1))
    faulty = np.zeros(n, bool)
    faulty[:8] = True
    unlikely = np.zeros(n, bool)
    unlikely[8:] = True
    segments = condition_timeline(np.log(post), faulty, unlikely, classes, np.arange(n) * 2.0, 10.0)
    assert [s.label for s in segments] == [UNKNOWN]


def test_bank_timeline_finds_normal_to_bit_bounce(model_dir):
    bank = HMMBank.load(model_dir)
    first = synthetic_run("NORMAL", SEED + 7, duration=40.0)
    second = synthetic_run("BB-M", SEED + 8, duration=40.0)
    second["time"] += 40.0
    run = pd.concat([first, second], ignore_index=True)
    result = bank.classify_frame(run, hop_s=2.0)
    labels = [s.label for s in result.timeline]
    assert labels == ["NORMAL", "BB-M"]
    assert result.timeline[0].end_s == pytest.approx(40.0, abs=3.0)
