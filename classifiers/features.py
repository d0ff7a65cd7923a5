"""Frame features: the observation sequence an HMM sees, made not to depend on the acquisition chain.

A window of surface measurements is cut into short frames (default 0.25 s, several per stick-slip
period and about one bit-bounce impact per frame at lab speeds); each frame gives a few statistics
per channel, and the sequence of frames is what the HMM models.  Severity lives in amplitude, so
nothing is normalised per window: the one global scaler of the bank acts on these raw features.

What a DAQ changes and the physics does not must not move the features (issue 14; the envelope is
:mod:`classifiers.envelope`).  So, per channel, before any statistic:

1. **One band, one rate.**  The recording is resampled onto :data:`CANONICAL_RATE_HZ` through a
   zero-phase band limit (flat to :data:`PASS_HZ`, a raised-cosine edge to :data:`BAND_HZ`,
   applied to the recording's spectrum after its end-to-end line is taken out, so the recording
   needs no periodic extension).  Whatever the sample rate (500 Hz to 10 kHz) and anti-alias
   filter (any order from 0.35 of the rate, which passes 175 Hz or more), the features see the
   same 0-100 Hz, which holds the platform ring of bit bounce (50-100 Hz) and the stick-slip and
   spin content of the current and speed.
2. **Offsets out.**  A signed acceleration is zero-mean physically: its frame means carry only the
   sensor's offset and are no feature (the mean of the current and speed is a level: load torque,
   operating speed).
3. **The noise floor from the measurement itself.**  White noise (sensor noise and quantisation)
   is flat up to the Nyquist frequency, while the drillstring's spectrum falls steeply above
   200 Hz and is cut by the anti-alias filter; :func:`white_noise_rms` reads the level in the
   recording's top band (:data:`NOISE_BAND` of the sample rate: the median periodogram over its
   bins, median over 0.25 s frames).  Its share in the feature band, ``n_B^2`` (of at most the
   envelope's largest noise), is subtracted from each frame's variance and a fixed floor ``F^2``
   (:class:`NoiseFloor`: half the envelope's largest white noise at its lowest rate) is added:
   every statistic is that of the signal plus exactly the floor noise, whatever noise the chain
   had.  Below ``F`` a signal is not told apart from noise.

Statistics of a frame ``y`` of the band-limited signal (``n`` samples at ``f_c``), per channel,
with ``v = max(var(y) - n_B^2, 0) + F^2`` (``F`` the shape floor; ``log_std`` has a lower one):

``mean``
    Level of the channel (current and speed only).
``log_std``
    ``0.5 log10(v)`` with the amplitude floor ``F_a = FLOOR_SHARE F``: vibration amplitude above it.
``log_kurt``
    ``log10(max(3 + k_4 / v^2, 1))`` with ``k_4`` the frame's fourth cumulant: impulsiveness
    (bit-bounce impacts).  Gaussian noise adds nothing to ``k_4``, so only ``v`` carries the floor.
``log_freq``
    ``log10(sqrt(d / v) / (2 pi) + 0.1 Hz)`` with ``d = max(var(f_c diff y) - D n_B^2, 0) + D F^2``:
    the mean frequency of the frame's spectrum (Rice's formula), noise replaced by the floor the
    same way; ``D`` is the derivative variance per unit variance of band-limited white noise
    (:data:`DERIVATIVE_GAIN`).  Separates forward from backward whirl and stick-slip from bounce.
``log_h2``
    ``log10(a_2 / (sqrt(2 v_c)) + s_0)`` over a context of :data:`SPIN_CONTEXT_S` around the frame
    (several turns): ``a_2`` is the Hann-windowed amplitude of the channel at twice the spin
    frequency (the context's mean rotary speed; its mean square with the noise's part replaced by
    the floor's), ``v_c`` the context's variance above the floor,
    so the statistic is the share of the channel's fluctuation at the second spin harmonic; ``s_0
    = sqrt(2 sum w^2) / sum w`` is the share a structureless fluctuation shows at any one frequency.
    Forward whirl touches the wall once a turn for a share of the turn (its wall-contact duty, the
    whirl severity); the speed fluctuation's second-harmonic share grows with that duty.

A channel the table lacks (all NaN, :func:`classifiers.measurements.check_measurements`) gives NaN
features; the bank marginalises them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.fft import irfft, next_fast_len, rfft, rfftfreq

from classifiers.measurements import CHANNELS, sample_rate

#: Statistics computed for each channel.  The names are checked against fmus.signals at import.
CHANNEL_STATISTICS: dict[str, tuple[str, ...]] = {
    "motor_current": ("mean", "log_std", "log_kurt", "log_freq"),
    "axial_acceleration": ("log_std", "log_kurt", "log_freq"),
    "rotary_speed": ("mean", "log_std", "log_kurt", "log_freq", "log_h2"),
    "lateral_acceleration": ("log_std", "log_kurt", "log_freq"),
}
if tuple(CHANNEL_STATISTICS) != CHANNELS:
    raise ImportError(f"classifiers.features: CHANNEL_STATISTICS {tuple(CHANNEL_STATISTICS)} != fmus.signals channels {CHANNELS}")

#: Feature names in observation-vector order, ``channel.statistic``.
FEATURE_NAMES: tuple[str, ...] = tuple(
    f"{channel}.{stat}" for channel, stats in CHANNEL_STATISTICS.items() for stat in stats
)

#: Channel index (``CHANNELS`` order) of every feature, shape (n_features,).
FEATURE_CHANNEL: np.ndarray = np.array([CHANNELS.index(name.split(".")[0]) for name in FEATURE_NAMES])

#: Rate of the band-limited signals the statistics are computed on, Hz (the envelope's lowest rate).
CANONICAL_RATE_HZ = 500.0
#: Feature band: flat to PASS_HZ, raised-cosine edge to BAND_HZ.
PASS_HZ = 80.0
BAND_HZ = 100.0
#: Band of the white-noise estimate, as fractions of the recording's sample rate.
NOISE_BAND = (0.40, 0.49)

_FREQ_OFFSET_HZ = 0.1

#: Context of the spin-harmonic statistic, s (about three and a half turns at the lab's 11 rad/s).
SPIN_CONTEXT_S = 2.0


def _band_gain(f: np.ndarray) -> np.ndarray:
    """Amplitude response of the feature band at frequencies ``f`` (Hz)."""
    edge = np.clip((f - PASS_HZ) / (BAND_HZ - PASS_HZ), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * edge))


def _band_integrals() -> tuple[float, float]:
    f = np.linspace(0.0, 0.5 * CANONICAL_RATE_HZ, 200001)
    power = _band_gain(f) ** 2
    derivative = (2.0 * CANONICAL_RATE_HZ * np.sin(np.pi * f / CANONICAL_RATE_HZ)) ** 2
    width = float(np.trapezoid(power, f))
    return width, float(np.trapezoid(power * derivative, f)) / width


#: Noise-equivalent width of the feature band (Hz), and ``D``: variance of ``f_c diff y`` per unit
#: variance of band-limited white noise ``y`` ((rad/s)^2).
BAND_WIDTH_HZ, DERIVATIVE_GAIN = _band_integrals()


#: The amplitude floor's share of the envelope's worst in-band noise (rms).  The noise estimate is
#: good to about 10 % in variance, so a measurement at the envelope's worst, its noise taken out,
#: is left within a fraction of a floor this low, while quiet channels (forward whirl's lateral
#: acceleration, 0.08-0.15 m/s2 against an in-band noise of up to 0.18 m/s2) still show above it.
#: The shape statistics (kurtosis, mean frequency, spin harmonic) keep the whole worst noise as
#: their floor: their sampling error grows with the noise taken out faster than the variance's.
FLOOR_SHARE = 0.5


@dataclass(frozen=True)
class NoiseFloor:
    """The noise floor of the features, set by a DAQ envelope.

    Attributes
    ----------
    variance : numpy.ndarray, shape (n_channels,)
        ``F^2`` of ``log_std``, each channel, in-band, channel units squared: :data:`FLOOR_SHARE`
        of the envelope's largest white noise at its lowest rate, squared.
    shape_variance : numpy.ndarray, shape (n_channels,)
        ``F^2`` of the other statistics: the envelope's largest white noise at its lowest rate, in-band.
    max_noise : numpy.ndarray, shape (n_channels,)
        The envelope's largest white-noise rms of each channel: no more than this is taken out of a
        measurement (an estimate above it holds the drillstring's own upper band).
    """

    variance: np.ndarray
    shape_variance: np.ndarray
    max_noise: np.ndarray

    @classmethod
    def of(cls, max_white_rms: np.ndarray, min_rate_hz: float) -> "NoiseFloor":
        """The floor of an envelope's largest white noise ``max_white_rms`` (rms at the sample rate)
        and lowest rate ``min_rate_hz``."""
        max_white_rms = np.asarray(max_white_rms, dtype=float)
        worst = max_white_rms**2 * BAND_WIDTH_HZ / (0.5 * min_rate_hz)
        return cls(FLOOR_SHARE**2 * worst, worst, max_white_rms)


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
        self.samples_per_frame(CANONICAL_RATE_HZ)

    def samples_per_frame(self, fs: float) -> int:
        """Number of samples in one frame at sample rate ``fs`` (Hz); at least 8 are needed."""
        n = int(round(self.frame_s * fs))
        if n < 8:
            raise ValueError(f"frame of {self.frame_s} s has {n} samples at {fs:.6g} Hz; at least 8 are needed")
        return n

    def frames(self, seconds: float) -> int:
        """Number of whole frames in ``seconds``."""
        return int(round(seconds / self.frame_s))


def band_limited(x: np.ndarray, fs: float) -> np.ndarray:
    """``x`` (sampled at ``fs`` Hz) in the feature band, resampled to :data:`CANONICAL_RATE_HZ`.

    Returns the ``round(len(x) * f_c / fs)`` samples from ``x``'s first instant on.
    """
    n = len(x)
    m = max(2, int(round(n * CANONICAL_RATE_HZ / fs)))
    trend = x[0] + (x[-1] - x[0]) * np.arange(n) / max(1, n - 1)
    # The residual starts and ends at zero, so zero padding to a fast FFT length adds no edge.
    padded = next_fast_len(n, real=True)
    spectrum = rfft(x - trend, padded) * _band_gain(rfftfreq(padded, 1.0 / fs))
    out = max(m, int(round(padded * CANONICAL_RATE_HZ / fs)))
    kept = np.zeros(out // 2 + 1, dtype=complex)
    k = min(len(kept), len(spectrum))
    kept[:k] = spectrum[:k]
    y = irfft(kept, out)[:m] * (out / padded)
    return y + np.interp(np.arange(m) * (padded / out), np.arange(n), trend)


def white_noise_rms(x: np.ndarray, fs: float, frame_s: float = 0.25, quantile: float = 0.5) -> float:
    """Rms of the white noise on ``x`` (at ``fs`` Hz, the units of ``x``), read in :data:`NOISE_BAND`.

    The periodogram of a 0.25 s Hann-windowed frame is exponentially distributed about the noise's
    spectral density, whose median is ``ln 2`` of the mean; the median over the band's bins is
    robust to spectral lines, and the ``quantile`` over the frames (default their median) to
    intermittent impacts.  A low quantile reads the recording's quietest stretches, where
    intermittent signal in the band (backward whirl's impacts ring the lateral channel's top band
    in most frames) is absent, at the cost of reading white noise low by a factor that depends on
    the bins per frame: 0.74 at 500 Hz, 0.93 at 10 kHz for the 0.1 quantile.
    """
    if not 0.0 < quantile < 1.0:
        raise ValueError(f"quantile must lie in (0, 1), got {quantile!r}")
    n = max(8, int(round(frame_s * fs)))
    n_frames = len(x) // n
    if n_frames == 0:
        return float("nan")
    frames = x[: n_frames * n].reshape(n_frames, n)
    window = np.hanning(n)
    spectrum = np.fft.rfft((frames - frames.mean(axis=1, keepdims=True)) * window, axis=1)
    density = 2.0 * np.abs(spectrum) ** 2 / (fs * np.sum(window**2))
    f = np.fft.rfftfreq(n, 1.0 / fs)
    band = (f >= NOISE_BAND[0] * fs) & (f <= NOISE_BAND[1] * fs)
    if not band.any():
        return float("nan")
    level = float(np.quantile(np.median(density[:, band], axis=1), quantile)) / np.log(2.0)
    return float(np.sqrt(level * 0.5 * fs))


def noise_rms(df: pd.DataFrame, quantile: float = 0.5) -> np.ndarray:
    """:func:`white_noise_rms` of every channel of a checked table, shape (n_channels,); NaN if absent."""
    fs = sample_rate(df)
    return np.array([white_noise_rms(df[c].to_numpy(dtype=float), fs, quantile=quantile) for c in CHANNELS])


def frame_features(df: pd.DataFrame, settings: FrameSettings, floor: NoiseFloor,
                   noise: np.ndarray | None = None) -> np.ndarray:
    """Frame features of a checked measurement table.

    Parameters
    ----------
    df : pandas.DataFrame, shape (n_samples, 5)
        Checked measurement table (:func:`classifiers.measurements.check_measurements`).
    settings : FrameSettings
        Frame length.
    floor : NoiseFloor
        The features' noise floor (of the bank's DAQ envelope).
    noise : numpy.ndarray, shape (n_channels,), optional
        White-noise rms of each channel (default: :func:`noise_rms` of ``df``).

    Returns
    -------
    numpy.ndarray, shape (n_frames, len(FEATURE_NAMES))
        One row per whole frame of the band-limited signals (a trailing partial frame is dropped),
        columns in :data:`FEATURE_NAMES` order, units as described in the module docstring; NaN
        columns for a channel the table lacks.
    """
    fs = sample_rate(df)
    fc = CANONICAL_RATE_HZ
    n = settings.samples_per_frame(fc)
    noise = noise_rms(df) if noise is None else np.asarray(noise, dtype=float)
    signals = {}
    for channel in CHANNELS:
        x = df[channel].to_numpy(dtype=float)
        signals[channel] = None if np.isnan(x).all() else band_limited(x, fs)
    length = min(len(y) for y in signals.values() if y is not None) if any(y is not None for y in signals.values()) else 0
    n_frames = length // n
    if n_frames == 0:
        return np.empty((0, len(FEATURE_NAMES)))
    speed = signals["rotary_speed"]
    columns = []
    for j, (channel, stats) in enumerate(CHANNEL_STATISTICS.items()):
        y = signals[channel]
        if y is None:
            columns.extend(np.full(n_frames, np.nan) for _ in stats)
            continue
        frames = y[: n_frames * n].reshape(n_frames, n)
        # The measurement's in-band noise is taken out (at most the envelope's), the floor's put in.
        removed = min(noise[j], floor.max_noise[j]) ** 2 * BAND_WIDTH_HZ / (0.5 * fs) if np.isfinite(noise[j]) else 0.0
        floor_var = floor.shape_variance[j]
        mean = frames.mean(axis=1)
        dev = frames - mean[:, None]
        signal_var = np.maximum(dev.var(axis=1) - removed, 0.0)
        var = signal_var + floor_var
        values = {
            "mean": lambda: mean,
            "log_std": lambda: 0.5 * np.log10(signal_var + floor.variance[j]),
            "log_kurt": lambda: np.log10(np.maximum(3.0 + ((dev**4).mean(axis=1) - 3.0 * dev.var(axis=1) ** 2) / var**2, 1.0)),
            "log_freq": lambda: np.log10(np.sqrt(
                (np.maximum((fc * np.diff(frames, axis=1)).var(axis=1) - DERIVATIVE_GAIN * removed, 0.0)
                 + DERIVATIVE_GAIN * floor_var) / var) / (2 * np.pi) + _FREQ_OFFSET_HZ),
            "log_h2": lambda: _spin_harmonic_share(y[: n_frames * n], speed[: n_frames * n], fc, n, removed, floor_var, 2),
        }
        columns.extend(values[stat]() for stat in stats)
    return np.column_stack(columns)


def _spin_harmonic_share(x: np.ndarray, speed: np.ndarray, fs: float, n: int, removed: float, floor: float,
                         harmonic: int) -> np.ndarray:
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
    # Mean square amplitude of band-limited white noise of unit variance (flat density 1 / BAND_WIDTH_HZ,
    # per-sample variance fs / (2 BAND_WIDTH_HZ) as white noise) at any frequency of the band.
    noise_power = gain**2 * np.sum(window**2) * fs / (2.0 * BAND_WIDTH_HZ)
    t = np.arange(length) / fs
    starts = np.clip(np.arange(n_frames) - c // 2, 0, n_frames - c)
    share = {}
    for s in np.unique(starts):
        piece = x[s * n : s * n + length]
        spin = abs(float(speed[s * n : s * n + length].mean()))
        dev = piece - piece.mean()
        amplitude = gain * abs(np.dot(window * dev, np.exp(-1j * harmonic * spin * t)))
        # The noise's part of the amplitude, mean square per unit in-band variance, replaced by the floor's.
        amplitude2 = max(amplitude**2 - noise_power * removed, 0.0) + noise_power * floor
        spread = np.sqrt(2.0 * (max(dev.var() - removed, 0.0) + floor))
        share[s] = np.log10(np.sqrt(amplitude2) / spread + noise_share)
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
