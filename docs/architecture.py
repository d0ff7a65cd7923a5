"""Draws docs/architecture.svg and docs/architecture.png, the README's concepts figure:

    python docs/architecture.py
"""
from pathlib import Path
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyBboxPatch, FancyArrowPatch

fig, ax = plt.subplots(figsize=(11, 6.2))
ax.set_xlim(0, 110); ax.set_ylim(0, 62); ax.axis("off")
plt.rcParams["svg.fonttype"] = "none"

colors = {"fmus": "#dbe9f6", "orchestrator": "#e3f1dc", "classifiers": "#fbe8d3", "fatigue": "#f3dcea", "io": "#eeeeee"}

def box(x, y, w, h, title, body, kind):
    ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.4,rounding_size=1.2",
                                fc=colors[kind], ec="#444444", lw=1.0))
    ax.text(x + w / 2, y + h - 1.6, title, ha="center", va="top", fontsize=10, weight="bold")
    ax.text(x + w / 2, y + h - 4.6, body, ha="center", va="top", fontsize=8, linespacing=1.35)

def arrow(a, b, text="", off=(0, 1.0), rad=0.0):
    ax.add_patch(FancyArrowPatch(a, b, arrowstyle="-|>", mutation_scale=12, lw=1.1, color="#333333",
                                 connectionstyle=f"arc3,rad={rad}", shrinkA=2, shrinkB=2))
    if text:
        ax.text((a[0] + b[0]) / 2 + off[0], (a[1] + b[1]) / 2 + off[1], text, ha="center", va="bottom",
                fontsize=7.5, style="italic", color="#222222")

# the FMUs (fmus/) inside the co-simulation (orchestrator/)
ax.add_patch(FancyBboxPatch((2, 30), 50, 29, boxstyle="round,pad=0.4,rounding_size=1.5",
                            fc=colors["orchestrator"], ec="#444444", lw=1.0))
ax.text(27, 58.2, "orchestrator/: co-simulation master (fmpy, 1 ms step)", ha="center", va="top",
        fontsize=10, weight="bold")
ax.text(27, 55.2, "scenario library, SSP import/export, vendor replacement, container FMU",
        ha="center", va="top", fontsize=8)
box(4, 37, 13, 13, "Motor.fmu", "DC gear motor\nv [V] in\ni [A] out", "fmus")
box(20.5, 37, 13, 13, "Flexible\nCoupling.fmu", "\n\nEq. 5-6: torque,\naxial shortening", "fmus")
box(37, 37, 13, 13, "Drillstring.fmu", "3D lumped\nsegments, wall,\ncam bit", "fmus")
arrow((17.4, 45.5), (20.1, 45.5)); arrow((20.1, 41.5), (17.4, 41.5))
arrow((33.9, 45.5), (36.6, 45.5)); arrow((36.6, 41.5), (33.9, 41.5))
ax.text(27, 34.0, "fmus/: FMI 2.0 co-simulation FMUs (pythonfmu) over pure physics modules",
        ha="center", va="top", fontsize=8, style="italic")

# training path
box(58, 44, 22, 15, "dataset", "seeded runs of the\n10 scenarios, labelled\nby downhole truth\n(local or Dask)", "io")
box(85, 44, 23, 15, "train", "classifiers/: one\nGMM-HMM per condition,\ncalibrated posteriors,\nUNKNOWN thresholds", "classifiers")
arrow((52.6, 51.5), (57.6, 51.5), "surface signals")
arrow((80.6, 51.5), (84.6, 51.5), "")

# twin path
box(2, 4, 20, 18, "measurement", "motor current,\naxial & lateral\nacceleration,\nrotary speed\n(DAQ or emulate)", "io")
box(28, 4, 22, 18, "classify", "classifiers/: windows\n-> condition,\nposterior, UNKNOWN", "classifiers")
box(56, 4, 24, 18, "re-run the condition", "co-simulation in every\nplausible condition\n-> bit-joint loads\nFx Fy Fz Mx My Mz", "orchestrator")
box(86, 4, 22, 18, "fatigue", "fatigue/: FE of the\nbit joint (scikit-fem),\ncritical plane,\nrainflow, Miner\n-> life", "fatigue")
arrow((22.6, 13), (27.6, 13))
arrow((50.6, 13), (55.6, 13), "condition")
arrow((80.6, 13), (85.6, 13), "loads")
arrow((96.5, 43.6), (39, 22.4), "model", off=(4, 0.5), rad=0.0)
arrow((30, 29.6), (64, 22.4), "the same FMUs, reconfigured", off=(17, 0.5), rad=0.15)
ax.text(97, 1.2, "twin: report.html, report.json, life.vtu", ha="center", va="bottom", fontsize=8, weight="bold")
ax.text(12, 25.5, "drilltwin twin", ha="center", fontsize=9, weight="bold", color="#555555")
ax.text(83, 60.5, "drilltwin dataset / train", ha="center", fontsize=9, weight="bold", color="#555555")

fig.tight_layout()
fig.savefig(Path(__file__).with_suffix(".svg"))
fig.savefig(Path(__file__).with_suffix(".png"), dpi=110)
