"""The scenario library: ten classes load, sample reproducibly, and one short monolithic run of each
is labelled as its own class from downhole truth; the threshold bands are ordered."""

import tomllib

import numpy as np
import pytest

from orchestrator.experiments.scenarios import library
from orchestrator.experiments.truth import THRESHOLDS_FILE, label_from_truth, monolithic_truth, thresholds

CLASSES = [f"{m}-{s}" for m in ("SS", "BB", "WH") for s in ("H", "M", "L")] + ["NORMAL"]


def test_all_ten_classes_load_in_library_order():
    assert list(library()) == CLASSES


@pytest.mark.parametrize("name", CLASSES)
def test_sample_is_reproducible_and_varies_across_seeds(name):
    scenario = library()[name]
    assert scenario.sample(3) == scenario.sample(3)
    assert scenario.sample(3) != scenario.sample(4)
    assert scenario.sample(0)["motor"]["v"] != 0.0


def test_thresholds_parse_and_bands_are_ordered():
    data = tomllib.loads(THRESHOLDS_FILE.read_text())
    assert set(data) == {"whirl", "stick-slip", "bit-bounce"}
    for mech in ("stick-slip", "bit-bounce"):
        assert data[mech]["high"] > data[mech]["medium"] > 0.0, mech
    for bands in data.values():
        assert isinstance(bands["severity_metric"], str)
    assert 0.0 < data["whirl"]["min_contact_duty"] < data["whirl"]["medium"] < 1.0
    # backward whirl turns against the spin: forward synchronous whirl (+1) never reaches it
    assert data["whirl"]["backward_whirl_ratio"] < 0.0


def test_label_rule_on_hand_made_metrics():
    quiet = {"wall_contact_duty": 0.0, "stick_fraction": 0.0, "stick_slip_index": 0.0,
             "liftoff_fraction": 0.0, "load_fluctuation": 0.0}
    t = thresholds()
    assert label_from_truth(quiet) == "NORMAL"
    stalled = dict(quiet, stick_fraction=0.3, stick_slip_index=t["stick-slip"]["high"] + 0.1)
    assert label_from_truth(stalled) == "SS-H"
    # a bit that stalls briefly on the ramps but never swings by its mean speed is not stick-slip
    ramp_stall = dict(quiet, stick_fraction=0.05, stick_slip_index=0.9, liftoff_fraction=0.8, load_fluctuation=3.0)
    assert label_from_truth(ramp_stall) == "BB-H"


def test_whirl_severity_is_backward_whirl_first_then_the_forward_whirls_contact_duty():
    # The model-varied training runs that rest on the wall in forward whirl (duty 0.75-0.99, whirl
    # ratio +1) were WH-H by duty alone; they are forward whirl, so WH-M.  Backward whirl (whirl
    # ratio -2.7 to -12 in the sets) is WH-H at any duty.
    t = thresholds()["whirl"]
    base = {"stick_fraction": 0.0, "stick_slip_index": 0.0, "liftoff_fraction": 0.0, "load_fluctuation": 0.0}
    resting = dict(base, wall_contact_duty=0.99, whirl_ratio=1.0)
    rubbing = dict(base, wall_contact_duty=t["medium"] + 0.01, whirl_ratio=1.0)
    touching = dict(base, wall_contact_duty=t["medium"] - 0.01, whirl_ratio=1.0)
    backward = dict(base, wall_contact_duty=0.86, whirl_ratio=-2.7)
    assert [label_from_truth(m) for m in (resting, rubbing, touching, backward)] == ["WH-M", "WH-M", "WH-L", "WH-H"]
    # a stalling bit in forward whirl is whirl (the first mechanism that holds), at its duty's severity
    assert label_from_truth(dict(touching, stick_fraction=0.3, stick_slip_index=4.0)) == "WH-L"


@pytest.mark.parametrize("name", CLASSES)
def test_short_run_is_labelled_as_its_class(name):
    scenario = library()[name]
    metrics, surface = monolithic_truth(scenario.sample(0), 6.0, scenario.settle)
    assert metrics["label"] == name, metrics
    assert set(surface) == {"motor_current", "axial_acceleration", "rotary_speed", "lateral_acceleration"}


def test_truth_clearances_are_the_models_contact_table():
    """The rubber-skinned holder's clearance down to rubber_depth, the wall's below, as the model's own
    table; start values of the drillstring's inputs beside its parameters are not parameters."""
    from fmus.physics.drillstring import Drillstring
    from fmus.physics.drillstring_layout import CP_CLEARANCE
    from orchestrator.experiments.run import clearances

    params = {"rubber_depth": 0.5, "wall_clearance": 0.01, "n_segments": 9}  # lower ends every 0.2 m
    c = clearances({"drillstring": dict(params, **{"top.tau": 0.2})}, 9)
    assert c.tolist() == [0.004, 0.004] + [0.01] * 7
    assert np.array_equal(c, Drillstring(params).layout.cp[:, CP_CLEARANCE])
