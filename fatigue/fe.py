"""Linear-elastic FE model of the joint (scikit-fem): stress influence tensors of the six loads.

Load convention: the six loads ``(Fx, Fy, Fz, Mx, My, Mz)`` are the section resultants at the
shoulder plane z = 0, acting on the string side through its face of outward normal +z (towards
the bit): ``Fz = int sigma_zz`` (positive in tension), ``Fx = int sigma_xz``,
``Mx = int y sigma_zz``, ``My = -int x sigma_zz``, ``Mz = int (x sigma_yz - y sigma_xz)``
(torque). Each unit load case applies the statically equivalent tractions on the two end faces
(uniform for forces, linear for bending, linear in the radius for torsion), so that the joint is
self-equilibrated; rigid-body motion is removed by six point constraints, which carry no force.

Thanks to the 4-fold symmetric mesh only Fx, Fz, Mx and Mz are solved; Fy and My are Fx and Mx
turned by 90 degrees about z (node permutation and tensor rotation).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fatigue.geometry import JointGeometry, MeshSettings
from fatigue.mesh import JointMesh, build_mesh, rotation_permutation, rotation_z90
from fmus.errors import InputError, SimulationError
from fmus.physics.jit import cache_root

log = logging.getLogger(__name__)

#: Bumped whenever a change of this module changes the influence tensors (invalidates caches).
FE_VERSION = "fe-2"

LOAD_NAMES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


@dataclass(frozen=True)
class Elasticity:
    """Isotropic linear elasticity: Young's modulus E (Pa) and Poisson's ratio nu."""

    youngs_modulus: float
    poissons_ratio: float

    def __post_init__(self) -> None:
        if not (self.youngs_modulus > 0 and np.isfinite(self.youngs_modulus)):
            raise InputError(f"Young's modulus must be positive, got {self.youngs_modulus}")
        if not -1.0 < self.poissons_ratio < 0.5:
            raise InputError(f"Poisson's ratio must lie in (-1, 0.5), got {self.poissons_ratio}")

    @property
    def lame(self) -> tuple[float, float]:
        e, nu = self.youngs_modulus, self.poissons_ratio
        return e * nu / ((1 + nu) * (1 - 2 * nu)), e / (2 * (1 + nu))


@dataclass(frozen=True)
class InfluenceModel:
    """Stress influence tensors of the joint at the mesh nodes.

    Attributes
    ----------
    mesh : JointMesh
    influence : ndarray, shape (N, 6, 6)
        ``influence[i, :, k]`` is the Voigt stress (Pa) at node i under a unit load k
        (1 N or 1 N.m), loads ordered as :data:`LOAD_NAMES`; sigma(x, t) = sum_k S_k(x) L_k(t).
    surface_cells : ndarray of int, shape (F, 6)
        triangle6 cells of the outer surface (VTK order).
    evaluation_nodes : ndarray of int
        Surface nodes away from the loaded end faces (by at least one string diameter), where
        the fatigue life is evaluated.
    compliance : ndarray, shape (6,)
        See :func:`solve_unit_loads`.
    solve_seconds : float
        Wall time of meshing, assembly and solves when the model was computed (0 if read from
        the cache).
    """

    mesh: JointMesh
    influence: np.ndarray
    surface_cells: np.ndarray
    evaluation_nodes: np.ndarray
    compliance: np.ndarray
    solve_seconds: float = 0.0

    @property
    def n_dofs(self) -> int:
        return 3 * len(self.mesh.points)

    def stress_history(self, loads, nodes=None) -> np.ndarray:
        """sigma(x, t) = sum_k S_k(x) L_k(t).

        Parameters
        ----------
        loads : ndarray, shape (T, 6)
            Load history (N, N.m) in :data:`LOAD_NAMES` order.
        nodes : array_like of int, optional
            Node indices (all nodes if omitted).

        Returns
        -------
        ndarray, shape (n_nodes, T, 6)
            Voigt stress histories (Pa).
        """
        s = self.influence if nodes is None else self.influence[np.asarray(nodes)]
        return np.einsum("ick,tk->itc", s, np.asarray(loads, dtype=float), optimize=True)


def surface_triangles(mesh: JointMesh) -> np.ndarray:
    """triangle6 cells (VTK order) of the faces that belong to a single tetrahedron."""
    faces = np.array([(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)])
    edge_slot = {e: 4 + k for k, e in enumerate(((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)))}
    tri = np.concatenate([mesh.cells[:, f] for f in faces])
    key = np.sort(tri, axis=1)
    _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    single = first[counts == 1]
    face_id, cell_id = np.divmod(single, len(mesh.cells))
    out = np.empty((single.size, 6), dtype=np.int64)
    for f_index, (a, b, c) in enumerate(faces):
        sel = face_id == f_index
        cells = mesh.cells[cell_id[sel]]
        out[sel] = np.column_stack(
            [cells[:, a], cells[:, b], cells[:, c], cells[:, edge_slot[(a, b)]],
             cells[:, edge_slot[(b, c)]], cells[:, edge_slot[(a, c)]]]
        )
    return out


def _disk_traction(x, centre_z, radius, force, moment):
    """Tractions on an end disk with resultant ``force`` and ``moment`` about its centre.

    Uniform for the force, sigma = M rho / I for bending, tau = T rho / J for torsion.
    """
    area = np.pi * radius**2
    inertia = np.pi * radius**4 / 4
    polar = 2 * inertia
    rx, ry = x[0], x[1]
    tx = force[0] / area - moment[2] * ry / polar
    ty = force[1] / area + moment[2] * rx / polar
    tz = force[2] / area + (moment[0] * ry - moment[1] * rx) / inertia
    return np.array([tx, ty, tz])


def _end_loads(unit: np.ndarray, geometry: JointGeometry):
    """Resultants (force, moment about the face centre) on the string and shank end faces."""
    force, moment = unit[:3], unit[3:]
    c_s = np.array([0.0, 0.0, -geometry.string_length])
    c_b = np.array([0.0, 0.0, geometry.shank_length])
    string_end = (-force, -moment + np.cross(c_s, force))
    shank_end = (force, moment - np.cross(c_b, force))
    return string_end, shank_end


def solve_unit_loads(mesh: JointMesh, geometry: JointGeometry, material: Elasticity,
                     tol: float = 1e-8, progress: bool = False) -> np.ndarray:
    """Influence tensors of the six unit loads at the nodes (4 solves, CG + smoothed aggregation).

    Returns
    -------
    influence : ndarray, shape (N, 6, 6)
        See :attr:`InfluenceModel.influence`.
    compliance : ndarray, shape (6,)
        ``f . u`` of each unit load case (m/N or rad/(N.m) scale), twice its strain energy:
        it can only grow as the mesh is refined (conforming FE are too stiff).
    """
    # scikit-fem and pyamg (~0.4 s) only when solving: a model read from the cache needs neither
    import pyamg
    from skfem import Basis, ElementTetP2, ElementVector, FacetBasis, LinearForm, MeshTet2, asm
    from skfem.models.elasticity import linear_elasticity

    lam, mu = material.lame
    m = MeshTet2(np.ascontiguousarray(mesh.points.T), np.ascontiguousarray(mesh.cells.T))
    element = ElementVector(ElementTetP2())
    # 4-point rule: exact for the P2 stiffness of straight elements, enough for curved ones
    basis = Basis(m, element, intorder=2)
    scalar = Basis(m, ElementTetP2())
    # skfem renumbers P2 nodes (vertices first): node_of_dof[skfem node] = mesh node
    node_of_dof = np.empty(scalar.N, dtype=np.int64)
    node_of_dof[scalar.element_dofs.T.ravel()] = mesh.cells.ravel()
    stiffness = asm(linear_elasticity(lam, mu), basis)

    a, b = 0.5 * geometry.string_diameter, 0.5 * geometry.shank_diameter
    z_s, z_b = -geometry.string_length, geometry.shank_length
    tol_z = 1e-6 * geometry.string_diameter
    faces = {
        "string": (FacetBasis(m, element, facets=m.facets_satisfying(lambda x: np.abs(x[2] - z_s) < tol_z)), z_s, a),
        "shank": (FacetBasis(m, element, facets=m.facets_satisfying(lambda x: np.abs(x[2] - z_b) < tol_z)), z_b, b),
    }

    # 3-2-1 point constraints on the axis and on the shank end rim: no reaction for
    # self-equilibrated loads, rigid-body motion removed
    xyz = scalar.doflocs
    def nearest(p):
        i = int(np.argmin(np.linalg.norm(xyz.T - p, axis=1)))
        if np.linalg.norm(xyz[:, i] - p) > 1e-6 * geometry.string_diameter:
            raise SimulationError(f"joint mesh has no node at {p}")
        return i
    n_b, n_s, n_rim = nearest([0, 0, z_b]), nearest([0, 0, z_s]), nearest([b, 0, z_b])
    fixed = np.array([3 * n_b, 3 * n_b + 1, 3 * n_b + 2, 3 * n_s, 3 * n_s + 1, 3 * n_rim + 1])

    # near-nullspace of elasticity for smoothed aggregation: 3 translations, 3 rotations
    coords = np.repeat(xyz.T, 3, axis=0)
    comp = np.tile(np.arange(3), scalar.N)
    rigid = np.zeros((basis.N, 6))
    for c in range(3):
        rigid[comp == c, c] = 1.0
    x, y, z = coords[:, 0], coords[:, 1], coords[:, 2]
    rigid[comp == 0, 3], rigid[comp == 1, 3] = -y[comp == 0], x[comp == 1]
    rigid[comp == 1, 4], rigid[comp == 2, 4] = -z[comp == 1], y[comp == 2]
    rigid[comp == 2, 5], rigid[comp == 0, 5] = -x[comp == 2], z[comp == 0]
    free = np.setdiff1d(np.arange(basis.N), fixed)
    k_free = stiffness[free][:, free].tocsr()
    solver = pyamg.smoothed_aggregation_solver(k_free, B=rigid[free], symmetry="hermitian",
                                               strength=("symmetric", {"theta": 0.0}), max_coarse=500,
                                               coarse_solver="splu")

    # nodal stresses: gradients at each element's own nodes, averaged over the elements
    ref_nodes = ElementTetP2().doflocs.T
    at_nodes = Basis(m, element, quadrature=(ref_nodes, np.full(10, 1.0 / 60)))
    node_ids = scalar.element_dofs  # (10, E)
    # volume-weighted average (|det J| at each node): thin slivers on the surface get little say
    weights = at_nodes.dx  # (E, 10)
    total = np.bincount(node_ids.T.ravel(), weights=weights.ravel(), minlength=scalar.N)

    influence = np.zeros((len(mesh.points), 6, 6))
    compliance = np.zeros(6)
    solved = {"Fx": 0, "Fz": 2, "Mx": 3, "Mz": 5}
    cases = tqdm(solved.items(), desc="unit load cases", disable=not progress)
    for name, k in cases:
        unit = np.zeros(6)
        unit[k] = 1.0
        rhs = np.zeros(basis.N)
        for (fb, zc, radius), (force, moment) in zip(faces.values(), _end_loads(unit, geometry)):
            @LinearForm
            def traction(v, w, zc=zc, radius=radius, force=force, moment=moment):
                t = _disk_traction(w.x, zc, radius, force, moment)
                return t[0] * v[0] + t[1] * v[1] + t[2] * v[2]
            rhs += asm(traction, fb)
        residuals = []
        u = np.zeros(basis.N)
        u[free] = solver.solve(rhs[free], tol=tol, accel="cg", maxiter=400, residuals=residuals)
        if residuals[-1] > 10 * tol * residuals[0]:
            raise SimulationError(f"CG did not converge for unit load {name}: relative residual "
                                  f"{residuals[-1] / residuals[0]:.2e}")
        compliance[k] = float(rhs @ u)  # twice the strain energy of the unit load case
        grad = at_nodes.interpolate(u).grad  # (3, 3, E, 10)
        eps = 0.5 * (grad + np.swapaxes(grad, 0, 1))
        tr = eps[0, 0] + eps[1, 1] + eps[2, 2]
        voigt = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
        for c, (i, j) in enumerate(voigt):
            sig = 2 * mu * eps[i, j] + (lam * tr if i == j else 0.0)
            nodal = np.bincount(node_ids.T.ravel(), weights=(weights * sig).ravel(), minlength=scalar.N) / total
            influence[node_of_dof, c, k] = nodal
    _rotate_cases(mesh, influence)
    compliance[[1, 4]] = compliance[[0, 3]]
    return influence, compliance


def _rotate_cases(mesh: JointMesh, influence: np.ndarray) -> None:
    """Fill Fy and My from Fx and Mx turned by +90 deg about z: sigma'(R x) = R sigma(x) R^T."""
    perm = rotation_permutation(mesh)
    r = rotation_z90()
    i, j = [0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]
    for src, dst in ((0, 1), (3, 4)):
        full = np.zeros((len(perm), 3, 3))
        full[:, i, j] = influence[:, :, src]
        full[:, j, i] = influence[:, :, src]
        rotated = r @ full @ r.T
        influence[perm, :, dst] = rotated[:, i, j]


def evaluation_nodes(mesh: JointMesh, surface: np.ndarray, geometry: JointGeometry) -> np.ndarray:
    """Surface nodes at least one string diameter away from both loaded end faces."""
    nodes = np.unique(surface)
    z = mesh.points[nodes, 2]
    margin = geometry.string_diameter
    keep = (z > -geometry.string_length + margin) & (z < geometry.shank_length - margin)
    return nodes[keep]


def cache_key(geometry: JointGeometry, settings: MeshSettings, material: Elasticity) -> str:
    """Hash of everything the influence tensors depend on (geometry, mesh, elasticity, code)."""
    payload = json.dumps(
        {"geometry": asdict(geometry), "mesh": asdict(settings), "elasticity": asdict(material),
         "version": FE_VERSION},
        sort_keys=True,
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def default_cache_dir() -> Path:
    """``fatigue`` in drilltwin's cache folder (:func:`fmus.physics.jit.cache_root`)."""
    return cache_root() / "fatigue"


def influence_model(geometry: JointGeometry, settings: MeshSettings, material: Elasticity,
                    cache_dir: str | Path | None = None, progress: bool = False) -> InfluenceModel:
    """Mesh, solve the unit loads and cache the result, or read it back from the cache.

    Parameters
    ----------
    cache_dir : str or Path, optional
        Cache directory (:func:`default_cache_dir` if omitted); the file name is
        :func:`cache_key`. Pass a directory per test to keep runs independent.
    """
    directory = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = directory / f"influence-{cache_key(geometry, settings, material)}.npz"
    if path.exists():
        with np.load(path) as data:
            mesh = JointMesh(data["points"], data["cells"])
            log.info("fatigue: influence tensors read from cache %s", path)
            return InfluenceModel(mesh, data["influence"], data["surface_cells"], data["evaluation_nodes"],
                                  data["compliance"])
    start = time.perf_counter()
    mesh = build_mesh(geometry, settings)
    influence, compliance = solve_unit_loads(mesh, geometry, material, progress=progress)
    surface = surface_triangles(mesh)
    nodes = evaluation_nodes(mesh, surface, geometry)
    elapsed = time.perf_counter() - start
    directory.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, points=mesh.points, cells=mesh.cells, influence=influence,
             surface_cells=surface, evaluation_nodes=nodes, compliance=compliance)
    os.replace(tmp, path)
    log.info("fatigue: %d DOF unit-load FE in %.1f s, cached in %s", 3 * len(mesh.points), elapsed, path)
    return InfluenceModel(mesh, influence, surface, nodes, compliance, elapsed)
