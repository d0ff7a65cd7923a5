"""Following a measurement file that a live DAQ is still writing.

Each poll reads only the rows appended since the last one (the file offset is kept; a last line
still being written waits for the next poll), pushes them into the streaming classifier
(:mod:`classifiers.streaming`) and the drift monitor (:mod:`classifiers.drift`), so a poll costs what
its new rows cost, whatever the file's length.  What the monitor finds is announced with its time:

* a change of condition re-runs the prognosis in the new condition;
* a parameter drift calls ``on_drift(time_s, recent_rows, condition)``, which returns the parameters
  that moved (``{"component.parameter": value}``, for example from a recalibration on the recent
  rows); without it the drift names the statistics that moved and by how much;
* a sensor fault is reported as such: no prognosis or drift is made of flagged windows.

``follow.json`` is rewritten (atomically) at every poll that read rows: how far the twin has read
(``rows``, ``t_end``), the current condition, and every change, drift and sensor fault so far.
"""

from __future__ import annotations

import io
import time as clock
from collections import deque
from pathlib import Path
from typing import Callable

import pandas as pd

from classifiers.drift import DriftMonitor, DriftSettings
from classifiers.labels import UNKNOWN
from fmus.errors import InputError
from fmus.signals import TIME

from orchestrator.experiments.io import write_json

from .twin import TwinSettings, joint_life, load_history

#: Rows kept for ``on_drift``, s: from a drift's onset to its detection and some before.
RECENT_S = 60.0


class AppendedRows:
    """The complete rows appended to a CSV file since the last :meth:`read`."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.offset = 0
        self.header: list[str] | None = None

    def read(self) -> pd.DataFrame | None:
        """New complete rows, or None if there are none (or no file yet)."""
        try:
            with self.path.open("rb") as f:
                f.seek(0, io.SEEK_END)
                size = f.tell()
                if size < self.offset:
                    raise InputError(f"{self.path}: the file shrank from {self.offset} to {size} bytes while followed")
                f.seek(self.offset)
                data = f.read()
        except FileNotFoundError:
            return None
        end = data.rfind(b"\n")
        if end < 0:
            return None
        data = data[: end + 1]
        self.offset += len(data)
        text = data.decode()
        if self.header is None:
            first, _, text = text.partition("\n")
            self.header = [c.strip() for c in first.split(",")]
            if not text:
                return None
        try:
            return pd.read_csv(io.StringIO(text), header=None, names=self.header)
        except (pd.errors.ParserError, ValueError) as exc:
            raise InputError(f"{self.path}: cannot be read as csv after byte {self.offset - len(data)}: "
                             f"{exc}".splitlines()[0]) from exc


def follow(input_path, model_dir, out_dir, settings: TwinSettings = TwinSettings(), poll_s: float = 0.5,
           max_idle_s: float | None = None, echo=print,
           on_drift: Callable[[float, pd.DataFrame, str], dict] | None = None,
           drift_settings: DriftSettings = DriftSettings()) -> dict:
    """Classify a measurement file as rows are appended, and announce changes of condition, parameter
    drifts and sensor faults with their time.  Returns what ``follow.json`` holds at the end.

    Stops after ``max_idle_s`` seconds without new rows (never, if None: Ctrl-C ends it).
    """
    from classifiers.features import FEATURE_NAMES
    from classifiers.hmm_bank import HMMBank
    from classifiers.streaming import StreamingClassifier

    bank = HMMBank.load(Path(model_dir))
    path = Path(input_path)
    tail = AppendedRows(path)
    stream = StreamingClassifier(bank, settings.window_s, settings.hop_s, source=str(path))
    window_s = stream.window_frames * bank.frame_s
    monitor = DriftMonitor(FEATURE_NAMES, bank.scaler_mean_, bank.scaler_scale_, bank.frame_s, window_s,
                           drift_settings)
    recent: deque[pd.DataFrame] = deque()
    state = {"input": str(path), "rows": 0, "t_end": None, "condition": None, "changes": [], "drifts": [],
             "sensor_faults": []}
    idle_since, windows_seen = clock.monotonic(), 0
    while True:
        rows = tail.read()
        idle = rows is None or not len(rows)
        if not idle:
            idle_since = clock.monotonic()
            recent.append(rows)
            while len(recent) > 1 and float(rows[TIME.name].iloc[-1] - recent[1][TIME.name].iloc[0]) > RECENT_S:
                recent.popleft()
        stopping = idle and max_idle_s is not None and clock.monotonic() - idle_since > max_idle_s
        if not idle or (stopping and stream.rows_):
            # the writer stopped: the last frames are made with the file's end as their edge
            windows, times, frames = stream.flush() if idle else stream.push(rows)
            monitor.add_frames(times, frames)
            for window in windows:
                windows_seen += 1
                for event in monitor.add_window(window):
                    event.detected_s = stream.t_end_  # what had been read when it was known
                    _announce(event, state, settings, echo, on_drift, recent)
            state.update(rows=stream.rows_, t_end=stream.t_end_, condition=monitor.condition)
            write_json(state, Path(out_dir) / "follow.json")
        if stopping:
            if not path.exists():
                raise InputError(f"{path}: no such file (waited {max_idle_s:g} s for it)")
            if not windows_seen:
                echo(f"{path}: {stream.rows_} rows, not one complete window yet; stopped after {max_idle_s:g} s "
                     "without new rows")
            return state
        clock.sleep(poll_s)


def _announce(event, state: dict, settings: TwinSettings, echo, on_drift, recent) -> None:
    entry = event.to_dict()
    when = f"t = {event.time_s:8.2f} s (known at {event.detected_s:.2f} s)"
    if event.kind == "condition":
        echo(f"{when}: condition {event.previous or '-'} -> {event.condition}")
        entry = {"time_s": event.time_s, "detected_s": event.detected_s, "from": event.previous, "to": event.condition}
        if event.condition != UNKNOWN:
            loads, record, _ = load_history(event.condition, settings)
            life = joint_life(loads, record["mean_rotary_speed"], settings)
            entry["life_hours"] = life["min_life_hours"]
            echo(f"               prognosis in {event.condition}: remaining life {life['min_life_hours']:.4g} h")
        else:
            echo("               out of distribution: no prognosis")
        state["changes"].append(entry)
    elif event.kind == "sensor fault":
        echo(f"{when}: sensor fault ({event.reason}); no prognosis or drift test on these windows")
        state["sensor_faults"].append(entry)
    else:
        moved = ", ".join(f"{s['statistic']} {s['reference']:.4g} -> {s['now']:.4g} ({s['shift_sd']:+.1f} sd)"
                          for s in event.statistics[:4]) or "no single statistic by itself"
        echo(f"{when}: parameter drift in {event.condition}: {moved}")
        if on_drift is not None:
            rows = pd.concat(list(recent), ignore_index=True)
            entry["parameters"] = on_drift(event.time_s, rows[rows[TIME.name] >= event.time_s].reset_index(drop=True),
                                           event.condition)
            echo("               parameters that moved: " + ", ".join(f"{k} = {v:.4g}" for k, v in
                                                                     entry["parameters"].items()))
        state["drifts"].append(entry)
