"""The calibrated model's form from the measurement: the segment count whose statistics match it,
the simplest where the chaos noise does not tell candidates apart."""

import json

import numpy as np
import pytest

from fmus.errors import InputError
from orchestrator.calibration.form import FORM_SEEDS, FormScore, choose_form, form_cost, parse_segments

DURATION = 7.5  # [s]: the 2 s start-up and the 5 s the statistics need, and a little more


def test_segments_option_reads_a_count_a_list_or_auto():
    assert parse_segments(None, 9) is None
    assert parse_segments("12", 9) == (12,)
    assert parse_segments("15, 6,9", 9) == (6, 9, 15)
    assert parse_segments("auto", 9) == (9, 12, 15)
    assert parse_segments("auto", 30) == (30, 40, 50)  # a candidate beyond the FMU's 60 would be left out
    assert form_cost((9,)) == 0 and form_cost((9, 12, 15)) == 3 * FORM_SEEDS
    for text, message in (("0", r"in \[2, 60\], got 0"), ("61", "got 61"), ("x", "a list N,M,... or auto"),
                          ("9,9", "names a form twice"), ("", "give a segment count")):
        with pytest.raises(InputError, match=message):
            parse_segments(text, 9)


def test_the_simplest_form_within_the_noise_of_the_best_is_chosen():
    # 12 is best, 9 within two standard errors of it (0.3 < 2 * hypot(0.2, 0.2)), 15 is not: 9 wins
    scores = [FormScore(9, 1.3, 0.2, 4), FormScore(12, 1.0, 0.2, 4), FormScore(15, 2.0, 0.2, 4)]
    choice = choose_form(scores)
    assert choice.n_segments == 9 and "does not tell them apart" in choice.rule
    # with a tighter error the measurement tells 9 from 12
    tight = [FormScore(9, 1.3, 0.05, 4), FormScore(12, 1.0, 0.05, 4), FormScore(15, 2.0, 0.05, 4)]
    assert choose_form(tight).n_segments == 12 and choose_form(tight).rule == "the best distance"
    doc = choose_form(tight).to_json()
    assert doc["n_segments"] == 12 and doc["candidates"]["15"] == {"distance": 2.0, "error": 0.05, "evaluations": 4}


def test_whirl_data_is_assigned_the_form_that_simulated_it():
    """Co-simulated whirl data (WH-L, nominal values, no DAQ) at 6 and at 9 segments: each is assigned
    its own form among the two, by about two distance units (the lateral band powers move with the
    bending modes of the string)."""
    from orchestrator.calibration.rig import score_forms
    from orchestrator.calibration.rig import rig_model, rig_parameters
    from orchestrator.calibration.statistics import DrillstringStatistics
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    scenario, system = get_scenario("WH-L"), builtin_system()
    parameters, _ = rig_parameters(scenario)
    nominal = {p.name: p.prior.nominal for p in parameters}
    for truth in (6, 9):
        table = rig_model(system, scenario, parameters, DURATION, truth).simulate(nominal, 424242)
        observed = DrillstringStatistics(scenario.settle)(table)
        choice, simulated = score_forms(observed, scenario, system, parameters, DURATION, (6, 9), workers=1)
        d = {s.n_segments: s.distance for s in choice.scores}
        print(f"data at {truth} segments: {choice.summary()}")
        assert simulated == 2 * FORM_SEEDS
        assert choice.n_segments == truth, choice.summary()
        other = 9 if truth == 6 else 6
        assert d[other] - d[truth] > 1.0, d


@pytest.mark.slow  # a calibration of one parameter with two candidate forms: about 30 s of CPU
def test_calibrate_writes_the_form_chosen_and_each_candidates_score(tmp_path, capsys):
    from orchestrator.calibration.result import read_calibration
    from orchestrator.cli import main
    from orchestrator.experiments.emulate import emulate
    from orchestrator.experiments.scenarios import get_scenario

    table, _ = emulate(get_scenario("SS-M"), 31337, DURATION)
    table.to_csv(tmp_path / "meas.csv", index=False)
    out = tmp_path / "cal"
    assert main(["calibrate", "--input", str(tmp_path / "meas.csv"), "--condition", "SS-M", "--out", str(out),
                 "--parameters", "motor.k", "--budget", "25", "--segments", "6,9", "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    doc = json.loads((out / "calibration.json").read_text())
    form = doc["form"]
    assert set(form["candidates"]) == {"6", "9"} and form["n_segments"] in (6, 9)
    assert all(c["evaluations"] == FORM_SEEDS and np.isfinite(c["distance"]) for c in form["candidates"].values())
    assert read_calibration(out).n_segments == form["n_segments"] == doc["n_segments"]
    assert doc["sensitivity"]["evaluations"] == 25  # the form's 8 evaluations spent of the budget
    assert f"form: {form['n_segments']} segments" in printed
