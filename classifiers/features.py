"""Frame features: the observation sequence an HMM sees.

A window of surface measurements is cut into short frames (default 0.25 s, several per stick-slip
period and about one bit-bounce impact per frame at lab speeds); each frame gives a few statistics
per channel, and the sequence of frames is what the HMM models.  Severity lives in amplitude, so
nothing is normalised per window: the one global scaler of the bank acts on these raw features.

Statistics of a frame ``x`` (``n`` samples at rate ``fs``), per channel:

``mean``
    Level of the channel (load torque in the current, operating speed).  Not used for the signed
    axial and lateral accelerations, whose frame means are zero physically and carry only the
    sensor's offset error (the DAQ draws a new one per run).
``log_std``
    ``log10(std(x) + floor)``: vibration amplitude; the floor (below any sensor's noise) keeps
    noise-free simulated channels finite.
``log_crest``
    ``log10((max|x - mean| + floor) / (std + floor))``: impulsiveness (bit-bounce impacts).
``log_freq``
    ``log10(fs / (2 pi) * std(diff x) / (std + floor) + 0.1 Hz)``: the mean frequency of the
    frame's spectrum (Rice's formula for a stationary process), separating forward from backward
    whirl and stick-slip from bounce.
``log_h2``
    ``log10(a_2 / (sqrt(2) std) + s_0)`` over a context of :data:`SPIN_CONTEXT_S` around the frame
    (several turns; a frame is less than half a turn): ``a_2`` is the Hann-windowed amplitude of the
    channel at twice the spin frequency (the context's mean rotary speed), so the statistic is the
    share of the channel's fluctuation at the second spin harmonic.  ``s_0 = sqrt(2 sum w^2) / sum w``
    is the share a structureless (white) fluctuation shows at any one frequency (0.039 for 2 s at
    1 kHz): shares below it are not told from noise, and the offset keeps them from being
    features (a bit bouncing over the three-lobed cam has almost all its speed ripple at three
    times the spin, a second-harmonic share of 0.2-0.5 %).  Forward whirl touches the wall
    once a turn for a share of the turn (its wall-contact duty, the whirl severity); the speed
    fluctuation's second-harmonic share grows with that duty (Spearman 0.70 over the forward-whirl
    runs of a 15 %-model-varied training set, where the frame statistics reach at most 0.35).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from fmus.signals import MEASUREMENTS

from classifiers.measurements import CHANNELS, sample_rate

#: Amplitude floor of each unit, far below the noise of the paper's sensors (Table 1), in SI units.
NOISE_FLOOR: dict[str, float] = {"A": 1e-4, "m/s2": 1e-3, "rad/s": 1e-4}

#: Statistics computed for each channel.  The names are checked against fmus.signals at import.
CHANNEL_STATISTICS: dict[str, tuple[str, ...]] = {
    "motor_current": ("mean", "log_std", "log_crest", "log_freq"),
    "axial_acceleration": ("log_std", "log_crest", "log_freq"),
    "rotary_speed": ("mean", "log_std", "log_crest", "log_freq", "log_h2"),
    "lateral_acceleration": ("log_std", "log_crest", "log_freq"),
}
if tuple(CHANNEL_STATISTICS) != CHANNELS:
    raise ImportError(f"classifiers.features: CHANNEL_STATISTICS {tuple(CHANNEL_STATISTICS)} != fmus.signals channels {CHANNELS}")

#: Feature names in observation-vector order, ``channel.statistic``.
FEATURE_NAMES: tuple[str, ...] = tuple(
    f"{channel}.{stat}" for channel, stats in CHANNEL_STATISTICS.items() for stat in stats
)

_FREQ_OFFSET_HZ = 0.1

#: Context of the spin-harmonic statistic, s (about three and a half turns at the lab's 11 rad/s).
SPIN_CONTEXT_S = 2.0


@dataclass(frozen=True)
class FrameSettings:
    """How a recording is cut into frames.

    Parameters
    ----------
    frame_s : float
        Frame length in s (default 0.25 s).  Windows and hops are whole numbers of frames.
    """

    frame_s: float = 0.25

    def __post_init__(self) -> None:
        if not (np.isfinite(self.frame_s) and self.frame_s > 0):
            raise ValueError(f"frame_s must be a positive number of seconds, got {self.frame_s!r}")

    def samples_per_frame(self, fs: float) -> int:
        """Number of samples in one frame at sample rate ``fs`` (Hz); at least 8 are needed."""
        n = int(round(self.frame_s * fs))
        if n < 8:
            raise ValueError(f"frame of {self.frame_s} s has {n} samples at {fs:.6g} Hz; at least 8 are needed")
        return n

    def frames(self, seconds: float) -> int:
        """Number of whole frames in ``seconds``."""
        return int(round(seconds / self.frame_s))


def frame_features(df: pd.DataFrame, settings: FrameSettings) -> np.ndarray:
    """Frame features of a checked measurement table.

    Parameters
    ----------
    df : pandas.DataFrame, shape (n_samples, 5)
        Checked measurement table (:func:`classifiers.measurements.check_measurements`).
    settings : FrameSettings
        Frame length.

    Returns
    -------
    numpy.ndarray, shape (n_frames, len(FEATURE_NAMES))
        One row per whole frame (a trailing partial frame is dropped), columns in
        :data:`FEATURE_NAMES` order, units as described in the module docstring.
    """
    fs = sample_rate(df)
    n = settings.samples_per_frame(fs)
    n_frames = len(df) // n
    if n_frames == 0:
        return np.empty((0, len(FEATURE_NAMES)))
    units = {s.name: s.unit for s in MEASUREMENTS}
    speed = df["rotary_speed"].to_numpy(dtype=float)[: n_frames * n]
    columns = []
    for channel, stats in CHANNEL_STATISTICS.items():
        floor = NOISE_FLOOR[units[channel]]
        x = df[channel].to_numpy(dtype=float)[: n_frames * n].reshape(n_frames, n)
        mean = x.mean(axis=1)
        std = x.std(axis=1)
        values = {
            "mean": lambda: mean,
            "log_std": lambda: np.log10(std + floor),
            "log_crest": lambda: np.log10((np.abs(x - mean[:, None]).max(axis=1) + floor) / (std + floor)),
            "log_freq": lambda: np.log10(
                fs / (2 * np.pi) * np.diff(x, axis=1).std(axis=1) / (std + floor) + _FREQ_OFFSET_HZ
            ),
            "log_h2": lambda: _spin_harmonic_share(x.ravel(), speed, fs, n, floor, 2),
        }
        columns.extend(values[stat]() for stat in stats)
    return np.column_stack(columns)


def _spin_harmonic_share(x: np.ndarray, speed: np.ndarray, fs: float, n: int, floor: float, harmonic: int) -> np.ndarray:
    """``log_h2`` of every frame: ``x`` and ``speed`` hold whole frames of ``n`` samples.

    Frame ``i``'s context is the :data:`SPIN_CONTEXT_S` of whole frames centred on it, shifted inside
    the recording at its ends (the whole recording when it is shorter).
    """
    n_frames = len(x) // n
    c = min(n_frames, max(1, int(round(SPIN_CONTEXT_S * fs / n))))
    length = c * n
    window = np.hanning(length)
    gain = 2.0 / window.sum()
    noise_share = np.sqrt(2.0 * np.sum(window**2)) / window.sum()  # s_0 of the module docstring
    t = np.arange(length) / fs
    starts = np.clip(np.arange(n_frames) - c // 2, 0, n_frames - c)
    share = {}
    for s in np.unique(starts):
        piece = x[s * n : s * n + length]
        spin = abs(float(speed[s * n : s * n + length].mean()))
        dev = piece - piece.mean()
        amplitude = gain * abs(np.dot(window * dev, np.exp(-1j * harmonic * spin * t)))
        share[s] = np.log10(amplitude / (np.sqrt(2.0) * dev.std() + floor) + noise_share)
    return np.array([share[s] for s in starts])


def window_starts(n_frames: int, window_frames: int, hop_frames: int) -> np.ndarray:
    """First frame of every whole window of ``window_frames`` frames, ``hop_frames`` apart.

    Returns
    -------
    numpy.ndarray of int, shape (n_windows,)
        Empty when the recording holds fewer than ``window_frames`` frames.
    """
    if window_frames < 1 or hop_frames < 1:
        raise ValueError(f"window and hop must be at least one frame, got {window_frames} and {hop_frames}")
    if n_frames < window_frames:
        return np.zeros(0, dtype=int)
    return np.arange(0, n_frames - window_frames + 1, hop_frames)
