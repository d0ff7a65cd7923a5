"""The port tables of the three FMUs: one source of truth for their interfaces.

Conventions (Modelica flanges, integral causality at every boundary):

* inertia-like components (motor, drillstring) take efforts in and give motions out;
  the compliance between them (the coupling) takes motions in and gives efforts out;
* an effort input (``flange.tau``, ``top.f``...) is the torque/force acting on this component at
  that port, so power into the component is tau w (f v);
* the coupling's effort outputs are the torques it applies to the component connected at that
  port: every connection of the built-in system is a plain identity, no sign change;
* the coupling's axial shortening (Eq. 5) is a flow source: it outputs the shortening and its rate,
  and the drillstring (which holds the platform, the string top and the axial compliance between
  them) integrates the axial dynamics at its own internal step;
* angles are passed with speeds so that no component integrates sampled speeds (no drift);
* the coupling is stiff against the communication step, so it also outputs the expansion of its
  efforts about the communication point (stiffness and damping of the torque, slope and curvature
  of the shortening, and the twist, twist rate and motor-side flange motion they were taken at);
  the drillstring evaluates the expanded law with its own top angle and speed at every internal
  step, the motor side extrapolated with its speed and its acceleration over the last step, and
  the motor likewise with its own flange motion, the string top extrapolated the same way. These
  connections are optional: without them the slope inputs keep their start value 0 and the
  torque is held over the step (the contracts mark them ``optional``, so a vendor coupling need
  not provide them and a vendor motor need not take them);
* axial positions are depths (positive downward) from the static operating point.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import coupling, drillstring, motor
from .params import Param

INPUT, OUTPUT = "input", "output"


@dataclass(frozen=True)
class Port:
    """One FMU input or output signal.

    ``depends_on`` lists the inputs an output depends on directly (feedthrough); empty for
    outputs of states.
    """

    name: str
    causality: str
    unit: str
    description: str
    start: float = 0.0
    depends_on: tuple[str, ...] = ()
    optional: bool = False  # a vendor component may leave it unmapped (its connections are dropped)


@dataclass(frozen=True)
class Component:
    """An FMU's interface: model identifier, ports and parameters."""

    model_identifier: str
    instance: str
    description: str
    ports: tuple[Port, ...]
    parameters: tuple[Param, ...]

    def port(self, name: str) -> Port:
        for p in self.ports:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def inputs(self) -> tuple[Port, ...]:
        return tuple(p for p in self.ports if p.causality == INPUT)

    @property
    def outputs(self) -> tuple[Port, ...]:
        return tuple(p for p in self.ports if p.causality == OUTPUT)


MOTOR = Component(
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
    motor.PARAMETERS,
)

_TWIST = ("flange_a.phi", "flange_b.phi")
_RATE = ("flange_a.w", "flange_b.w")
_TWIST_AND_RATE = ("flange_a.phi", "flange_a.w", "flange_b.phi", "flange_b.w")

COUPLING = Component(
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
    coupling.PARAMETERS,
)


_DRILLSTRING_OUTPUTS = {
    "top.phi": ("rad", "string top angle"),
    "top.w": ("rad/s", "string top angular speed (the rotary speed measurement)"),
    "top.z": ("m", "string top depth from the static operating point"),
    "top.v": ("m/s", "string top axial velocity (down)"),
    "platform.z": ("m", "platform displacement from its static position (down)"),
    "platform.v": ("m/s", "platform velocity (down)"),
    "platform.a": ("m/s2", "platform axial acceleration (down), mean over the step: the rig-floor accelerometer"),
    "top.a_lat": ("m/s2", "lateral acceleration of the top segment along the rig's x axis, mean over the step (rotary-table accelerometer)"),
    "bit_joint.Fx": ("N", "bit joint shear force, string-fixed x"),
    "bit_joint.Fy": ("N", "bit joint shear force, string-fixed y"),
    "bit_joint.Fz": ("N", "bit joint axial force, tension positive"),
    "bit_joint.Mx": ("N.m", "bit joint bending moment about string-fixed x"),
    "bit_joint.My": ("N.m", "bit joint bending moment about string-fixed y"),
    "bit_joint.Mz": ("N.m", "bit joint torque about the string axis"),
    "bit.w": ("rad/s", "downhole truth: bit angular speed"),
    "bit.phi": ("rad", "downhole truth: bit angle"),
    "bit.z": ("m", "downhole truth: height of the bit's bottom above the base reference"),
    "bit.contact_force": ("N", "downhole truth: bit-base contact force (the dynamic weight on bit)"),
    "bit.x": ("m", "downhole truth: lateral position of the bit's axis, x"),
    "bit.y": ("m", "downhole truth: lateral position of the bit's axis, y"),
    "bit.locked": ("1", "downhole truth: 1 while the bit is locked against a cam cliff face (the stick phase), else 0"),
    "energy.kinetic": ("J", "kinetic energy of string, bit and platform"),
    "energy.potential": ("J", "potential energy: gravity, springs, contact penalties, preload"),
}
_SEGMENT_OUTPUTS = {
    "x": ("m", "downhole truth: lateral x of segment {j}'s lower end (0 beyond n_segments)"),
    "y": ("m", "downhole truth: lateral y of segment {j}'s lower end (0 beyond n_segments)"),
    "wall_force": ("N", "downhole truth: wall contact force at segment {j}'s lower end (0 beyond n_segments)"),
}


def _drillstring_ports() -> tuple[Port, ...]:
    """Inputs, then outputs in the order of the kernel's output vector (so no copy is needed)."""
    ports = [
        Port("top.tau", INPUT, "N.m", "torque acting on the string top about the vertical (clockwise positive)"),
        Port("top.shortening", INPUT, "m", "axial shortening of the coupling between platform and string top"),
        Port("top.shortening_rate", INPUT, "m/s", "rate of the coupling's axial shortening (flow source), also used to follow it through a step"),
        # the coupling's linearisation: 0 slopes (the start values) hold top.tau over the step
        Port("top.stiffness", INPUT, "N.m/rad", "coupling stiffness d top.tau / d twist at the communication point "
             "(0: torque held over the step)"),
        Port("top.damping", INPUT, "N.m.s/rad", "coupling damping d top.tau / d twist rate at the communication point"),
        Port("top.shortening_slope", INPUT, "m/rad", "d top.shortening / d twist at the communication point"),
        Port("top.shortening_curvature", INPUT, "m/rad2", "d2 top.shortening / d twist2 at the communication point"),
        Port("top.twist", INPUT, "rad", "coupling twist at the communication point (motor-side angle - top angle)"),
        Port("top.twist_rate", INPUT, "rad/s", "coupling twist rate at the communication point"),
        Port("top.drive_phi", INPUT, "rad", "motor-side flange angle at the communication point, extrapolated "
             "with top.drive_w and its change since the last communication point through the step"),
        Port("top.drive_w", INPUT, "rad/s", "motor-side flange speed at the communication point"),
    ]
    ports += [Port(name, OUTPUT, *_DRILLSTRING_OUTPUTS[name]) for name in drillstring.OUT_NAMES]
    for j in range(1, drillstring.MAX_SEGMENTS + 1):
        ports += [Port(f"segment[{j}].{field}", OUTPUT, unit, text.format(j=j))
                  for field, (unit, text) in _SEGMENT_OUTPUTS.items()]
    return tuple(ports)


DRILLSTRING = Component(
    "Drillstring",
    "drillstring",
    "Lumped-segment 3D bond-graph drillstring (Newton-Euler, body-fixed frames) with platform, "
    "wellbore contact with Stribeck friction, rubber-skinned holder region and cam bit (chatter mechanism)",
    _drillstring_ports(),
    drillstring.PARAMETERS,
)

COMPONENTS = (MOTOR, COUPLING, DRILLSTRING)

#: The built-in system's connections (from component.port, to component.port): all identities.
CONNECTIONS = (
    ("motor", "flange.phi", "coupling", "flange_a.phi"),
    ("motor", "flange.w", "coupling", "flange_a.w"),
    ("drillstring", "top.phi", "coupling", "flange_b.phi"),
    ("drillstring", "top.w", "coupling", "flange_b.w"),
    ("coupling", "flange_a.tau", "motor", "flange.tau"),
    ("coupling", "stiffness", "motor", "flange.stiffness"),
    ("coupling", "damping", "motor", "flange.damping"),
    ("coupling", "twist_rate", "motor", "flange.twist_rate"),
    ("coupling", "flange_b.tau", "drillstring", "top.tau"),
    ("coupling", "shortening", "drillstring", "top.shortening"),
    ("coupling", "shortening_rate", "drillstring", "top.shortening_rate"),
    # the coupling's linearisation about the communication point (optional, see the module docstring)
    ("coupling", "stiffness", "drillstring", "top.stiffness"),
    ("coupling", "damping", "drillstring", "top.damping"),
    ("coupling", "shortening_slope", "drillstring", "top.shortening_slope"),
    ("coupling", "shortening_curvature", "drillstring", "top.shortening_curvature"),
    ("coupling", "twist", "drillstring", "top.twist"),
    ("coupling", "twist_rate", "drillstring", "top.twist_rate"),
    ("coupling", "drive.phi", "drillstring", "top.drive_phi"),
    ("coupling", "drive.w", "drillstring", "top.drive_w"),
)
