"""A calibration's result and its directory, the one format ``drilltwin calibrate`` writes and
``drilltwin twin --calibration`` reads.

``DIR/calibration.json`` holds, under ``"parameters"``, one entry per ``component.parameter``: its
unit, its prior (uniform on ``[low, high]`` around the nominal value), the posterior ``median``,
``q05`` and ``q95``, and ``identifiable`` (whether the sensitivity study found the measurement's
statistics to determine it; an undetermined parameter keeps its prior spread). Beside them: the
condition calibrated in, the drillstring's segment count chosen, the acquisition chain the
measurement went through (``"daq"`` or ``"none"``, whose floors its statistics took; absent in a
calibration written before chains were named, which was a DAQ measurement's), the fit quality and
the input's hash. ``DIR/posterior.csv`` is the posterior ensemble, one row per parameter set with its weight:
what the twin propagates into the life interval.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fmus.errors import InputError

CALIBRATION_JSON = "calibration.json"
POSTERIOR_CSV = "posterior.csv"
#: The figure of measured against simulated statistics, which the twin's report shows.
FIT_FIGURE = "fit.png"
#: Column of :data:`POSTERIOR_CSV` holding each parameter set's normalised weight.
WEIGHT = "weight"
FORMAT = "drilltwin-calibration"
FORMAT_VERSION = 1


def split_name(name: str) -> tuple[str, str]:
    """``"drillstring.bit_mu_c"`` -> ``("drillstring", "bit_mu_c")``."""
    comp, sep, param = name.partition(".")
    if not sep or not comp or not param:
        raise InputError(f"{name!r}: a parameter is named component.parameter, e.g. drillstring.bit_mu_c")
    return comp, param


def nested(flat: dict) -> dict:
    """``{"comp.param": v}`` -> ``{"comp": {"param": v}}``, the form systems and scenarios take."""
    out: dict = {}
    for name, value in flat.items():
        comp, param = split_name(name)
        out.setdefault(comp, {})[param] = float(value)
    return out


@dataclass(frozen=True)
class Prior:
    """Uniform prior on ``[low, high]``; ``nominal`` is the model's value before calibration."""

    nominal: float
    low: float
    high: float

    def __post_init__(self):
        if not self.low <= self.nominal <= self.high or not self.low < self.high:
            raise InputError(f"prior [{self.low:g}, {self.high:g}] must be a range holding its nominal {self.nominal:g}")


@dataclass(frozen=True)
class Estimate:
    """One parameter's calibration."""

    name: str            # component.parameter
    unit: str
    prior: Prior
    median: float
    q05: float
    q95: float
    identifiable: bool


@dataclass(frozen=True)
class Calibration:
    """A calibration: estimates, the posterior ensemble and how well it fits.

    ``samples`` has one column per estimate's name plus :data:`WEIGHT`; ``fit`` maps each
    statistic's name to its measured value, its simulated median and 5-95 % range under the
    posterior, and its unit, with an overall ``"distance"`` beside them.
    """

    condition: str
    estimates: tuple
    samples: pd.DataFrame
    fit: dict
    n_segments: int | None = None
    source: dict = field(default_factory=dict)   # the measurement: path, sha256, duration
    acquisition: str | None = None   # a rig's: the chain its measurement went through (statistics.ACQUISITIONS)

    def __post_init__(self):
        names = [e.name for e in self.estimates]
        missing = [n for n in names if n not in self.samples.columns]
        if missing or WEIGHT not in self.samples.columns:
            raise InputError(f"posterior samples lack columns {missing + ([] if WEIGHT in self.samples else [WEIGHT])}")

    def estimate(self, name: str) -> Estimate:
        for e in self.estimates:
            if e.name == name:
                return e
        raise KeyError(name)

    def values(self) -> dict:
        """The calibrated values (posterior medians) as ``{component: {parameter: value}}``, with the
        segment count chosen when the calibration chose one."""
        out = nested({e.name: e.median for e in self.estimates})
        if self.n_segments is not None:
            out.setdefault("drillstring", {})["n_segments"] = int(self.n_segments)
        return out

    def draws(self, k: int, seed: int = 0) -> list[dict]:
        """``k`` parameter sets drawn from the posterior ensemble by weight, each as :meth:`values` gives."""
        rng = np.random.default_rng(seed)
        w = self.samples[WEIGHT].to_numpy(float)
        rows = rng.choice(len(self.samples), size=k, replace=True, p=w / w.sum())
        names = [e.name for e in self.estimates]
        out = []
        for i in rows:
            v = nested({n: self.samples[n].iloc[i] for n in names})
            if self.n_segments is not None:
                v.setdefault("drillstring", {})["n_segments"] = int(self.n_segments)
            out.append(v)
        return out

    def to_json(self) -> dict:
        return {"format": FORMAT, "version": FORMAT_VERSION, "condition": self.condition,
                "n_segments": self.n_segments, "source": self.source, "acquisition": self.acquisition,
                "parameters": {e.name: {"unit": e.unit, "prior": asdict(e.prior), "median": e.median,
                                        "q05": e.q05, "q95": e.q95, "identifiable": e.identifiable}
                               for e in self.estimates},
                "fit": self.fit, "samples": POSTERIOR_CSV}


def save_estimates(calibration: Calibration, directory) -> Path:
    """Write ``calibration``'s json and posterior into ``directory`` (made if missing), all or none:
    what the twin reads. :func:`orchestrator.calibration.files.write_calibration` writes the whole
    directory (with the SSP parameter set, the calibrated SSP and the fit figure)."""
    from orchestrator.experiments.io import write_tables

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    write_tables([(calibration.samples, d / POSTERIOR_CSV)], documents=[(calibration.to_json(), d / CALIBRATION_JSON)])
    return d


def read_calibration(directory) -> Calibration:
    """The calibration in ``directory``; a missing or malformed one is one :class:`InputError` line."""
    d = Path(directory)
    path = d / CALIBRATION_JSON
    if not path.is_file():
        raise InputError(f"{d}: not a calibration directory (no {CALIBRATION_JSON}); make one with drilltwin calibrate")
    try:
        doc = json.loads(path.read_text())
        if doc.get("format") != FORMAT or doc.get("version") != FORMAT_VERSION:
            raise InputError(f"{path}: not a {FORMAT} file of version {FORMAT_VERSION}")
        estimates = tuple(Estimate(name, e["unit"], Prior(**e["prior"]), float(e["median"]), float(e["q05"]),
                                   float(e["q95"]), bool(e["identifiable"]))
                          for name, e in doc["parameters"].items())
        samples = pd.read_csv(d / doc.get("samples", POSTERIOR_CSV))
        return Calibration(doc["condition"], estimates, samples, doc.get("fit", {}),
                           doc.get("n_segments"), doc.get("source", {}), doc.get("acquisition"))
    except InputError:
        raise
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: malformed calibration ({type(exc).__name__}: {exc})") from None
