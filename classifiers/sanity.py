"""Explicit sensor-sanity checks of a window, independent of the HMMs.

Four statistics per channel and window, on the raw samples:

``std``
    Standard deviation.  A flat-lined or dropped channel (stuck value, zeros) has none.
``spike``
    Isolated samples far from their neighbours.  The residual ``r = x - medfilt5(x)`` removes
    everything a 5-point median follows (mechanical transients of the string and platform last
    several samples); a sample's isolation is how far its ``|r|`` stands above the larger ``|r|``
    of its two neighbours (a glitch is one sample, while the ringing of a wall or base impact
    leaves large residuals on neighbouring samples too: with the plain residual peak, the
    backward-whirl impacts set the lateral limit at 23 times the local spread and 20-sigma
    glitches on a quiet channel passed).  The window is cut into frames, and each frame's largest
    isolation is divided by the typical spread around it: the larger of the median of ``std(r)``
    and ``SIGNAL_FRACTION`` times the median of ``std(x)`` over the frame and its neighbours
    (``SPREAD_FRAMES`` in all), plus :data:`SPREAD_FLOOR`.  The share of the signal's own spread
    keeps one-sample errors far smaller than the signal (interpolation of a jittered time base at
    a sharp onset of a noise-free signal) from counting as glitches.  The statistic is the
    ``SPIKE_RANK``-th largest frame value: a start-up transient or one impact lifts a frame or two,
    glitches repeat across the window.  Robust to the rig's gain and offset (a ratio of residuals),
    to the start-up transient of a run and to a change of condition inside the window (a local
    median of spreads).
``clip``
    Plateau at either extreme: samples within 1e-9 of the window's range from its maximum
    (minimum), divided by one plus the samples in the band just below it (the larger of 1 % of the
    range and 1.5 quantisation steps, the step being the median spacing of the window's distinct
    values).  A smooth peak puts fewer samples at the very top than just below it (about 0.5 for a
    sine); a clipped signal piles them up at the rail.  This needs a continuous signal: on a
    quantised noise-only channel the top code is always a plateau, so the next statistic decides.
``rail``
    Share of the window's samples sitting exactly at an ADC rail code of the channel's configured
    range (the lowest or highest 12-bit code of :class:`classifiers.daq.DAQSettings`, within a
    thousandth of a step).  Quantised noise in the middle of the range never reaches those codes;
    a clipped channel sits on them whatever the signal level, so the check is measured against the
    configured range, never against the window's own extremes.  Valid emulator windows touch the
    rails at most a few samples (the hardest backward-whirl impacts, the stall current at start-up).

Limits are learned from valid training windows: a channel is flat below ``FLAT_FRACTION`` of the
smallest training std (the check is off for a channel that is constant in some training window),
spiky or clipped above ``MARGIN`` times the largest training value, and never below the absolute
floors ``SPIKE_MIN``, ``CLIP_MIN`` and ``RAIL_MIN``.  Train with DAQ copies (``HMMBank(daq_copies=...)``) so the
limits see what quantisation and sensor noise do to valid windows.  A flat-lined channel is
reported apart (:meth:`SensorLimits.flat`): the bank classifies such a window on the other channels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.ndimage import median_filter

from classifiers.daq import DAQSettings
from classifiers.measurements import CHANNELS

STATISTICS = ("std", "spike", "clip", "rail")
FLAT_FRACTION = 0.05
MARGIN = 1.25
SPIKE_MIN = 6.0
CLIP_MIN = 3.0
#: Smallest share of a window's samples at a rail code that counts as clipping (20 samples in a
#: 20 s window at 1 kHz; valid emulator windows have at most 3).
RAIL_MIN = 1e-3
#: Rank (1 = largest) of the frame value taken as a window's spike statistic.
SPIKE_RANK = 3
#: Frame length of the spike statistic, samples (0.25 s at the DAQ's 1 kHz).
SPIKE_FRAME = 250
#: Frames (centred) over which the median residual spread is taken.
SPREAD_FRAMES = 5
#: Share of the channel's own spread that a sample's isolation is also measured against.
SIGNAL_FRACTION = 0.3
#: Smallest residual spread of each channel (channel units): half the DAQ model's sensor noise, so
#: a noise-free simulated channel's tiny residuals do not make every transient a "spike".
SPREAD_FLOOR: tuple[float, ...] = tuple(0.5 * v for v in DAQSettings().noise_std)


def rail_codes(settings: DAQSettings = DAQSettings()) -> np.ndarray:
    """Values of the lowest and highest ADC code of every channel, shape (n_channels, 2)."""
    lsb = settings.lsb()
    return np.array([(lo + 0.5 * q, hi - 0.5 * q) for (lo, hi), q in zip(settings.ranges, lsb)])


_RAILS = rail_codes()
_RAIL_TOL = 1e-3 * DAQSettings().lsb()


def _clip_statistic(x: np.ndarray) -> float:
    hi, lo = float(x.max()), float(x.min())
    span = hi - lo
    if span <= 0:
        return 0.0
    levels = np.unique(x)
    step = float(np.median(np.diff(levels))) if levels.size > 2 else span
    tol = 1e-9 * span
    band = max(1e-2 * span, 1.5 * step)
    worst = 0.0
    for distance in (hi - x, x - lo):
        top = np.count_nonzero(distance <= tol)
        near = np.count_nonzero((distance > tol) & (distance <= band))
        worst = max(worst, top / (near + 1.0))
    return worst


def _isolation(residual: np.ndarray) -> np.ndarray:
    a = np.abs(residual)
    neighbours = np.maximum(np.r_[a[1:], 0.0], np.r_[0.0, a[:-1]])
    return np.clip(a - neighbours, 0.0, None)


def _spike_statistic(x: np.ndarray, residual: np.ndarray, floor: float) -> float:
    n_frames = len(residual) // SPIKE_FRAME
    isolation = _isolation(residual)
    if n_frames < SPIKE_RANK + 1:
        frames, isolated, signal = residual[None, :], isolation[None, :], x[None, :]
    else:
        shape = (n_frames, SPIKE_FRAME)
        frames = residual[: n_frames * SPIKE_FRAME].reshape(shape)
        isolated = isolation[: n_frames * SPIKE_FRAME].reshape(shape)
        signal = x[: n_frames * SPIKE_FRAME].reshape(shape)
    # Typical spread around each frame: the median over it and its neighbours, so one spiky frame
    # does not raise its own yardstick and a change of condition inside the window moves it along.
    spread = np.maximum(median_filter(frames.std(axis=1), size=SPREAD_FRAMES, mode="nearest"),
                        SIGNAL_FRACTION * median_filter(signal.std(axis=1), size=SPREAD_FRAMES, mode="nearest")) + floor
    peaks = isolated.max(axis=1) / spread
    return float(np.sort(peaks)[-min(SPIKE_RANK, len(peaks))])


def _rail_statistic(x: np.ndarray, j: int) -> float:
    at_rail = (np.abs(x - _RAILS[j, 0]) <= _RAIL_TOL[j]) | (np.abs(x - _RAILS[j, 1]) <= _RAIL_TOL[j])
    return float(np.count_nonzero(at_rail)) / max(1, x.size)


def window_statistics(df: pd.DataFrame, sample_slices: list[slice]) -> np.ndarray:
    """Sanity statistics of every window of a recording.

    Parameters
    ----------
    df : pandas.DataFrame, shape (n_samples, 5)
        Checked measurement table.
    sample_slices : list of slice
        Sample range of each window.

    Returns
    -------
    numpy.ndarray, shape (n_windows, n_channels, 4)
        ``std`` (channel units), ``spike``, ``clip`` and ``rail`` (dimensionless), channels in
        :data:`classifiers.measurements.CHANNELS` order.
    """
    out = np.empty((len(sample_slices), len(CHANNELS), len(STATISTICS)))
    for j, channel in enumerate(CHANNELS):
        x = df[channel].to_numpy(dtype=float)
        residual = x - median_filter(x, size=5, mode="nearest")
        for i, window in enumerate(sample_slices):
            xw = x[window]
            out[i, j] = (float(xw.std()), _spike_statistic(xw, residual[window], SPREAD_FLOOR[j]), _clip_statistic(xw),
                         _rail_statistic(xw, j))
    return out


@dataclass(frozen=True)
class SensorLimits:
    """Limits of the sanity statistics, one value per channel (``CHANNELS`` order).

    Attributes
    ----------
    min_std : tuple of float
        A window whose std is below this is flat-lined (0 disables the check), channel units.
    max_spike, max_clip, max_rail : tuple of float
        A window above these has a spike or a clipped channel.
    """

    min_std: tuple[float, ...]
    max_spike: tuple[float, ...]
    max_clip: tuple[float, ...]
    max_rail: tuple[float, ...]

    @classmethod
    def fit(cls, stats: np.ndarray) -> "SensorLimits":
        """Learn limits from the statistics of valid windows, shape (n_windows, n_channels, 4)."""
        stats = np.asarray(stats, dtype=float)
        if stats.ndim != 3 or stats.shape[1:] != (len(CHANNELS), len(STATISTICS)) or len(stats) == 0:
            raise ValueError(f"sanity statistics must have shape (n>0, {len(CHANNELS)}, {len(STATISTICS)}), got {stats.shape}")
        return cls(
            min_std=tuple(float(v) for v in FLAT_FRACTION * stats[:, :, 0].min(axis=0)),
            max_spike=tuple(float(v) for v in np.maximum(SPIKE_MIN, MARGIN * stats[:, :, 1].max(axis=0))),
            max_clip=tuple(float(v) for v in np.maximum(CLIP_MIN, MARGIN * stats[:, :, 2].max(axis=0))),
            max_rail=tuple(float(v) for v in np.maximum(RAIL_MIN, MARGIN * stats[:, :, 3].max(axis=0))),
        )

    def flat(self, stats: np.ndarray) -> np.ndarray:
        """Flat-lined (stuck or dropped) channels of every window, boolean shape (n_windows, n_channels).

        A channel that does not move at all is flat whatever the limit (a coarse ADC can hold a
        quiet channel on one code in a valid training window, which turns the limit off).
        """
        std = np.asarray(stats, dtype=float)[:, :, 0]
        return (std < np.asarray(self.min_std)) | (std == 0)

    def faults(self, stats: np.ndarray, flat: bool = True) -> list[str]:
        """One entry per window: ``''`` if the window is sane, else what is wrong.

        Parameters
        ----------
        stats : numpy.ndarray, shape (n_windows, n_channels, 4)
            From :func:`window_statistics`.
        flat : bool
            Report flat-lined channels too (the bank marginalises them instead).

        Returns
        -------
        list of str
            For example ``'rotary_speed flat-lined; motor_current spikes'``.
        """
        reasons = []
        flat_lined = self.flat(stats)
        for w, window in enumerate(np.asarray(stats, dtype=float)):
            found = []
            for j, channel in enumerate(CHANNELS):
                std, spike, clip, rail = window[j]
                if flat and flat_lined[w, j]:
                    found.append(f"{channel} flat-lined")
                elif spike > self.max_spike[j]:
                    found.append(f"{channel} spikes")
                if not flat_lined[w, j] and (clip > self.max_clip[j] or rail > self.max_rail[j]):
                    found.append(f"{channel} clipped")
            reasons.append("; ".join(found))
        return reasons
