"""The twin's report: report.json and a self-contained report.html (figures embedded as PNG)."""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np

from classifiers.labels import UNKNOWN, spelled_out
from fmus.signals import MEASUREMENTS, TIME

from orchestrator.experiments.io import write_json


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    _pyplot().close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def signal_limits(time, values, settle: float) -> tuple[float, float] | None:
    """Axis limits from the samples after the start-up, so that its spike (a motor starting from rest
    draws several times its running current) does not flatten the rest; None for too short a record."""
    time, values = np.asarray(time), np.asarray(values)
    later = values[time >= time[0] + settle] if len(time) else values
    if len(later) < 2 or not np.isfinite(later).all():
        return None
    lo, hi = float(later.min()), float(later.max())
    pad = 0.05 * (hi - lo) or 0.05 * max(abs(hi), 1e-12)
    return lo - pad, hi + pad


def fig_measurements(meas, settle: float) -> str:
    plt = _pyplot()
    fig, axes = plt.subplots(len(MEASUREMENTS), 1, figsize=(9, 7), sharex=True)
    clipped = False
    for ax, s in zip(axes, MEASUREMENTS):
        ax.plot(meas[TIME.name], meas[s.name], lw=0.6)
        limits = signal_limits(meas[TIME.name], meas[s.name], settle)
        if limits is not None:
            ax.set_ylim(*limits)
            clipped |= bool((meas[s.name] < limits[0]).any() or (meas[s.name] > limits[1]).any())
        ax.set_ylabel(f"{s.name}\n[{s.unit}]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Measured surface signals" + (f" (scaled to the signals after the first {settle:g} s: the start-up "
                                               "runs off the scale)" if clipped else ""), fontsize=10)
    fig.tight_layout()
    return _png(fig)


def fig_log_likelihoods(result) -> str:
    """Per-class average log-likelihood (paper Fig. 15 / Table 2): per window and on average."""
    plt = _pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2, 1]})
    im = a.imshow(result.avg_ll.T, aspect="auto", cmap="viridis",
                  extent=[result.start_s[0], result.end_s[-1], len(result.classes) - 0.5, -0.5])
    a.set_yticks(range(len(result.classes)), result.classes)
    a.set_xlabel("window start [s]")
    a.set_title("average log-likelihood per frame (nats)")
    fig.colorbar(im, ax=a)
    mean = result.avg_ll.mean(axis=0)
    b.barh(range(len(result.classes)), mean)
    b.set_yticks(range(len(result.classes)), result.classes)
    b.invert_yaxis()
    b.set_title("mean over windows")
    fig.tight_layout()
    return _png(fig)


def fig_training(bank) -> str:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, curve in bank.history_.items():
        ax.plot(np.arange(1, len(curve) + 1), np.asarray(curve) / bank.fit_frames_[label], marker=".", label=label)
    ax.set_xlabel("EM iteration")
    ax.set_ylabel("log-likelihood per frame (nats)")
    ax.set_title("HMM training curves (Fig. 12)")
    ax.legend(ncol=2, fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def unknown_stretches(result) -> list[tuple[float, float]]:
    """Time spans covered by windows answered UNKNOWN (overlapping windows merged)."""
    spans = []
    for start, end, label in sorted(zip(result.start_s, result.end_s, result.labels)):
        if label != UNKNOWN:
            continue
        if spans and start <= spans[-1][1]:
            spans[-1] = (spans[-1][0], max(spans[-1][1], float(end)))
        else:
            spans.append((float(start), float(end)))
    return spans


def unknown_share(labels) -> str:
    """How many of the windows were answered UNKNOWN: "1 of 3 windows (33 %) UNKNOWN"."""
    n, k = len(labels), sum(label == UNKNOWN for label in labels)
    return f"{k} of {n} windows ({100 * k / max(n, 1):.0f} %) UNKNOWN"


def fig_timeline(result) -> str:
    plt = _pyplot()
    classes = list(result.classes) + [UNKNOWN]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    for k, (start, end) in enumerate(unknown_stretches(result)):
        ax.axvspan(start, end, color="0.6", alpha=0.35, lw=0, label="windows answered UNKNOWN" if k == 0 else None)
    mid = 0.5 * (result.start_s + result.end_s)
    ax.plot(mid, [classes.index(x) for x in result.labels], "o", ms=4, color="C0", label="window label")
    for k, seg in enumerate(result.timeline):
        ax.hlines(classes.index(seg.label), seg.start_s, seg.end_s, lw=6, alpha=0.5, color="C1",
                  label="smoothed condition" if k == 0 else None)
    ax.set_yticks(range(len(classes)), [spelled_out(c) for c in classes], fontsize=7)
    ax.set_xlabel("time [s]")
    ax.set_title("condition timeline (Viterbi over conditions)")
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def _img(data: str, caption: str) -> str:
    return f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}"/><figcaption>{html.escape(caption)}</figcaption></figure>'


def ensemble_words(band: dict) -> str:
    """What the calibrated rig's life interval is taken over, in words."""
    members = band.get("members", band["draws"])
    searched = band.get("searched", 0)
    how = (f"weighted by how well their surface statistics match the measurement's, "
           f"{band['effective_members']:.1f} effective" if band.get("weighted") else
           "weighted alike (no surface statistics to weigh them by)")
    if "prognosed" in band and band["prognosed"] < members:
        how += (f"; the fatigue run for the {band['prognosed']} holding "
                f"{100 * band['prognosed_weight']:.0f} % of the weight")
    if not searched:
        return (f"{members} runs of the calibrated rig ({band['draws']} posterior draws, each from an initial state "
                f"of its own{', and the posterior medians' if members > band['draws'] else ''}), {how}")
    return (f"{members} runs of the calibrated rig, each from an initial state of its own: {band['draws']} posterior "
            f"draws and {members - band['draws']} at the posterior medians (an attractor search), {how}")


def calibration_section(prog: dict) -> list[str]:
    """HTML of the calibrated rig: its life against the nominal rig's, the life interval, the parameter table."""
    cal, band = prog["calibration"], prog["life_interval"]
    parts = [f"<h2>The calibrated rig</h2><p>Calibration <code>{html.escape(cal['directory'])}</code>, made in "
             f"{html.escape(spelled_out(cal['condition']))}" + (f", {cal['n_segments']} segments" if cal["n_segments"] else "")
             + (f", fit distance {cal['fit_distance']:.3g}" if cal.get("fit_distance") is not None else "") + ".</p>"]
    if cal["warning"]:
        parts.append(f"<p><strong>Warning: {html.escape(cal['warning'])}.</strong></p>")
    parts.append(f"<p>Life in the identified condition on the calibrated rig: <b>{prog['identified_life_s'] / 3600:.4g} h</b>; "
                 f"on the nominal rig: <b>{prog['nominal_life_s'] / 3600:.4g} h</b>.")
    if band:
        parts.append(f" 5-95 % interval over {ensemble_words(band)}: <b>{band['q05_s'] / 3600:.4g} to "
                     f"{band['q95_s'] / 3600:.4g} h</b> (median {band['median_s'] / 3600:.4g} h, the life given above).")
    cost = prog["nominal_and_interval_cost"]
    if band and "figures" in band:
        f = band["figures"]
        adjusted = [k for k in ("Fz", "Mz", "bending") if f[k].get("adjusted")]
        parts.append(" Bit-joint load amplitudes over that ensemble (std after the start-up"
                     + (f"; {', '.join(adjusted)} moved to the measurement's statistics by a regression adjustment, "
                        "and the stress and life of their loads so scaled" if adjusted else "") + "): " + ", ".join(
                         f"{name} {f[k]['median']:.4g} {unit} (5-95 % {f[k]['q05']:.4g} to {f[k]['q95']:.4g})"
                         for k, name, unit in (("Fz", "Fz", "N"), ("Mz", "Mz", "N.m"), ("bending", "bending", "N.m")))
                     + ".")
    runs = f"{cost['runs']} runs and " if "runs" in cost else ""
    parts.append(f" The nominal run and the ensemble took {cost['wall_time_s']:.0f} s for {runs}{cost['prognoses']} "
                 "fatigue prognoses.</p>")
    parts.append("<table><tr><th>parameter</th><th>unit</th><th>prior (nominal, range)</th><th>posterior median</th>"
                 "<th>5-95 %</th><th>identifiable</th></tr>")
    for p in cal["parameters"]:
        parts.append(f"<tr><td>{html.escape(p['name'])}</td><td>{html.escape(p['unit'])}</td>"
                     f"<td>{p['prior_nominal']:.4g} [{p['prior_low']:.4g}, {p['prior_high']:.4g}]</td><td>{p['median']:.4g}</td>"
                     f"<td>{p['q05']:.4g} to {p['q95']:.4g}</td><td>{'yes' if p['identifiable'] else 'no: kept at its prior'}</td></tr>")
    parts.append("</table>")
    if not cal["fit_figure"]:
        parts.append("<p>The calibration directory holds no fit figure.</p>")
    return parts


def write_report(report: dict, meas, result, bank, model_dir: Path, out: Path) -> None:
    """Write ``out/report.json`` and ``out/report.html`` (only links to files that exist)."""
    figures = {"measurements": fig_measurements(meas, report["settings"]["settle"]), "log_likelihoods": fig_log_likelihoods(result),
               "training_curves": fig_training(bank), "timeline": fig_timeline(result)}
    prog = report.get("prognosis")
    if prog:
        # the fatigue run's own figures: the six load histories (Fig. 16) and the life map (Fig. 17)
        for key, name in (("loads", "loads.png"), ("life_map", "life_map.png")):
            png = out / "fatigue" / name
            if png.exists():
                figures[key] = base64.b64encode(png.read_bytes()).decode()
        fit = (prog.get("calibration") or {}).get("fit_figure")
        if fit:
            figures["calibration_fit"] = base64.b64encode((out / fit).read_bytes()).decode()
    report = dict(report, figures=sorted(figures), unknown_stretches_s=unknown_stretches(result))
    write_json(report, out / "report.json")
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>drilltwin report</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}img{max-width:100%}"
             "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:3px 8px}</style></head><body>",
             "<h1>drilltwin: vibration condition and remaining life of the bit joint</h1>",
             f"<p>Input: <code>{html.escape(str(report['input']))}</code>; model: <code>{html.escape(str(report['model']))}</code></p>",
             f"<h2>Identified condition: {html.escape(spelled_out(report['condition']))}</h2>",
             f"<p>{html.escape(unknown_share(result.labels))}"
             + (": out of distribution (a sensor fault or a condition never trained), shaded in the condition "
                "timeline.</p>" if UNKNOWN in result.labels else ".</p>")]
    if report["condition"] == UNKNOWN:
        parts.append(f"<p><strong>{html.escape(report['statement'])}</strong></p>")
    parts.append("<table><tr><th>class</th><th>mean posterior</th><th>mean log-likelihood per frame</th></tr>")
    mean_ll = result.avg_ll.mean(axis=0)
    for j, c in enumerate(result.classes):
        parts.append(f"<tr><td>{html.escape(spelled_out(c))}</td><td>{report['posterior'].get(c, 0.0):.3f}</td><td>{mean_ll[j]:.4f}</td></tr>")
    parts.append("</table>")
    if prog:
        parts.append("<h2>Remaining life of the bit joint</h2><table>"
                     "<tr><th>condition</th><th>posterior</th><th>life [h]</th><th>label by truth of the re-run</th><th>load history</th></tr>")
        for c, d in prog["conditions"].items():
            parts.append(f"<tr><td>{html.escape(spelled_out(c))}</td><td>{d['posterior']:.3f}</td><td>{d['min_life_hours']:.4g}</td>"
                         f"<td>{d['label_by_truth']}</td><td>{'reused from the database' if d['load_history_reused'] else 'simulated'}</td></tr>")
        parts.append("</table>")
        parts.append(f"<p>Life in the identified condition: <b>{prog['identified_life_hours']:.4g} h</b>; "
                     f"posterior-weighted: <b>{prog['weighted_life_s'] / 3600:.4g} h</b>; worst plausible "
                     f"({prog['worst_condition']}): <b>{prog['worst_life_s'] / 3600:.4g} h</b>.</p>")
        reading = prog["conditions"][prog["identified"]]["assessment"]
        parts.append(f"<p><strong>What it means:</strong> {html.escape(reading['text'])}.</p>")
        if prog.get("calibration"):
            parts.extend(calibration_section(prog))
        vtu = sorted((out / "fatigue").glob("*.vtu")) if (out / "fatigue").exists() else []
        if vtu:
            rel = vtu[0].relative_to(out)
            parts.append(f'<p>Life field for ParaView: <a href="{rel.as_posix()}">{rel.as_posix()}</a></p>')
    captions = {"measurements": "Measured surface signals", "log_likelihoods": "Per-class average log-likelihood (Fig. 15, Table 2)",
                "training_curves": "HMM training curves (Fig. 12)", "timeline": "Condition timeline",
                "loads": "Load fluctuations at the bit joint (Fig. 16)", "life_map": "Life map of the joint (Fig. 17)",
                "calibration_fit": "Calibration: measured against simulated statistics"}
    for key in ("measurements", "log_likelihoods", "training_curves", "timeline", "loads", "life_map", "calibration_fit"):
        if key in figures:
            parts.append(_img(figures[key], captions[key]))
    parts.append("<h2>Report data</h2><pre>" + html.escape(json.dumps({k: v for k, v in report.items() if k != "classification"}, indent=1, default=str)[:20000]) + "</pre>")
    parts.append("</body></html>")
    tmp = out / ".report.html.part"
    tmp.write_text("\n".join(parts))
    tmp.replace(out / "report.html")
