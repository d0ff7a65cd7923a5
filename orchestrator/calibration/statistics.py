"""What a surface measurement of the chaotic drillstring determines: statistics of its four channels.

A run of the drillstring is chaotic: two runs of one rig from slightly different starts (cam phase,
initial bow) part sample by sample within a few turns, yet their distributions and spectra agree.
So the calibration compares distributions and spectra, never samples.  Every statistic is computed
after the start-up transient (the scenario's ``settle``) on the channel band-limited to the
classifier's feature band (0-100 Hz at 500 Hz, :func:`classifiers.features.band_limited`), which
removes what the acquisition chain adds above it (sample rate, anti-alias filter).

What else the chain leaves uncertain depends on which chain the measurement went through
(:data:`ACQUISITIONS`).  Through the paper's DAQ (``"daq"``, :mod:`classifiers.daq`), the white
noise of the chain is read from the recording's top band (:func:`classifiers.features.white_noise_rms`)
and its in-band share taken out of every variance, a fixed floor of one 12-bit step put in
(:func:`floor_rms`): an amplitude below the floor is not told apart from quantisation; and each
statistic's distance has a scale of at least what the chain's gain error and steps leave uncertain
(:data:`STATISTICS`).  A record with no chain (``"none"``: simulated, as the recovery test's) has
no noise to take out, and its floors are at the numerical level only (:data:`NUMERICAL_RESOLUTION`):
there an axial vibration far below one DAQ step (WH-L's, some 0.04 mm/s2 rms) still moves with the
weight on bit, and the levels' chaos spread (0.02 % of the mean current) sets their scales.  A signed acceleration's mean carries only its sensor's offset and is no statistic.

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
absorbs (:attr:`Statistic.floor`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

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
#: The acquisition chains a measurement can have gone through: the paper's 12-bit DAQ
#: (:mod:`classifiers.daq`), or none (an exact record, simulated).
ACQUISITIONS = ("daq", "none")
#: The chain of a measurement nobody says otherwise of: a rig's, recorded through the DAQ.
DEFAULT_ACQUISITION = "daq"
#: Relative resolution of an exact record: the 9 significant digits drilltwin writes tables with
#: (:func:`orchestrator.experiments.io.write_table`).  The floors of a chainless record, which
#: only keep a silent channel's logarithms finite.
NUMERICAL_RESOLUTION = 1e-9


def check_acquisition(name: str) -> str:
    """``name`` if it is one of :data:`ACQUISITIONS`, else one InputError line."""
    if name not in ACQUISITIONS:
        raise InputError(f"unknown acquisition chain {name!r}: give daq (the measurement went through the "
                         "paper's 12-bit DAQ) or none (an exact, simulated record)")
    return name


def floor_rms(acquisition: str = DEFAULT_ACQUISITION) -> dict:
    """Floor of each channel's in-band rms under ``acquisition`` (current A, axial m/s2, speed
    rad/s, lateral m/s2): one step of the DAQ over its ranges, or the numerical resolution of the
    channel's full scale for a record with no chain."""
    from classifiers.daq import DAQSettings
    from classifiers.measurements import CHANNELS

    daq = DAQSettings()
    if check_acquisition(acquisition) == "daq":
        steps = daq.lsb()
    else:
        steps = NUMERICAL_RESOLUTION * np.array([max(abs(lo), abs(hi)) for lo, hi in daq.ranges])
    return dict(zip(CHANNELS, map(float, steps)))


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


#: The drillstring's statistics in the order :class:`DrillstringStatistics` returns them, with the
#: DAQ's floors.
STATISTICS = _table()


def statistics_table(acquisition: str = DEFAULT_ACQUISITION) -> tuple:
    """:data:`STATISTICS` with the floors of ``acquisition``'s chain: the DAQ's, or the numerical
    resolution (in a level's relative part and in every absolute floor) for a record with no chain."""
    if check_acquisition(acquisition) == "daq":
        return STATISTICS
    return tuple(replace(s, floor=NUMERICAL_RESOLUTION, relative=NUMERICAL_RESOLUTION if s.relative else 0.0)
                 for s in STATISTICS)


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


@dataclass(frozen=True, repr=False)
class DrillstringStatistics:
    """The statistics of a surface measurement table (``time`` + the four channels), after ``settle``
    [s], recorded through ``acquisition`` (one of :data:`ACQUISITIONS`).

    Calling it returns ``{name: value}`` in :data:`STATISTICS` order; a table too short for them
    (less than :data:`MIN_SECONDS` after ``settle``) is an :class:`~fmus.errors.InputError`.
    """

    settle: float = 2.0
    acquisition: str = DEFAULT_ACQUISITION

    def __post_init__(self):
        check_acquisition(self.acquisition)

    def __repr__(self) -> str:
        # Evaluations are cached under this repr (Model.key): the DAQ chain's keeps the form it had
        # before chains were named, so the evaluations cached for DAQ measurements stay valid.
        chain = "" if self.acquisition == DEFAULT_ACQUISITION else f", acquisition={self.acquisition!r}"
        return f"DrillstringStatistics(settle={self.settle!r}{chain})"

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
        floors = floor_rms(self.acquisition)
        out = {}
        for channel, short in (("motor_current", "current"), ("rotary_speed", "speed"),
                               ("axial_acceleration", "axial"), ("lateral_acceleration", "lateral")):
            x = kept[channel].to_numpy(float)
            removed = 0.0
            if self.acquisition == "daq":
                noise = white_noise_rms(x, fs)
                # The chain's white noise inside the feature band (noise power is spread up to fs/2).
                removed = (noise**2 * BAND_WIDTH_HZ / (0.5 * fs)) if np.isfinite(noise) else 0.0
            y = band_limited(x, fs)
            floor = floors[channel]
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
