"""DC gear motor: armature circuit, rotor, gear.

    L di/dt = v - R i - k w_m,           w_m = ratio w       (armature, back-emf)
    J ratio^2 dw/dt = eta ratio (k i - b w_m) + tau        (rotor reflected through the gear)
    dphi/dt = w

``w``, ``phi``: output-shaft (flange) speed and angle; ``tau``: torque acting on the motor at its
flange (Modelica convention: power into the motor is tau w). The gear's efficiency ``eta`` is a
constant factor on the torque the rotor delivers; gear inertia and backlash are neglected.
The sign of ``v`` sets the direction of rotation (positive: clockwise seen from above).

Through a communication step the flange torque is either held, or, when the compliance it comes
from gives its expansion about the communication point (stiffness ``k_c``, damping ``c_c`` and the
twist rate, i.e. the far end's speed ``w_load``), followed with the motor's own motion and the far
end extrapolated with its speed and acceleration (:func:`motor_advance_coupled`):

    tau(s) = tau0 - k_c ((phi(s) - phi0) - (w_load s + a_load s^2 / 2)) - c_c (w(s) - w0 - a_load s)

with the far end's acceleration ``a_load`` from its speeds at this and the last communication
point. This is what the drillstring does on its side of the coupling: the torque does not lag
the motor's response by a step (first order in the step), as a held torque would, but follows it.
"""

from __future__ import annotations

import math

from .jit import njit
from .contract import INPUT, OUTPUT, Component, Port
from .coupling import partner_acceleration
from .params import Param

PARAMETERS = (
    Param("R", 2.5, "Ohm", "armature resistance", low=0.0, low_open=True),
    Param("L", 2e-3, "H", "armature inductance", low=0.0, low_open=True),
    Param("k", 0.02, "N.m/A", "torque constant = back-emf constant", low=0.0, low_open=True),
    Param("J", 5e-6, "kg.m2", "rotor inertia (motor side of the gear)", low=0.0, low_open=True),
    Param("b", 1e-6, "N.m.s/rad", "rotor viscous loss (motor side)", low=0.0),
    Param("ratio", 50.0, "1", "gear ratio, motor speed / output speed", low=0.0, low_open=True),
    Param("eta", 0.7, "1", "gear efficiency", low=0.0, high=1.0, low_open=True),
    Param("max_step", 5e-5, "s", "internal integration step", low=0.0, high=1e-2, low_open=True),
)

# State layout: i [A], w [rad/s], phi [rad]; then what the step keeps of the load's far end: its
# speed at the last communication point and 1 once there was one (for its acceleration)
N_STATES = 3
X_LOAD_W_LAST, X_LOAD_SEEN, N_X = 3, 4, 5


@njit
def motor_derivatives(i, w, v, tau, R, L, k, J, b, ratio, eta):
    """(di/dt [A/s], dw/dt [rad/s2]) of the DC gear motor."""
    w_m = ratio * w
    di = (v - R * i - k * w_m) / L
    dw = (eta * ratio * (k * i - b * w_m) + tau) / (J * ratio * ratio)
    return di, dw


@njit(inline="always")
def _load_torque(tau0, k_c, c_c, w_load, a_load, s, phi, phi0, w, w0):
    """The load's expansion at time ``s`` into the step (see the module docstring)."""
    return tau0 - k_c * (phi - phi0 - (w_load + 0.5 * a_load * s) * s) - c_c * (w - w0 - a_load * s)


@njit
def motor_advance_coupled(x, v, tau0, k_c, c_c, w_load, a_load, h, n_sub, R, L, k, J, b, ratio, eta):
    """Advance ``x`` = [i, w, phi] in place by ``n_sub`` RK4 steps of ``h`` [s] with the flange
    torque following the load's expansion about the start of the advance: ``tau0`` [N.m] there,
    stiffness ``k_c`` [N.m/rad] and damping ``c_c`` [N.m.s/rad] against the flange's motion relative
    to the far end, which turns at ``w_load`` [rad/s] and accelerates at ``a_load`` [rad/s2]
    (see the module docstring)."""
    i = x[0]
    w = x[1]
    phi = x[2]
    w0 = w
    phi0 = phi
    s = 0.0
    for _ in range(n_sub):
        t1 = _load_torque(tau0, k_c, c_c, w_load, a_load, s, phi, phi0, w, w0)
        k1i, k1w = motor_derivatives(i, w, v, t1, R, L, k, J, b, ratio, eta)
        k1p = w
        i2 = i + 0.5 * h * k1i
        w2 = w + 0.5 * h * k1w
        p2 = phi + 0.5 * h * k1p
        sm = s + 0.5 * h
        t2 = _load_torque(tau0, k_c, c_c, w_load, a_load, sm, p2, phi0, w2, w0)
        k2i, k2w = motor_derivatives(i2, w2, v, t2, R, L, k, J, b, ratio, eta)
        i3 = i + 0.5 * h * k2i
        w3 = w + 0.5 * h * k2w
        p3 = phi + 0.5 * h * w2
        t3 = _load_torque(tau0, k_c, c_c, w_load, a_load, sm, p3, phi0, w3, w0)
        k3i, k3w = motor_derivatives(i3, w3, v, t3, R, L, k, J, b, ratio, eta)
        i4 = i + h * k3i
        w4 = w + h * k3w
        p4 = phi + h * w3
        t4 = _load_torque(tau0, k_c, c_c, w_load, a_load, s + h, p4, phi0, w4, w0)
        k4i, k4w = motor_derivatives(i4, w4, v, t4, R, L, k, J, b, ratio, eta)
        phi += h / 6.0 * (k1p + 2.0 * w2 + 2.0 * w3 + w4)
        i += h / 6.0 * (k1i + 2.0 * k2i + 2.0 * k3i + k4i)
        w += h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
        s += h
    x[0] = i
    x[1] = w
    x[2] = phi


@njit
def motor_advance(x, v, tau, h, n_sub, R, L, k, J, b, ratio, eta):
    """Advance the state ``x`` = [i, w, phi] in place by ``n_sub`` RK4 steps of ``h`` [s],
    with supply voltage ``v`` [V] and flange torque ``tau`` [N.m] held constant: the coupled
    advance with a load of zero stiffness and damping (its torque is then ``tau`` exactly)."""
    motor_advance_coupled(x, v, tau, 0.0, 0.0, 0.0, 0.0, h, n_sub, R, L, k, J, b, ratio, eta)


@njit
def motor_step(x, u, out, h, n_sub, c):
    """One communication step of the motor FMU in one call: advance ``x`` with the inputs
    ``u`` = [v, tau, k_c, c_c, twist_rate] (``c``: R, L, k, J, b, ratio, eta), the torque held when
    the load's stiffness and damping are both 0 and followed through the step otherwise
    (:func:`motor_advance_coupled`, the far end's speed being w - twist_rate and its acceleration
    the change of that speed since the last step, kept in ``x[X_LOAD_W_LAST:]``; ``x`` has
    :data:`N_X` entries), then write the outputs [w, phi, i] into ``out`` if all are finite.
    Returns False, ``out`` untouched, if one is not."""
    if u[2] == 0.0 and u[3] == 0.0:
        motor_advance(x, u[0], u[1], h, n_sub, c[0], c[1], c[2], c[3], c[4], c[5], c[6])
    else:
        w_load = x[1] - u[4]
        a_load = partner_acceleration(x, X_LOAD_W_LAST, w_load, h * n_sub)
        motor_advance_coupled(x, u[0], u[1], u[2], u[3], w_load, a_load, h, n_sub,
                              c[0], c[1], c[2], c[3], c[4], c[5], c[6])
    if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])):
        return False
    out[0] = x[1]
    out[1] = x[2]
    out[2] = x[0]
    return True


def no_load_speed(p: dict, v: float) -> float:
    """Steady output speed [rad/s] at supply ``v`` [V] with no load torque."""
    # 0 = v - R i - k r w ;  0 = eta r (k i - b r w)  ->  i = b r w / k
    r = p["ratio"]
    return v / (p["R"] * p["b"] * r / p["k"] + p["k"] * r)


def stall_torque(p: dict, v: float) -> float:
    """Output torque [N.m] at zero speed with supply ``v`` [V]."""
    return p["eta"] * p["ratio"] * p["k"] * v / p["R"]


COMPONENT = Component(
    "Motor",
    "motor",
    "DC gear motor: armature R-L circuit, torque/back-emf constant, rotor inertia and viscous loss, gear ratio and efficiency",
    (
        Port("v", INPUT, "V", "supply voltage; its sign sets the direction (positive: clockwise seen from above)", 12.0),
        Port("flange.tau", INPUT, "N.m", "torque acting on the motor at its output flange"),
        # the load's expansion about the communication point: 0 (the start values) hold flange.tau
        Port("flange.stiffness", INPUT, "N.m/rad", "stiffness of the load at the flange, -d flange.tau / d flange.phi, "
             "at the communication point (0 with flange.damping 0: flange.tau held over the step)", optional=True),
        Port("flange.damping", INPUT, "N.m.s/rad", "damping of the load at the flange, -d flange.tau / d flange.w, "
             "at the communication point", optional=True),
        Port("flange.twist_rate", INPUT, "rad/s", "flange speed minus the speed of the load's far end at the "
             "communication point (the far end is extrapolated with that speed and its change since the "
             "last communication point through the step)", optional=True),
        Port("flange.w", OUTPUT, "rad/s", "output flange angular speed"),
        Port("flange.phi", OUTPUT, "rad", "output flange angle"),
        Port("i", OUTPUT, "A", "armature current"),
    ),
    PARAMETERS,
)
