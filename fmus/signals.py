"""The surface measurements and bit-joint loads as tables of signals: one source of truth.

These tables drive the FMU output names, the CSV/Parquet columns written by ``drilltwin simulate``
and ``drilltwin dataset``, the classifier's feature order and the tables of README.md and docs/fmus.md.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Signal:
    """A named time series with its SI unit and the FMU output it is read from (component, variable)."""

    name: str
    unit: str
    description: str
    source: tuple[str, str] = ("", "")


#: Surface measurements of the apparatus (what a rig can record), in CSV column order after `time`.
MEASUREMENTS: tuple[Signal, ...] = (
    Signal("motor_current", "A", "DC motor armature current", ("motor", "i")),
    Signal("axial_acceleration", "m/s2", "platform (rig floor) axial acceleration, positive downward", ("drillstring", "platform.a")),
    Signal("rotary_speed", "rad/s", "rotary speed of the string top, positive clockwise seen from above", ("drillstring", "top.w")),
    Signal("lateral_acceleration", "m/s2", "lateral acceleration of the string top along the rig's x axis (rotary table)", ("drillstring", "top.a_lat")),
)

#: Loads at the bit joint: efforts of the interface C element between the last segment and the bit,
#: in the string-fixed frame of the last segment (z along the axis, downward).
BIT_JOINT_LOADS: tuple[Signal, ...] = (
    Signal("Fx", "N", "bit joint shear force along the string-fixed x axis", ("drillstring", "bit_joint.Fx")),
    Signal("Fy", "N", "bit joint shear force along the string-fixed y axis", ("drillstring", "bit_joint.Fy")),
    Signal("Fz", "N", "bit joint axial force, positive in tension", ("drillstring", "bit_joint.Fz")),
    Signal("Mx", "N.m", "bit joint bending moment about the string-fixed x axis", ("drillstring", "bit_joint.Mx")),
    Signal("My", "N.m", "bit joint bending moment about the string-fixed y axis", ("drillstring", "bit_joint.My")),
    Signal("Mz", "N.m", "bit joint torque about the string axis", ("drillstring", "bit_joint.Mz")),
)

TIME = Signal("time", "s", "simulation time")

MEASUREMENT_COLUMNS: tuple[str, ...] = (TIME.name,) + tuple(s.name for s in MEASUREMENTS)
LOAD_COLUMNS: tuple[str, ...] = (TIME.name,) + tuple(s.name for s in BIT_JOINT_LOADS)

#: Downhole truth recorded for labels and tests (never given to the classifier).
TRUTH: tuple[Signal, ...] = (
    Signal("bit_speed", "rad/s", "bit angular speed", ("drillstring", "bit.w")),
    Signal("bit_height", "m", "height of the bit's bottom above the base reference", ("drillstring", "bit.z")),
    Signal("bit_contact_force", "N", "bit-base contact force (dynamic weight on bit)", ("drillstring", "bit.contact_force")),
    Signal("bit_locked", "1", "1 while the bit is locked against a cam cliff face", ("drillstring", "bit.locked")),
    Signal("bit_x", "m", "lateral x of the bit's axis", ("drillstring", "bit.x")),
    Signal("bit_y", "m", "lateral y of the bit's axis", ("drillstring", "bit.y")),
)


def segment_truth(n_segments: int) -> tuple[Signal, ...]:
    """Per-segment downhole truth: lateral position of each lower end and its wall force."""
    out = []
    for j in range(1, n_segments + 1):
        out += [
            Signal(f"segment{j}_x", "m", f"lateral x of segment {j}'s lower end", ("drillstring", f"segment[{j}].x")),
            Signal(f"segment{j}_y", "m", f"lateral y of segment {j}'s lower end", ("drillstring", f"segment[{j}].y")),
            Signal(f"segment{j}_wall_force", "N", f"wall contact force at segment {j}'s lower end",
                   ("drillstring", f"segment[{j}].wall_force")),
        ]
    return tuple(out)

#: What the rig sets on the apparatus (the scenarios' operating point): the system's inputs, with
#: the built-in component input each drives (where a scenario's value, e.g. ``motor.v``, goes).
INPUTS: tuple[Signal, ...] = (
    Signal("supply_voltage", "V", "DC motor supply voltage; its sign sets the direction (positive: clockwise seen from above)",
           ("motor", "v")),
)
