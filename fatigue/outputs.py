"""Outputs of ``drilltwin fatigue``: life fields (VTU, XDMF), figures (PNG) and a JSON summary.

Every file is first written next to its destination under a temporary name and renamed into place
only once all of them have been written, so that an error never leaves a half-written result.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import meshio
import numpy as np

from fatigue.fe import InfluenceModel
from fatigue.prognosis import Prognosis
from fmus.signals import BIT_JOINT_LOADS

OUTPUT_FILES = ("life.vtu", "life.xdmf", "life_map.png", "loads.png", "summary.json")


def surface_fields(model: InfluenceModel, prognosis: Prognosis) -> meshio.Mesh:
    """The joint surface (triangle6) with the life and damage fields at its nodes.

    Nodes outside the evaluated set (near the loaded end faces) carry NaN.
    """
    surface_nodes = np.unique(model.surface_cells)
    local = np.full(len(model.mesh.points), -1, dtype=np.int64)
    local[surface_nodes] = np.arange(surface_nodes.size)
    where = local[prognosis.nodes]

    def field(values, width=None):
        shape = (surface_nodes.size,) if width is None else (surface_nodes.size, width)
        out = np.full(shape, np.nan)
        out[where] = values
        return out

    data = {
        "damage_per_block": field(prognosis.damage),
        "life_seconds": field(prognosis.life_seconds),
        "life_hours": field(prognosis.life_hours),
        "life_revolutions": field(prognosis.life_revolutions),
        "log10_life_hours": field(np.log10(prognosis.life_hours)),
        "equivalent_stress_Pa": field(prognosis.equivalent_stress),
        "critical_plane_normal": field(prognosis.normal, 3),
        "full_search": field(prognosis.searched.astype(float)),
    }
    return meshio.Mesh(model.mesh.points[surface_nodes], [("triangle6", local[model.surface_cells])],
                       point_data=data)


def _json_number(value: float):
    return None if value is None or not math.isfinite(value) else float(value)


def summary(model: InfluenceModel, prognosis: Prognosis, metadata: dict) -> dict:
    """JSON-ready summary: minimum life, its location and critical plane, and all inputs."""
    k = prognosis.critical_index
    node = int(prognosis.nodes[k])
    life_s = float(prognosis.life_seconds[k])
    return {
        "minimum_life": {
            "infinite": not math.isfinite(life_s),
            "seconds": _json_number(life_s),
            "hours": _json_number(life_s / 3600.0),
            "revolutions": _json_number(float(prognosis.life_revolutions[k])),
            "load_blocks": _json_number(float(prognosis.life_blocks[k])),
            "damage_per_block": float(prognosis.damage[k]),
        },
        "location": {"node": node, "xyz_m": model.mesh.points[node].tolist()},
        "critical_plane": {
            "normal": prognosis.normal[k].tolist(),
            "equivalent_stress_Pa": _json_number(float(prognosis.equivalent_stress[k])),
        },
        "criterion": {
            "name": prognosis.criterion.name, "a": prognosis.criterion.a,
            "coef": prognosis.criterion.coef, "projection": prognosis.criterion.projection,
            "delta_osci": prognosis.criterion.delta_osci,
            "coef_preecrou": prognosis.criterion.coef_preecrou,
            "plane_selection": prognosis.criterion.plane_selection,
        },
        "rotary_speed_rad_s": prognosis.rotary_speed,
        "block_duration_s": prognosis.block_duration,
        "nodes": {"evaluated": int(len(prognosis.nodes)), "full_search": int(prognosis.searched.sum())},
        "fe": {"dofs": model.n_dofs, "solve_seconds": model.solve_seconds},
        **metadata,
    }


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend, imported when a figure is drawn (~0.5 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _plot_life_map(path: Path, model: InfluenceModel, prognosis: Prognosis) -> None:
    plt = _pyplot()
    p = model.mesh.points[prognosis.nodes] * 1e3
    finite = np.isfinite(prognosis.life_hours)
    life = np.log10(np.where(finite, prognosis.life_hours, 1.0))
    theta = np.degrees(np.arctan2(p[:, 1], p[:, 0]))
    fig, (ax_side, ax_map) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1, 2]})
    limits = (life[finite].min(), life[finite].max()) if finite.any() else (0.0, 1.0)
    for ax, x, keep in ((ax_side, p[:, 0], p[:, 1] <= 0), (ax_map, theta, np.ones(len(p), bool))):
        ax.scatter(x[keep & ~finite], -p[keep & ~finite, 2], c="0.75", s=4,
                   label="infinite (below the endurance limit)")
        sc = ax.scatter(x[keep & finite], -p[keep & finite, 2], c=life[keep & finite], s=4, cmap="jet_r",
                        vmin=limits[0], vmax=limits[1])
        ax.set_ylabel("height above the shoulder (mm)")
    ax_side.set_aspect("equal")
    ax_side.set_xlabel("x (mm)")
    ax_side.set_title("joint, front half")
    k = prognosis.critical_index
    ax_map.plot(theta[k], -p[k, 2], "k*", ms=14, label="minimum life / most loaded node")
    ax_map.set_xlabel("angle about the axis (deg)")
    ax_map.set_title("surface unrolled")
    ax_map.legend(loc="upper right", fontsize=8)
    fig.colorbar(sc, ax=[ax_side, ax_map], label="log10 remaining life (operating hours)")
    fig.suptitle(f"{prognosis.criterion.name}: minimum life "
                 f"{prognosis.life_hours[k]:.3g} h at {prognosis.rotary_speed * 30 / np.pi:.0f} rpm")
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


def _plot_loads(path: Path, time: np.ndarray, loads: np.ndarray) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    for k, (ax, signal) in enumerate(zip(axes.T.ravel(), BIT_JOINT_LOADS)):
        ax.plot(time, loads[:, k], lw=0.6)
        ax.set_ylabel(f"{signal.name} ({signal.unit})")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle("Load fluctuations at the drill bit-string connection")
    fig.tight_layout()
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


def write_outputs(out_dir: str | Path, model: InfluenceModel, prognosis: Prognosis, time: np.ndarray,
                  loads: np.ndarray, metadata: dict) -> dict[str, Path]:
    """Write :data:`OUTPUT_FILES` into ``out_dir`` atomically (temporary files, then rename).

    Returns
    -------
    dict
        File name -> path written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".fatigue-", dir=out))
    try:
        mesh = surface_fields(model, prognosis)
        meshio.write(staging / "life.vtu", mesh)
        meshio.xdmf.write(staging / "life.xdmf", mesh, data_format="XML")
        _plot_life_map(staging / "life_map.png", model, prognosis)
        _plot_loads(staging / "loads.png", time, loads)
        (staging / "summary.json").write_text(json.dumps(summary(model, prognosis, metadata), indent=2) + "\n")
        written = {}
        for name in OUTPUT_FILES:
            os.replace(staging / name, out / name)
            written[name] = out / name
        return written
    finally:
        for leftover in staging.iterdir():
            leftover.unlink()
        staging.rmdir()

