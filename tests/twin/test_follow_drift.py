"""Issue 16 acceptance, drift test: a follow run whose rig's bit friction rises 30 % mid-file reports
the drift within 30 s and no change of condition; the same file without the change reports nothing;
and a real change of condition at the same time is still reported as one, within 30 s (the new
condition's severity within 35 s).

The files come from the real simulator through the DAQ model (``friction_step.py``: two runs of one
scenario sample spliced at the change, the control spliced to itself; two scenarios' runs spliced
for a change of condition); the bank is trained as a small ``drilltwin demo`` trains it, on a
domain-randomised set (parameters spread by 15 %).

Measured (bank below, seeds 9101; the rule for a change of condition is
:class:`classifiers.drift.DriftSettings`' ``persistence`` and ``margin``):

* BB-M and SS-L: the drift's onset is found at 88 s for the change at 90 s and it is known from
  the data up to 109 s, the label staying.
* SS-M: the windows' label moves to SS-H by a margin of 0.10-0.19 over SS-M (posterior about 0.5
  against 0.4) although the downhole truth stays SS-M: a marginal relabel, so the drift is reported
  (onset 88 s, known at 109 s) with those posteriors, and no change of condition.
* WH-M: the drift is found at 88 s and known at 109 s, by the motor current's level, 0.118 ->
  0.129 A (about 100 of its one-block standard deviations, 15 of the floor ``min_sd``), the label
  staying WH-M.  Its control raises nothing (largest CUSUM sum 5.8 of the decision interval 30),
  although the run's lateral spread falls by 4 one-block standard deviations from 80 s on: those
  block means are autocorrelated (lag-1 0.73 in the reference), the regime switching of the whirl
  itself, which the reference's long-run spread (:func:`classifiers.drift.long_run_sd`) takes in.
  Over six seeds of WH-M and of WH-L, and two of BB-M, SS-L and SS-M, every rise is found the same
  way and no control raises a drift (``tests/benchmarks/bench_drift.py``).
* The BB-M, SS-L, SS-M and WH-M controls: no alarm and only the starting condition.
* Real changes at 90 s: SS-M -> SS-H is known at 109 s (margin 0.46-0.78 once past the
  transition); BB-M -> NORMAL goes through UNKNOWN windows at the seam (known at 104 s), NORMAL
  (posterior 0.42) is known at 119 s; NORMAL -> WH-M is known as WH-L at 114 s and settles to WH-M
  at 124 s (34 s: the bank tells NORMAL, WH-L and WH-M apart by posteriors of 0.29-0.37 only).
* Recalibration (``twin --follow --recalibrate`` on the SS-M file, bit_mu_c and bit_mu_brk, 30
  evaluations each side, both scaled by 1.3 at 90 s): the two act together on the bit torque, and
  which of them a 30-run calibration determines depends on its draws.  Measured on the code of
  the sampler in DE moves: before the onset (47-88 s) bit_mu_c 0.261 (90 % 0.242-0.291) for a true
  0.290, bit_mu_brk undetermined at its nominal 0.40 (true 0.418); after it (88-109 s) bit_mu_c
  undetermined, bit_mu_brk 0.548 (0.414-0.584) for a true 0.543, so bit_mu_brk is reported as
  moved.  With the stretch move before it, bit_mu_c was the one determined after the onset: 0.380
  (0.341-0.399) for a true 0.377.  In the condition's own prior (bit_mu_c up to 0.368) the after
  calibration was pinned at its edge (0.367, 90 % in 0.366-0.368): hence
  :func:`orchestrator.twin.follow.drifted_prior`.
Runtime: 1452 s on a loaded machine (load average 7-10), 375 s of it the training set and the bank.
The recalibration test alone: 1194 s wall at load 17-28 (353 CPU-s) with the evaluations in the
cache, most of it the training set, the bank and the friction step's two runs; its two
calibrations (30 runs of 41 s before the onset, 30 of 21 s after it) cost 185 CPU-s more (14 min
wall at load 25) when the cache is cold.
"""

import functools
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from friction_step import condition_step, friction_step  # noqa: E402
from live_file import append_live  # noqa: E402

from classifiers.drift import DriftSettings  # noqa: E402
from orchestrator.cli import main  # noqa: E402
from orchestrator.experiments.scenarios import get_scenario  # noqa: E402
from orchestrator.twin.follow import follow  # noqa: E402
from orchestrator.twin.twin import TwinSettings  # noqa: E402

pytestmark = pytest.mark.slow

#: Seed of every drift-test file, used by no other test or training set.
SEED = 9101
CHANGE_S, AFTER_S = 90.0, 40.0

@pytest.fixture(scope="module")
def model(tmp_path_factory):
    root = tmp_path_factory.mktemp("drift")
    assert main(["dataset", "--out", str(root / "data"), "--runs-per-class", "4", "--duration", "24",
                 "--model-variation", "0.15"]) == 0
    assert main(["train", "--data", str(root / "data"), "--out", str(root / "bank"), "--restarts", "1",
                 "--iter", "20", "--daq-copies", "1"]) == 0
    return root / "bank"


@functools.lru_cache(maxsize=None)
def _friction_step(scenario: str, factor: float):
    """:func:`friction_step` of this module's file, made once for the tests that follow it."""
    return friction_step(scenario, SEED, CHANGE_S, AFTER_S, factor)


def _follow_live(table, model, tmp_path):
    """Append ``table`` to a CSV file 2 s of data at a time while ``follow`` reads it."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    live = tmp_path / "live.csv"
    thread = append_live(table, live, 2000, 0.02)
    lives = []
    state = follow(live, model, tmp_path / "out", TwinSettings(), poll_s=0.01, max_idle_s=2.0, echo=print,
                   prognose=lambda condition: lives.append(condition) or 1.0)
    thread.join()
    return state


@pytest.mark.parametrize("scenario", ["BB-M", "SS-L", "SS-M", "WH-M"])
def test_a_30_percent_rise_of_bit_friction_is_a_drift_not_a_change_of_condition(scenario, model, tmp_path):
    control, info = _friction_step(scenario, 1.0)
    state = _follow_live(control, model, tmp_path / "control")
    print(f"{scenario} control (spliced at {info['spliced_at_s']:.2f} s): {state['changes']} {state['drifts']}")
    assert state["drifts"] == [] and [c["to"] for c in state["changes"]] == [scenario]

    changed, info = _friction_step(scenario, 1.3)
    assert info["label_after"] == scenario  # the downhole truth of the changed rig
    state = _follow_live(changed, model, tmp_path / "changed")
    print(f"{scenario} +30 % bit friction: {state['changes']} {state['drifts']}")
    assert [c["to"] for c in state["changes"]] == [scenario]
    drift, = state["drifts"]
    assert CHANGE_S - 5.0 <= drift["time_s"] <= CHANGE_S + 10.0
    assert drift["detected_s"] - CHANGE_S <= 30.0
    assert drift["statistics"]
    if "relabel" in drift:  # the windows' label moved, by less than a change of condition needs
        assert drift["posterior"][drift["relabel"]] - drift["posterior"][scenario] < DriftSettings().margin


@pytest.mark.parametrize("before, after", [("SS-M", "SS-H"), ("BB-M", "NORMAL"), ("NORMAL", "WH-M")])
def test_a_real_change_of_condition_is_still_reported_within_30_s(before, after, model, tmp_path):
    table, info = condition_step(before, after, SEED, CHANGE_S, AFTER_S)
    assert (info["label_before"], info["label_after"]) == (before, after)  # the downhole truth
    state = _follow_live(table, model, tmp_path)
    print(f"{before} -> {after} (spliced at {info['spliced_at_s']:.2f} s): {state['changes']} {state['drifts']}")
    changes = state["changes"]
    assert changes[0]["to"] == before and changes[-1]["to"] == after and state["drifts"] == []
    # the change is known within 30 s of the splice (first the move away, through UNKNOWN windows at
    # the seam if the bank finds them out of distribution), the new condition's severity within 35 s
    assert changes[1]["detected_s"] - CHANGE_S <= 30.0 and changes[-1]["detected_s"] - CHANGE_S <= 35.0


#: Recalibrated at the drift: both bit friction coefficients, which the drift scales by 1.3.
RECALIBRATED = ("drillstring.bit_mu_c", "drillstring.bit_mu_brk")
#: Evaluations of each of the two calibrations (the least for two parameters is 22).
BUDGET = 30


def test_recalibrating_at_the_drift_finds_the_bit_friction_risen_by_30_percent(model, tmp_path, capsys, monkeypatch):
    """``twin --follow --recalibrate``: the rig is calibrated (co-simulations through the master) on the
    rows before the drift's onset and on those from the onset to its detection, and the report names
    a bit friction coefficient as what moved, to within 10 % of its risen truth, inside its interval."""
    import orchestrator.twin.follow as following

    monkeypatch.setattr(following, "nominal_life", lambda condition, settings: 1.0)  # not what is tested here
    changed, _ = _friction_step("SS-M", 1.3)
    live, out = tmp_path / "live.csv", tmp_path / "out"
    thread = append_live(changed, live, 2000, 0.02)
    assert main(["twin", "--follow", str(live), "--model", str(model), "--out", str(out), "--max-idle", "2",
                 "--recalibrate", "--parameters", ",".join(RECALIBRATED), "--budget", str(BUDGET)]) == 0
    thread.join()
    printed = capsys.readouterr().out
    state = json.loads((out / "follow.json").read_text())
    assert [c["to"] for c in state["changes"]] == ["SS-M"], printed
    drift, = state["drifts"]
    assert abs(drift["time_s"] - CHANGE_S) <= 30.0 and drift["detected_s"] - CHANGE_S <= 30.0
    moved = drift["parameters"]
    assert moved and set(moved) <= set(RECALIBRATED), printed
    where = out / f"drift_{drift['time_s']:.0f}s"
    before, after = (json.loads((where / side / "calibration.json").read_text())["parameters"]
                     for side in ("before", "after"))
    sampled = get_scenario("SS-M").sample(SEED)["drillstring"]
    for name, value in moved.items():
        assert f"parameters that moved: {name} = " in printed or f", {name} = " in printed, printed
        truth = 1.3 * sampled[name.split(".")[1]]
        estimate = after[name]
        print(f"{name}: before {before[name]['median']:.4f} (identifiable {before[name]['identifiable']}), "
              f"after {estimate['median']:.4f} in {estimate['q05']:.4f}-{estimate['q95']:.4f}, true after {truth:.4f}")
        assert value == pytest.approx(estimate["median"]) and estimate["identifiable"]
        assert abs(estimate["median"] / truth - 1) <= 0.10
        assert estimate["q05"] <= truth <= estimate["q95"]
        assert 1.15 <= estimate["median"] / before[name]["median"] <= 1.6  # the rise, about the true x 1.3
