"""The calibration directory's format: what calibrate writes, the twin reads back unchanged."""

import json

import numpy as np
import pandas as pd
import pytest

from fmus.errors import InputError
from orchestrator.calibration.result import (Calibration, Estimate, Prior, nested, read_calibration,
                                             split_name)


def _calibration(n=400, seed=3):
    rng = np.random.default_rng(seed)
    mu = rng.uniform(0.27, 0.33, n)
    v = rng.uniform(11.0, 13.0, n)
    samples = pd.DataFrame({"drillstring.bit_mu_c": mu, "motor.v": v, "weight": np.full(n, 1.0 / n)})
    est = (Estimate("drillstring.bit_mu_c", "1", Prior(0.3, 0.25, 0.35), float(np.median(mu)),
                    float(np.quantile(mu, 0.05)), float(np.quantile(mu, 0.95)), True),
           Estimate("motor.v", "V", Prior(12.0, 10.0, 14.0), float(np.median(v)),
                    float(np.quantile(v, 0.05)), float(np.quantile(v, 0.95)), False))
    return Calibration("SS-M", est, samples, {"distance": 0.42}, n_segments=12,
                       source={"path": "meas.csv"}, acquisition="none")


def test_round_trip_keeps_estimates_samples_and_form(tmp_path):
    cal = _calibration()
    (tmp_path / "calibration.json").write_text(json.dumps(cal.to_json()))
    cal.samples.to_csv(tmp_path / "posterior.csv", index=False)
    back = read_calibration(tmp_path)
    assert back.estimates == cal.estimates
    assert back.condition == "SS-M" and back.n_segments == 12 and back.acquisition == "none"
    assert back.values() == {"drillstring": {"bit_mu_c": cal.estimates[0].median, "n_segments": 12},
                             "motor": {"v": cal.estimates[1].median}}
    draws = back.draws(200, seed=1)
    mus = np.array([d["drillstring"]["bit_mu_c"] for d in draws])
    # draws come from the ensemble: inside its range, and spread like it (uniform 0.27-0.33: std 0.0173)
    assert mus.min() >= 0.27 and mus.max() <= 0.33
    assert mus.std() == pytest.approx(0.06 / np.sqrt(12), rel=0.15)


def test_weights_decide_the_draws(tmp_path):
    cal = _calibration(n=2)
    samples = cal.samples.assign(weight=[1.0, 0.0])
    cal = Calibration(cal.condition, cal.estimates, samples, cal.fit)
    draws = cal.draws(20)
    assert {d["drillstring"]["bit_mu_c"] for d in draws} == {samples["drillstring.bit_mu_c"].iloc[0]}


def test_names_and_bad_directories_are_one_line_errors(tmp_path):
    assert split_name("motor.R") == ("motor", "R")
    assert nested({"motor.R": 1, "motor.k": 2}) == {"motor": {"R": 1.0, "k": 2.0}}
    with pytest.raises(InputError, match="component.parameter"):
        split_name("bit_mu_c")
    with pytest.raises(InputError, match="not a calibration directory"):
        read_calibration(tmp_path)
    (tmp_path / "calibration.json").write_text('{"format": "drilltwin-calibration", "version": 1, "condition": "SS-M", "parameters": {"motor.R": {}}}')
    with pytest.raises(InputError, match="malformed calibration"):
        read_calibration(tmp_path)
    with pytest.raises(InputError, match="prior"):
        Prior(1.0, 2.0, 3.0)
