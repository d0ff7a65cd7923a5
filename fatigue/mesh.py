"""gmsh mesh of the joint: second-order tetrahedra refined at the fillet, with 4-fold symmetry.

A quarter of the joint (x >= 0, y >= 0) is meshed with its two cut faces made periodic under the
90-degree rotation about z, then copied three times by rotation. The full mesh is therefore
invariant under that rotation node by node, which lets the FE model obtain the bending and shear
load cases about y from those about x by rotation (4 solves instead of 6).
"""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import meshio
import numpy as np
from scipy.spatial import cKDTree

from fatigue.geometry import JointGeometry, MeshSettings
from fmus.errors import DrillTwinError

#: VTK / meshio tetra10 node order: vertices, then edges (0,1) (1,2) (0,2) (0,3) (1,3) (2,3).
TETRA10_EDGES = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))


class MeshingError(DrillTwinError):
    """gmsh failed or produced a mesh that does not have the expected symmetry."""


@dataclass(frozen=True)
class JointMesh:
    """A tetra10 mesh of the joint.

    Attributes
    ----------
    points : ndarray, shape (N, 3)
        Node coordinates (m).
    cells : ndarray of int, shape (E, 10)
        Tetra10 connectivity in meshio/VTK order.
    """

    points: np.ndarray
    cells: np.ndarray

    def to_meshio(self) -> meshio.Mesh:
        return meshio.Mesh(self.points, [("tetra10", self.cells)])

    @classmethod
    def from_meshio(cls, mesh: meshio.Mesh) -> "JointMesh":
        cells = mesh.cells_dict.get("tetra10")
        if cells is None:
            raise MeshingError("mesh has no tetra10 cells")
        return cls(np.asarray(mesh.points[:, :3], dtype=float), np.asarray(cells, dtype=np.int64))


def _profile_quarter(gmsh, geometry: JointGeometry) -> tuple[int, int, int]:
    """Revolve the half-profile by 90 deg; returns (volume, face in y=0, face in x=0)."""
    occ = gmsh.model.occ
    a = 0.5 * geometry.string_diameter
    b = 0.5 * geometry.shank_diameter
    r = geometry.fillet_radius
    ls, lb = geometry.string_length, geometry.shank_length
    # profile in the xz-plane (x = radius), z downward: string above, shank below
    pts = [
        occ.addPoint(0, 0, -ls),
        occ.addPoint(a, 0, -ls),
        occ.addPoint(a, 0, -r),
        occ.addPoint(a + r, 0, 0),
        occ.addPoint(b, 0, 0),
        occ.addPoint(b, 0, lb),
        occ.addPoint(0, 0, lb),
    ]
    centre = occ.addPoint(a + r, 0, -r)
    lines = [
        occ.addLine(pts[0], pts[1]),
        occ.addLine(pts[1], pts[2]),
        occ.addCircleArc(pts[2], centre, pts[3]),
    ]
    if b - (a + r) > 1e-12 * b:
        lines.append(occ.addLine(pts[3], pts[4]))
    else:
        pts[4] = pts[3]
    lines += [occ.addLine(pts[4], pts[5]), occ.addLine(pts[5], pts[6]), occ.addLine(pts[6], pts[0])]
    loop = occ.addCurveLoop(lines)
    face = occ.addPlaneSurface([loop])
    out = occ.revolve([(2, face)], 0, 0, 0, 0, 0, 1, np.pi / 2)
    occ.remove([(0, centre)])
    occ.synchronize()
    volume = next(tag for dim, tag in out if dim == 3)
    faces = [tag for dim, tag in gmsh.model.getBoundary([(3, volume)], oriented=False) if dim == 2]
    cut_y0 = cut_x0 = None
    tol = 1e-4 * a  # OCC bounding boxes are padded by the geometric tolerance
    for tag in faces:
        xmin, ymin, _, xmax, ymax, _ = gmsh.model.getBoundingBox(2, tag)
        if abs(ymax) < tol and abs(ymin) < tol:
            cut_y0 = tag
        elif abs(xmax) < tol and abs(xmin) < tol:
            cut_x0 = tag
    if cut_y0 is None or cut_x0 is None:
        raise MeshingError("could not identify the symmetry cut faces of the quarter joint")
    return volume, cut_y0, cut_x0


def _fillet_faces(gmsh) -> list[int]:
    """The fillet face(s): the revolved circular arc is the only toroidal surface."""
    tags = [tag for dim, tag in gmsh.model.getEntities(2) if gmsh.model.getType(dim, tag) == "Torus"]
    if not tags:
        raise MeshingError("could not identify the fillet face of the joint")
    return tags


def build_mesh(geometry: JointGeometry, settings: MeshSettings) -> JointMesh:
    """Mesh the joint with gmsh: P2 tetrahedra, size ``fillet_size * r`` at the fillet.

    gmsh runs in a child process of its own: a process that goes on after meshing in-process
    (the twin, the test suite) was seen to crash later in a garbage collection.

    Parameters
    ----------
    geometry : JointGeometry
    settings : MeshSettings

    Returns
    -------
    JointMesh
        The full joint, invariant node by node under the 90-degree rotation about z.
    """
    with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
        coords, quarter_cells, h_fillet = pool.submit(_gmsh_quarter, geometry, settings).result()
    return _replicate_quarter(coords, quarter_cells, h_fillet)


def _gmsh_quarter(geometry: JointGeometry, settings: MeshSettings):
    """The quarter joint's nodes, P2 cells (VTK order) and fillet element size, from gmsh."""
    import gmsh  # in the meshing child process only (see build_mesh)

    initialised_here = not gmsh.isInitialized()
    if initialised_here:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("joint")
        volume, cut_y0, cut_x0 = _profile_quarter(gmsh, geometry)
        # x = 0 face is the y = 0 face turned by +90 deg about z
        rot = [0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
        gmsh.model.mesh.setPeriodic(2, [cut_x0], [cut_y0], rot)
        r = geometry.fillet_radius
        h_fillet = settings.fillet_size * r
        h_far = max(settings.far_size * geometry.string_diameter, h_fillet)
        field = gmsh.model.mesh.field
        dist = field.add("Distance")
        field.setNumbers(dist, "SurfacesList", _fillet_faces(gmsh))
        field.setNumber(dist, "Sampling", 40)
        thr = field.add("Threshold")
        field.setNumber(thr, "InField", dist)
        field.setNumber(thr, "SizeMin", h_fillet)
        field.setNumber(thr, "SizeMax", h_far)
        field.setNumber(thr, "DistMin", 0.5 * r)
        field.setNumber(thr, "DistMax", settings.transition * r)
        field.setAsBackgroundMesh(thr)
        for name, value in (
            ("Mesh.MeshSizeExtendFromBoundary", 0),
            ("Mesh.MeshSizeFromPoints", 0),
            ("Mesh.MeshSizeFromCurvature", 0),
            ("Mesh.ElementOrder", 2),
            ("Mesh.HighOrderOptimize", 0),
            ("Mesh.SecondOrderLinear", 0),
            ("Mesh.OptimizeNetgen", 1),
            ("General.NumThreads", 1),
        ):
            gmsh.option.setNumber(name, value)
        gmsh.model.mesh.generate(3)
        node_tags, coords, _ = gmsh.model.mesh.getNodes()
        coords = coords.reshape(-1, 3)
        index = np.full(int(node_tags.max()) + 1, -1, dtype=np.int64)
        index[node_tags.astype(np.int64)] = np.arange(node_tags.size)
        etypes, _, enodes = gmsh.model.mesh.getElements(3, volume)
        tet10 = [n for t, n in zip(etypes, enodes) if t == 11]
        if not tet10:
            raise MeshingError("gmsh produced no second-order tetrahedra")
        # gmsh tetra10 edge order (0,1) (1,2) (2,0) (3,0) (3,2) (3,1) -> VTK order
        quarter_cells = index[tet10[0].astype(np.int64).reshape(-1, 10)][:, [0, 1, 2, 3, 4, 5, 6, 7, 9, 8]]
    except Exception as exc:
        if isinstance(exc, MeshingError):
            raise
        raise MeshingError(f"gmsh failed to mesh the joint: {exc}") from exc
    finally:
        gmsh.model.remove()
        if initialised_here:
            gmsh.finalize()
    return coords, quarter_cells, h_fillet


def rotation_z90() -> np.ndarray:
    """Rotation by +90 degrees about z, shape (3, 3)."""
    return np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _replicate_quarter(points, cells, h_min) -> JointMesh:
    """Copy the quarter by 0, 90, 180, 270 deg about z and merge the nodes of the cut faces."""
    rot = rotation_z90()
    all_pts, all_cells = [], []
    pts = points
    for k in range(4):
        all_pts.append(pts)
        all_cells.append(cells + k * len(points))
        pts = pts @ rot.T
    stacked = np.vstack(all_pts)
    tol = 1e-6 * h_min
    tree = cKDTree(stacked)
    pairs = tree.query_pairs(tol, output_type="ndarray")
    parent = np.arange(len(stacked))
    # union of coincident nodes (nodes on the axis appear in all four copies)
    for i, j in sorted(map(tuple, np.sort(pairs, axis=1))):
        ri, rj = parent[i], parent[j]
        while parent[ri] != ri:
            ri = parent[ri]
        while parent[rj] != rj:
            rj = parent[rj]
        parent[max(ri, rj)] = min(ri, rj)
    for i in range(len(parent)):
        root = parent[i]
        while parent[root] != root:
            root = parent[root]
        parent[i] = root
    keep = np.unique(parent)
    new_index = np.full(len(stacked), -1, dtype=np.int64)
    new_index[keep] = np.arange(keep.size)
    merged_cells = new_index[parent[np.vstack(all_cells)]]
    mesh = JointMesh(stacked[keep], merged_cells)
    rotation_permutation(mesh)  # raises if the merged mesh is not 4-fold symmetric
    return mesh


def rotation_permutation(mesh: JointMesh) -> np.ndarray:
    """Node map of the 90-degree rotation: ``points[perm[i]] == R @ points[i]``.

    Raises
    ------
    MeshingError
        If some rotated node has no counterpart (the mesh is not 4-fold symmetric).
    """
    rotated = mesh.points @ rotation_z90().T
    dist, perm = cKDTree(mesh.points).query(rotated)
    scale = np.abs(mesh.points).max()
    if dist.max() > 1e-9 * scale or len(np.unique(perm)) != len(perm):
        raise MeshingError("joint mesh is not symmetric under a 90-degree rotation about z")
    return perm


def write_mesh(mesh: JointMesh, path) -> None:
    """Write the mesh through meshio (format from the file suffix, e.g. .vtu or .msh)."""
    meshio.write(str(path), mesh.to_meshio())


def read_mesh(path) -> JointMesh:
    """Read a tetra10 mesh through meshio."""
    return JointMesh.from_meshio(meshio.read(str(path)))
