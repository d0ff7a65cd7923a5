import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fatigue.critical_plane import PlaneSearch, _as_history, _hydrostatic_and_tolerance, _plane_damage
from fatigue.criterion import Criterion, damage_law, equivalent_amplitude, half_range_reaching
from fatigue.plane_bounds import bound_inputs_of, coarse_bounds
from fatigue.planes import hemisphere_grid, plane_basis, plane_operators
from fatigue.curves import LifeCurve
from fatigue.options import CriterionKind
from fmus.errors import InputError
from tests.fatigue.test_curves import sslv135_curve

MPA = 1e6


def sslv135_history():
    # Code_Aster sslv135a: sigma_xx = c(t), sigma_yy = -2 c(t), c = 0, 100, 0, -100, 0 MPa
    c = np.array([0.0, 100.0, 0.0, -100.0, 0.0]) * MPA
    sig = np.zeros((5, 6))
    sig[:, 0] = c
    sig[:, 1] = -2 * c
    return sig


def test_hemisphere_grid_has_209_unit_normals_on_18_rings():
    gamma, phi = hemisphere_grid()
    n, u, v = plane_basis(gamma, phi)
    assert n.shape == (209, 3)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n, u), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n, v), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.cross(u, v), n, atol=1e-15)
    assert len(np.unique(np.round(np.degrees(gamma), 6))) == 18


@pytest.mark.parametrize("projection", ["UN_AXE", "DEUX_AXES"])
def test_sslv135a_matake(projection):
    # sslv135a checks Matake on the plane of largest shear amplitude (MATAKE_MODI_AC)
    criterion = Criterion("MATAKE_MODI_AV", a=1.0, coef=1.5, projection=projection,
                          plane_selection="shear_amplitude")
    result = PlaneSearch(criterion, sslv135_curve()).search(sslv135_history())
    assert result.damage == pytest.approx(9.1356470832e-5, rel=1e-6)
    assert result.equivalent_stress == pytest.approx(300 * MPA, rel=1e-9)
    assert result.shear_amplitude == pytest.approx(150 * MPA, rel=1e-9)
    assert result.cycles == 1.0
    np.testing.assert_allclose(result.normal, [np.sqrt(0.5), np.sqrt(0.5), 0.0], atol=1e-9)


@pytest.mark.parametrize("selection", ["damage", "shear_amplitude"])
@pytest.mark.parametrize("projection", ["UN_AXE", "DEUX_AXES"])
def test_sslv135a_dang_van(projection, selection):
    criterion = Criterion("DANG_VAN_MODI_AV", a=1.0, coef=1.5, projection=projection,
                          plane_selection=selection)
    result = PlaneSearch(criterion, sslv135_curve()).search(sslv135_history())
    assert result.damage == pytest.approx(6.7099587679e-5, rel=1e-6)
    assert result.equivalent_stress == pytest.approx(275 * MPA, rel=1e-9)
    np.testing.assert_allclose(np.abs(result.normal), [np.sqrt(0.5), np.sqrt(0.5), 0.0], atol=1e-9)


def test_sslv135a_with_the_basquin_form():
    curve = LifeCurve.basquin(4098.3 * MPA, -0.2693)
    matake = Criterion("MATAKE_MODI_AV", 1.0, 1.5, plane_selection="shear_amplitude")
    dang_van = Criterion("DANG_VAN_MODI_AV", 1.0, 1.5)
    d_m = PlaneSearch(matake, curve).search(sslv135_history()).damage
    d_dv = PlaneSearch(dang_van, curve).search(sslv135_history()).damage
    assert round(1 / d_m) == 16460 and d_m == pytest.approx(6.0754e-5, rel=1e-4)
    assert round(1 / d_dv) == 22738 and d_dv == pytest.approx(4.3980e-5, rel=1e-4)


def test_damage_selection_finds_the_most_damaging_plane():
    # With the normal-stress term, Matake's worst plane is not the 45 deg plane: scan the z = 0
    # planes finely and compare with the grid search plus refinement.
    history = sslv135_history()
    search = PlaneSearch(Criterion("MATAKE_MODI_AV", 1.0, 1.5), sslv135_curve())
    phi = np.radians(np.linspace(0.0, 180.0, 36001))
    damage_scan, seq_scan, _, _ = search.planes(history, np.full_like(phi, np.pi / 2), phi)
    result = search.search(history)
    assert result.damage == pytest.approx(damage_scan.max(), rel=1e-4)
    assert result.damage > 3 * 9.1356470832e-5
    # analytical maximum of 1.5 (1.5 c |sin 2f| + c |cos^2 f - 2 sin^2 f|), c = 100 MPa
    f = phi
    analytic = 1.5 * (150 * np.abs(np.sin(2 * f)) + 100 * np.abs(np.cos(f) ** 2 - 2 * np.sin(f) ** 2))
    assert result.equivalent_stress / MPA == pytest.approx(analytic.max(), rel=1e-5)


def random_history(rng, steps=400):
    t = np.linspace(0.0, 1.0, steps)
    sig = np.zeros((steps, 6))
    for k in range(6):
        freqs = rng.uniform(1.0, 12.0, size=3)
        amps = rng.uniform(20.0, 150.0, size=3) * MPA
        phases = rng.uniform(0, 2 * np.pi, size=3)
        sig[:, k] = (amps[:, None] * np.sin(2 * np.pi * freqs[:, None] * t + phases[:, None])).sum(0)
    sig[:, 0] += 80 * MPA
    return sig


@pytest.mark.parametrize("name", ["MATAKE_MODI_AV", "DANG_VAN_MODI_AV"])
@pytest.mark.parametrize("projection", ["UN_AXE", "DEUX_AXES"])
def test_damage_is_the_same_for_n_and_minus_n(rng, name, projection):
    history = random_history(rng)
    search = PlaneSearch(Criterion(name, 0.6, 1.2, projection), sslv135_curve())
    gamma = rng.uniform(0.1, np.pi - 0.1, size=25)
    phi = rng.uniform(0, 2 * np.pi, size=25)
    d, s, c, _ = search.planes(history, gamma, phi)
    d_opp, s_opp, c_opp, _ = search.planes(history, np.pi - gamma, phi + np.pi)
    np.testing.assert_allclose(plane_basis(np.pi - gamma, phi + np.pi)[0], -plane_basis(gamma, phi)[0],
                               atol=1e-15)
    assert d.max() > 0
    np.testing.assert_allclose(d_opp, d, rtol=1e-12)
    np.testing.assert_allclose(s_opp, s, rtol=1e-12)
    np.testing.assert_array_equal(c_opp, c)


def rotate(history, rotation):
    r = rotation.as_matrix()
    i, j = [0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]
    full = np.zeros((len(history), 3, 3))
    full[:, i, j] = history
    full[:, j, i] = history
    rotated = r @ full @ r.T
    return rotated[:, i, j]


def proportional_history(steps=400):
    t = np.linspace(0.0, 1.0, steps)
    shape = np.sin(2 * np.pi * 3 * t) + 0.5 * np.sin(2 * np.pi * 7 * t)
    sig = np.outer(shape, [100.0, -50.0, 30.0, 40.0, -20.0, 60.0]) * MPA
    sig[:, 0] += 50 * MPA
    return sig


@pytest.mark.parametrize("projection", ["UN_AXE", "DEUX_AXES"])
def test_damage_is_invariant_under_a_rigid_rotation(rng, projection):
    # Proportional history: the shear path on every plane is a segment, which its bounding box
    # measures the same in any in-plane frame, so only the normal grid is not invariant; the
    # refinement to 0.25 deg brings the damage back to 0.2-0.4 % (measured).
    history = proportional_history()
    search = PlaneSearch(Criterion("MATAKE_MODI_AV", 0.6, 1.2, projection), sslv135_curve())
    reference = search.search(history)
    for rotation in Rotation.random(4, random_state=int(rng.integers(1 << 31))):
        result = search.search(rotate(history, rotation))
        assert result.damage == pytest.approx(reference.damage, rel=1e-2)
        assert abs(result.normal @ rotation.apply(reference.normal)) == pytest.approx(1.0, abs=5e-3)


@pytest.mark.parametrize("projection", ["UN_AXE", "DEUX_AXES"])
def test_plane_damage_is_exactly_invariant_when_the_plane_frame_turns_with_the_history(rng, projection):
    # The kernels themselves are rotation invariant: the same plane, with its in-plane frame
    # (u, v) turned together with a non-proportional history, gets the same damage to round-off.
    history = random_history(rng)
    rotation = Rotation.random(random_state=int(rng.integers(1 << 31)))
    search = PlaneSearch(Criterion("MATAKE_MODI_AV", 0.6, 1.2, projection), sslv135_curve())
    n, u, v = plane_basis(rng.uniform(0.1, 3.0, 30), rng.uniform(0.0, 2 * np.pi, 30))
    r = rotation.as_matrix()
    damage = []
    for sig, frame in ((history, (n, u, v)), (rotate(history, rotation), (n @ r.T, u @ r.T, v @ r.T))):
        s = _as_history(sig)
        damage.append(search._evaluate(s, *_hydrostatic_and_tolerance(s), plane_operators(*frame))[0])
    assert damage[0].max() > 0
    np.testing.assert_allclose(damage[1], damage[0], rtol=1e-12)


#: The history the rotation-invariance ranges were measured on.
MEASURED_HISTORY_SEED = 20240515


def fibonacci_hemisphere(count):
    """(gamma, phi) of ``count`` nearly evenly spread normals with n_z > 0."""
    i = np.arange(count) + 0.5
    return np.arccos(1 - i / count), np.pi * (1 + 5**0.5) * i


@pytest.mark.parametrize("projection, about_z, general",
                         [("UN_AXE", (0.93, 1.01), (0.80, 1.03)), ("DEUX_AXES", (0.87, 1.01), (0.85, 1.25))])
def test_rotation_invariance_of_a_non_proportional_history_holds_to_the_search_resolution(
        projection, about_z, general):
    # For a non-proportional path the damage is not a smooth function of the normal: the diagonal
    # that UN_AXE / DEUX_AXES project on flips from plane to plane, and the landscape has several
    # peaks. The grid plus local refinement of the two best grid planes (R7.04.04) lands a few per
    # cent below the true maximum, and where exactly depends on how the history sits on the grid.
    # Measured on this history, search damage over the maximum on a dense grid of 40000 normals
    # (0.9 deg), 40 rotations each: about z (the in-plane frames turn with the history, only the
    # normals move) -5.1..+0.3 % (UN_AXE), -10.4..-1.1 % (DEUX_AXES); general rotations, which
    # also turn the in-plane frames the projections' bounding boxes are drawn in (a property of
    # Code_Aster's method, kept on purpose), -15.2..+0.9 % and -10.8..+17.7 %. Pinned with margin,
    # so the history is part of the test: its own seed, not the suite's.
    rng = np.random.default_rng(MEASURED_HISTORY_SEED)
    history = random_history(rng)
    search = PlaneSearch(Criterion("MATAKE_MODI_AV", 0.6, 1.2, projection), sslv135_curve())
    gamma, phi = fibonacci_hemisphere(40000)
    dense = search.planes(history, gamma, phi)[0].max()
    assert about_z[0] < search.search(history).damage / dense <= about_z[1]
    seed = int(rng.integers(1 << 31))
    turns = Rotation.from_euler("z", np.random.default_rng(seed).uniform(0, 2 * np.pi, (3, 1)))
    for rotations, (low, high) in ((turns, about_z), (Rotation.random(3, random_state=seed), general)):
        for rotation in rotations:
            assert low < search.search(rotate(history, rotation)).damage / dense <= high
    # the dense maximum itself is invariant to its resolution (measured 0.7 % / 1.7 %)
    assert search.planes(rotate(history, turns[0]), gamma, phi)[0].max() == pytest.approx(dense, rel=0.03)


@pytest.mark.parametrize("name", ["MATAKE_MODI_AV", "DANG_VAN_MODI_AV"])
@pytest.mark.parametrize("amplitude", [250.0, 400.0, 700.0])
def test_uniaxial_constant_amplitude_gives_the_basquin_life(name, amplitude):
    # Without the normal-stress term and with coef = 2 both criteria reduce to Tresca: the
    # equivalent amplitude of a uniaxial cycle is its stress amplitude.
    curve = LifeCurve.basquin(1800 * MPA, -0.09, endurance_limit=200 * MPA)
    n_cycles = 7
    t = np.linspace(0.0, n_cycles, 48 * n_cycles + 1)  # samples on the peaks
    history = np.zeros((t.size, 6))
    history[:, 0] = amplitude * MPA * np.sin(2 * np.pi * t)
    result = PlaneSearch(Criterion(name, 0.0, 2.0), curve).search(history)
    basquin_life = (amplitude / 1800) ** (1 / -0.09)
    assert result.cycles == n_cycles
    assert result.damage == pytest.approx(n_cycles / basquin_life, rel=1e-9)
    assert result.equivalent_stress == pytest.approx(amplitude * MPA, rel=1e-9)


def test_below_the_endurance_limit_the_damage_is_zero_but_the_plane_is_reported():
    curve = LifeCurve.basquin(1800 * MPA, -0.09, endurance_limit=500 * MPA)
    history = np.zeros((97, 6))
    history[:, 0] = 300 * MPA * np.sin(np.linspace(0, 4 * np.pi, 97))  # samples on the peaks
    result = PlaneSearch(Criterion("MATAKE_MODI_AV", 0.0, 2.0), curve).search(history)
    assert result.damage == 0.0
    assert result.equivalent_stress == pytest.approx(300 * MPA, rel=1e-9)
    assert abs(result.normal[0]) == pytest.approx(np.sqrt(0.5), abs=1e-6)


def test_fatemi_socie_uses_the_elastic_shear_strain():
    e, nu = 200e9, 0.3
    g = e / (2 * (1 + nu))
    curve = LifeCurve.manson_coffin(e, 1500 * MPA, -0.09, 0.6, -0.6)
    history = np.zeros((101, 6))
    tau = 200 * MPA
    history[:, 4] = tau * np.sin(np.linspace(0, 2 * np.pi, 101))  # pure shear xz
    # on the plane of largest shear amplitude (normal z, a grid pole) sigma_n = 0
    criterion = Criterion("FATESOCI_MODI_AV", 1 / (600 * MPA), 1.0, shear_modulus=g,
                          plane_selection="shear_amplitude")
    result = PlaneSearch(criterion, curve).search(history)
    np.testing.assert_allclose(np.abs(result.normal), [0.0, 0.0, 1.0], atol=1e-12)
    assert result.equivalent_stress == pytest.approx(tau / (2 * g), rel=1e-6)
    assert result.damage == pytest.approx(1 / curve.cycles_to_failure(tau / (2 * g)), rel=1e-9)
    # the damage-maximising plane trades shear for tension: more damage than the pure-shear plane
    damaging = PlaneSearch(Criterion("FATESOCI_MODI_AV", 1 / (600 * MPA), 1.0, shear_modulus=g), curve)
    assert damaging.search(history).damage > result.damage


def joint_like_history(rng, steps=3000):
    """As at the joint's surface: bending and axial stress, a smaller torsion, small other
    components, non-proportional, with sample-to-sample noise (a rough total variation)."""
    t = np.linspace(0.0, 2.0, steps)
    sig = 0.1 * random_history(rng, steps)
    sig[:, 2] += 250 * MPA * np.sin(2 * np.pi * 1.7 * t) + 60 * MPA * np.sin(2 * np.pi * 11 * t) + 40 * MPA
    sig[:, 5] += 60 * MPA * ((1.3 * t) % 1.0) + 30 * MPA * np.cos(2 * np.pi * 1.7 * t)
    return sig + rng.normal(0.0, 20 * MPA, size=sig.shape).cumsum(axis=0) / np.sqrt(steps)


@pytest.mark.parametrize("name, projection, curve", [
    ("MATAKE_MODI_AV", "UN_AXE", "table"),
    ("MATAKE_MODI_AV", "UN_AXE", "haibach"),
    ("MATAKE_MODI_AV", "DEUX_AXES", "haibach"),
    ("DANG_VAN_MODI_AV", "UN_AXE", "endurance"),
    ("FATESOCI_MODI_AV", "UN_AXE", "manson_coffin"),
])
def test_plane_bounds_dominate_the_damage_and_skipped_grid_planes_cannot_be_chosen(rng, name, projection, curve):
    g = 200e9 / 2.6
    curves = {
        "table": sslv135_curve(),
        "haibach": LifeCurve.basquin(900 * MPA, -0.1, endurance_limit=250 * MPA, second_exponent=-1 / 19),
        "endurance": LifeCurve.basquin(900 * MPA, -0.1, endurance_limit=150 * MPA),
        "manson_coffin": LifeCurve.manson_coffin(200e9, 1500 * MPA, -0.09, 0.6, -0.6),
    }
    extra = {"shear_modulus": g} if name == "FATESOCI_MODI_AV" else {}
    a = 1 / (600 * MPA) if name == "FATESOCI_MODI_AV" else 0.6
    search = PlaneSearch(Criterion(name, a, 1.2, projection, **extra), curves[curve])
    sig = _as_history(joint_like_history(rng))
    hydro, eps = _hydrostatic_and_tolerance(sig)
    inputs = bound_inputs_of(sig, hydro, eps)
    ops = search.grid_ops
    full = search._evaluate(sig, hydro, eps, ops, inputs)
    damage = full[0]
    assert np.count_nonzero(damage) > 20
    coarse = coarse_bounds(ops, eps, sig.shape[1], search._law, search._curve_arrays, inputs)
    assert np.all(coarse >= damage)
    # the finer bound from each plane's exact shear box: a plane is never given up at its own damage
    work, iwork = np.empty((9, sig.shape[1] + 2)), np.empty((5, sig.shape[1] + 2), dtype=np.int64)
    for p in np.flatnonzero(damage > 0):
        again = _plane_damage(sig, hydro, ops[p], search._law, search._curve_arrays,
                              search.criterion.delta_osci, eps, damage[p], inputs, work, iwork)
        assert again[0] == damage[p]
    skipping = search._evaluate(sig, hydro, eps, ops, inputs, coarse, adaptive=True)
    searched = skipping[0] >= 0
    for got, want in zip(skipping, full):
        np.testing.assert_array_equal(got[searched], want[searched])
    # every skipped plane lies strictly below the second most damaged one: same two best planes
    assert np.all(damage[~searched] < np.sort(damage)[-2])
    print(f"{name} {projection} {curve}: {np.count_nonzero(~searched)} of {len(ops)} grid planes skipped")
    assert np.count_nonzero(~searched) > 0


@pytest.mark.parametrize("name, a, expected", [
    # R7.04.04: coef (c_p dtau/2 + a sigma_n), coef (c_p dtau/2 + a p), coef c_p dgamma/2 (1 + a sigma_n)
    ("MATAKE_MODI_AV", 0.3, 1.2 * (50 * MPA + 0.3 * 80 * MPA)),
    ("DANG_VAN_MODI_AV", 0.3, 1.2 * (50 * MPA + 0.3 * 80 * MPA)),
    ("FATESOCI_MODI_AV", 1 / (600 * MPA), 1.2 * 50 * MPA * (1 + 80 / 600)),
])
def test_equivalent_amplitude_is_each_criterion_and_inverts(name, a, expected):
    extra = {"shear_modulus": 80e9} if name == "FATESOCI_MODI_AV" else {}
    law = damage_law(Criterion(name, a, 1.2, **extra), sslv135_curve())
    assert law.kind == CriterionKind[name]
    # the law's own value, and the same value from the bounds' array form
    assert equivalent_amplitude(law, 50 * MPA, 80 * MPA) == pytest.approx(expected, rel=1e-15)
    arrays = equivalent_amplitude(law, np.array([0.0, 50 * MPA]), np.full(2, 80 * MPA))
    assert arrays[1] == equivalent_amplitude(law, 50 * MPA, 80 * MPA)
    assert arrays[0] == pytest.approx(0.0 if name == "FATESOCI_MODI_AV" else 1.2 * 0.3 * 80 * MPA, rel=1e-15)
    assert half_range_reaching(law, expected, 80 * MPA) == pytest.approx(50 * MPA, rel=1e-14)


def test_criterion_codes_do_not_follow_the_order_of_the_names():
    # the kernels branch on these codes: they are fixed, not positions in a tuple
    assert [(k.name, int(k)) for k in CriterionKind] == [
        ("MATAKE_MODI_AV", 0), ("DANG_VAN_MODI_AV", 1), ("FATESOCI_MODI_AV", 2)]
    assert Criterion("DANG_VAN_MODI_AV", 0.3, 1.0).kind is CriterionKind.DANG_VAN_MODI_AV


def test_bad_criterion_and_history_are_rejected():
    with pytest.raises(InputError, match="unknown criterion"):
        Criterion("GOODMAN", 1.0, 1.0)
    with pytest.raises(InputError, match="shear modulus"):
        Criterion("FATESOCI_MODI_AV", 1.0, 1.0)
    search = PlaneSearch(Criterion("MATAKE_MODI_AV", 1.0, 1.5), sslv135_curve())
    with pytest.raises(InputError, match="shape"):
        search.search(np.zeros((5, 3)))
