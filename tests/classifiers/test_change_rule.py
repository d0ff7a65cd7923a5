"""The drift monitor's rule for a change of condition: a confident, persistent new label.

Windows are made by hand (label, posteriors, times as the streaming classifier gives them: 20 s
windows every 5 s, known 4 s after their end) and the frames are Gaussian block means, so each
test sets exactly what the rule sees.
"""

import numpy as np
import pytest

from classifiers.drift import DriftMonitor, DriftSettings
from classifiers.labels import CLASSES, UNKNOWN
from classifiers.streaming import StreamWindow

WINDOW_S, HOP_S, FRAME_S = 20.0, 5.0, 0.25
FEATURES = ("a.mean", "b.log_std", "c.log_kurt")


def _window(start_s: float, label: str, posteriors: dict[str, float], sane: bool = True) -> StreamWindow:
    posterior = np.array([posteriors.get(c, 0.0) for c in CLASSES])
    best = max(posteriors, key=posteriors.get)
    return StreamWindow(start_s, start_s + WINDOW_S, label, best, np.log(posterior + 1e-9), posterior, "",
                        ("motor_current",), sane, start_s + WINDOW_S + 4.0, CLASSES)


def _run(labels, shift_from_s: float = np.inf, shift: float = 0.0, seed: int = 5) -> list:
    """Events of a stream whose ``k``-th window is ``labels[k]`` (label, posteriors); feature 0 of the
    frames moves by ``shift`` (frame standard deviations) from ``shift_from_s`` on."""
    rng = np.random.default_rng(seed)
    monitor = DriftMonitor(FEATURES, np.zeros(3), np.ones(3), FRAME_S, WINDOW_S, DriftSettings())
    events, t = [], 0.0
    for k, (label, posteriors) in enumerate(labels):
        window = _window(k * HOP_S, label, posteriors)
        times = np.arange(t, window.end_s, FRAME_S)
        frames = rng.normal(size=(len(times), 3))
        frames[times >= shift_from_s, 0] += shift
        monitor.add_frames(times, frames)
        t = window.end_s
        events += monitor.add_window(window)
    return events


SS_M = ("SS-M", {"SS-M": 0.56, "SS-H": 0.35, "SS-L": 0.09})
SS_H_CONFIDENT = ("SS-H", {"SS-H": 0.88, "SS-M": 0.11, "SS-L": 0.01})
SS_H_MARGINAL = ("SS-H", {"SS-H": 0.54, "SS-M": 0.35, "SS-L": 0.11})
BB_M_MARGINAL = ("BB-M", {"BB-M": 0.5, "SS-M": 0.4, "BB-L": 0.1})


def test_a_confident_label_held_for_the_persistence_is_a_change_dated_to_its_first_window():
    persistence = DriftSettings().persistence
    events = _run([SS_M] * 10 + [SS_H_CONFIDENT] * persistence)
    assert [(e.kind, e.condition) for e in events] == [("condition", "SS-M"), ("condition", "SS-H")]
    change = events[1]
    assert change.previous == "SS-M" and change.time_s == 10 * HOP_S
    assert change.detected_s == (10 + persistence - 1) * HOP_S + WINDOW_S + 4.0
    assert change.posterior == pytest.approx(0.88)


def test_a_confident_label_for_fewer_windows_than_the_persistence_is_no_change():
    flicker = [SS_H_CONFIDENT] * (DriftSettings().persistence - 1)
    events = _run([SS_M] * 10 + flicker + [SS_M] * 5 + flicker + [SS_M])
    assert [e.condition for e in events] == ["SS-M"]


def test_a_marginal_relabel_to_another_severity_however_long_it_holds_is_no_change():
    armed = int(DriftSettings().reference_s / HOP_S)  # windows from the condition's start to the armed drift test
    events = _run([SS_M] * armed + [SS_H_MARGINAL] * 12)
    assert [e.condition for e in events] == ["SS-M"]


def test_a_marginal_severity_before_the_drift_test_is_armed_is_the_severity_settling():
    persistence = DriftSettings().persistence
    events = _run([SS_M] * 4 + [SS_H_MARGINAL] * persistence)
    assert [e.condition for e in events] == ["SS-M", "SS-H"] and events[1].time_s == 4 * HOP_S


def test_another_mechanism_held_for_the_persistence_is_a_change_however_small_its_margin():
    events = _run([SS_M] * 20 + [BB_M_MARGINAL] * DriftSettings().persistence)
    assert [e.condition for e in events] == ["SS-M", "BB-M"] and events[1].time_s == 20 * HOP_S


def test_a_drift_during_a_marginal_relabel_is_reported_as_the_drift_with_the_posteriors():
    # the label moves as the shifted frames enter the windows (window 18 ends at 110 s)
    labels = [SS_M] * 18 + [SS_H_MARGINAL] * 12
    events = _run(labels, shift_from_s=100.0, shift=2.0)
    assert [e.kind for e in events] == ["condition", "drift"], [e.to_dict() for e in events]
    drift = events[1]
    assert drift.condition == "SS-M" and drift.relabel == "SS-H"
    assert drift.posterior == {"SS-H": pytest.approx(0.54), "SS-M": pytest.approx(0.35)}
    assert 84.0 <= drift.time_s <= 104.0 and drift.statistics[0]["statistic"] == "a.mean"
    # the same shift with the label kept is the same drift, without a relabel
    kept = _run([SS_M] * 30, shift_from_s=100.0, shift=2.0)
    assert [e.kind for e in kept] == ["condition", "drift"] and kept[1].relabel is None
    assert kept[1].time_s == drift.time_s


def test_the_same_shift_with_a_confident_new_label_is_a_change_not_a_drift():
    labels = [SS_M] * 18 + [SS_H_CONFIDENT] * 12
    events = _run(labels, shift_from_s=100.0, shift=2.0)
    assert [(e.kind, e.condition) for e in events] == [("condition", "SS-M"), ("condition", "SS-H")]


def test_out_of_distribution_windows_are_a_change_to_unknown_after_the_persistence():
    persistence = DriftSettings().persistence
    unknown = (UNKNOWN, {"SS-M": 0.5, "SS-H": 0.5})
    assert [e.condition for e in _run([SS_M] * 5 + [unknown] * (persistence - 1) + [SS_M])] == ["SS-M"]
    events = _run([SS_M] * 5 + [unknown] * persistence)
    assert [e.condition for e in events] == ["SS-M", UNKNOWN] and events[1].posterior is None


def test_the_rule_settings_are_checked():
    with pytest.raises(ValueError, match="persistence"):
        DriftSettings(persistence=0)
    with pytest.raises(ValueError, match="margin"):
        DriftSettings(margin=1.0)
