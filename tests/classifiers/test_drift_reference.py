"""The drift test's reference spread: the long-run standard deviation of autocorrelated block means."""

import numpy as np
import pytest

from classifiers.drift import MAX_AUTOCORRELATION, DriftMonitor, long_run_sd

SEED = 16016


def _ar1(rho: float, n: int, rng: np.random.Generator) -> np.ndarray:
    x = np.empty(n)
    x[0] = rng.normal()
    for t in range(1, n):
        x[t] = rho * x[t - 1] + np.sqrt(1 - rho ** 2) * rng.normal()
    return x


def test_autocorrelated_block_means_get_the_long_run_spread_and_independent_ones_their_own():
    print(f"seed {SEED}")
    rng = np.random.default_rng(SEED)
    blocks = np.column_stack([_ar1(0.7, 20000, rng), rng.normal(size=20000)])
    sd = long_run_sd(blocks, np.array([0, 1]))
    # an AR(1) of unit variance: the running mean's spread is sqrt((1 + 0.7) / (1 - 0.7)) = 2.38 of one block's
    assert sd[0] == pytest.approx(np.sqrt(1.7 / 0.3), rel=0.05)
    assert sd[1] == pytest.approx(1.0, rel=0.03)
    # measured spread of such a sum: the mean of 25 consecutive blocks varies as sd / 5
    means = blocks[: 20000 // 25 * 25, 0].reshape(-1, 25).mean(axis=1)
    assert means.std() * 5 == pytest.approx(sd[0], rel=0.15)


def test_a_channels_fluctuation_statistics_share_their_largest_autocorrelation_a_level_keeps_its_own():
    rng = np.random.default_rng(SEED + 1)
    wander, noise = _ar1(0.8, 15, rng), rng.normal(size=(15, 3))
    blocks = np.column_stack([noise[:, 0], wander, noise[:, 1], noise[:, 2]])
    names = ("lateral_acceleration.log_std", "lateral_acceleration.log_freq", "motor_current.mean",
             "motor_current.log_std")
    monitor = DriftMonitor(names, np.zeros(4), np.ones(4), 0.25, 20.0)
    sd = long_run_sd(blocks, monitor._group)
    one_block = blocks.std(axis=0, ddof=1)
    x = wander - wander.mean()
    rho = min(float((x[1:] * x[:-1]).sum() / (x * x).sum()), MAX_AUTOCORRELATION)
    assert rho > 0.3  # the wandering statistic's own, from 15 blocks
    # the lateral spread, independent here, is scaled by its channel's frequency statistic's
    assert sd[0] / one_block[0] == pytest.approx(np.sqrt((1 + rho) / (1 - rho)))
    assert sd[1] / one_block[1] == pytest.approx(np.sqrt((1 + rho) / (1 - rho)))
    # the current's level and spread are not the lateral channel's
    assert sd[2] / one_block[2] < sd[0] / one_block[0] and sd[3] / one_block[3] < sd[0] / one_block[0]
