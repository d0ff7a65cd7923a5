"""The digital twin end to end (paper Fig. 2): measurements -> vibration condition -> reconfigured
simulation -> bit-joint load history -> remaining fatigue life, with a report.

1. The measured surface signals are classified window by window by the HMM bank (label,
   per-class average log-likelihoods, calibrated posteriors, a smoothed condition timeline).
   If the measurement is out of distribution (most windows ``UNKNOWN``), the prognosis stops and
   says so instead of guessing.
2. For every condition with a posterior of at least ``min_posterior``, the bond-graph system is
   run in that condition's nominal parameter set (paper Section VIII-C) to get the bit-joint load
   history; histories are kept in a database keyed by system, values, duration and package
   version, and reused when they match (the paper's "database for a rapid fatigue prognosis").
3. Each history goes through the fatigue model; the report gives the life of the identified
   condition, the posterior-weighted life (damage rates weighted by the posteriors) and the worst
   plausible life (the shortest among the plausible conditions).
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from classifiers.labels import UNKNOWN
from fmus.errors import InputError
from fmus.files import file_sha256
from fmus.physics._jit import cache_root
from fmus.signals import BIT_JOINT_LOADS, TIME

from orchestrator.experiments.io import read_table, write_json, write_table

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TwinSettings:
    """Options of a twin run."""

    window_s: float | None = None
    hop_s: float | None = None
    duration: float = 10.0        # reconfigured simulation [s]
    settle: float = 2.0           # start-up left out of the load history [s]
    min_posterior: float = 0.05   # a condition at least this probable is prognosed
    max_unknown: float = 0.5      # above this fraction of UNKNOWN windows, no prognosis
    seed: int = 0
    geometry: str | None = None
    material: str | None = None

    def __post_init__(self):
        if not self.duration > self.settle >= 0:
            raise InputError(f"the reconfigured run ({self.duration} s) must outlast its settling time ({self.settle} s)")
        if not 0 < self.min_posterior < 1:
            raise InputError(f"min_posterior must be in (0, 1), got {self.min_posterior}")


# ---------------------------------------------------------------------------------------------
# 1. classification
# ---------------------------------------------------------------------------------------------
def overall_condition(result, max_unknown: float) -> tuple[str, dict, float]:
    """The measurement's condition, mean posterior per class over accepted windows, UNKNOWN share."""
    labels = np.array(result.labels)
    unknown = float(np.mean(labels == UNKNOWN))
    accepted = labels != UNKNOWN
    if unknown > max_unknown or not accepted.any():
        return UNKNOWN, {c: 0.0 for c in result.classes}, unknown
    post = result.posterior[accepted].mean(axis=0)
    posterior = {c: float(p) for c, p in zip(result.classes, post)}
    return max(posterior, key=posterior.get), posterior, unknown


# ---------------------------------------------------------------------------------------------
# 2. reconfigured simulation with its load-history database
# ---------------------------------------------------------------------------------------------
def load_database() -> Path:
    return cache_root() / "load_histories"


def load_history(condition: str, settings: TwinSettings, progress=None) -> tuple[pd.DataFrame, dict, bool]:
    """Bit-joint loads of ``condition`` run in its nominal parameter set: (loads, record, reused)."""
    from fmus.version import package_version
    from orchestrator.experiments.run import run_scenario
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    scenario = get_scenario(condition)
    system = builtin_system()
    values = scenario.sample(settings.seed)
    key_data = {"system": {n: file_sha256(p) for n, p in system.components.items()}, "values": values,
                "duration": settings.duration, "version": package_version(), "scenario": condition}
    key = hashlib.sha256(json.dumps(key_data, sort_keys=True, default=float).encode()).hexdigest()[:24]
    db = load_database()
    path = db / f"{condition}_{key}.parquet"
    if path.exists():
        return read_table(path), json.loads(path.with_suffix(".json").read_text()), True
    run = run_scenario(scenario, settings.seed, settings.duration, system=system, progress=progress)
    loads = run.loads[run.loads[TIME.name] >= settings.settle].reset_index(drop=True)
    record = {**key_data, "label_by_truth": run.label, "metrics": run.metrics,
              "mean_rotary_speed": float(run.measurements["rotary_speed"][run.measurements[TIME.name] >= settings.settle].mean())}
    write_table(loads, path)
    write_json(record, path.with_suffix(".json"))
    return loads, record, False


# ---------------------------------------------------------------------------------------------
# 3. fatigue
# ---------------------------------------------------------------------------------------------
def joint_life(loads: pd.DataFrame, rotary_speed: float, settings: TwinSettings, out_dir: Path | None = None,
               progress: bool = False) -> dict:
    """Fatigue prognosis of one load history; writes the fatigue outputs into ``out_dir`` if given."""
    from fatigue.api import bit_joint_life
    from fatigue.geometry import load_joint
    from fatigue.materials import load_material

    geometry, mesh_settings = load_joint(settings.geometry)
    material = load_material(settings.material)
    t = loads[TIME.name].to_numpy()
    x = loads[[s.name for s in BIT_JOINT_LOADS]].to_numpy()
    run = bit_joint_life(t, x, geometry, mesh_settings, material, rotary_speed=abs(rotary_speed) or 1e-9,
                         progress=progress)
    prog = run.prognosis
    k = prog.critical_index
    life = float(prog.life_seconds[k])
    summary = {
        "min_life_s": life,
        "min_life_hours": life / 3600.0,
        "critical_mesh_node": int(prog.nodes[k]),
        "critical_point_m": [float(v) for v in run.model.mesh.points[prog.nodes[k]]],
        "critical_normal": [float(v) for v in prog.normal[k]],
        "equivalent_stress_Pa": float(prog.equivalent_stress[k]),
        "criterion": prog.criterion.name,
        "assessment": run.assessment().to_dict(),
    }
    if out_dir is not None:
        from fatigue.outputs import write_outputs

        written = write_outputs(out_dir, run.model, prog, t, x, {**run.metadata(), "assessment": summary["assessment"]})
        summary["files"] = {k: str(Path(v).name) for k, v in (written or {}).items()}
    return summary


def combine_lives(lives: dict, posterior: dict) -> dict:
    """Posterior-weighted life (damage rates weighted by the posteriors) and the worst plausible life."""
    weight = sum(posterior[c] for c in lives)
    rate = sum(posterior[c] / lives[c] for c in lives) / weight
    worst = min(lives, key=lives.get)
    return {"weighted_life_s": float(1.0 / rate) if rate > 0 else float("inf"),
            "worst_condition": worst, "worst_life_s": float(lives[worst])}


# ---------------------------------------------------------------------------------------------
# the whole twin
# ---------------------------------------------------------------------------------------------
def run_twin(input_path, model_dir, out_dir, settings: TwinSettings = TwinSettings(), progress: bool = False) -> dict:
    """Classify ``input_path``, prognose the plausible conditions, write report.json and report.html.

    ``progress`` draws bars for the reconfigured runs and the fatigue stages on a terminal.
    """
    from classifiers.hmm_bank import HMMBank

    from orchestrator.experiments.run import progress_bar

    out = Path(out_dir)
    bank = HMMBank.load(Path(model_dir))
    meas = read_table(input_path)
    result = bank.classify_frame(meas, settings.window_s, settings.hop_s, source=str(input_path))
    condition, posterior, unknown = overall_condition(result, settings.max_unknown)
    out.mkdir(parents=True, exist_ok=True)
    report = {
        "input": str(input_path), "model": str(model_dir), "settings": asdict(settings),
        "classification": result.to_dict(), "condition": condition, "posterior": posterior,
        "unknown_fraction": unknown, "prognosis": None,
    }
    if condition == UNKNOWN:
        report["statement"] = (f"{100 * unknown:.0f} % of the windows are out of distribution (sensor fault or a "
                               "condition never trained): no prognosis is made rather than a guess.")
        # the loads and life field a previous run left in this folder are not this report's
        (out / "loads.csv").unlink(missing_ok=True)
        shutil.rmtree(out / "fatigue", ignore_errors=True)
    else:
        plausible = [c for c, p in sorted(posterior.items(), key=lambda kv: -kv[1]) if p >= settings.min_posterior]
        lives, details = {}, {}
        for c in plausible:
            bar = progress_bar(f"re-running {c}") if progress else None
            loads, record, reused = load_history(c, settings, bar)
            target = out / "fatigue" if c == condition else None
            life = joint_life(loads, record["mean_rotary_speed"], settings, target, progress=progress)
            lives[c] = life["min_life_s"]
            details[c] = {**life, "posterior": posterior[c], "load_history_reused": reused,
                          "label_by_truth": record["label_by_truth"]}
            if c == condition:
                write_table(loads, out / "loads.csv")
        report["prognosis"] = {"identified": condition, "identified_life_s": lives[condition],
                               "identified_life_hours": lives[condition] / 3600.0, **combine_lives(lives, posterior),
                               "conditions": details}
    from .report import write_report

    write_report(report, meas, result, bank, Path(model_dir), out)
    return report


def summary_lines(report: dict) -> list[str]:
    """What the user reads at the end of a twin run: the condition, the UNKNOWN share, the life and what
    it means; the last line names the condition and the life."""
    from classifiers.labels import spelled_out

    from .report import unknown_share

    condition = report["condition"]
    share = unknown_share([w["label"] for w in report["classification"]["windows"]])
    if not report["prognosis"]:
        return [f"{share}", f"condition {spelled_out(condition)}: {report['statement']}"]
    p = report["prognosis"]
    reading = p["conditions"][condition]["assessment"]
    return [f"{share}; posterior-weighted life {p['weighted_life_s'] / 3600:.4g} h, worst plausible "
            f"{p['worst_life_s'] / 3600:.4g} h ({p['worst_condition']})",
            f"what the life means: {reading['text']}",
            f"condition {spelled_out(condition)} (posterior {report['posterior'][condition]:.2f}); remaining life "
            f"of the bit joint {p['identified_life_hours']:.4g} h: {reading['verdict']}"]
