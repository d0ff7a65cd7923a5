"""FE verification: Peterson's shouldered-bar Kt, an independent axisymmetric model, beam theory, refinement."""

import numpy as np
import pytest

from fatigue.fe import Elasticity, influence_model
from fatigue.geometry import JointGeometry, MeshSettings
from fatigue.mesh import read_mesh, rotation_permutation, rotation_z90, write_mesh
from fmus.errors import InputError
from tests.fatigue.axisymmetric import shoulder_kt

D_STRING = 6.35e-3
STEEL = Elasticity(200e9, 0.3)
COARSE = MeshSettings(fillet_size=0.5, far_size=0.5)


def peterson_kt(load, big_d, d, r):
    """Peterson / Roark fit for a shouldered round bar (fatigue.md; Roark Table 17.1)."""
    t = (big_d - d) / 2
    x, u = t / r, 2 * t / big_d
    q = np.sqrt(x)
    if load == "tension":
        c = ([0.926 + 1.157 * q - 0.099 * x, 0.012 - 3.036 * q + 0.961 * x,
              -0.302 + 3.977 * q - 1.744 * x, 0.365 - 2.098 * q + 0.878 * x] if x <= 2 else
             [1.200 + 0.860 * q - 0.022 * x, -1.805 - 0.346 * q - 0.038 * x,
              2.198 - 0.486 * q + 0.165 * x, -0.593 - 0.028 * q - 0.106 * x])
    elif load == "bending":
        c = ([0.947 + 1.206 * q - 0.131 * x, 0.022 - 3.405 * q + 0.915 * x,
              0.869 + 1.777 * q - 0.555 * x, -0.810 + 0.422 * q - 0.260 * x] if x <= 2 else
             [1.232 + 0.832 * q - 0.008 * x, -3.813 + 0.968 * q - 0.260 * x,
              7.423 - 4.868 * q + 0.869 * x, -3.839 + 3.070 * q - 0.600 * x])
    else:
        c = [0.905 + 0.783 * q - 0.075 * x, -0.437 - 1.969 * q + 0.553 * x,
             1.557 + 1.073 * q - 0.578 * x, -1.061 + 0.171 * q + 0.086 * x]
    return c[0] + c[1] * u + c[2] * u**2 + c[3] * u**3


def principal(voigt):
    i, j = [0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]
    full = np.zeros((len(voigt), 3, 3))
    full[:, i, j] = voigt
    full[:, j, i] = voigt
    return np.linalg.eigvalsh(full)


def fe_kt(model, load):
    s = model.influence[model.evaluation_nodes]
    d = D_STRING
    if load == "tension":
        return principal(s[:, :, 2])[:, 2].max() / (4 / (np.pi * d**2))
    if load == "bending":
        return principal(s[:, :, 3])[:, 2].max() / (32 / (np.pi * d**3))
    e = principal(s[:, :, 5])
    return ((e[:, 2] - e[:, 0]) / 2).max() / (16 / (np.pi * d**3))


GEOMETRIES = {"D/d=1.5,r/d=0.1": (1.5, 0.10), "D/d=1.2,r/d=0.05": (1.2, 0.05)}


def shouldered_bars(geometries, cache):
    """(geometry, influence model) of each shouldered bar (D/d, r/d), 3 d of string, 1.5 D of shank."""
    out = {}
    for name, (ratio, rd) in geometries.items():
        g = JointGeometry(D_STRING, ratio * D_STRING, rd * D_STRING, 3 * D_STRING, 1.5 * ratio * D_STRING)
        out[name] = (g, influence_model(g, COARSE, STEEL, cache_dir=cache))
    return out


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    return shouldered_bars(GEOMETRIES, tmp_path_factory.mktemp("fe-cache"))


def test_peterson_values_of_the_brief():
    assert peterson_kt("tension", 1.2, 1, 0.05) == pytest.approx(2.018, abs=1e-3)
    assert peterson_kt("bending", 1.2, 1, 0.05) == pytest.approx(1.956, abs=1e-3)
    assert peterson_kt("torsion", 1.2, 1, 0.05) == pytest.approx(1.560, abs=1e-3)
    assert peterson_kt("tension", 1.5, 1, 0.10) == pytest.approx(1.860, abs=1e-3)
    assert peterson_kt("bending", 1.5, 1, 0.10) == pytest.approx(1.743, abs=1e-3)
    assert peterson_kt("torsion", 1.5, 1, 0.10) == pytest.approx(1.413, abs=1e-3)


@pytest.mark.parametrize("geometry", list(GEOMETRIES))
@pytest.mark.parametrize("load", ["bending", "torsion"])
def test_kt_within_7_percent_of_peterson(models, geometry, load):
    g, model = models[geometry]
    expected = peterson_kt(load, g.shank_diameter, g.string_diameter, g.fillet_radius)
    assert fe_kt(model, load) == pytest.approx(expected, rel=0.07)


#: Shoulders with generous fillets, where the photoelastic tension fit is reliable (see below).
GENEROUS = {"D/d=2.0,r/d=0.4": (2.0, 0.4), "D/d=3.0,r/d=0.3": (3.0, 0.3)}


@pytest.fixture(scope="module")
def generous_models(tmp_path_factory):
    return shouldered_bars(GENEROUS, tmp_path_factory.mktemp("fe-cache-generous"))


@pytest.mark.slow  # two more 3D joint models: 214 s on the shared machine
@pytest.mark.parametrize("geometry", list(GENEROUS))
@pytest.mark.parametrize("load", ["tension", "bending", "torsion"])
def test_kt_within_7_percent_of_peterson_for_generous_fillets(generous_models, geometry, load):
    # measured (3D test mesh): tension +2.0 % / +3.9 %, bending -1.8 % / -2.0 %, torsion -0.8 % / -3.3 %
    g, model = generous_models[geometry]
    expected = peterson_kt(load, g.shank_diameter, g.string_diameter, g.fillet_radius)
    assert fe_kt(model, load) == pytest.approx(expected, rel=0.07)


@pytest.mark.slow  # axisymmetric models of four fillets: 45 s on the shared machine
def test_peterson_tension_fit_bias_grows_as_the_fillet_sharpens():
    # Axisymmetric model against the fit at D/d = 2: measured +2.9 % (r/d 0.4), +4.8 % (0.3),
    # +7.5 % (0.2), +13.3 % (0.1), +19.4 % (0.05). The fit's tension error is concentrated at
    # sharp fillets, where the round-bar chart was not measured directly; bending and torsion,
    # and tension with generous fillets, agree with the FE (the tests above).
    bias = [shoulder_kt("tension", 2.0, rd, size=0.05) / peterson_kt("tension", 2.0, 1, rd) - 1
            for rd in (0.4, 0.2, 0.05)]
    assert 0.0 < bias[0] < 0.05 < bias[1] < 0.10 < 0.15 < bias[2] < 0.25


@pytest.fixture(scope="module")
def axisymmetric_tension():
    """Converged axisymmetric tension Kt (elements r/40 at the fillet) per geometry."""
    return {name: shoulder_kt("tension", ratio, rd) for name, (ratio, rd) in GEOMETRIES.items()}


@pytest.mark.parametrize("geometry", list(GEOMETRIES))
def test_tension_kt_agrees_with_an_independent_axisymmetric_model(models, axisymmetric_tension, geometry):
    # measured: 2.122 vs 2.113 and 2.291 vs 2.310 (3D test mesh r/2 at the fillet)
    _, model = models[geometry]
    assert fe_kt(model, "tension") == pytest.approx(axisymmetric_tension[geometry], rel=0.03)


@pytest.mark.parametrize("geometry", list(GEOMETRIES))
def test_peterson_tension_fit_is_12_percent_below_both_fe_models(models, axisymmetric_tension, geometry):
    # The Roark / Peterson round-bar tension fit is the outlier, not the FE: two independent FE
    # models (3D P2 tetrahedra, axisymmetric P2 at r/40) agree within 1 %, are converged, and do not
    # move when the loaded ends are pushed twice as far (axisymmetric: 2.1117 vs 2.1111); the same
    # fit in bending and torsion agrees with the FE within 3.2 %. Pinned so that a change of either
    # side shows up.
    g, model = models[geometry]
    expected = peterson_kt("tension", g.shank_diameter, g.string_diameter, g.fillet_radius)
    for kt in (fe_kt(model, "tension"), axisymmetric_tension[geometry]):
        assert 1.10 < kt / expected < 1.16


def observed_order(values, ratio):
    """Observed order of convergence p of three solutions on meshes refined by ``ratio`` each time
    (Richardson): (f1 - f2) / (f2 - f3) = ratio**p; nan when the increments change sign."""
    f1, f2, f3 = values
    with np.errstate(invalid="ignore"):
        return float(np.log((f1 - f2) / (f2 - f3)) / np.log(ratio))


def test_axisymmetric_model_converges_at_its_rate_and_matches_peterson_in_torsion():
    tension = [shoulder_kt("tension", 1.5, 0.10, size=h) for h in (0.1, 0.05, 0.025)]
    # P2 displacements, so stresses of order 2 where the fields are smooth, less along the fillet
    # arc drawn with straight-sided triangles: measured 2.1042, 2.1111, 2.1133, order 1.65 (1.49
    # one level finer, at r/80: 2.1141); a first-order stress (P1, or a wrong quadrature) gives 1.
    p = observed_order(tension, 2.0)
    assert 1.3 < p < 2.5, p
    extrapolated = tension[2] + (tension[2] - tension[1]) / (2.0**p - 1.0)
    assert abs(tension[2] - extrapolated) < 0.002 * extrapolated  # measured 0.05 %
    # torsion, where the photoelastic fit is good: measured 1.3796 vs 1.413, 1.5275 vs 1.560
    for ratio, rd in GEOMETRIES.values():
        assert shoulder_kt("torsion", ratio, rd) == pytest.approx(peterson_kt("torsion", ratio, 1, rd), rel=0.03)


@pytest.mark.parametrize("geometry", list(GEOMETRIES))
def test_tension_concentrates_more_than_bending(models, geometry):
    _, model = models[geometry]
    assert fe_kt(model, "tension") > fe_kt(model, "bending") > 1.2


def test_beam_theory_in_the_string_for_all_six_loads(models):
    g, model = models["D/d=1.5,r/d=0.1"]
    p = model.mesh.points
    a = g.string_diameter / 2
    inertia, polar, area = np.pi * a**4 / 4, np.pi * a**4 / 2, np.pi * a**2
    h = 1.5 * g.string_diameter  # mid-string, 1.5 d from the shoulder
    sel = (np.abs(p[:, 2] + h) < 0.5 * a) & (np.hypot(p[:, 0], p[:, 1]) > 0.99 * a)
    assert sel.sum() > 10
    x, y, z = p[sel, 0], p[sel, 1], p[sel, 2]
    s = model.influence[sel]
    scale = a / inertia  # coarse test mesh: 5 % on surface nodal stresses
    np.testing.assert_allclose(s[:, 2, 2], 1 / area, rtol=0.05)  # Fz
    np.testing.assert_allclose(s[:, 2, 3] / scale, y / a, atol=0.05)  # Mx: sigma_zz = Mx y / I
    np.testing.assert_allclose(s[:, 2, 4] / scale, -x / a, atol=0.05)  # My (rotated Mx)
    # shear forces act at the shoulder plane: moment h F at the section, no moment at z = 0
    np.testing.assert_allclose(s[:, 2, 0] / scale, z * x / a, atol=0.05 * h)  # Fx: My(z) = -z Fx
    np.testing.assert_allclose(s[:, 2, 1] / scale, z * y / a, atol=0.05 * h)  # Fy (rotated Fx)
    tau = np.hypot(s[:, 4, 5], s[:, 5, 5])  # Mz: tau = T a / J
    np.testing.assert_allclose(tau, a / polar, rtol=0.05)


def test_cache_returns_the_same_tensors(tmp_path):
    g = JointGeometry()
    settings = MeshSettings(fillet_size=1.0, far_size=1.0)
    first = influence_model(g, settings, STEEL, cache_dir=tmp_path)
    # the mesh goes through meshio unchanged, and is 4-fold symmetric
    write_mesh(first.mesh, tmp_path / "joint.vtu")
    back = read_mesh(tmp_path / "joint.vtu")
    np.testing.assert_array_equal(back.cells, first.mesh.cells)
    np.testing.assert_allclose(back.points, first.mesh.points)
    perm = rotation_permutation(back)
    np.testing.assert_allclose(back.points[perm], back.points @ rotation_z90().T, atol=1e-12)
    assert first.solve_seconds > 0 and len(list(tmp_path.glob("influence-*.npz"))) == 1
    second = influence_model(g, settings, STEEL, cache_dir=tmp_path)
    assert second.solve_seconds == 0
    np.testing.assert_array_equal(first.influence, second.influence)
    other = influence_model(g, settings, Elasticity(100e9, 0.3), cache_dir=tmp_path)
    assert len(list(tmp_path.glob("influence-*.npz"))) == 2
    # stresses of a self-equilibrated load case do not depend on E
    np.testing.assert_allclose(other.influence, first.influence, rtol=1e-5, atol=1e-6 * np.abs(first.influence).max())


@pytest.mark.slow  # three 3D joint models down to fillet_size 0.5: 186 s on the shared machine
def test_mesh_refinement_converges(tmp_path):
    # Conforming displacement FE is too stiff: the compliance f.u grows monotonically with
    # refinement, by shrinking increments; Kt settles. No rate here: the graded, non-nested gmsh
    # meshes of the joint are not in the asymptotic range at affordable sizes (one level finer,
    # fillet_size 0.35, the compliance increments grow again: Fz 1.59, 0.53, 1.70e-12 m/N); the
    # rate is checked on nested refinements of one joint mesh (test_fe_convergence.py) and on the
    # axisymmetric reference model.
    g = JointGeometry()
    compliance, kt = [], []
    for size in (1.0, 0.7, 0.5):
        model = influence_model(g, MeshSettings(fillet_size=size, far_size=0.8), STEEL, cache_dir=tmp_path)
        compliance.append(model.compliance[[2, 3, 5]])
        kt.append(fe_kt(model, "bending"))
    c = np.array(compliance)
    steps = np.diff(c, axis=0)
    assert np.all(steps > 0)
    assert np.all(steps[1] < steps[0])
    assert abs(kt[2] - kt[1]) < 0.03 * kt[2]


def test_fillet_that_cannot_fit_is_rejected():
    with pytest.raises(InputError, match="fillet radius .* cannot fit"):
        JointGeometry(6.35e-3, 7.0e-3, 1.0e-3, 19e-3, 14e-3)
    with pytest.raises(InputError, match="shank_diameter"):
        JointGeometry(6.35e-3, 6.0e-3, 0.1e-3, 19e-3, 14e-3)
