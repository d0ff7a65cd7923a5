"""The lumped-segment drillstring checked against theory: natural frequencies, energy, equilibrium."""

import math

import numpy as np
import pytest

from fmus.physics import modal, rod_theory
from fmus.physics.drillstring import N_U, OUT, Drillstring
from fmus.physics.drillstring_layout import P_RF

FREE = dict(top_clamped=1, gravity=0.0, cam_stiffness=0.0, wall_stiffness=0.0, rubber_stiffness=0.0, wob=0.0)


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def theory():
    p = Drillstring(FREE).p
    return dict(axial=rod_theory.rod_axial_frequencies(p, 2), torsional=rod_theory.rod_torsional_frequencies(p, 2),
                bending=rod_theory.beam_bending_frequencies(p, 1))


@pytest.fixture(scope="module")
def modes():
    strings = {n: Drillstring(dict(FREE, n_segments=n)) for n in (9, 18, 36)}
    return {n: modal.natural_modes(d.layout, d.state) for n, d in strings.items()}


def test_theory_reduces_to_textbook_values():
    # Clamped-free beam without tip body: lambda_1 = 1.8751; rod without tip: (2k-1) pi / 2.
    p = dict(Drillstring(FREE).p, bit_mass=1e-12, bit_length=1e-9, bit_radius=1e-9)
    r = p["diameter"] / 2
    fb = 1.87510407**2 / (2 * math.pi * p["length"] ** 2) * math.sqrt(p["E"] * r**2 / 4 / p["rho"])
    assert rod_theory.beam_bending_frequencies(p, 1)[0] == pytest.approx(fb, rel=1e-5)
    c = math.sqrt(p["E"] / p["rho"])
    assert rod_theory.rod_axial_frequencies(p, 2) == pytest.approx(
        [c / (4 * p["length"]), 3 * c / (4 * p["length"])], rel=1e-6)


def test_nine_segments_match_continuous_rod(modes, theory):
    m = modes[9]
    for k in range(2):
        assert rel(m["axial"][k], theory["axial"][k]) < 0.05
        assert rel(m["torsional"][k], theory["torsional"][k]) < 0.05
    assert rel(m["bending"][0], theory["bending"][0]) < 0.10
    print("n=9 axial", m["axial"][:2], "theory", theory["axial"])
    print("n=9 torsional", m["torsional"][:2], "theory", theory["torsional"])
    print("n=9 bending", m["bending"][0], "theory", theory["bending"][0])


def test_frequencies_converge_with_segments(modes, theory):
    for family, k in (("axial", 1), ("torsional", 1), ("bending", 2)):
        # the second axial/torsional mode; the second bending pair (modes come in x/y pairs)
        target = theory[family][k] if family != "bending" else rod_theory.beam_bending_frequencies(
            Drillstring(FREE).p, 2)[1]
        errs = [rel(modes[n][family][k], target) for n in (9, 18, 36)]
        assert errs[0] > errs[1] > errs[2], (family, errs)
        assert errs[2] < 0.01, (family, errs)


def test_energy_is_conserved_without_damping_friction_and_contact():
    d = Drillstring(dict(top_clamped=1, damping_ratio=0.0, cam_stiffness=0.0, wall_stiffness=0.0,
                         rubber_stiffness=0.0, fluid_damping=0.0, fluid_lateral_damping=0.0,
                         platform_damping_ratio=0.0, lateral_disturbance=3e-3))
    e_static = Drillstring(dict(d.p, lateral_disturbance=0.0)).energy()
    # a spinning, twisted, bowed and axially moving string
    d.state.W[:, 2] = np.linspace(0.0, 2.0, d.n_bodies)
    d.state.V[-1, 2] = 0.01
    d.step(np.zeros(N_U), 0.0)
    e0 = d.energy()
    disturbance = e0 - e_static
    energies = []
    for _ in range(2000):
        d.step(np.zeros(N_U), 1e-3)
        energies.append(d.energy())
    drift = max(abs(np.array(energies) - e0))
    print(f"energy of the disturbance {disturbance:.4g} J, max deviation {drift:.3g} J over 2 s")
    assert disturbance > 1e-3
    assert drift < 1e-3 * disturbance  # 0.1 % of the dynamic energy (far stricter than of the total)
    assert drift < 1e-3 * abs(e0)


def test_static_equilibrium_axial_forces_match_hand_calculation():
    # Flat base (no ramp torque), start 2 mm off equilibrium, let the damped string settle.
    wob = 20.0
    d = Drillstring(dict(cam_step=0.0, wob=wob, damping_ratio=0.3, platform_damping_ratio=0.5))
    d.state.P[:, 2] += 2e-3
    d.state.ext[0] += 1e-3  # platform
    for _ in range(3000):
        d.step(np.zeros(N_U), 1e-3)
    tension = d.interface_efforts()[:, 2]
    g = d.p["gravity"]
    # hand calculation: each interface carries the weight below it minus the WOB
    below = np.cumsum(d.layout.mass[::-1])[::-1][1:]  # mass below interface j (bodies j+1..bit)
    expected = below * g - wob
    print("interface tension [N]", tension.round(3), "hand", expected.round(3))
    assert np.abs(tension - expected).max() < 0.01 * np.abs(expected).max()
    assert d.output("bit.contact_force") == pytest.approx(wob, rel=0.01)
    assert d.output("bit_joint.Fz") == pytest.approx(d.layout.mass[-1] * g - wob, rel=0.01)


def test_internal_step_respects_the_stability_limit():
    d = Drillstring({})
    assert d.dt_max < 2.0 / modal.natural_modes(d.layout, d.state)["omega_max"]
    assert d.substeps(1e-3) * d.dt_max >= 1e-3


@pytest.mark.parametrize("name,value", [("E", -1.0), ("n_segments", 61), ("n_segments", 1),
                                        ("bit_mass", float("nan")), ("wall_stiffness", -5.0)])
def test_non_physical_parameters_are_rejected_by_name(name, value):
    with pytest.raises(ValueError, match=name):
        Drillstring({name: value})


def test_divergence_is_reported_with_the_time():
    d = Drillstring(dict(max_step=2e-4))  # far above the stability limit
    with pytest.raises(FloatingPointError, match=r"diverged at t = .* s: (segment\[\d+\]|bit|kinetic energy) "):
        for _ in range(200):
            d.step(np.zeros(N_U), 1e-3)
    assert not np.isfinite(d.out[OUT["energy.kinetic"]]) or d.time < 0.2


def test_creep_under_a_steady_torque_follows_eq1_whatever_the_step():
    # The bit on a flat base, a steady torque on the string top below the Coulomb capacity: the
    # string creeps at the slip speed where Eq. 1 carries that torque. The regularised law is far
    # too steep near zero slip for the internal step (its time constant is shorter than the step),
    # so this holds only because the friction is solved implicitly; an explicitly stabilised law
    # would creep at a speed proportional to the step.
    from scipy.optimize import brentq

    from fmus.physics import friction

    base = dict(cam_step=0.0, wall_stiffness=0.0, rubber_stiffness=0.0, fluid_damping=0.0)
    creep = []
    for factor in (1.0, 0.5):
        d0 = Drillstring(base)
        d = Drillstring(dict(base, max_step=d0.dt_max * factor))
        wob, rf = d.p["wob"], d.layout.prm[P_RF]
        tau = 0.5 * wob * rf * d.p["bit_mu_c"]
        for _ in range(3000):
            d.step(np.array([tau, 0.0, 0.0]), 1e-3)
        creep.append(d.output("bit.w"))
        assert d.output("bit.contact_force") == pytest.approx(wob, rel=0.02)
    # Eq. 1 at the friction radius carries the torque: wob rf mu(w rf) = tau
    v = brentq(lambda v: wob * rf * friction.friction_force(v, d.p["bit_mu_brk"], d.p["bit_mu_c"],
                                                            d.p["bit_v_brk"], 0.0) - tau, 0.0, d.p["bit_v_brk"])
    expected = v / rf
    print(f"creep speed {creep} rad/s at dt and dt/2, Eq. 1: {expected:.6g} rad/s")
    assert creep[0] == pytest.approx(expected, rel=0.01)
    assert creep[1] == pytest.approx(expected, rel=0.01)


def test_the_kernels_unpack_state_and_layout_in_their_fields_order():
    """The kernels take State and Layout as plain tuples and unpack them by position: a field added
    or moved in either named tuple must be moved in every kernel too."""
    import ast
    import inspect

    from fmus.physics import drillstring_kernels
    from fmus.physics.drillstring_kernels import State
    from fmus.physics.drillstring_layout import Layout

    fields = {"s": State._fields, "string": Layout._fields}
    seen = {"s": 0, "string": 0}
    for node in ast.walk(ast.parse(inspect.getsource(drillstring_kernels))):
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Name) and node.value.id in fields:
            names = tuple(elt.id for elt in node.targets[0].elts)
            assert names == fields[node.value.id], (node.lineno, names)
            seen[node.value.id] += 1
    assert seen["s"] >= 4 and seen["string"] >= 4, seen
