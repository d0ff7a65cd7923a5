"""Convergence rate of the 3D joint model under uniform refinement, as scikit-fem's own tests check
theirs: the observed order of a quantity on nested meshes, asserted in a band around the theory."""

import numpy as np
import pytest
from skfem import Basis, ElementTetP2, MeshTet2

from fatigue.fe import Elasticity, solve_unit_loads
from fatigue.geometry import JointGeometry, MeshSettings
from fatigue.mesh import JointMesh, build_mesh, rotation_permutation
from tests.fatigue.refinement import refine
from tests.fatigue.test_fe import observed_order

STEEL = Elasticity(200e9, 0.3)


def _volume(mesh: JointMesh) -> float:
    m = MeshTet2(np.ascontiguousarray(mesh.points.T), np.ascontiguousarray(mesh.cells.T))
    return float(Basis(m, ElementTetP2(), intorder=4).dx.sum())  # exact for a P2 map's cubic det J


def test_refinement_keeps_the_curved_domain(rng):
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    edges = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))
    midpoints = np.array([(vertices[i] + vertices[j]) / 2 for i, j in edges]) + 0.05 * rng.normal(size=(6, 3))
    curved = JointMesh(np.vstack([vertices, midpoints]), np.arange(10)[None])
    once = refine(curved)
    twice = refine(once)
    assert (len(once.cells), len(once.points)) == (8, 35)
    assert len(twice.cells) == 64
    assert _volume(once) == pytest.approx(_volume(curved), rel=1e-12)
    assert _volume(twice) == pytest.approx(_volume(curved), rel=1e-12)
    assert _volume(curved) != pytest.approx(1 / 6, rel=1e-3)  # the midpoints moved: a curved element


@pytest.mark.slow  # three levels, the finest 168k DOF: 181 s of CPU, 522 s on the shared machine
def test_3d_joint_compliance_converges_at_a_sustained_rate():
    # P2 elements give the compliance (twice the strain energy of a unit load) order 2p = 4 where the
    # solution is smooth; the domain's edges cap it: the 90-degree rim of the shoulder, and the kinks
    # between the quadratic faces of the fillet, which the nested levels keep (they refine one gmsh
    # mesh, domain and all). Measured on the levels 3.4k, 23k, 168k DOF: 1.51 (Fz), 2.14 (Mx),
    # 2.66 (Mz), the finest 0.06 %, 0.09 % and 0.06 % from the extrapolated value. A solve that stopped
    # converging (wrong quadrature, loads or constraints that change with the mesh, a loose CG)
    # breaks the sign or the ratio of the increments.
    g = JointGeometry()
    mesh = build_mesh(g, MeshSettings(fillet_size=1.26, far_size=2.0))
    compliance = []
    for level in range(3):
        if level:
            mesh = refine(mesh)
            rotation_permutation(mesh)  # the refined mesh keeps the 4-fold symmetry the solver uses
        compliance.append(solve_unit_loads(mesh, g, STEEL)[1][[2, 3, 5]])  # Fz, Mx, Mz
    c = np.array(compliance)
    assert np.all(np.diff(c, axis=0) > 0)  # nested conforming meshes: each level less stiff
    orders = np.array([observed_order(c[:, k], 2.0) for k in range(3)])
    print("observed orders (Fz, Mx, Mz):", orders)
    assert np.all((1.2 < orders) & (orders < 3.5)), orders
    extrapolated = c[2] + (c[2] - c[1]) / (2.0**orders - 1.0)
    assert np.all(np.abs(c[2] - extrapolated) < 0.002 * extrapolated)
