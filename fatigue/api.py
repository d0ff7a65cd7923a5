"""High-level fatigue prognosis: one call from a load history to the life over the joint surface."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from fatigue.assessment import Assessment, assess
from fatigue.fe import InfluenceModel, influence_model
from fatigue.geometry import JointGeometry, MeshSettings
from fatigue.loads import DEFAULT_ROTARY_SPEED, validate_history
from fatigue.materials import Material
from fatigue.prognosis import Prognosis, prognose


@dataclass(frozen=True)
class FatigueRun:
    """A prognosis with the model it was computed on."""

    model: InfluenceModel
    prognosis: Prognosis
    geometry: JointGeometry
    mesh_settings: MeshSettings
    material: Material

    def metadata(self) -> dict:
        return {"geometry_m": asdict(self.geometry), "mesh_settings": asdict(self.mesh_settings),
                "material": self.material.metadata()}

    def assessment(self) -> Assessment:
        """What the life means: safety factor against the endurance limit, verdict, estimated data."""
        _, curve = self.material.criterion(self.prognosis.criterion.name)
        return assess(self.prognosis, curve, self.material.name, self.material.source)


def bit_joint_life(time, loads, geometry: JointGeometry, mesh_settings: MeshSettings, material: Material,
                   criterion: str = "MATAKE_MODI_AV", projection: str = "UN_AXE", delta_osci: float = 0.0,
                   rotary_speed: float = DEFAULT_ROTARY_SPEED, cache_dir: str | Path | None = None,
                   screening: bool = True, progress: bool = False) -> FatigueRun:
    """Remaining fatigue life of the bit-string joint for a load history held in memory.

    Parameters
    ----------
    time : array_like, shape (T,)
        Instants (s), strictly increasing.
    loads : array_like, shape (T, 6)
        ``Fx, Fy, Fz`` (N), ``Mx, My, Mz`` (N.m): the bit-joint loads of an orchestrator run.
    geometry, mesh_settings : JointGeometry, MeshSettings
        See :func:`fatigue.geometry.load_joint`.
    material : Material
        See :func:`fatigue.materials.load_material`.
    criterion, projection, delta_osci
        Code_Aster POST_FATIGUE options (delta_osci in Pa).
    rotary_speed : float
        Rad/s (default 100 rpm).
    cache_dir : path, optional
        Influence-tensor cache (default ``~/.cache/drilltwin/fatigue``).
    """
    t, x = validate_history(time, np.asarray(loads, dtype=float))
    chosen, curve = material.criterion(criterion, projection=projection, delta_osci=delta_osci)
    model = influence_model(geometry, mesh_settings, material.elasticity, cache_dir=cache_dir, progress=progress)
    result = prognose(t, x, model, chosen, curve, rotary_speed=rotary_speed, screening=screening,
                      progress=progress)
    return FatigueRun(model, result, geometry, mesh_settings, material)
