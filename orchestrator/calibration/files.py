"""A calibration's directory, written all or none.

``DIR/calibration.json`` and ``DIR/posterior.csv`` (:mod:`.result`), ``DIR/calibrated.ssv`` (an SSP
parameter set of the calibrated values, names ``component.parameter``), ``DIR/calibrated.ssp`` (the
system with those values: runs in drilltwin and fmpy), ``DIR/calibrated-libcosim.ssp`` (the same
without the system's own connectors, which libcosim's SSP parser refuses) and ``DIR/fit.png``
(measured against simulated statistics).  Everything is written into a temporary sibling folder
first, which replaces ``DIR`` only once complete: a failure leaves ``DIR`` as it was.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from fmus.errors import InputError

from .result import CALIBRATION_JSON, FIT_FIGURE, POSTERIOR_CSV, Calibration

CALIBRATED_SSV = "calibrated.ssv"
CALIBRATED_SSP = "calibrated.ssp"
LIBCOSIM_SSP = "calibrated-libcosim.ssp"


def check_output_dir(directory) -> Path:
    """``directory`` may be written: absent, empty, or a calibration directory (then replaced)."""
    d = Path(directory)
    if d.exists() and (not d.is_dir() or (any(d.iterdir()) and not (d / CALIBRATION_JSON).is_file())):
        raise InputError(f"--out {d}: exists and is not a calibration directory; name a new or empty one")
    parent = d.resolve().parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise InputError(f"--out {d}: cannot write into {parent}")
    return d


def merged_values(fixed: dict, calibration: Calibration) -> dict:
    """The calibrated system's values: ``fixed`` (the condition's operating point) under the calibration's."""
    out = {k: dict(v) for k, v in fixed.items()}
    for comp, vals in calibration.values().items():
        out.setdefault(comp, {}).update(vals)
    return out


def fit_figure(calibration: Calibration, path: Path) -> None:
    """Each statistic's simulated 5-95 % band and median under the posterior, against the measured
    value, in units of the statistic's distance scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [k for k, v in calibration.fit.items() if isinstance(v, dict)]
    fit = calibration.fit
    z = lambda key: np.array([(fit[n][key] - fit[n]["measured"]) / fit[n]["scale"] for n in names])
    y = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(7, 0.3 * len(names) + 1.5))
    ax.barh(y, z("q95") - z("q05"), left=z("q05"), height=0.6, color="tab:blue", alpha=0.35,
            label="simulated, 5-95 % under the posterior")
    ax.plot(z("median"), y, "o", color="tab:blue", label="simulated median")
    ax.axvline(0.0, color="k", lw=1.2, label="measured")
    for s in (-2, 2):
        ax.axvline(s, color="0.6", ls=":", lw=0.8)
    ax.set_yticks(y, [f"{n} [{fit[n]['unit']}]" if fit[n].get("unit") else n for n in names], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("(simulated - measured) / scale of the statistic  [1]")
    ax.set_title(f"Calibration fit ({calibration.condition or 'system'}): distance {fit['distance']:.2f}", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_calibration(directory, calibration: Calibration, system, fixed: dict, study: dict | None = None,
                      form: dict | None = None) -> Path:
    """Write ``calibration`` of ``system`` (whose ``fixed`` values the calibration did not change)
    into ``directory``, all or none; returns the directory.  ``study`` is kept under
    ``"sensitivity"``, ``form`` (the segment count's choice, :meth:`.form.FormChoice.to_json`) under
    ``"form"``."""
    from orchestrator.system.ssp_write import export_ssp, parameter_set

    d = check_output_dir(directory)
    tmp = d.with_name(f".{d.name}.part{os.getpid()}")
    old = d.with_name(f".{d.name}.old{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        doc = calibration.to_json()
        if study:
            doc["sensitivity"] = study
        if form:
            doc["form"] = form
        (tmp / CALIBRATION_JSON).write_text(json.dumps(doc, indent=2))
        calibration.samples.to_csv(tmp / POSTERIOR_CSV, index=False)
        values = merged_values(fixed, calibration)
        (tmp / CALIBRATED_SSV).write_bytes(parameter_set(system, calibration.values(), name="calibrated"))
        calibrated = system.with_values(values)
        export_ssp(calibrated, tmp / CALIBRATED_SSP)
        export_ssp(calibrated, tmp / LIBCOSIM_SSP, system_connectors=False)
        fit_figure(calibration, tmp / FIT_FIGURE)
        if d.exists():
            d.rename(old)
        tmp.rename(d)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return d
