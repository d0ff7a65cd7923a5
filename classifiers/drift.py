"""Telling a drift of the rig's parameters from a change of condition and from a sensor fault.

While a stream is followed (:class:`classifiers.streaming.StreamingClassifier`), three things can
move its statistics, and each wants a different answer:

* a **change of vibration condition**: the HMM bank's window label changes;
* a **sensor fault**: the sanity checks (:mod:`classifiers.sanity`) or the DAQ-envelope check flag a
  window;
* a **parameter drift** (bit friction rising in a new formation, the wall friction changing): the
  label stays, the sensors are sane, and the measurement's statistics shift for good against those
  of the same condition a while ago.

The statistics are the bank's frame features (:mod:`classifiers.features`: per channel levels,
log spreads, kurtosis, mean frequency, spin-harmonic share), scaled by the bank's global scaler:
they are made not to depend on the acquisition chain, so a DAQ change within the envelope does not
look like a drift.  They are averaged over blocks of ``block_s`` (several stick-slip periods, so
the block means of a stationary condition are close to independent and Gaussian).

The reference is the mean and standard deviation of the first ``reference_s`` of blocks after the
follow starts, after each change of condition and after each drift (the recalibrated rig).  Each
later block mean is standardised against it, ``x = (z - mu) / max(sd, min_sd)``, and every feature
runs a two-sided CUSUM (Page 1954; Montgomery, *Introduction to Statistical Quality Control*,
Section 9.1): ``S+ = max(0, S+ + x - k)``, ``S- = max(0, S- - x - k)``, with the slack ``k`` half
the smallest shift worth reporting (in reference standard deviations).  An alarm is raised when any
feature's ``S`` exceeds ``h``; the onset is the end of that sum's last zero.  ``h`` sets the false-
alarm rate, measured on stationary simulated data (``tests/benchmarks/bench_drift.py``).

A condition's own slow wandering is not a drift, and the reference tells it apart by how the
statistic moves, not by which statistic it is.  Measured on six seeds of WH-M and of WH-L (the
first 60 s of 4 s blocks): a whirl's lateral spread switches regime over minutes, so its block
means are autocorrelated (lag-1 0.63-0.78 in WH-M's reference, 0.8-0.9 over 130 s) and wander by up
to 4.2 (WH-M) and 4.6 (WH-L) of the reference's standard deviations with the rig unchanged, while the
motor current's level holds within 0.4 of them (lag-1 between -0.4 and 0.3).  So ``sd`` is the
*long-run* standard deviation (:func:`long_run_sd`): a sum of autocorrelated deviations grows as
one of that spread, the autocorrelation taken over the statistics of how a channel fluctuates
together.  A 30 % rise of bit friction moves the whirl's current level by 0.085-0.093 scaled
units, 100-180 of its block standard deviations (0.0006-0.0009); ``min_sd`` is set below that (a
floor of 0.05 would make the rise 1.8 "standard deviations" and the drift undetectable within 40 s).

A **change of condition** is a persistent claim, as condition monitoring makes it: one label other
than the condition's in :attr:`DriftSettings.persistence` consecutive sane windows, dated to the
first of them.  A relabel to another severity of the condition's mechanism must also be confident
once the condition has held for ``reference_s`` (the drift test is armed): its windows need a
posterior margin over the condition (the label's posterior minus the condition's) of at least
:attr:`DriftSettings.margin`.  A smaller one is a *marginal relabel*: the bank's severities are
neighbours on the same statistics, so a rig whose parameters drift moves onto their boundary, where
the bank cannot tell them apart, and the window still counts as the condition's, for the drift
test too.  A change of mechanism (or to or from ``UNKNOWN``) needs no margin: the drifts measured
never crossed one, while a bank trained as small as ``drilltwin demo`` trains it tells NORMAL from
whirl by posterior margins of 0.03-0.07 only.  Neither does a severity settling within
``reference_s`` after a change, when there is no drift test to explain it.  A window of another
label that is not (yet) a change holds its blocks back from the drift test until the label is
settled.

An alarm is only a drift once a window that lies mostly after the onset has kept the condition
(its label, or a marginal relabel of it) with sane sensors, and the alarming feature is still
shifted by ``reported_sd`` over the last :data:`SUSTAINED_BLOCKS` blocks: a change of condition
moves the statistics too, and its windows' label changes confidently a few seconds after them, so
an alarm followed by another label is the change of condition; an alarm during flagged windows is
the sensor fault; a shift that has died out by then was a transient.  None of them is a drift.  A
drift found during a marginal relabel says so, with the window's posteriors.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from classifiers.labels import UNKNOWN, mechanism_of

#: Latest blocks over which an alarm's shift must still hold to be a drift.
SUSTAINED_BLOCKS = 3
#: Largest lag-1 autocorrelation of the reference's block means that :func:`long_run_sd` believes
#: (its standard error from 15 blocks is about 0.25; 0.9 inflates the spread 4.4 times).
MAX_AUTOCORRELATION = 0.9


def long_run_sd(blocks: np.ndarray, group: np.ndarray) -> np.ndarray:
    """Standard deviation of the running mean of block means, per feature, from ``blocks`` (n, n_features).

    Block means of a condition that wanders slowly (a whirl's lateral regime) are autocorrelated, so
    a sum of their deviations grows faster than independent ones would.  The standard deviation is
    scaled by ``sqrt((1 + rho) / (1 - rho))``, the long-run to one-block ratio of an AR(1) series
    with the blocks' lag-1 autocorrelation ``rho`` (Box, Jenkins & Reinsel, *Time Series Analysis*,
    Section 3.2; the CUSUM on autocorrelated data, Montgomery Section 10.4); a negative ``rho`` is
    taken as none.  ``rho`` is the largest in each ``group`` (a label per feature): the statistics of
    how one channel fluctuates (spread, kurtosis, frequency, spin harmonic) are of one vibration and
    wander together when its regime switches, while 15 blocks give each alone a standard error of
    about 0.25 (WH-L seed 9103's reference: lateral spread 0.09, lateral mean frequency 0.76; the
    spread's over 130 s, 0.81).  A level (current, speed) is the operating balance, a group of its own.
    """
    sd = np.nanstd(blocks, axis=0, ddof=1)
    deviation = np.nan_to_num(blocks - np.nanmean(blocks, axis=0))
    power = (deviation ** 2).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.where(power > 0, (deviation[1:] * deviation[:-1]).sum(axis=0) / power, 0.0)
    rho = np.array([rho[group == g].max() for g in group])
    rho = np.clip(rho, 0.0, MAX_AUTOCORRELATION)
    return sd * np.sqrt((1 + rho) / (1 - rho))


@dataclass(frozen=True)
class DriftSettings:
    """The sequential test of :class:`DriftMonitor`.

    Attributes
    ----------
    block_s : float
        Length of the blocks whose feature means are tested, s.
    reference_s : float
        Blocks taken as the reference after each reset, s.
    slack : float
        CUSUM slack ``k``, reference standard deviations (half the shift to detect).
    threshold : float
        CUSUM decision interval ``h``, reference standard deviations.  Measured with
        ``tests/benchmarks/bench_drift.py`` (the bank of ``tests/twin/test_follow_drift.py``, 130 s
        files made as there): on 18 controls (the rig unchanged, spliced to itself: WH-M and WH-L
        on six seeds each, BB-M, SS-L and SS-M on two) no drift was raised and the largest sum
        reached was 8.4 (WH-L's lateral spread), while each of the 18 rigs of the same seeds whose
        bit friction rose 30 % had a sum of at least 38.8 before its drift was known (found at
        88 s for the rise at 90 s, known at 109 s, in every one); three real changes of condition
        raised no drift.  30 lies between, nearer the drifts: with the one-block spread instead of
        the long-run one, WH-L's control of seed 9103 reaches 19.9 and WH-M's of 9101 alarms.
    min_sd : float
        Smallest reference standard deviation of a block mean, in the bank's scaled feature units:
        a feature pinned at its noise floor has almost none, and any rounding would be a "shift".
        0.005: five times the block standard deviation of the steadiest level measured (the
        current in whirl, 0.0006-0.0009 through the DAQ), twenty times below what a 30 % rise of
        bit friction moves it by.
    reported_sd : float
        A feature is named among the statistics that moved when its mean since the onset is this
        many reference standard deviations from the reference.
    persistence : int
        Consecutive sane windows that must give the new label for a change of condition.  Two: a
        single window of another label (a glitch, an impact, a seam) is no change, and with 20 s
        windows a hop of 5 s apart a real change is still known within 30 s of it (measured in
        ``tests/twin/test_follow_drift.py``: the first change away from the old condition 14-24 s
        after it, the new condition's severity 19-34 s).
    margin : float
        Posterior margin over the condition that each of those windows needs when the label is
        another severity of the condition's mechanism (drift test armed).  Measured with a bank
        trained as ``drilltwin demo`` trains it (``tests/twin/test_follow_drift.py``): windows of a
        rig whose bit friction rose 30 % labelled SS-H over SS-M by at most 0.19 and WH-L over WH-M
        by at most 0.03, while a real SS-M -> SS-H change, once past its transition, gave 0.46-0.78;
        0.3 lies between.
    """

    block_s: float = 4.0
    reference_s: float = 60.0
    slack: float = 1.0
    threshold: float = 30.0
    min_sd: float = 0.005
    reported_sd: float = 4.0
    persistence: int = 2
    margin: float = 0.3

    def __post_init__(self):
        for name in ("block_s", "reference_s", "slack", "threshold", "min_sd", "reported_sd"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"drift setting {name} must be a positive number, got {value!r}")
        if not (isinstance(self.persistence, int) and self.persistence >= 1):
            raise ValueError(f"drift setting persistence must be a whole number of windows >= 1, "
                             f"got {self.persistence!r}")
        if not 0 <= self.margin < 1:
            raise ValueError(f"drift setting margin must be in [0, 1), got {self.margin!r}")
        if self.reference_s < 3 * self.block_s:
            raise ValueError(f"the drift reference ({self.reference_s} s) must hold at least three "
                             f"{self.block_s} s blocks")


@dataclass
class Event:
    """What the monitor found: ``kind`` is ``'condition'``, ``'sensor fault'`` or ``'drift'``.

    ``time_s`` is when it began (a drift: the CUSUM's onset; a condition change or a sensor fault:
    the start of the first window showing it), ``detected_s`` the time of the last sample it needed:
    the stream time from which on it is known, however fast the rows were read.
    A drift lists the ``statistics`` that moved: feature, reference mean, mean since the onset (in
    the feature's own units, see :mod:`classifiers.features`) and the shift in reference standard
    deviations.  ``posterior`` is, for a change of condition, the new class's mean posterior over
    the windows that settled it; for a drift found while the windows' label was a marginal relabel
    (``relabel``: that label), the window's posteriors of it and of the condition.
    """

    kind: str
    time_s: float
    detected_s: float
    condition: str | None = None
    previous: str | None = None
    reason: str = ""
    statistics: list[dict] = field(default_factory=list)
    relabel: str | None = None
    posterior: float | dict | None = None

    def to_dict(self) -> dict:
        return {k: float(v) if isinstance(v, (float, np.floating)) else v for k, v in asdict(self).items()
                if v is not None and not (isinstance(v, (str, list)) and not v)}


class DriftMonitor:
    """Sorts a followed stream's changes into condition changes, sensor faults and drifts.

    Parameters
    ----------
    feature_names : sequence of str
        Names of the frame features, in column order.
    scaler_mean, scaler_scale : numpy.ndarray, shape (n_features,)
        The bank's scaler: reported statistics are turned back into feature units with it.
    frame_s : float
        Frame length, s.
    hop_s, window_s : float
        Classification hop and window, s (a drift is confirmed by the first window with at least
        three quarters of it after the onset).
    settings : DriftSettings
    """

    def __init__(self, feature_names, scaler_mean: np.ndarray, scaler_scale: np.ndarray, frame_s: float,
                 window_s: float, settings: DriftSettings = DriftSettings()):
        self.feature_names = tuple(feature_names)
        # the autocorrelation groups of long_run_sd: a level alone, the rest of a channel together
        groups = [name if name.endswith(".mean") else name.split(".")[0] for name in self.feature_names]
        self._group = np.array([groups.index(g) for g in groups])
        self.scaler_mean = np.asarray(scaler_mean, dtype=float)
        self.scaler_scale = np.asarray(scaler_scale, dtype=float)
        self.settings = settings
        self.window_s = window_s
        self.block_frames = max(1, int(round(settings.block_s / frame_s)))
        self.reference_blocks = int(round(settings.reference_s / settings.block_s))
        self.condition: str | None = None
        self._condition_since = float("nan")  # when the condition began, s
        self.fault = False
        self._pending_frames: list[tuple[float, np.ndarray]] = []   # frames not yet in a block
        self._blocks: list[tuple[float, float, np.ndarray]] = []    # blocks awaiting their window
        self._candidate: list = []   # consecutive windows of one label other than the condition's, no change yet
        self._held: list[tuple[float, float, np.ndarray]] = []      # their blocks, tested if it comes to nothing
        self._reset()

    def _reset(self) -> None:
        """Forget the reference and the sums: the next blocks make the new reference."""
        self._reference: list[np.ndarray] = []
        self._mu = self._sd = None
        n = len(self.feature_names)
        self._up, self._down = np.zeros(n), np.zeros(n)
        self._up_start, self._down_start = np.full(n, np.nan), np.full(n, np.nan)
        self._since: list[tuple[float, np.ndarray]] = []   # tested blocks: (start, mean)
        self._alarm: float | None = None  # onset of the first sum over the decision interval

    @property
    def reference_ready(self) -> bool:
        return self._mu is not None

    def add_frames(self, times: np.ndarray, frames: np.ndarray) -> None:
        """Frames of the stream, scaled (start times ``times`` s, shape (n, n_features))."""
        for t, f in zip(times, frames):
            self._pending_frames.append((float(t), f))
            if len(self._pending_frames) == self.block_frames:
                start = self._pending_frames[0][0]
                end = t + (t - start) / max(1, self.block_frames - 1) if self.block_frames > 1 else t
                self._blocks.append((start, end, np.nanmean([x for _, x in self._pending_frames], axis=0)))
                self._pending_frames = []

    def add_window(self, window) -> list[Event]:
        """A classified window (a :class:`classifiers.streaming.StreamWindow`); the events it settles."""
        events = []
        if not window.sane:
            if not self.fault:
                events.append(Event("sensor fault", window.start_s, window.known_s, self.condition,
                                    reason=window.reason))
                self._alarm = None
                self._up[:] = self._down[:] = 0.0
            self.fault = True
            self._candidate, self._held = [], []
        else:
            self.fault = False
        # The blocks this window covers (it is the first to end after them).
        ready = [b for b in self._blocks if b[1] <= window.end_s + 1e-9]
        self._blocks = [b for b in self._blocks if b[1] > window.end_s + 1e-9]
        if self.fault:
            return events
        label = window.label
        if self.condition is None:  # the first condition: what the follow starts in, not a change
            return events + self._change([window], window.reason if label == UNKNOWN else "")
        if not self._keeps(window):
            if self._candidate and self._candidate[-1].label != label:
                self._candidate, self._held = [], []
            self._candidate.append(window)
            if label != UNKNOWN:
                self._held += ready
            if len(self._candidate) >= self.settings.persistence:
                return events + self._change(self._candidate, window.reason if label == UNKNOWN else "")
            return events
        # The window keeps the condition: a candidate label came to nothing, its blocks are tested.
        ready, self._held, self._candidate = self._held + ready, [], []
        if self.condition == UNKNOWN:
            return events
        for start, end, mean in ready:
            self._test(start, end, mean)
        if self._alarm is not None:
            # each sum's last zero dates the change; one that noise lifted just before it dates it a
            # block early, so the drift is dated by the median over the statistics still shifted
            held = sorted(self._sustained())
            onset = held[len(held) // 2] if held else self._alarm
            if window.start_s >= onset - 0.25 * self.window_s:
                if held:
                    events.append(self._drift(window, onset))
                    self._reset()
                else:  # a transient (an impact, a stall) the rig came back from: no drift
                    self._alarm = None
                    self._up[self._up > self.settings.threshold] = 0.0
                    self._down[self._down > self.settings.threshold] = 0.0
        return events

    def _margin(self, window) -> float:
        """The window label's posterior minus the condition's."""
        return window.posterior_of(window.label) - window.posterior_of(self.condition)

    def _keeps(self, window) -> bool:
        """The window is the condition's: its label, or a marginal relabel to another severity of it
        once the condition has held for the drift test's reference."""
        label, condition = window.label, self.condition
        if label == condition:
            return True
        return (UNKNOWN not in (label, condition) and mechanism_of(label) == mechanism_of(condition)
                and self._margin(window) < self.settings.margin
                and window.start_s - self._condition_since >= self.settings.reference_s)

    def _change(self, windows: list, reason: str) -> list[Event]:
        """The change of condition that ``windows`` (the first dates it, the last settles it) make."""
        first, last = windows[0], windows[-1]
        posterior = float(np.mean([w.posterior_of(last.label) for w in windows])) if last.label != UNKNOWN else None
        event = Event("condition", first.start_s, last.known_s, last.label, self.condition, reason=reason,
                      posterior=posterior)
        self.condition, self._condition_since = last.label, first.start_s
        self._reset()
        self._candidate, self._held = [], []
        # blocks before this window's end were the old condition's or the transition's
        self._blocks = [b for b in self._blocks if b[0] >= last.end_s]
        return [event]

    def _sustained(self) -> list[float]:
        """The onset of every sum over the decision interval whose feature is still shifted its
        way, by ``reported_sd``, over the last :data:`SUSTAINED_BLOCKS` blocks.

        Every sum over it is asked, not only the first to cross: at a seam or an impact one feature
        may jump for a block and come back while the drift's own features are still climbing.
        """
        s = self.settings
        latest = (np.nanmean([m for _, m in self._since[-SUSTAINED_BLOCKS:]], axis=0) - self._mu) / self._sd
        return [float(starts[j])
                for sums, starts, sign in ((self._up, self._up_start, 1.0), (self._down, self._down_start, -1.0))
                for j in np.flatnonzero(sums > s.threshold) if sign * latest[j] >= s.reported_sd]

    def _test(self, start: float, end: float, mean: np.ndarray) -> None:
        s = self.settings
        if self._mu is None:
            self._reference.append(mean)
            if len(self._reference) == self.reference_blocks:
                ref = np.array(self._reference)
                self._mu = np.nanmean(ref, axis=0)
                self._sd = np.maximum(long_run_sd(ref, self._group), s.min_sd)
            return
        x = np.nan_to_num((mean - self._mu) / self._sd)
        self._since.append((start, mean))
        up, down = self._up + x - s.slack, self._down - x - s.slack
        self._up_start = np.where(self._up <= 0, start, self._up_start)
        self._down_start = np.where(self._down <= 0, start, self._down_start)
        self._up, self._down = np.maximum(up, 0.0), np.maximum(down, 0.0)
        if self._alarm is None:
            peak = np.maximum(self._up, self._down)
            j = int(np.argmax(peak))
            if peak[j] > s.threshold:
                self._alarm = float(self._up_start[j] if self._up[j] >= self._down[j] else self._down_start[j])

    def _drift(self, window, onset: float) -> Event:
        after = np.array([m for t, m in self._since if t >= onset - 1e-9])
        shift = (np.nanmean(after, axis=0) - self._mu) / self._sd
        order = np.argsort(-np.abs(shift))
        moved = [{"statistic": self.feature_names[j],
                  "reference": float(self._mu[j] * self.scaler_scale[j] + self.scaler_mean[j]),
                  "now": float((self._mu[j] + shift[j] * self._sd[j]) * self.scaler_scale[j] + self.scaler_mean[j]),
                  "shift_sd": float(shift[j])}
                 for j in order if abs(shift[j]) >= self.settings.reported_sd]
        relabel = {}
        if window.label != self.condition:
            relabel = dict(relabel=window.label, posterior={window.label: window.posterior_of(window.label),
                                                          self.condition: window.posterior_of(self.condition)})
        return Event("drift", onset, window.known_s, self.condition, statistics=moved, **relabel)
