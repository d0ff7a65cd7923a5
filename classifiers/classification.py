"""The answer of the HMM bank for a recording: :class:`Classification`, window by window, and the
:class:`Windows` the recording is cut into (scaled frames and where each window lies).

:meth:`classifiers.hmm_bank.HMMBank.classify_frame` makes both; the CLI, the streaming classifier and the
twin read the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from classifiers.timeline import Segment


@dataclass
class Classification:
    """Result of classifying a recording window by window.

    Attributes
    ----------
    classes : tuple of str
        Column order of ``avg_ll`` and ``posterior``.
    start_s, end_s : numpy.ndarray, shape (n_windows,)
        Window bounds in s (recording time).
    labels : list of str
        Answer per window: a class or ``UNKNOWN``.
    best : list of str
        Highest-likelihood class per window, also for rejected windows.
    avg_ll : numpy.ndarray, shape (n_windows, n_classes)
        Average log-likelihood per frame under each class model (nats).
    posterior : numpy.ndarray, shape (n_windows, n_classes)
        Calibrated class probabilities (they describe the trained classes only).
    reasons : list of str
        Why a window was rejected, or on which channels it was classified when one was missing
        or dead (``''`` if neither).
    timeline : list of Segment
        Smoothed conditions over time.
    channels : list of tuple of str
        Channels each window was classified on (all of them unless one was missing or dead).
    acquisition : list of dict
        Per channel, what the measurement's chain did as estimated from it (``channel``,
        ``noise_rms``, ``offset``, ``clipped_share``, ``unit``) and, when outside the bank's DAQ
        envelope, ``outside``: by how much.
    sample_rate_hz : float
        The measurement's sample rate.
    """

    classes: tuple[str, ...]
    start_s: np.ndarray
    end_s: np.ndarray
    labels: list[str]
    best: list[str]
    avg_ll: np.ndarray
    posterior: np.ndarray
    reasons: list[str]
    timeline: list[Segment] = field(default_factory=list)
    channels: list[tuple[str, ...]] = field(default_factory=list)
    acquisition: list[dict] = field(default_factory=list)
    sample_rate_hz: float = float("nan")

    def to_frame(self) -> pd.DataFrame:
        """One row per window: bounds, label, reason, then ``ll.CLASS`` and ``p.CLASS`` columns."""
        table = pd.DataFrame({"start_s": self.start_s, "end_s": self.end_s, "label": self.labels,
                              "best": self.best, "reason": self.reasons})
        for j, c in enumerate(self.classes):
            table[f"ll.{c}"] = self.avg_ll[:, j]
        for j, c in enumerate(self.classes):
            table[f"p.{c}"] = self.posterior[:, j]
        return table

    def to_dict(self) -> dict:
        """JSON-ready form: windows and timeline."""
        windows = [
            {
                "start_s": float(self.start_s[i]), "end_s": float(self.end_s[i]), "label": self.labels[i],
                "best": self.best[i], "reason": self.reasons[i], "channels": list(self.channels[i]),
                "avg_log_likelihood": {c: float(self.avg_ll[i, j]) for j, c in enumerate(self.classes)},
                "posterior": {c: float(self.posterior[i, j]) for j, c in enumerate(self.classes)},
            }
            for i in range(len(self.labels))
        ]
        timeline = [{"start_s": s.start_s, "end_s": s.end_s, "label": s.label} for s in self.timeline]
        return {"classes": list(self.classes), "sample_rate_hz": self.sample_rate_hz, "acquisition": self.acquisition,
                "windows": windows, "timeline": timeline}


@dataclass(frozen=True)
class Windows:
    """Windows of one recording: scaled frames and where each window lies."""

    frames: np.ndarray  # scaled frame features, shape (n_frames, n_features)
    starts: np.ndarray  # first frame of each window, shape (n_windows,)
    window_frames: int
    samples_per_frame: int
    t0: float
    fs: float

    def sample_slices(self) -> list[slice]:
        n = self.samples_per_frame
        return [slice(s * n, (s + self.window_frames) * n) for s in self.starts]

    def start_s(self) -> np.ndarray:
        return self.t0 + self.starts * self.samples_per_frame / self.fs

    def window(self, i: int) -> np.ndarray:
        s = self.starts[i]
        return self.frames[s : s + self.window_frames]
