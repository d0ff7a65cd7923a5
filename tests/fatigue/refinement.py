"""Uniform refinement of a tetra10 joint mesh that keeps its curved geometry, for convergence-rate tests.

Each tetrahedron is split into eight (four at the corners, four from the inner octahedron cut along
its shortest diagonal), and every node of the children is placed by the parent's quadratic map.
A quadratic map restricted to a child is quadratic, so the children's P2 maps reproduce it: every
level of refinement describes exactly the domain of the mesh it started from, and the meshes are
nested (as ``skfem.MeshTet2.refined`` is not: it drops the midside nodes and refines the straight
tetrahedra). Solutions on the levels then converge at the rate of the discretisation on one fixed
domain, which a sequence of gmsh meshes of the curved joint, each with its own geometry error and
topology, does not show at affordable sizes.
"""

import numpy as np
from scipy.spatial import cKDTree

from fatigue.mesh import TETRA10_EDGES, JointMesh

#: Tetra10 (VTK) node index of the midpoint of each edge.
_MID = {tuple(sorted(e)): 4 + k for k, e in enumerate(TETRA10_EDGES)}


def _mid(a: int, b: int) -> int:
    return _MID[tuple(sorted((a, b)))]


#: The four corner children, by their parent node indices (0-9).
_CORNER_CHILDREN = [(0, _mid(0, 1), _mid(0, 2), _mid(0, 3)), (_mid(0, 1), 1, _mid(1, 2), _mid(1, 3)),
                    (_mid(0, 2), _mid(1, 2), 2, _mid(2, 3)), (_mid(0, 3), _mid(1, 3), _mid(2, 3), 3)]
#: The inner octahedron's three diagonals, as pairs of opposite edge midpoints.
_DIAGONALS = [((0, 1), (2, 3)), ((0, 2), (1, 3)), ((0, 3), (1, 2))]


def _octahedron(diagonal: int) -> list[tuple[int, int, int, int]]:
    """The four tetrahedra of the inner octahedron around one diagonal (parent node indices)."""
    (a, b), (c, d) = _DIAGONALS[diagonal]
    p, q = _mid(a, b), _mid(c, d)
    # the four midpoints around the diagonal, in cyclic order
    ring = [_mid(a, c), _mid(c, b), _mid(b, d), _mid(d, a)]
    return [(p, q, ring[k], ring[(k + 1) % 4]) for k in range(4)]


def _barycentric(nodes: tuple[int, ...]) -> np.ndarray:
    """Barycentric coordinates of a child's 10 nodes, shape (10, 4), from its 4 parent-node corners."""
    vertices = np.eye(4)
    parent = np.vstack([vertices, [(vertices[i] + vertices[j]) / 2 for i, j in TETRA10_EDGES]])
    corners = parent[list(nodes)]
    return np.vstack([corners, [(corners[i] + corners[j]) / 2 for i, j in TETRA10_EDGES]])


def _p2_shape(bary: np.ndarray) -> np.ndarray:
    """Tetra10 shape functions at barycentric points, shape (n_points, 10)."""
    vertex = bary * (2 * bary - 1)
    edge = np.column_stack([4 * bary[:, i] * bary[:, j] for i, j in TETRA10_EDGES])
    return np.hstack([vertex, edge])


def _oriented(points: np.ndarray, child: np.ndarray) -> np.ndarray:
    """Swap two vertices (and the midpoints that follow) of children with negative volume."""
    v = points[child[:, :4]]
    volume = np.einsum("ij,ij->i", np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), v[:, 3] - v[:, 0])
    flip = volume < 0
    # swapping vertices 1 and 2 maps edges (0,1)<->(0,2), (1,2) stays, (1,3)<->(2,3)
    child[flip] = child[flip][:, [0, 2, 1, 3, 6, 5, 4, 7, 9, 8]]
    return child


def refine(mesh: JointMesh) -> JointMesh:
    """The mesh with every tetrahedron split into eight along its own quadratic map."""
    x = mesh.points[mesh.cells]  # (E, 10, 3)
    lengths = np.column_stack([np.linalg.norm(x[:, _mid(*ends[0])] - x[:, _mid(*ends[1])], axis=1)
                               for ends in _DIAGONALS])
    choice = lengths.argmin(axis=1)  # rotation invariant, so the refined mesh keeps the 4-fold symmetry
    points, cells = [], []
    for diagonal in range(3):
        members = np.flatnonzero(choice == diagonal)
        for child in _CORNER_CHILDREN + _octahedron(diagonal):
            shape = _p2_shape(_barycentric(child))  # (10, 10)
            points.append(np.einsum("cn,enk->eck", shape, x[members]).reshape(-1, 3))
            cells.append(np.arange(len(members) * 10).reshape(-1, 10))
    offsets = np.cumsum([0] + [len(p) for p in points[:-1]])
    stacked = np.vstack(points)
    raw = np.vstack([c + o for c, o in zip(cells, offsets)])
    # shared faces and edges give the same points, to rounding: merge them
    scale = np.abs(stacked).max()
    _, first, inverse = np.unique(np.round(stacked / (1e-9 * scale)).astype(np.int64), axis=0,
                                  return_index=True, return_inverse=True)
    merged = stacked[first]
    child = inverse.reshape(-1)[raw]
    assert cKDTree(merged).query_pairs(1e-10 * scale) == set(), "points within rounding left unmerged"
    return JointMesh(merged, _oriented(merged, child))
