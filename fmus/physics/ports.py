"""The port tables of the three FMUs, gathered, and the built-in system's connections.

Each table is declared beside its physics (see :mod:`.contract` for the conventions they follow);
this module is the one place that imports all three, for the master, the SSP export and the docs.
"""

from __future__ import annotations

from . import coupling, drillstring, motor
from .contract import INPUT, OUTPUT, Component, Port

__all__ = ["INPUT", "OUTPUT", "Port", "Component", "MOTOR", "COUPLING", "DRILLSTRING", "COMPONENTS", "CONNECTIONS",
           "units"]

MOTOR = motor.COMPONENT
COUPLING = coupling.COMPONENT
DRILLSTRING = drillstring.COMPONENT

COMPONENTS = (MOTOR, COUPLING, DRILLSTRING)

def units() -> dict:
    """``{"component.variable": unit}`` of every parameter and port of the three FMUs."""
    return {f"{c.instance}.{q.name}": q.unit for c in COMPONENTS for q in c.parameters + c.ports}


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
    # the coupling's linearisation about the communication point (optional, see .contract)
    ("coupling", "stiffness", "drillstring", "top.stiffness"),
    ("coupling", "damping", "drillstring", "top.damping"),
    ("coupling", "shortening_slope", "drillstring", "top.shortening_slope"),
    ("coupling", "shortening_curvature", "drillstring", "top.shortening_curvature"),
    ("coupling", "twist", "drillstring", "top.twist"),
    ("coupling", "twist_rate", "drillstring", "top.twist_rate"),
    ("coupling", "drive.phi", "drillstring", "top.drive_phi"),
    ("coupling", "drive.w", "drillstring", "top.drive_w"),
)
