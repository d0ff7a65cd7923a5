"""Downhole truth: the metrics that decide a run's label, and the documented thresholds.

Labels come from what happened at the bit and along the string, never from the scenario's name:

* stick-slip index SSI = (w_max - w_min) / (2 |w_mean|) of the bit speed, and the stick fraction
  (time the bit is locked against a cam face or turns slower than 10 % of its mean speed); a run is
  stick-slip when the bit both stalls and swings by more than its mean speed (both thresholds);
* bit bounce: lift-off fraction (bit-base contact force zero) and load fluctuation
  std(W) / mean(W) of the bit-base contact force;
* whirl: wall-contact duty (time any segment touches the wall), lateral ratio (largest mean radial
  offset of a segment end over its clearance) and whirl ratio (whirl angular rate of the most
  displaced point over the bit's spin rate: +1 forward synchronous, negative backward).

The thresholds live in ``scenarios/_thresholds.toml`` (one source of truth, printed by
``drilltwin scenarios``).
"""

from __future__ import annotations

import tomllib
from functools import cache
from pathlib import Path

import numpy as np

from fmus.signals import MEASUREMENTS

from .scenarios import SCENARIO_DIR

THRESHOLDS_FILE = SCENARIO_DIR / "_thresholds.toml"


@cache
def thresholds() -> dict:
    return tomllib.loads(Path(THRESHOLDS_FILE).read_text())


def truth_metrics(truth: dict, dt: float, clearance: np.ndarray) -> dict:
    """Truth metrics of one run (the settling transient already removed).

    Parameters
    ----------
    truth : dict of str to ndarray, shape (T,)
        ``bit_speed`` [rad/s], ``bit_contact_force`` [N], ``bit_locked`` [1], and per segment j
        ``segment{j}_x``, ``segment{j}_y`` [m], ``segment{j}_wall_force`` [N].
    dt : float
        Sample interval [s].
    clearance : ndarray, shape (n_segments,)
        Radial clearance at each segment's lower end [m].
    """
    w = np.asarray(truth["bit_speed"])
    mean_w = float(np.mean(w))
    W = np.asarray(truth["bit_contact_force"])
    locked = np.asarray(truth["bit_locked"]) > 0.5
    n = len(clearance)
    x = np.array([truth[f"segment{j}_x"] for j in range(1, n + 1)])
    y = np.array([truth[f"segment{j}_y"] for j in range(1, n + 1)])
    fw = np.array([truth[f"segment{j}_wall_force"] for j in range(1, n + 1)])
    radius = np.hypot(x, y)
    ratio = radius.mean(axis=1) / clearance
    k = int(np.argmax(ratio))
    # whirl: angular rate of the most displaced point about its mean position
    xc, yc = x[k] - x[k].mean(), y[k] - y[k].mean()
    angle = np.unwrap(np.arctan2(yc, xc))
    whirl_rate = (angle[-1] - angle[0]) / (dt * max(len(angle) - 1, 1))
    spin = mean_w if abs(mean_w) > 1e-9 else 1e-9
    stuck = locked | (np.abs(w) < 0.1 * abs(mean_w))
    return {
        "mean_bit_speed": mean_w,
        "stick_slip_index": float((w.max() - w.min()) / (2.0 * abs(spin))),
        "stick_fraction": float(np.mean(stuck)),
        "liftoff_fraction": float(np.mean(W <= 0.0)),
        "mean_wob": float(np.mean(W)),
        "load_fluctuation": float(np.std(W) / max(np.mean(W), 1e-9)),
        "wall_contact_duty": float(np.mean(fw.max(axis=0) > 0.0)),
        "lateral_ratio": float(ratio[k]),
        "whirl_ratio": float(whirl_rate / spin) if float(np.max(radius[k])) > 1e-6 else 0.0,
    }


def label_from_truth(m: dict) -> str:
    """The class (``SS-H`` ... ``NORMAL``) that the truth metrics ``m`` say happened."""
    t = thresholds()
    wh, ss, bb = t["whirl"], t["stick-slip"], t["bit-bounce"]
    if m["wall_contact_duty"] >= wh["min_contact_duty"]:
        # backward whirl is the high severity; forward whirl is M or L by its contact duty
        if m["whirl_ratio"] <= wh["backward_whirl_ratio"]:
            return "WH-H"
        return "WH-M" if m[wh["severity_metric"]] >= wh["medium"] else "WH-L"
    if m["stick_fraction"] >= ss["min_stick_fraction"] and m["stick_slip_index"] >= ss["min_stick_slip_index"]:
        mech, metric, bands = "SS", m[ss["severity_metric"]], ss
    elif m["liftoff_fraction"] >= bb["min_liftoff_fraction"] or m["load_fluctuation"] >= bb["min_load_fluctuation"]:
        mech, metric, bands = "BB", m[bb["severity_metric"]], bb
    else:
        return "NORMAL"
    if metric >= bands["high"]:
        return f"{mech}-H"
    if metric >= bands["medium"]:
        return f"{mech}-M"
    return f"{mech}-L"


#: Surface measurements summarised per run, as (component, variable) of the built-in system.
SURFACE_SIGNALS = {s.name: s.source for s in MEASUREMENTS}


def monolithic_truth(values: dict, duration: float, settle: float, step_size: float = 1e-3):
    """Run ``values`` monolithically and return its truth metrics and surface signals after ``settle``.

    Returns
    -------
    metrics : dict
        :func:`truth_metrics` of the run, plus ``label`` (:func:`label_from_truth`).
    surface : dict of str to ndarray, shape (T,)
        The measurements of :data:`SURFACE_SIGNALS` over the same window.
    """
    from fmus.physics.drillstring_layout import CP_CLEARANCE, PARAMETERS, contact_table
    from fmus.physics.params import validate
    from fmus.signals import TRUTH, segment_truth

    from .monolithic import run_monolithic

    clearance = contact_table(validate(PARAMETERS, values.get("drillstring", {})))[:, CP_CLEARANCE]
    wanted = {"bit_speed", "bit_contact_force", "bit_locked"}
    truth_map = {s.name: s.source for s in TRUTH if s.name in wanted}
    truth_map.update({s.name: s.source for s in segment_truth(len(clearance))})
    record = list(truth_map.values()) + list(SURFACE_SIGNALS.values())
    res = run_monolithic(values, duration, step_size, record)
    k = int(round(settle / step_size))
    truth = {name: res[src][k:] for name, src in truth_map.items()}
    metrics = truth_metrics(truth, step_size, clearance)
    metrics["label"] = label_from_truth(metrics)
    return metrics, {name: res[src][k:] for name, src in SURFACE_SIGNALS.items()}
