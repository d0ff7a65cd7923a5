"""The declared DAQ envelope, measurements outside it, and channels missing or dead (issue 14)."""

import json
import re
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import multivariate_normal, norm
from vibration_synthetic import SEED, synthetic_run

from orchestrator.cli import main

from classifiers.envelope import DEFAULT_ENVELOPE, DAQEnvelope, load_envelope
from classifiers.gmmhmm import build_gmmhmm, marginal_arrays
from classifiers.hmm_bank import HMMBank
from classifiers.labels import UNKNOWN
from classifiers.measurements import CHANNELS, check_measurements


@pytest.mark.parametrize("covariance_type", ["diag", "full"])
def test_marginal_model_is_the_gaussian_of_the_kept_dimensions(covariance_type):
    rng = np.random.default_rng(SEED)
    n_features = 4
    mean = rng.normal(size=n_features)
    if covariance_type == "diag":
        covars = rng.uniform(0.5, 2.0, size=(1, 1, n_features))
    else:
        a = rng.normal(size=(n_features, n_features))
        covars = (a @ a.T + n_features * np.eye(n_features))[None, None]
    arrays = {"startprob": np.ones(1), "transmat": np.ones((1, 1)), "weights": np.ones((1, 1)),
              "means": mean[None, None], "covars": covars}
    keep = np.array([True, False, True, True])
    model = build_gmmhmm(marginal_arrays(arrays, covariance_type, keep), covariance_type)
    x = rng.normal(size=(5, n_features))
    if covariance_type == "diag":
        expected = norm.logpdf(x[:, keep], mean[keep], np.sqrt(covars[0, 0, keep])).sum()
    else:
        expected = multivariate_normal.logpdf(x[:, keep], mean[keep], covars[0, 0][np.ix_(keep, keep)]).sum()
    assert model.score(x[:, keep]) == pytest.approx(expected, rel=1e-9)


def test_envelope_file_round_trip_and_bad_files(tmp_path, capsys):
    envelope = load_envelope()
    assert DAQEnvelope.from_dict(envelope.to_dict()) == envelope
    assert envelope.max_white_noise()[CHANNELS.index("axial_acceleration")] == pytest.approx(np.hypot(0.3, 0.25 / np.sqrt(12)))
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT_ENVELOPE.read_text().replace("max_noise = 0.3", "max_noise = -0.3", 1))
    code = main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "m"), "--daq-envelope", str(bad)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "bad.toml" in err[0] and "max_noise must be a non-negative number" in err[0]


def test_the_model_directory_records_the_envelope(model_dir):
    document = json.loads((model_dir / "model.json").read_text())
    assert DAQEnvelope.from_dict(document["daq_envelope"]) == load_envelope()
    assert sorted(tuple(c["absent"]) for c in document["calibration"]) == sorted([()] + [(c,) for c in CHANNELS])


def test_three_channels_are_classified_by_marginalisation_and_say_so(capsys, model_dir, tmp_path):
    run = synthetic_run("BB-M", SEED + 60, duration=25.0).drop(columns=["lateral_acceleration"])
    run.to_csv(tmp_path / "m.csv", index=False)
    assert main(["classify", "--model", str(model_dir), "--input", str(tmp_path / "m.csv"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert [w["label"] for w in result["windows"]] == ["BB-M", "BB-M"]
    assert all(w["channels"] == ["motor_current", "axial_acceleration", "rotary_speed"] for w in result["windows"])
    assert all("lateral_acceleration missing: classified on" in w["reason"] for w in result["windows"])
    assert [c["channel"] for c in result["acquisition"]] == ["motor_current", "axial_acceleration", "rotary_speed"]


def test_a_dead_channel_is_marginalised_and_two_are_unknown(model_dir):
    bank = HMMBank.load(model_dir)
    run = synthetic_run("SS-M", SEED + 61, duration=20.0)
    stuck = run.assign(rotary_speed=float(run["rotary_speed"].iloc[500]))
    result = bank.classify_frame(stuck)
    assert result.labels == ["SS-M"] and "rotary_speed flat-lined: classified on" in result.reasons[0]
    # classified by the models with the speed's dimensions marginalised out, and calibrated as such
    assert result.channels[0] == ("motor_current", "axial_acceleration", "lateral_acceleration")
    # (Its posterior is that subset's calibrated posterior, not a bound of the four-channel one: at
    # the suite's seed it is 0.864 against 0.834 on all four channels.)
    both = stuck.assign(motor_current=0.0)
    result = bank.classify_frame(both)
    assert result.labels == [UNKNOWN] and "at most one channel is marginalised" in result.reasons[0]


def test_noise_outside_the_envelope_is_unknown_with_the_channel_and_figure(capsys, model_dir, tmp_path):
    run = synthetic_run("WH-M", SEED + 62, duration=20.0)
    rng = np.random.default_rng(SEED)
    run["axial_acceleration"] += 3.0 * rng.standard_normal(len(run))  # 10 x the envelope's 0.3 m/s2
    run.to_csv(tmp_path / "m.csv", index=False)
    assert main(["classify", "--model", str(model_dir), "--input", str(tmp_path / "m.csv")]) == 0
    out = capsys.readouterr().out
    window = [line for line in out.splitlines() if line.strip().startswith("0.00")][0]
    assert "UNKNOWN" in window
    figure = re.search(r"axial_acceleration: noise ([0-9.]+) m/s2 rms, ([0-9.]+) x the envelope's 0.309 m/s2", window)
    assert figure and float(figure[1]) == pytest.approx(3.0, rel=0.1) and float(figure[2]) == pytest.approx(9.7, rel=0.1)
    lines = [line for line in out.splitlines() if "OUTSIDE THE ENVELOPE" in line]
    assert len(lines) == 1 and lines[0].strip().startswith("axial_acceleration")


def test_a_class_allowance_for_its_own_upper_band_explains_no_window_that_class_does_not_explain(model_dir):
    # Every class but NORMAL allowed a lateral top band 20 times the envelope's noise, as backward
    # whirl's impacts need: a window with 5 times the envelope's lateral noise is named outside it
    # when it is unlikely under its best class, whichever that is.
    bank = HMMBank.load(model_dir)
    j = CHANNELS.index("lateral_acceleration")
    envelope_noise = bank.envelope_.max_white_noise()[j]
    limit = bank.noise_limit_.copy()
    limit[:, j] = 20 * envelope_noise
    limit[bank.classes_.index("NORMAL"), j] = 1.5 * envelope_noise
    bank.fitted_ = replace(bank.fitted_, noise_limit=limit)
    run = synthetic_run("BB-M", SEED + 63, duration=20.0)
    run["lateral_acceleration"] += 5 * envelope_noise * np.random.default_rng(SEED).standard_normal(len(run))
    table = check_measurements(run)
    best = bank.classes_.index("BB-M")
    assert bank.acquisition(table, best_class=best)[1] == []
    outside = bank.acquisition(table, best_class=best, explained=False)[1]
    assert len(outside) == 1 and outside[0].startswith("lateral_acceleration: noise")
    result = bank.classify_frame(run)
    assert result.labels == [UNKNOWN] and result.best[0] != "NORMAL"
    assert "outside the DAQ envelope: lateral_acceleration: noise" in result.reasons[0]
