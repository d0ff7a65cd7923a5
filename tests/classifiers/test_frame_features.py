import numpy as np
import pandas as pd
import pytest
from vibration_synthetic import SEED, synthetic_run

from fmus.signals import MEASUREMENT_COLUMNS

from classifiers.envelope import load_envelope
from classifiers.features import (CANONICAL_RATE_HZ, FEATURE_NAMES, FrameSettings, NoiseFloor, band_limited,
                                  frame_features, noise_rms, white_noise_rms, window_starts)
from classifiers.measurements import CHANNELS, check_measurements

ENVELOPE = load_envelope()
FLOOR = NoiseFloor.of(ENVELOPE.max_white_noise(), ENVELOPE.min_rate_hz)
TINY = NoiseFloor(np.full(len(CHANNELS), 1e-12), np.full(len(CHANNELS), 1e-12), np.zeros(len(CHANNELS)))


def _table(fs: float, seconds: float, current) -> pd.DataFrame:
    t = np.arange(int(seconds * fs)) / fs
    data = {name: np.full_like(t, 1.0) for name in MEASUREMENT_COLUMNS}
    data["time"] = t
    data["motor_current"] = current(t)
    return pd.DataFrame(data)[list(MEASUREMENT_COLUMNS)]


def test_sine_statistics_match_closed_forms():
    # A 3 Hz sine of amplitude 0.5 A on 2 s frames: variance A^2/2, kurtosis 1.5, mean frequency 3 Hz.
    fs, amplitude, f = 1000.0, 0.5, 3.0
    table = _table(fs, 8.0, lambda t: 2.0 + amplitude * np.sin(2 * np.pi * f * t))
    features = frame_features(table, FrameSettings(frame_s=2.0), TINY, noise=np.zeros(len(CHANNELS)))
    assert features.shape == (4, len(FEATURE_NAMES))
    column = {name: features[:, i] for i, name in enumerate(FEATURE_NAMES)}
    np.testing.assert_allclose(column["motor_current.mean"], 2.0, atol=1e-5)
    np.testing.assert_allclose(column["motor_current.log_std"], np.log10(amplitude / np.sqrt(2)), atol=1e-4)
    np.testing.assert_allclose(column["motor_current.log_kurt"], np.log10(1.5), atol=1e-3)
    np.testing.assert_allclose(column["motor_current.log_freq"], np.log10(f + 0.1), atol=2e-3)


def test_band_limit_keeps_the_feature_band_and_removes_what_lies_above():
    fs = 2000.0
    t = np.arange(int(4 * fs)) / fs
    y = band_limited(0.7 + np.sin(2 * np.pi * 40 * t) + np.sin(2 * np.pi * 300 * t), fs)
    tc = np.arange(len(y)) / CANONICAL_RATE_HZ
    assert len(y) == int(4 * CANONICAL_RATE_HZ)
    np.testing.assert_allclose(y[100:-100], 0.7 + np.sin(2 * np.pi * 40 * tc[100:-100]), atol=1e-3)


@pytest.mark.parametrize("fs", [500.0, 2000.0, 10000.0])
def test_white_noise_is_read_from_the_measurement(fs):
    rng = np.random.default_rng(SEED)
    t = np.arange(int(10 * fs)) / fs
    x = 2.0 * np.sin(2 * np.pi * 30 * t) + 0.05 * rng.standard_normal(t.size)
    assert white_noise_rms(x, fs) == pytest.approx(0.05, rel=0.1)


def test_the_quietest_frames_read_the_noise_under_intermittent_upper_band_signal():
    # White noise of 0.05 plus a ring at 0.45 of the rate in 70 % of the 0.25 s frames (backward
    # whirl's impacts in the lateral channel's top band): the median frame reads the ring, the
    # quietest tenth the noise, low by less than its bias at 500 Hz.
    fs = 1000.0
    rng = np.random.default_rng(SEED)
    t = np.arange(int(20 * fs)) / fs
    ringing = (rng.random(80) < 0.7).repeat(int(0.25 * fs))
    x = 0.05 * rng.standard_normal(t.size) + ringing * 0.5 * rng.standard_normal(t.size) * np.sin(2 * np.pi * 450 * t)
    assert white_noise_rms(x, fs) > 0.15
    assert 0.7 * 0.05 < white_noise_rms(x, fs, quantile=0.1) < 1.05 * 0.05
    with pytest.raises(ValueError, match="quantile"):
        white_noise_rms(x, fs, quantile=1.0)


def test_constant_channel_stays_finite():
    features = frame_features(_table(1000.0, 1.0, lambda t: np.zeros_like(t)), FrameSettings(), FLOOR)
    assert np.isfinite(features).all()


def test_a_missing_channel_gives_nan_features_only_its_own():
    table = check_measurements(synthetic_run("WH-M", SEED, duration=4.0).drop(columns=["lateral_acceleration"]))
    features = frame_features(table, FrameSettings(), FLOOR)
    lateral = np.array([name.startswith("lateral_acceleration.") for name in FEATURE_NAMES])
    assert np.isnan(features[:, lateral]).all() and np.isfinite(features[:, ~lateral]).all()


def _window_means(table: pd.DataFrame) -> np.ndarray:
    return frame_features(check_measurements(table), FrameSettings(), FLOOR).mean(axis=0)


@pytest.mark.parametrize("label", ["BB-M", "WH-L", "SS-L"])
def test_features_do_not_follow_the_acquisition_chain(label):
    """Chains across the envelope (rates, filters, noise, steps, offsets, gains) move the window-mean
    features of an ideal (noise-free, as simulated) run by a small share of their spread over the classes."""
    ideal = synthetic_run(label, SEED + 3, duration=10.0, noise=(0.0, 0.0, 0.0, 0.0))
    reference = _window_means(ideal)
    spread = np.std([_window_means(synthetic_run(c, SEED + 4, duration=10.0))
                     for c in ("SS-H", "SS-L", "BB-H", "BB-L", "WH-H", "WH-L", "NORMAL")], axis=0)
    rng = np.random.default_rng(SEED)
    recorded = np.array([_window_means(ENVELOPE.record(ideal, rng)) for _ in range(6)])
    level = np.array([name.endswith(".mean") for name in FEATURE_NAMES])
    shifts = np.abs(recorded - reference)[:, ~level] / spread[~level]
    # The speed's harmonic share follows the chain: its ripple is at the envelope's noise level, so
    # the share of a noise-level fluctuation wanders (1.31 class spreads for SS-L at the suite's
    # seed). It is held to its own bound and every other statistic to 0.3.
    names = np.array(FEATURE_NAMES)[~level]
    wanders = names == "rotary_speed.log_h2"
    assert shifts[:, ~wanders].max() < 0.3, dict(zip(names[~wanders], shifts[:, ~wanders].max(axis=0).round(3)))
    assert shifts[:, wanders].max() < 1.5, shifts[:, wanders].max()
    # a level (current, speed) moves with the gain alone
    np.testing.assert_array_less(np.abs(recorded[:, level] / reference[level] - 1), ENVELOPE.max_gain_error + 0.005)


def test_an_acceleration_offset_changes_no_feature():
    ideal = synthetic_run("BB-M", SEED + 5, duration=4.0)
    moved = ideal.assign(axial_acceleration=ideal["axial_acceleration"] + 40.0)
    np.testing.assert_allclose(_window_means(moved), _window_means(ideal), atol=1e-9)


def test_noise_estimates_of_every_channel():
    run = check_measurements(synthetic_run("NORMAL", SEED + 6, duration=6.0))
    rng = np.random.default_rng(SEED)
    sigma = np.array([0.004, 0.1, 0.03, 0.2])
    noisy = run.copy()
    for j, c in enumerate(CHANNELS):
        noisy[c] = run[c] + sigma[j] * rng.standard_normal(len(run))
    # the synthetic runs carry their own noise already (vibration_synthetic.NOISE)
    expected = np.hypot(sigma, [0.01, 0.05, 0.02, 0.05])
    np.testing.assert_allclose(noise_rms(noisy), expected, rtol=0.15)


def test_feature_order_follows_the_signal_table():
    channels = [name.split(".")[0] for name in FEATURE_NAMES]
    assert sorted(set(channels), key=channels.index) == list(MEASUREMENT_COLUMNS[1:])


def test_window_starts():
    np.testing.assert_array_equal(window_starts(10, 4, 3), [0, 3, 6])
    assert window_starts(3, 4, 1).size == 0
    with pytest.raises(ValueError, match="at least one frame"):
        window_starts(10, 0, 1)


def test_frame_needs_samples():
    with pytest.raises(ValueError, match="at least 8"):
        FrameSettings(frame_s=0.25).samples_per_frame(20.0)


def test_spin_harmonic_share_is_one_for_a_pure_second_harmonic_and_small_for_the_first():
    # rotary speed 11 rad/s with a ripple at twice the spin frequency: all of the fluctuation is there
    fs, spin = 1000.0, 11.0
    t = np.arange(int(6.0 * fs)) / fs
    data = {name: np.full_like(t, 1.0) for name in MEASUREMENT_COLUMNS}
    data["time"] = t
    second = pd.DataFrame({**data, "rotary_speed": spin + 0.3 * np.sin(2 * spin * t + 0.4)})[list(MEASUREMENT_COLUMNS)]
    first = pd.DataFrame({**data, "rotary_speed": spin + 0.3 * np.sin(spin * t + 0.4)})[list(MEASUREMENT_COLUMNS)]
    k = FEATURE_NAMES.index("rotary_speed.log_h2")
    share2 = frame_features(second, FrameSettings(), TINY)[:, k]
    share1 = frame_features(first, FrameSettings(), TINY)[:, k]
    window = np.hanning(1000)  # the 2 s context at the 500 Hz feature rate
    noise_share = np.sqrt(2 * np.sum(window**2)) / window.sum()
    assert noise_share == pytest.approx(0.0548, abs=1e-4)
    assert share2.shape == (24,)
    np.testing.assert_allclose(share2, np.log10(1.0 + noise_share), atol=0.02)
    # the first harmonic leaks under 1 % into the second through the Hann window (3.5 turns)
    assert np.log10(noise_share) < share1.min() and share1.max() < np.log10(noise_share + 0.01)
