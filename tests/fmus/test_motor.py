"""DC gear motor against its closed-form steady state."""

import math

import numpy as np
import pytest

from fmus.physics import motor
from fmus.physics.params import validate


def run(p, v, tau, t_end=1.0, h=5e-5):
    x = np.zeros(3)
    n = int(round(t_end / h))
    motor.motor_advance(x, v, tau, h, n, p["R"], p["L"], p["k"], p["J"], p["b"], p["ratio"], p["eta"])
    return x


def test_no_load_speed_matches_closed_form():
    p = validate(motor.PARAMETERS, {})
    i, w, phi = run(p, 12.0, 0.0)
    assert w == pytest.approx(motor.no_load_speed(p, 12.0), rel=1e-6)
    assert w * 60 / (2 * math.pi) == pytest.approx(114.0, abs=1.0)  # physics.md: about 115 rpm
    assert i == pytest.approx(p["b"] * p["ratio"] * w / p["k"], rel=1e-5)


def test_loaded_steady_state_and_reverse_direction():
    p = validate(motor.PARAMETERS, {})
    load = -0.5  # torque acting on the motor [N.m], opposing clockwise rotation
    i, w, _ = run(p, 12.0, load)
    r = p["ratio"]
    # steady state: v = R i + k r w ; eta r (k i - b r w) + tau = 0
    a = np.array([[p["R"], p["k"] * r], [p["eta"] * r * p["k"], -p["eta"] * r * r * p["b"]]])
    i_ss, w_ss = np.linalg.solve(a, [12.0, -load])
    assert (i, w) == pytest.approx((i_ss, w_ss), rel=1e-6)
    i2, w2, _ = run(p, -12.0, -load)
    assert (i2, w2) == pytest.approx((-i_ss, -w_ss), rel=1e-6)


def test_stall_torque():
    p = validate(motor.PARAMETERS, {})
    assert motor.stall_torque(p, 12.0) == pytest.approx(0.7 * 50 * 0.02 * 12 / 2.5)


@pytest.mark.parametrize("name,value", [("R", -1.0), ("eta", 1.5), ("L", float("nan")), ("J", 0.0)])
def test_non_physical_parameters_are_named(name, value):
    with pytest.raises(ValueError, match=name):
        validate(motor.PARAMETERS, {name: value})


def test_one_call_step_is_the_rk4_advance_with_the_outputs_in_port_order_and_refuses_non_finite():
    p = validate(motor.PARAMETERS, {})
    c = np.array([p[k] for k in ("R", "L", "k", "J", "b", "ratio", "eta")])
    x, reference = np.zeros(motor.N_X), np.zeros(motor.N_X)
    out = np.full(3, -1.0)
    assert motor.motor_step(x, np.array([12.0, -0.05, 0.0, 0.0, 0.0]), out, 5e-5, 20, c)
    motor.motor_advance(reference, 12.0, -0.05, 5e-5, 20, *c)
    assert np.array_equal(x, reference) and np.array_equal(out, reference[[1, 2, 0]])  # w, phi, i
    assert out[0] > 0.1  # it turned
    before = out.copy()
    assert not motor.motor_step(x, np.array([np.nan, 0.0, 0.0, 0.0, 0.0]), out, 5e-5, 20, c)
    assert np.array_equal(out, before)  # the last finite outputs stay


def _spring_load_system(p, v, k_c, c_c, w_far, t_end, h_comm, mode, a_far=0.0):
    """The motor driving a linear torsional spring-damper whose far end turns at ``w_far`` +
    ``a_far`` t, co-simulated: the spring's torque evaluated at each communication point of
    ``h_comm`` and, by ``mode``, held through the step ("held"), followed with the load's
    expansion as the motor FMU does ("followed"), or followed with the far end extrapolated at its
    speed only ("constant speed")."""
    c = np.array([p[k] for k in ("R", "L", "k", "J", "b", "ratio", "eta")])
    x = np.zeros(motor.N_X)
    n_sub = max(1, int(round(h_comm / 5e-5)))
    phi_far, t = 0.0, 0.0
    for _ in range(int(round(t_end / h_comm))):
        twist, rate = x[2] - phi_far, x[1] - (w_far + a_far * t)
        tau = -(k_c * twist + c_c * rate)  # the spring's torque acting on the motor
        if mode == "constant speed":
            motor.motor_advance_coupled(x, v, tau, k_c, c_c, x[1] - rate, 0.0, h_comm / n_sub, n_sub, *c)
        else:
            u = np.array([v, tau, k_c, c_c, rate]) if mode == "followed" else np.array([v, tau, 0.0, 0.0, 0.0])
            assert motor.motor_step(x, u, np.zeros(3), h_comm / n_sub, n_sub, c)
        phi_far += (w_far + a_far * (t + 0.5 * h_comm)) * h_comm
        t += h_comm
    return x[:3]


def _spring_load_reference(p, k_c, c_c, w_far, a_far, t_end):
    """[i, w, phi] of the motor and the spring-damper integrated as one RK4 system at 5 us."""
    r, J = p["ratio"], p["J"]

    def rhs(y, t):
        i, w, phi, phi_far = y
        tau = -(k_c * (phi - phi_far) + c_c * (w - (w_far + a_far * t)))
        return np.array([(12.0 - p["R"] * i - p["k"] * r * w) / p["L"],
                         (p["eta"] * r * (p["k"] * i - p["b"] * r * w) + tau) / (J * r * r), w, w_far + a_far * t])

    y, h, t = np.zeros(4), 5e-6, 0.0
    for _ in range(int(round(t_end / h))):
        k1 = rhs(y, t)
        k2 = rhs(y + 0.5 * h * k1, t + 0.5 * h)
        k3 = rhs(y + 0.5 * h * k2, t + 0.5 * h)
        k4 = rhs(y + h * k3, t + h)
        y, t = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + h
    return y[:3]


def test_following_the_load_expansion_is_exact_for_a_linear_load_and_second_order_against_a_held_torque():
    """With a linear spring-damper load whose far end turns at constant speed, the expansion IS
    the load: the co-simulated motor must then match the motor integrated with the spring inside
    (one RK4 system) whatever the communication step, while a held torque lags it by O(step)."""
    p = validate(motor.PARAMETERS, {})
    k_c, c_c, w_far = 0.5, 2e-3, 5.0
    ref = _spring_load_reference(p, k_c, c_c, w_far, 0.0, 0.2)
    held = {hc: _spring_load_system(p, 12.0, k_c, c_c, w_far, 0.2, hc, "held") for hc in (2e-3, 1e-3)}
    followed = {hc: _spring_load_system(p, 12.0, k_c, c_c, w_far, 0.2, hc, "followed") for hc in (2e-3, 1e-3)}
    for hc in (2e-3, 1e-3):
        assert followed[hc] == pytest.approx(ref, rel=1e-6)  # exact up to the motor's own RK4 step
    err = {hc: abs(held[hc][1] - ref[1]) for hc in held}  # speed error of the held torque
    assert err[1e-3] > 1e-4 * abs(ref[1])  # the held torque's error is real...
    assert 1.7 < err[2e-3] / err[1e-3] < 2.3  # ...and first order in the step


def test_an_accelerating_load_is_followed_with_its_acceleration_from_the_last_step():
    """The far end accelerating at a constant rate: from the second step on, the acceleration the
    motor estimates from the far end's speeds at the last two communication points is exact, so
    the co-simulated motor is off only by what the first step (acceleration unknown, 0) left."""
    p = validate(motor.PARAMETERS, {})
    k_c, c_c, w0, a = 0.5, 2e-3, 5.0, 40.0
    y = _spring_load_reference(p, k_c, c_c, w0, a, 0.2)
    err = {}
    for hc in (2e-3, 1e-3):
        followed, held, slow = (_spring_load_system(p, 12.0, k_c, c_c, w0, 0.2, hc, mode, a_far=a)
                                for mode in ("followed", "held", "constant speed"))
        err[hc] = abs(followed[2] - y[2])
        slow = abs(slow[2] - y[2])
        print(f"h {hc}: angle error followed {err[hc]:.2e}, constant far speed {slow:.2e}, held {abs(held[2] - y[2]):.2e} rad")
        assert err[hc] < 0.05 * slow < 0.05 * abs(held[2] - y[2])  # measured: 1/90 and 1/180 of it
    assert err[1e-3] < 0.3 * err[2e-3]  # the first step's error, second order in the step


def test_zero_load_stiffness_and_damping_hold_the_torque_bit_for_bit():
    p = validate(motor.PARAMETERS, {})
    c = np.array([p[k] for k in ("R", "L", "k", "J", "b", "ratio", "eta")])
    a, b = np.zeros(motor.N_X), np.zeros(motor.N_X)
    motor.motor_step(a, np.array([12.0, -0.05, 0.0, 0.0, 3.0]), np.zeros(3), 5e-5, 20, c)
    motor.motor_advance(b, 12.0, -0.05, 5e-5, 20, *c)
    assert np.array_equal(a, b)
