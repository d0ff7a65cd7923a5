"""What an FMU's interface is: ports and parameters, and the conventions every port table follows.

Each physics module declares its own table (``motor.COMPONENT``, ``coupling.COMPONENT``,
``drillstring.COMPONENT``) beside the physics it describes, so that an FMU imports only its own
physics; :mod:`.ports` gathers them with the built-in system's connections.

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
