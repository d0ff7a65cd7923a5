"""Following a measurement file that a live DAQ is still writing.

Each poll reads only the rows appended since the last one (the file offset is kept; a last line
still being written waits for the next poll), pushes them into the streaming classifier
(:mod:`classifiers.streaming`) and the drift monitor (:mod:`classifiers.drift`), so a poll costs what
its new rows cost, whatever the file's length.  What the monitor finds is announced with its time:

* a change of condition (a persistent new label, confident if it is another severity of the same
  mechanism: :mod:`classifiers.drift` states the rule) re-runs the prognosis in the new condition;
* a parameter drift calls ``on_drift(time_s, recent_rows, condition, before=rows_before)`` with the
  rows from its onset to its detection and those of the :data:`RECENT_S` up to the detection that
  lie before the onset; it returns the parameters that moved (``{"component.parameter": value}``,
  for example from :func:`recalibrating`); without it the drift names the statistics that moved
  and by how much;
* a sensor fault is reported as such: no prognosis or drift is made of flagged windows.

``follow.json`` is rewritten (atomically) at every poll that read rows: how far the twin has read
(``rows``, ``t_end``), the current condition, the latest window's label and posterior (which may
differ from the condition while it is not a confident claim), and every change, drift and sensor
fault so far.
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
#: Relative change of a parameter that a recalibration after a drift can find (its prior's half-width).
DRIFT_RANGE = 0.5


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


class Follower:
    """One followed file: its reader, streaming classifier and drift monitor.

    Each :meth:`poll` costs what the rows appended since the last one cost (the benchmark
    ``tests/benchmarks/bench_follow.py`` times it).
    """

    def __init__(self, path, bank, settings: TwinSettings = TwinSettings(),
                 drift_settings: DriftSettings = DriftSettings()):
        from classifiers.features import FEATURE_NAMES
        from classifiers.streaming import StreamingClassifier

        self.path = Path(path)
        self.tail = AppendedRows(self.path)
        self.stream = StreamingClassifier(bank, settings.window_s, settings.hop_s, source=str(self.path))
        self.monitor = DriftMonitor(FEATURE_NAMES, bank.scaler_mean_, bank.scaler_scale_, bank.frame_s,
                                    self.stream.window_frames * bank.frame_s, drift_settings)
        self.windows_seen = 0
        self.last_window = None
        self._recent: deque[pd.DataFrame] = deque()

    def poll(self, final: bool = False) -> tuple[bool, list]:
        """Read the appended rows: (whether there were any, the events they settled).

        ``final``: the writer has stopped, so the last frames are made with the file's end as their
        edge (:meth:`classifiers.streaming.StreamingClassifier.flush`).
        """
        rows = self.tail.read()
        read = rows is not None and len(rows) > 0
        if read:
            self._recent.append(rows)
            while (len(self._recent) > 1
                   and float(rows[TIME.name].iloc[-1] - self._recent[1][TIME.name].iloc[0]) > RECENT_S):
                self._recent.popleft()
            windows, times, frames = self.stream.push(rows)
        elif final and self.stream.rows_:
            windows, times, frames = self.stream.flush()
        else:
            return False, []
        self.monitor.add_frames(times, frames)
        events = []
        for window in windows:
            self.windows_seen += 1
            self.last_window = window
            events += self.monitor.add_window(window)
        return read, events

    def recent_rows(self, since_s: float, until_s: float = float("inf")) -> pd.DataFrame:
        """The rows read with ``since_s <= time < until_s`` (of at least the last :data:`RECENT_S`)."""
        rows = pd.concat(list(self._recent), ignore_index=True)
        t = rows[TIME.name]
        return rows[(t >= since_s) & (t < until_s)].reset_index(drop=True)


def follow(input_path, model_dir, out_dir, settings: TwinSettings = TwinSettings(), poll_s: float = 0.5,
           max_idle_s: float | None = None, echo=print,
           on_drift: Callable[..., dict] | None = None,
           drift_settings: DriftSettings = DriftSettings(), prognose: Callable[[str], float] | None = None) -> dict:
    """Classify a measurement file as rows are appended, and announce changes of condition, parameter
    drifts and sensor faults with their time.  Returns what ``follow.json`` holds at the end.

    ``prognose(condition)`` gives the remaining life in hours on entering a condition (default: the
    nominal rig's, :func:`nominal_life`).  Stops after ``max_idle_s`` seconds without new rows
    (never, if None: Ctrl-C ends it).
    """
    from classifiers.hmm_bank import HMMBank

    path = Path(input_path)
    follower = Follower(path, HMMBank.load(Path(model_dir)), settings, drift_settings)
    state = {"input": str(path), "rows": 0, "t_end": None, "condition": None, "window": None, "changes": [],
             "drifts": [], "sensor_faults": []}
    idle_since = clock.monotonic()
    while True:
        stopping = max_idle_s is not None and clock.monotonic() - idle_since > max_idle_s
        read, events = follower.poll(final=stopping)
        for event in events:
            _announce(event, state, echo, on_drift, prognose or (lambda c: nominal_life(c, settings)), follower)
        if read or events:
            last = follower.last_window
            state.update(rows=follower.stream.rows_, t_end=follower.stream.t_end_,
                         condition=follower.monitor.condition,
                         window=None if last is None else {"start_s": last.start_s, "label": last.label,
                                                           "posterior": last.posterior_of(last.label)})
            write_json(state, Path(out_dir) / "follow.json")
        if read:
            idle_since = clock.monotonic()
        elif stopping:
            if not path.exists():
                raise InputError(f"{path}: no such file (waited {max_idle_s:g} s for it)")
            if not follower.windows_seen:
                echo(f"{path}: {follower.stream.rows_} rows, not one complete window yet; stopped after "
                     f"{max_idle_s:g} s without new rows")
            return state
        clock.sleep(poll_s)


def nominal_life(condition: str, settings: TwinSettings) -> float:
    """Remaining life (h) of the bit joint in ``condition`` on the nominal rig (the twin's database)."""
    loads, record, _ = load_history(condition, settings)
    return joint_life(loads, record["mean_rotary_speed"], settings)["min_life_hours"]


def _announce(event, state: dict, echo, on_drift, prognose, follower: Follower) -> None:
    entry = event.to_dict()
    when = f"t = {event.time_s:8.2f} s (known at {event.detected_s:.2f} s)"
    if event.kind == "condition":
        held = f" (posterior {event.posterior:.2f})" if event.posterior is not None else ""
        echo(f"{when}: condition {event.previous or '-'} -> {event.condition}{held}")
        entry = {"time_s": event.time_s, "detected_s": event.detected_s, "from": event.previous, "to": event.condition,
                 "posterior": event.posterior}
        if event.condition != UNKNOWN:
            entry["life_hours"] = prognose(event.condition)
            echo(f"               prognosis in {event.condition}: remaining life {entry['life_hours']:.4g} h")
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
        if event.relabel is not None:
            echo(f"               the windows' label {event.relabel} (posterior {event.posterior[event.relabel]:.2f} "
                 f"against {event.posterior[event.condition]:.2f} for {event.condition}) is a marginal relabel: "
                 f"reported as this drift, not as a change of condition")
        if on_drift is not None:
            # what was known at the detection, whatever else this poll read: a poll that read much
            # (a follower catching up with a file) recalibrates on the same stretches as a live one
            known = event.detected_s
            entry["parameters"] = on_drift(event.time_s, follower.recent_rows(event.time_s, known), event.condition,
                                           before=follower.recent_rows(known - RECENT_S, event.time_s))
            echo("               parameters that moved: " + ", ".join(f"{k} = {v:.4g}" for k, v in
                                                                     entry["parameters"].items()))
        state["drifts"].append(entry)


def drifted_prior(name: str, prior, before_median: float):
    """The prior of parameter ``name`` after a drift: around its calibrated value before the drift,
    wide enough for a drift of :data:`DRIFT_RANGE` of that value, never narrower than the
    condition's ``prior`` and within the parameter's physical limits."""
    from orchestrator.calibration.result import Prior
    from orchestrator.calibration.rig import within_physical_limits

    half = DRIFT_RANGE * abs(before_median)
    low, high = within_physical_limits(name, min(prior.low, before_median - half),
                                       max(prior.high, before_median + half))
    return Prior(before_median, low, high)


def recalibrating(out_dir, budget: int, names: list | None = None, workers: int | None = None,
                  scheduler: str | None = None, echo=print) -> Callable[..., dict]:
    """An ``on_drift`` that recalibrates the rig on either side of the drift's onset and returns the
    parameters that moved: ``{"component.parameter": posterior median after the onset}``.

    The rows before the onset (what :meth:`Follower.recent_rows` still holds) and those from the
    onset to the detection are each calibrated (:func:`orchestrator.calibration.rig.calibrate_rig`:
    the parameters ``names``, by default the condition's, with the same budget and seed).  The
    rows before the onset get the condition's priors; those after it :func:`drifted_prior`, since a
    drift may take a parameter out of the condition's range (bit friction 30 % up in a new
    formation is twice the range's half-width).  A parameter moved when it is identifiable after the
    onset and its median there lies outside the 5-95 % interval before it.  Both calibrations are
    written to ``out_dir/drift_<onset>s/{before,after}``.  A stretch too short to calibrate is said
    and skipped (the drift is still reported).
    """
    from orchestrator.calibration.files import write_calibration
    from orchestrator.calibration.rig import calibrate_rig
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    def on_drift(onset_s: float, rows: pd.DataFrame, condition: str, before: pd.DataFrame | None = None) -> dict:
        scenario, system = get_scenario(condition), builtin_system()
        where = Path(out_dir) / f"drift_{onset_s:.0f}s"
        where.mkdir(parents=True, exist_ok=True)
        fits, priors = {}, None
        for side, table in (("before", before), ("after", rows)):
            if table is None or table.empty:
                echo(f"               no rows {side} the onset kept: parameters not recalibrated")
                return {}
            try:
                calibration, study, model = calibrate_rig(table, scenario, system, names, budget, workers=workers,
                                                          scheduler=scheduler, priors=priors)
            except InputError as exc:
                echo(f"               recalibration {side} the onset skipped: {exc}")
                return {}
            write_calibration(where / side, calibration, system, model.values, study.get("sensitivity"))
            fits[side] = {e.name: e for e in calibration.estimates}
            priors = {e.name: drifted_prior(e.name, e.prior, e.median) for e in calibration.estimates}
        return {name: e.median for name, e in fits["after"].items()
                if e.identifiable and not fits["before"][name].q05 <= e.median <= fits["before"][name].q95}

    return on_drift
