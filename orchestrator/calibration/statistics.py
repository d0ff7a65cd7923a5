"""What a surface measurement of the chaotic drillstring determines: statistics of its four channels.

A run of the drillstring is chaotic: two runs of one rig from slightly different starts (cam phase,
initial bow) part sample by sample within a few turns, yet their distributions and spectra agree.
So the calibration compares distributions and spectra, never samples.  Every statistic is computed
after the start-up transient (the scenario's ``settle``) on the channel band-limited to the
classifier's feature band (0-100 Hz at 500 Hz, :func:`classifiers.features.band_limited`), which
removes what the acquisition chain adds above it (sample rate, anti-alias filter).  The white noise
of the chain is read from the recording's top band (:func:`classifiers.features.white_noise_rms`)
and its in-band share taken out of every variance, a fixed floor of one 12-bit step put in
(:data:`FLOOR_RMS`): an amplitude below the floor is not told apart from quantisation.  A signed
acceleration's mean carries only its sensor's offset and is no statistic.

========================  =========  ==============================================================
statistic                 unit       why
========================  =========  ==============================================================
current.mean              A          the mean load torque (bit and wall friction, WOB) over k, R
current.log_std           log10 A    torque fluctuation: stick-slip severity, bit-bounce torque
current.q05, current.q95  A          the torque distribution's tails: peak torque before a slip
speed.mean                rad/s      operating speed: supply voltage, motor k and R, mean load
speed.log_std             log10      the speed swing of stick-slip and whirl
speed.q05, speed.q95      rad/s      the slip peak and the stuck floor of the speed distribution
speed.stuck               1          share of time the top is nearly stopped (|w| < 0.5 rad/s)
speed.log_f               log10 Hz   power-weighted mean frequency below 10 Hz: the stick-slip
                                     period (torsional stiffness G, inertia, friction drop)
axial.log_std             log10      axial vibration: bit bounce, cam step, WOB, platform stiffness
axial.log_p_low/mid/high  log10      band powers 0-20 / 20-50 / 50-100 Hz: the platform ring and
                                     axial modes (E, coupling and platform stiffness, damping)
axial.log_kurt            log10      impulsiveness of the bit's impacts
lateral.log_std           log10      lateral vibration: whirl and wall contact (wall friction)
lateral.log_p_low/mid/h.  log10      where the lateral energy sits: whirl frequency and bending modes
lateral.log_kurt          log10      impulsiveness of wall impacts
========================  =========  ==============================================================

Band powers and standard deviations are logarithms because they span decades between conditions,
and a gain error of the chain (about 1 %) then shifts them by a constant the distance's scale
absorbs (:data:`SCALE_FLOOR`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from fmus.errors import InputError

#: Shortest stretch of measurement after the start-up the statistics need [s]: a few stick-slip
#: periods (1-3 s at lab speeds) for the spectrum below 10 Hz to have a peak.
MIN_SECONDS = 5.0
#: Speed below which the string top counts as stuck [rad/s] (3 % of the lab's 11 rad/s).
STUCK_SPEED = 0.5
#: Bands of the acceleration powers [Hz].
BANDS = ((0.0, 20.0), (20.0, 50.0), (50.0, 100.0))
#: Band of the stick-slip frequency [Hz].
SLOW_BAND = (0.2, 10.0)
#: Floor of each channel's in-band rms (current A, axial m/s2, speed rad/s, lateral m/s2): one
#: step of the paper's 12-bit DAQ over its ranges (:mod:`classifiers.daq`).
FLOOR_RMS = {"motor_current": 10.0 / 4096, "axial_acceleration": 2 * 98.0665 / 4096,
             "rotary_speed": 100.0 / 4096, "lateral_acceleration": 2 * 98.0665 / 4096}


@dataclass(frozen=True)
class Statistic:
    """One statistic: its name, unit and the smallest scale its distance may have.

    The scale of its distance is at least ``max(floor, relative * |nominal value|)``: what the
    acquisition chain leaves uncertain where the chaos spread over seeds is smaller (a 1 % gain
    error is 0.004 in log10 of an amplitude and 1 % of a level; one 12-bit step).
    """

    name: str
    unit: str
    floor: float
    relative: float = 0.0


def _table() -> tuple[Statistic, ...]:
    out = [Statistic("current.mean", "A", 0.003, 0.01), Statistic("current.log_std", "log10 A", 0.01),
           Statistic("current.q05", "A", 0.003, 0.01), Statistic("current.q95", "A", 0.003, 0.01),
           Statistic("speed.mean", "rad/s", 0.03, 0.01), Statistic("speed.log_std", "log10 rad/s", 0.01),
           Statistic("speed.q05", "rad/s", 0.05, 0.01), Statistic("speed.q95", "rad/s", 0.05, 0.01),
           Statistic("speed.stuck", "1", 0.01), Statistic("speed.log_f", "log10 Hz", 0.01)]
    for ch in ("axial", "lateral"):
        out += [Statistic(f"{ch}.log_std", "log10 m/s2", 0.01)]
        out += [Statistic(f"{ch}.log_p_{b}", "log10 (m/s2)2", 0.02) for b in ("low", "mid", "high")]
        out += [Statistic(f"{ch}.log_kurt", "log10 1", 0.01)]
    return tuple(out)


#: The drillstring's statistics in the order :class:`DrillstringStatistics` returns them.
STATISTICS = _table()


def _noise_free_variance(y: np.ndarray, removed: float, floor: float) -> float:
    return max(float(np.var(y)) - removed, 0.0) + floor**2


def _band_power(y: np.ndarray, fs: float, band: tuple, removed_density: float, floor_density: float) -> float:
    """Power of ``y`` in ``band`` [Hz]: the periodogram summed, the chain's white noise replaced by the floor's."""
    spectrum = np.abs(np.fft.rfft(y - y.mean())) ** 2 * 2.0 / (fs * len(y))
    f = np.fft.rfftfreq(len(y), 1.0 / fs)
    inside = (f >= band[0]) & (f < band[1])
    df = fs / len(y)
    width = band[1] - band[0]
    return max(float(spectrum[inside].sum() * df) - removed_density * width, 0.0) + floor_density * width


@dataclass(frozen=True)
class DrillstringStatistics:
    """The statistics of a surface measurement table (``time`` + the four channels), after ``settle`` [s].

    Calling it returns ``{name: value}`` in :data:`STATISTICS` order; a table too short for them
    (less than :data:`MIN_SECONDS` after ``settle``) is an :class:`~fmus.errors.InputError`.
    """

    settle: float = 2.0

    def __call__(self, table: pd.DataFrame) -> dict:
        from classifiers.features import BAND_WIDTH_HZ, CANONICAL_RATE_HZ, band_limited, white_noise_rms
        from classifiers.measurements import drop_settle, sample_rate

        t = table["time"].to_numpy(float)
        if len(t) < 2 or t[-1] - t[0] - self.settle < MIN_SECONDS:
            span = t[-1] - t[0] if len(t) > 1 else 0.0
            raise InputError(f"the measurement spans {span:.3g} s: the statistics need {MIN_SECONDS:g} s after "
                             f"the {self.settle:g} s start-up, {self.settle + MIN_SECONDS:g} s in all")
        fs = sample_rate(table)
        kept = drop_settle(table, self.settle)
        fc = CANONICAL_RATE_HZ
        out = {}
        for channel, short in (("motor_current", "current"), ("rotary_speed", "speed"),
                               ("axial_acceleration", "axial"), ("lateral_acceleration", "lateral")):
            x = kept[channel].to_numpy(float)
            noise = white_noise_rms(x, fs)
            # The chain's white noise inside the feature band (noise power is spread up to fs/2).
            removed = (noise**2 * BAND_WIDTH_HZ / (0.5 * fs)) if np.isfinite(noise) else 0.0
            y = band_limited(x, fs)
            floor = FLOOR_RMS[channel]
            log_std = 0.5 * np.log10(_noise_free_variance(y, removed, floor))
            if short in ("current", "speed"):
                out[f"{short}.mean"] = float(np.mean(y))
                out[f"{short}.log_std"] = float(log_std)
                out[f"{short}.q05"], out[f"{short}.q95"] = (float(q) for q in np.quantile(y, [0.05, 0.95]))
            if short == "speed":
                out["speed.stuck"] = float(np.mean(np.abs(y) < STUCK_SPEED))
                out["speed.log_f"] = float(np.log10(_slow_frequency(y, fc)))
            if short in ("axial", "lateral"):
                out[f"{short}.log_std"] = float(log_std)
                density = removed / BAND_WIDTH_HZ
                for name, band in zip(("low", "mid", "high"), BANDS):
                    out[f"{short}.log_p_{name}"] = float(np.log10(_band_power(y, fc, band, density, floor**2 / BAND_WIDTH_HZ)))
                dev = y - y.mean()
                var = _noise_free_variance(y, removed, floor)
                kurt = 3.0 + (np.mean(dev**4) - 3.0 * np.var(y) ** 2) / var**2
                out[f"{short}.log_kurt"] = float(np.log10(max(kurt, 1.0)))
        return {s.name: out[s.name] for s in STATISTICS}


def _slow_frequency(y: np.ndarray, fs: float) -> float:
    """Mean frequency of ``y``'s squared periodogram in :data:`SLOW_BAND` [Hz]: the squared power
    weights the stick-slip peak over the broadband floor, and varies smoothly with the parameters
    where a peak's bin would jump."""
    p = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(len(y)))) ** 2
    f = np.fft.rfftfreq(len(y), 1.0 / fs)
    inside = (f >= SLOW_BAND[0]) & (f <= SLOW_BAND[1])
    w = p[inside] ** 2
    return float(np.sum(f[inside] * w) / np.sum(w)) if w.sum() > 0 else SLOW_BAND[0]


def scales(statistics: tuple, spread: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """Scale of each statistic's distance, shape (n_stats,): its spread over seeds at nominal (the
    chaos noise) in quadrature with its :class:`Statistic` floor."""
    floor = np.array([max(s.floor, s.relative * abs(m)) for s, m in zip(statistics, nominal)])
    return np.sqrt(np.asarray(spread, float) ** 2 + floor**2)
