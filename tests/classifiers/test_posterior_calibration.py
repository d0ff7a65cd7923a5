import numpy as np
import pytest
from vibration_synthetic import SEED

from classifiers.calibration import (
    TEMPERATURE_BOUNDS, expected_calibration_error, fit_temperature, likelihood_thresholds, log_posteriors,
)


def test_ece_hand_example():
    # Bins of width 0.1, intervals ((m-1)/10, m/10]:
    # 0.95 right -> |1 - 0.95|; 0.85 wrong -> 0.85; 0.65 right -> 0.35; 0.55 right -> 0.45; each weight 1/4.
    ece = expected_calibration_error(np.array([0.95, 0.85, 0.65, 0.55]), np.array([True, False, True, True]))
    assert ece == pytest.approx((0.05 + 0.85 + 0.35 + 0.45) / 4)


def test_ece_shared_bin_and_edges():
    # 0.91 and 0.99 share the last bin: accuracy 0.5, confidence 0.95 -> 0.45.
    assert expected_calibration_error(np.array([0.91, 0.99]), np.array([True, False])) == pytest.approx(0.45)
    # 0.1 belongs to the first bin (0, 0.1], 1.0 to the last.
    assert expected_calibration_error(np.array([0.1, 1.0]), np.array([False, True])) == pytest.approx(0.05)
    with pytest.raises(ValueError, match="confidence"):
        expected_calibration_error(np.array([1.2]), np.array([True]))


def test_temperature_recovers_the_generating_one():
    rng = np.random.default_rng(SEED)
    n, k, t_true = 4000, 5, 2.5
    avg_ll = rng.normal(0, 4, size=(n, k))
    p = np.exp(log_posteriors(avg_ll, t_true))
    y = np.array([rng.choice(k, p=row) for row in p])
    assert fit_temperature(avg_ll, y) == pytest.approx(t_true, rel=0.08)


def test_temperature_is_the_plain_nll_minimum():
    # Two windows, one right with margin 4 nats/frame, one wrong with margin 1: the NLL of
    # softmax(l / T) is minimal where d/dT [log(1 + e^(-4/T)) + log(1 + e^(1/T))] = 0, which is
    # 4 / (1 + e^(4/T)) = 1 / (1 + e^(-1/T)), solved numerically below (no softness rule on top).
    from scipy.optimize import brentq

    avg_ll = np.array([[0.0, -4.0], [-1.0, 0.0]])
    y = np.array([0, 0])
    t_star = brentq(lambda t: 4 / (1 + np.exp(4 / t)) - 1 / (1 + np.exp(-1 / t)), 0.1, 100)
    assert fit_temperature(avg_ll, y) == pytest.approx(t_star, rel=1e-3)
    assert 1.0 < t_star < 3.0


def test_separable_data_get_a_hard_temperature():
    # Every window right by 40 nats/frame or more: the data support full confidence.
    avg_ll = np.array([[0.0, -50.0], [-40.0, 0.0], [0.0, -60.0]])
    y = np.array([0, 1, 0])
    t = fit_temperature(avg_ll, y)
    assert TEMPERATURE_BOUNDS[0] <= t < 2.0
    assert np.exp(log_posteriors(avg_ll, t)[np.arange(3), y]).min() > 1 - 1e-8


def test_likelihood_thresholds_hand_example():
    # Class 0 own scores [1, 2, 3] (mean 2, var 2/3); class 1 own scores [10, 12] (mean 11, var 1).
    # Pooled residuals [-1, 0, 1, -1, 1]: variance 4/5.  Shrunk variances with weight 5:
    # class 0: (3 * 2/3 + 5 * 0.8) / 8 = 0.75; class 1: (2 * 1 + 5 * 0.8) / 7 = 6/7.
    avg_ll = np.array([[1, -9], [2, -9], [3, -9], [-9, 10], [-9, 12]], dtype=float)
    y = np.array([0, 0, 0, 1, 1])
    limits = likelihood_thresholds(avg_ll, y, n_sigma=2.0)
    np.testing.assert_allclose(limits, [2 - 2 * np.sqrt(0.75), 11 - 2 * np.sqrt(6 / 7)])
    with pytest.raises(ValueError, match="no held-out window"):
        likelihood_thresholds(avg_ll[:3], y[:3], 2.0)


def test_floor_recovers_label_noise_and_keeps_the_temperature():
    # Windows drawn from softmax(l / 1.5); then 8 % of the labels replaced by a uniform draw
    # (windows no model can place). The temperature alone softens everything to pay for them;
    # temperature and floor recover both.
    from classifiers.calibration import fit_calibration

    rng = np.random.default_rng(SEED)
    n, k, t_true, eps_true = 6000, 5, 1.5, 0.08
    avg_ll = rng.normal(0, 6, size=(n, k))
    p = np.exp(log_posteriors(avg_ll, t_true))
    y = np.array([rng.choice(k, p=row) for row in p])
    noisy = rng.random(n) < eps_true
    y[noisy] = rng.integers(k, size=int(noisy.sum()))
    t, eps = fit_calibration(avg_ll, y)
    assert t == pytest.approx(t_true, rel=0.1)
    assert eps == pytest.approx(eps_true, rel=0.25)
    assert fit_temperature(avg_ll, y) > 1.3 * t_true
    rows = np.arange(n)
    assert -log_posteriors(avg_ll, t, eps)[rows, y].mean() < -log_posteriors(avg_ll, fit_temperature(avg_ll, y))[rows, y].mean()


def test_floor_is_zero_without_label_noise():
    from classifiers.calibration import fit_calibration

    rng = np.random.default_rng(SEED + 1)
    avg_ll = rng.normal(0, 4, size=(3000, 4))
    y = np.array([rng.choice(4, p=row) for row in np.exp(log_posteriors(avg_ll, 2.0))])
    t, eps = fit_calibration(avg_ll, y)
    assert eps < 0.01
    assert t == pytest.approx(2.0, rel=0.1)
    floored = np.exp(log_posteriors(avg_ll[:3], 2.0, 0.2))
    assert floored.sum(axis=1) == pytest.approx(np.ones(3))
    assert floored.min() >= 0.2 / 4


def test_ece_run_bootstrap_draws_whole_runs():
    from classifiers.evaluation import ece_spread

    # one run: every resample is the data itself
    conf, correct = np.array([0.9, 0.6, 0.8]), np.array([True, False, True])
    one = ece_spread(conf, correct, np.array(["a", "a", "a"]))
    assert one["p5"] == one["p95"] == pytest.approx(expected_calibration_error(conf, correct))
    # two sure runs, two right windows and one wrong: AA gives 0, BB 1, AB or BA 1/3 (half the draws)
    two = ece_spread(np.array([1.0, 1.0, 1.0]), np.array([True, True, False]), np.array(["a", "a", "b"]))
    assert (two["p5"], two["p95"], two["runs"]) == (0.0, 1.0, 2)
    assert two["median"] == pytest.approx(1 / 3)


def test_run_bootstrap_of_an_accuracy_draws_whole_runs():
    from classifiers.evaluation import run_spread

    # run a right twice, run b wrong twice: AA gives 1, BB 0, AB or BA 1/2 (half the draws)
    right = np.array([True, True, False, False])
    spread = run_spread(lambda pick: np.mean(right[pick]), np.array(["a", "a", "b", "b"]))
    assert (spread["p5"], spread["median"], spread["p95"], spread["runs"]) == (0.0, 0.5, 1.0, 2)
