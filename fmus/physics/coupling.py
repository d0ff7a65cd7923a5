"""Flexible coupling between the motor and the string (paper Eq. 5-6).

The paper fits the coupling's measured behaviour for positive twist theta [rad]:

    c   = 0.0013 theta^3 + 0.0038 theta^2 + 0.0005 theta + 0.00005     axial shortening [m]   (Eq. 5)
    tau = -0.1342 theta^3 + 0.3088 theta^2 + 0.0699 theta - 0.0049     torque [N.m]            (Eq. 6)

Eq. 6 is a modulated torsional C element, Eq. 5 differentiated in time a modulated flow source
(the shortening rate): the FMU outputs the shortening and its rate, and the axial compliance the
flow source drives (coupling body and holder) sits with the platform and string top in the
drillstring model, so the fast axial dynamics never cross the co-simulation boundary.

The coupling is stiff against the communication step, so the FMU also outputs the expansion of its
efforts about the communication point (:func:`coupling_stiffness`, the damping,
:func:`coupling_shortening_slope`, :func:`coupling_shortening_curvature`), which the drillstring
follows through the step with its own top motion.

The fit is one-sided and carries offsets, so the model defines:

* offsets removed: tau(0) = 0 and c(0) = 0 (a coupling at rest carries no torque and is not
  shortened; the fit's -0.0049 N.m and 0.05 mm are calibration offsets);
* negative twist: tau is odd, c is even (the coupling is symmetric, it shortens whichever way
  it is wound);
* beyond the fit: the torque peaks at theta_peak = 1.64 rad (d tau/d theta = 0). Past it the
  coupling's elastomer is solid against its stops: tau continues from its peak with the stop
  stiffness ``k_stop``; the shortening continues along its tangent at theta_peak.
"""

from __future__ import annotations

import math

from .jit import njit
from .contract import INPUT, OUTPUT, Component, Port
from .params import Param

# Eq. 5 and Eq. 6 coefficients, highest power first, exactly as printed.
C_COEFFS = (0.0013, 0.0038, 0.0005, 0.00005)
TAU_COEFFS = (-0.1342, 0.3088, 0.0699, -0.0049)


@njit
def shortening_fit(theta):
    """Eq. 5 as printed: axial shortening [m] for twist ``theta`` [rad]."""
    return ((0.0013 * theta + 0.0038) * theta + 0.0005) * theta + 0.00005


@njit
def torque_fit(theta):
    """Eq. 6 as printed: coupling torque [N.m] for twist ``theta`` [rad]."""
    return ((-0.1342 * theta + 0.3088) * theta + 0.0699) * theta - 0.0049


@njit
def torque_fit_slope(theta):
    """d tau / d theta of Eq. 6 [N.m/rad]."""
    return (-3.0 * 0.1342 * theta + 2.0 * 0.3088) * theta + 0.0699


@njit
def shortening_fit_slope(theta):
    """d c / d theta of Eq. 5 [m/rad]."""
    return (3.0 * 0.0013 * theta + 2.0 * 0.0038) * theta + 0.0005


@njit
def shortening_fit_curvature(theta):
    """d2 c / d theta2 of Eq. 5 [m/rad2]."""
    return 6.0 * 0.0013 * theta + 2.0 * 0.0038


def _peak_twist():
    # Positive root of d tau/d theta = -0.4026 theta^2 + 0.6176 theta + 0.0699 = 0.
    a, b, c = -3.0 * 0.1342, 2.0 * 0.3088, 0.0699
    return (-b - math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)


THETA_PEAK = _peak_twist()  # 1.64 rad


@njit
def coupling_torque(theta, k_stop):
    """Elastic torque of the coupling [N.m] for twist ``theta`` [rad], the model's extension of Eq. 6.

    Odd in theta, zero at zero twist, Eq. 6 up to the peak, then stiffness ``k_stop`` [N.m/rad].
    """
    a = abs(theta)
    if a <= THETA_PEAK:
        t = torque_fit(a) - torque_fit(0.0)
    else:
        t = torque_fit(THETA_PEAK) - torque_fit(0.0) + k_stop * (a - THETA_PEAK)
    return t if theta >= 0.0 else -t


@njit
def coupling_stiffness(theta, k_stop):
    """Tangent torsional stiffness d tau/d theta of :func:`coupling_torque` [N.m/rad]."""
    a = abs(theta)
    if a <= THETA_PEAK:
        return torque_fit_slope(a)
    return k_stop


@njit
def coupling_shortening(theta):
    """Axial shortening [m] for twist ``theta`` [rad], the model's extension of Eq. 5 (even, c(0) = 0)."""
    a = abs(theta)
    if a <= THETA_PEAK:
        return shortening_fit(a) - shortening_fit(0.0)
    return shortening_fit(THETA_PEAK) - shortening_fit(0.0) + shortening_fit_slope(THETA_PEAK) * (a - THETA_PEAK)


@njit
def coupling_shortening_slope(theta):
    """d c/d theta [m/rad] of :func:`coupling_shortening`: odd in theta (the shortening is even),
    the tangent's slope beyond the peak."""
    slope = shortening_fit_slope(min(abs(theta), THETA_PEAK))
    return slope if theta >= 0.0 else -slope


@njit
def coupling_shortening_curvature(theta):
    """d2 c/d theta2 [m/rad2] of :func:`coupling_shortening`: even in theta, 0 beyond the peak
    (the tangent). The slope's jump at theta = 0 (the even extension's kink) is not in it."""
    a = abs(theta)
    return shortening_fit_curvature(a) if a <= THETA_PEAK else 0.0


@njit
def coupling_shortening_rate(theta, theta_dot):
    """d c/dt [m/s]: Eq. 5 differentiated in time, the modulated flow source."""
    a = abs(theta)
    slope = shortening_fit_slope(min(a, THETA_PEAK))
    return slope * theta_dot if theta >= 0.0 else -slope * theta_dot


@njit
def coupling_transmitted_torque(theta, theta_dot, c_t, k_stop):
    """Torque [N.m] the coupling transmits for twist ``theta`` = phi_a - phi_b [rad] and its rate:
    acting on end b (the string) in +phi and on end a (the motor) in -phi."""
    return coupling_torque(theta, k_stop) + c_t * theta_dot



@njit
def partner_acceleration(memory, k, w, h):
    """Acceleration [rad/s2] of a coupling partner whose speed at this communication point is ``w``
    [rad/s], over the step ``h`` [s] since the last one: ``memory[k]`` holds the speed there and
    ``memory[k + 1]`` is 1 once there was one (0 at the first point). Updates the memory, unless
    ``h`` is 0 (no step: returns 0). Both sides of the coupling's expansion extrapolate the other
    with it through the next step."""
    if not h > 0.0:
        return 0.0
    a = (w - memory[k]) / h if memory[k + 1] > 0.0 else 0.0
    memory[k] = w
    memory[k + 1] = 1.0
    return a


@njit
def coupling_outputs(inputs, c_t, k_stop, out):
    """The coupling FMU's outputs in one call (an FMU step costs one dispatch, not twelve).

    ``inputs``: flange_a.phi, flange_a.w, flange_b.phi, flange_b.w; ``out`` is filled with
    flange_a.tau, flange_b.tau, shortening, shortening_rate, twist, then the linearisation about
    this point: twist_rate, stiffness, damping, shortening_slope, shortening_curvature, drive.phi,
    drive.w (the port
    order of :data:`fmus.physics.ports.COUPLING`). Nothing is returned: boxing an array on the way
    out of a jitted function costs more than the function itself.
    """
    theta = inputs[0] - inputs[2]
    theta_dot = inputs[1] - inputs[3]
    tau = coupling_transmitted_torque(theta, theta_dot, c_t, k_stop)
    out[0] = -tau
    out[1] = tau
    out[2] = coupling_shortening(theta)
    out[3] = coupling_shortening_rate(theta, theta_dot)
    out[4] = theta
    out[5] = theta_dot
    out[6] = coupling_stiffness(theta, k_stop)
    out[7] = c_t
    out[8] = coupling_shortening_slope(theta)
    out[9] = coupling_shortening_curvature(theta)
    out[10] = inputs[0]
    out[11] = inputs[1]


@njit
def coupling_step(inputs, c_t, k_stop, scratch, out):
    """:func:`coupling_outputs` into ``scratch``, copied to ``out`` if all are finite (the FMU's
    step in one call). Returns False, ``out`` untouched, if one is not."""
    coupling_outputs(inputs, c_t, k_stop, scratch)
    for v in scratch:
        if not math.isfinite(v):
            return False
    out[:] = scratch
    return True


PARAMETERS = (
    Param("c_t", 2e-3, "N.m.s/rad", "torsional damping of the coupling", low=0.0),
    Param("k_stop", 5.0, "N.m/rad", "torsional stiffness beyond the fit's peak (elastomer against its stops)", low=0.0, low_open=True),
)


_TWIST = ("flange_a.phi", "flange_b.phi")
_RATE = ("flange_a.w", "flange_b.w")
_TWIST_AND_RATE = ("flange_a.phi", "flange_a.w", "flange_b.phi", "flange_b.w")

COMPONENT = Component(
    "FlexibleCoupling",
    "coupling",
    "Flexible coupling (paper Eq. 5-6): nonlinear torsional compliance with damping (Eq. 6) and the "
    "axial shortening its twist produces, a modulated flow source (Eq. 5 differentiated in time)",
    (
        Port("flange_a.phi", INPUT, "rad", "angle of the motor-side flange"),
        Port("flange_a.w", INPUT, "rad/s", "speed of the motor-side flange"),
        Port("flange_b.phi", INPUT, "rad", "angle of the string-side flange"),
        Port("flange_b.w", INPUT, "rad/s", "speed of the string-side flange"),
        Port("flange_a.tau", OUTPUT, "N.m", "torque the coupling applies to the motor flange", depends_on=_TWIST_AND_RATE),
        Port("flange_b.tau", OUTPUT, "N.m", "torque the coupling applies to the string top", depends_on=_TWIST_AND_RATE),
        Port("shortening", OUTPUT, "m", "axial shortening produced by the twist (Eq. 5, offset removed, even in the twist)", depends_on=_TWIST),
        Port("shortening_rate", OUTPUT, "m/s", "rate of the axial shortening: the modulated flow source (Eq. 5 differentiated)", depends_on=_TWIST_AND_RATE),
        Port("twist", OUTPUT, "rad", "coupling twist flange_a.phi - flange_b.phi", depends_on=_TWIST),
        # the linearisation of the efforts about this point (optional for a vendor coupling)
        Port("twist_rate", OUTPUT, "rad/s", "twist rate flange_a.w - flange_b.w",
             depends_on=_RATE, optional=True),
        Port("stiffness", OUTPUT, "N.m/rad", "local torsional stiffness d flange_b.tau / d twist at this twist "
             "(tangent of Eq. 6, k_stop in the stop region)", depends_on=_TWIST, optional=True),
        Port("damping", OUTPUT, "N.m.s/rad", "d flange_b.tau / d twist rate (the damping c_t)", optional=True),
        Port("shortening_slope", OUTPUT, "m/rad", "d shortening / d twist at this twist (odd in the twist)",
             depends_on=_TWIST, optional=True),
        Port("shortening_curvature", OUTPUT, "m/rad2", "d2 shortening / d twist2 at this twist (even in the twist, "
             "0 beyond the peak)", depends_on=_TWIST, optional=True),
        Port("drive.phi", OUTPUT, "rad", "the motor-side flange angle these outputs were evaluated at "
             "(flange_a.phi: the expansion point)", depends_on=("flange_a.phi",), optional=True),
        Port("drive.w", OUTPUT, "rad/s", "the motor-side flange speed these outputs were evaluated at "
             "(flange_a.w: the expansion point)", depends_on=("flange_a.w",), optional=True),
    ),
    PARAMETERS,
)
