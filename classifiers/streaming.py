"""Window-by-window classification of a measurement that grows: the HMM bank on a live DAQ stream.

:meth:`classifiers.hmm_bank.HMMBank.classify_frame` classifies a whole table.  A twin following a
rig all day cannot re-read and re-score the whole file at every poll (its cost grows with the
file), so :class:`StreamingClassifier` takes the rows as they come (:meth:`~StreamingClassifier.push`)
and keeps what it needs between pushes, at a constant cost per new row:

* **Frame features** of new frames only.  The band limit of :func:`classifiers.features.band_limited`
  is a zero-phase filter on the recording's spectrum, and the spin-harmonic statistic looks at a
  2 s context around each frame; a frame is computed once :data:`MARGIN_FRAMES` frames of samples
  exist on either side of it, from a segment reaching that far, so it sees what it sees in the
  whole file to rounding (the impulse response of the band limit has died out over the margin).
* **The white-noise estimate** of every channel as the whole-file one is made: the median over all
  frames so far of each frame's estimate (:func:`classifiers.features.white_noise_rms`).  Frames
  are made a hop at a time with the estimate of the samples up to the hop's margin, so the result
  does not depend on how the stream was cut into pushes; the batch uses the whole file's estimate.
* **Each class HMM's forward variable** ``log alpha`` of every window still open (a window is
  ``window_frames`` long and a new one starts every ``hop_frames``, so a frame lies in
  ``ceil(window / hop)`` of them): a new frame's emission log-likelihoods are computed once per
  class and carried into every open window by the forward recursion (Rabiner 1989, eq. 20), and a
  window's average log-likelihood is ``logsumexp(log alpha_T) / T`` when its last frame arrives,
  what ``GMMHMM.score`` gives on the window alone.
* **The last window of raw samples**, for the sensor-sanity statistics and the DAQ-envelope check
  of the window when it completes (:mod:`classifiers.sanity`).

A window with a channel missing or flat-lined is scored again from its stored frames by the
marginal models (as the batch does); the others use the carried forward variables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from classifiers import calibration
from classifiers.features import FrameSettings, frame_features, white_noise_rms
from classifiers.hmm_bank import HMMBank
from classifiers.labels import UNKNOWN
from classifiers.measurements import CHANNELS, check_measurements
from classifiers.sanity import window_statistics
from fmus.errors import InputError
from fmus.signals import MEASUREMENT_COLUMNS, TIME

#: Frames of samples kept on either side of a frame whose features are computed (4 s at 0.25 s
#: frames): the spin-harmonic context reaches 1 s to each side, and at 2 s a frame's features still
#: differed from the whole file's by up to 0.1 nats/frame in the far-tail class log-likelihoods
#: (the band limit's impulse response, a raised-cosine edge 20 Hz wide, decays as 1 / t^3).
MARGIN_FRAMES = 16
#: Samples either side of a window that the sanity checks' 5-point median filter reads.
_MEDIAN_REACH = 2


@dataclass(frozen=True)
class StreamWindow:
    """One classified window of a stream (the fields of one row of a ``Classification``)."""

    start_s: float
    end_s: float
    label: str
    best: str
    avg_ll: np.ndarray          # (n_classes,) nats per frame
    posterior: np.ndarray       # (n_classes,)
    reason: str
    channels: tuple[str, ...]
    sane: bool                  # no sensor-sanity fault and inside the DAQ envelope
    known_s: float              # time of the last sample the window's frames needed (s)
    classes: tuple[str, ...]    # the bank's classes, the order of ``avg_ll`` and ``posterior``

    def posterior_of(self, label: str) -> float:
        """Posterior of class ``label`` in this window (0 for ``UNKNOWN``, which is no class)."""
        return float(self.posterior[self.classes.index(label)]) if label in self.classes else 0.0


class StreamingClassifier:
    """Classify a measurement window by window as its rows arrive.

    Parameters
    ----------
    bank : HMMBank
        Fitted bank.
    window_s, hop_s : float, optional
        As :meth:`HMMBank.classify_frame` (default: the bank's window, a quarter of it).
    source : str
        Name of the stream in error messages.

    Attributes
    ----------
    rows_ : int
        Rows pushed so far.
    t_end_ : float
        Time of the last row pushed (s), NaN before the first.
    noise_ : numpy.ndarray, shape (n_channels,)
        White-noise rms of every channel that the latest frames were computed with.
    """

    def __init__(self, bank: HMMBank, window_s: float | None = None, hop_s: float | None = None,
                 source: str = "input"):
        self.bank = bank
        self.source = source
        try:
            self.window_frames, self.hop_frames = bank.frames_per_window(window_s, hop_s)
        except ValueError as exc:
            raise InputError(f"{source}: {exc}") from exc
        self.settings = FrameSettings(bank.frame_s)
        self.classes = tuple(bank.classes_)
        models = bank.models_
        self._log_start = np.log(np.maximum(np.stack([m.startprob_ for m in models]), np.finfo(float).tiny))
        self._log_trans = np.log(np.maximum(np.stack([m.transmat_ for m in models]), np.finfo(float).tiny))
        self.rows_ = 0
        self.t_end_ = float("nan")
        self._columns = {c: np.empty(0) for c in MEASUREMENT_COLUMNS}
        self._offset = 0            # stream index of the first buffered sample
        self._fs = None
        self._samples_per_frame = None
        self._noise_frames = 0      # raw frames whose noise estimate is taken
        self._noise_levels = [[] for _ in CHANNELS]
        self._frames_done = 0       # frames whose features are computed
        self._frames = np.empty((0, len(bank.scaler_mean_)))  # scaled frames of the open windows
        self._frames_offset = 0     # stream frame index of _frames[0]
        self._known: list[float] = []  # per frame from _frames_offset on: time of the last sample it needed
        self._open = {}             # window start frame -> log alpha per class, shape (n_classes, n_states)
        self._next_start = 0
        self._missing: tuple[str, ...] | None = None
        self.noise_ = np.full(len(CHANNELS), np.nan)

    # ------------------------------------------------------------------ input
    def push(self, rows: pd.DataFrame) -> tuple[list[StreamWindow], np.ndarray, np.ndarray]:
        """Take the next rows of the stream.

        Parameters
        ----------
        rows : pandas.DataFrame, shape (n_rows, 5)
            The rows following the previous push (measurement columns, SI units, the same step).

        Returns
        -------
        windows : list of StreamWindow
            Windows completed by these rows, in time order.
        frame_times : numpy.ndarray, shape (n_new,)
            Start time (s) of each frame whose features these rows completed.
        frames : numpy.ndarray, shape (n_new, n_features)
            Their scaled frame features.

        Raises
        ------
        InputError
            A bad table, a step other than the stream's, a channel appearing or vanishing.
        """
        if len(rows) == 0:
            return [], np.empty(0), np.empty((0, self._frames.shape[1]))
        self._append(rows)
        self._update_noise()
        return self._score(*self._new_frames())

    def _score(self, times: np.ndarray, frames: np.ndarray) -> tuple[list[StreamWindow], np.ndarray, np.ndarray]:
        log_b = None
        if len(frames) and not self._missing:
            with threadpool_limits(1), np.errstate(divide="ignore"):
                log_b = np.stack([m._compute_log_likelihood(frames) for m in self.bank.models_], axis=1)
        windows = []
        for k, frame in enumerate(frames):
            windows.extend(self._advance(self._frames_done - len(frames) + k, frame,
                                         None if log_b is None else log_b[k]))
        self._trim()
        return windows, times, frames

    def flush(self) -> tuple[list[StreamWindow], np.ndarray, np.ndarray]:
        """The stream has ended: make its last frames with the recording's end as their edge (as the
        whole-file classification does) and return what they complete, as :meth:`push`."""
        if not self.rows_:
            return [], np.empty(0), np.empty((0, self._frames.shape[1]))
        return self._score(*self._new_frames(final=True))

    def _append(self, rows: pd.DataFrame) -> None:
        previous = None
        if self.rows_:
            previous = pd.DataFrame({c: self._columns[c][-1:] for c in MEASUREMENT_COLUMNS})
            frame = pd.concat([previous, rows[[c for c in rows.columns]]], ignore_index=True)
        else:
            frame = rows
        table = check_measurements(frame, self.source)
        if previous is not None:
            table = table.iloc[1:]
        missing = tuple(c for c in CHANNELS if np.isnan(table[c].to_numpy()).all())
        if self._missing is None:
            self._missing = missing
        elif missing != self._missing:
            raise InputError(f"{self.source}: channel {', '.join(set(missing) ^ set(self._missing))} "
                             f"{'vanishes' if len(missing) > len(self._missing) else 'appears'} at t = {table[TIME.name].iloc[0]:.6g} s")
        time = table[TIME.name].to_numpy()
        if self._fs is None:
            if len(time) < 2:
                raise InputError(f"{self.source}: the first rows hold {len(time)} sample; a measurement needs two")
            self._fs = (len(time) - 1) / (time[-1] - time[0])
            self._samples_per_frame = self.settings.samples_per_frame(self._fs)
            self._t0 = float(time[0])
        else:
            expected = self._t0 + (self.rows_ + np.arange(len(time))) / self._fs
            step = 1.0 / self._fs
            worst = int(np.argmax(np.abs(time - expected)))
            if abs(time[worst] - expected[worst]) > 0.1 * step:
                raise InputError(f"{self.source}: time {time[worst]:.9g} s where the stream's {step:.6g} s step "
                                 f"puts {expected[worst]:.9g} s (row {self.rows_ + worst})")
        for c in MEASUREMENT_COLUMNS:
            self._columns[c] = np.concatenate([self._columns[c], table[c].to_numpy(dtype=float)])
        self.rows_ += len(table)
        self.t_end_ = float(time[-1])

    def _buffer(self, start: int, stop: int) -> pd.DataFrame:
        """Rows ``start:stop`` of the stream (stream indices, inside the buffer)."""
        a, b = start - self._offset, stop - self._offset
        return pd.DataFrame({c: self._columns[c][a:b] for c in MEASUREMENT_COLUMNS})

    def _update_noise(self) -> None:
        # Per raw frame, the estimate of white_noise_rms on that frame alone; the median of their
        # squares over all frames is the square of the estimate on all of them.
        n = self._samples_per_frame
        while (self._noise_frames + 1) * n <= self.rows_:
            a = self._noise_frames * n - self._offset
            for j, c in enumerate(CHANNELS):
                if c not in self._missing:
                    self._noise_levels[j].append(white_noise_rms(self._columns[c][a:a + n], self._fs) ** 2)
            self._noise_frames += 1

    def _noise_of(self, n_frames: int) -> np.ndarray:
        """White-noise rms of every channel over the stream's first ``n_frames`` frames; NaN if absent."""
        return np.array([np.sqrt(np.median(v[:n_frames])) if v else np.nan for v in self._noise_levels])

    def _new_frames(self, final: bool = False) -> tuple[np.ndarray, np.ndarray]:
        # Frames are made a hop at a time, each hop once its margin of samples has arrived, with the
        # noise estimate of the samples up to there: the frames are the same however the stream
        # was cut into pushes, and a window (it ends on a hop) is complete as soon as they are.
        # At the end, the last frames reach the recording's end as their edge.
        n, hop = self._samples_per_frame, self.hop_frames
        whole = self.rows_ // n
        times, out = [], []
        while self._frames_done + hop + MARGIN_FRAMES <= whole or (final and self._frames_done < whole):
            stop = min(self._frames_done + hop, whole)
            first = max(0, self._frames_done - MARGIN_FRAMES)
            end = (stop + MARGIN_FRAMES) * n if stop + MARGIN_FRAMES <= whole else self.rows_
            segment = self._buffer(first * n, end)
            self.noise_ = self._noise_of(end // n)
            self._known.extend([self._t0 + (end - 1) / self._fs] * (stop - self._frames_done))
            try:
                raw = frame_features(segment, self.settings, self.bank.floor_, self.noise_)
            except ValueError as exc:
                raise InputError(f"{self.source}: {exc}") from exc
            out.append(self.bank.scale_frames(raw[self._frames_done - first: stop - first]))
            times.append(self._t0 + np.arange(self._frames_done, stop) * n / self._fs)
            self._frames_done = stop
        if not out:
            return np.empty(0), np.empty((0, self._frames.shape[1]))
        return np.concatenate(times), np.vstack(out)

    # ------------------------------------------------------------------ HMM forward recursion
    def _advance(self, index: int, frame: np.ndarray, log_b: np.ndarray | None) -> list[StreamWindow]:
        """Carry frame ``index`` (its emission log-likelihoods ``log_b``, shape (n_classes, n_states))
        into every open window; return the windows it completes."""
        self._frames = np.vstack([self._frames, frame[None, :]])
        if index == self._next_start:
            self._open[index] = None
            self._next_start += self.hop_frames
        if log_b is None:
            # A channel is missing: scored whole from the stored frames at the window's end (marginal models).
            return [self._complete(s) for s in list(self._open) if index - s + 1 == self.window_frames]
        done = []
        for s, alpha in self._open.items():
            if alpha is None:
                self._open[s] = self._log_start + log_b
            else:
                self._open[s] = np.logaddexp.reduce(alpha[:, :, None] + self._log_trans, axis=1) + log_b
            if index - s + 1 == self.window_frames:
                done.append(s)
        return [self._complete(s) for s in done]

    def _complete(self, start: int) -> StreamWindow:
        alpha = self._open.pop(start)
        bank, n, W = self.bank, self._samples_per_frame, self.window_frames
        first, stop = start * n, (start + W) * n
        lo = max(first - _MEDIAN_REACH, self._offset)
        table = self._buffer(lo, stop + _MEDIAN_REACH)
        window = table.iloc[first - lo: first - lo + (stop - first)].reset_index(drop=True)
        stats = window_statistics(table, [slice(first - lo, stop - lo)])
        reason = bank.sensor_limits_.faults(stats, flat=False)[0]
        dead = bank.sensor_limits_.flat(stats)[0]
        absent = tuple(c for j, c in enumerate(CHANNELS) if c in self._missing or dead[j])
        channels = tuple(c for c in CHANNELS if c not in absent)
        rejected = bool(reason)
        notes = [reason]
        n_classes = len(self.classes)
        if absent not in bank.calibration_:
            rejected = True
            notes.append(f"{', '.join(absent)} missing or dead: at most one channel is marginalised")
            ll = np.zeros(n_classes)
            log_post = np.full(n_classes, -np.log(n_classes))
            threshold = np.full(n_classes, -np.inf)
        else:
            if absent or alpha is None:
                frames = self._frames[start - self._frames_offset: start - self._frames_offset + W]
                ll = bank.window_log_likelihood(frames, absent)
            else:
                ll = np.logaddexp.reduce(alpha, axis=1) / W
            cal = bank.calibration_[absent]
            log_post = calibration.log_posteriors(ll[None, :], cal.temperature, cal.posterior_floor)[0]
            threshold = cal.ll_threshold
            if absent:
                notes.append(f"{', '.join(absent)} {'missing' if set(absent) <= set(self._missing) else 'flat-lined'}: "
                             f"classified on {', '.join(channels)}")
        b = int(np.argmax(ll))
        outside = bank.acquisition(window, self.noise_, b)[1]
        if outside:
            rejected = True
            notes.append("outside the DAQ envelope: " + "; ".join(outside))
        unlikely = not rejected and ll[b] < threshold[b]
        if unlikely:
            notes.append(f"likelihood {ll[b]:.3g} under best class {self.classes[b]} is below its threshold "
                         f"{threshold[b]:.3g} nats/frame")
        start_s = self._t0 + first / self._fs
        return StreamWindow(start_s, start_s + W * n / self._fs,
                            UNKNOWN if rejected or unlikely else self.classes[b], self.classes[b], ll,
                            np.exp(log_post), "; ".join(filter(None, notes)), channels,
                            not (bool(reason) or bool(outside)), self._known[start + W - 1 - self._frames_offset],
                            self.classes)

    def _trim(self) -> None:
        """Forget samples and frames no open or future window, frame or noise estimate needs."""
        n = self._samples_per_frame
        oldest = min(self._open) if self._open else self._next_start
        keep_frame = min(oldest, self._frames_done)
        drop = keep_frame - self._frames_offset
        if drop > 0:
            self._frames = self._frames[drop:]
            del self._known[:drop]
            self._frames_offset = keep_frame
        keep_sample = min(keep_frame * n - _MEDIAN_REACH, (self._frames_done - MARGIN_FRAMES) * n,
                          self._noise_frames * n)
        drop = keep_sample - self._offset
        if drop > 0:
            for c in MEASUREMENT_COLUMNS:
                self._columns[c] = self._columns[c][drop:]
            self._offset = keep_sample
