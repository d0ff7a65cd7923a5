"""One unit resolver for every way a foreign model enters the system: SSP connectors, connections
and parameter sets, and vendor map files.

A unit name means one thing wherever it appears:

* a name in drilltwin's table (:data:`fmus.physics.units.UNITS` and ``DERIVED``) is the table's
  unit. A definition of that name in an FMU's UnitDefinitions or an SSP's Units must agree with
  the table on factor and offset, and on the exponents apart from ``rad``: many tools leave rad
  out of their BaseUnits (``rpm`` as ``s-1``), which is taken as the table's unit, rad included;
* any other name is its definition, and the definitions the context gives (the SSD's, the FMU's,
  a parameter set's) must agree with each other.

Conversions then need equal exponents, rad included, so a torque [N.m] never converts into a
stiffness [N.m/rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fmus.errors import InputError
from fmus.physics.units import BASE, DERIVED, UNITS

_RAD = BASE.index("rad")


@dataclass(frozen=True)
class Unit:
    """value in SI base units = factor * value + offset; ``exponents`` of kg, m, s, A, K, mol, cd, rad."""

    name: str
    exponents: tuple
    factor: float = 1.0
    offset: float = 0.0

    def describe(self) -> str:
        dims = " ".join(f"{b}{e}" for b, e in zip(BASE, self.exponents) if e) or "dimensionless"
        return f"{dims}, factor {self.factor:g}, offset {self.offset:g}"


def table_unit(name: str) -> Unit | None:
    """``name`` as drilltwin's unit table defines it, or None."""
    if name in UNITS:
        return Unit(name, UNITS[name])
    if name in DERIVED:
        si, factor, offset = DERIVED[name]
        return Unit(name, UNITS[si], factor, offset)
    return None


def fmu_definitions(model_description) -> dict:
    """The units an FMU defines with a BaseUnit (fmpy's model description) -> :class:`Unit`."""
    out = {}
    for u in model_description.unitDefinitions:
        b = u.baseUnit
        if b is not None:
            out[u.name] = Unit(u.name, tuple(int(getattr(b, k)) for k in BASE), float(b.factor), float(b.offset))
    return out


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _same_scale(a: Unit, b: Unit) -> bool:
    return _close(a.factor, b.factor) and _close(a.offset, b.offset)


def _agrees_with_table(defined: Unit, known: Unit) -> bool:
    """``defined`` is ``known``, or ``known`` with rad left out of the exponents."""
    same = all(d == k for i, (d, k) in enumerate(zip(defined.exponents, known.exponents)) if i != _RAD)
    rad = defined.exponents[_RAD] in (0, known.exponents[_RAD])
    return same and rad and _same_scale(defined, known)


def resolve(name: str, definitions=(), where: str = "") -> Unit:
    """The unit ``name`` means in a context.

    Parameters
    ----------
    name : str
        The unit's name.
    definitions : sequence of (str, dict)
        (who defines them, e.g. ``"Vendor.fmu"``, and their units name -> :class:`Unit`), each
        consulted for ``name``.
    where : str
        Prefix of the error message (the element being read).

    Raises
    ------
    InputError
        A definition disagrees with drilltwin's table or with another definition, or ``name`` is
        defined nowhere.
    """
    prefix = f"{where}: " if where else ""
    found = [(origin, units[name]) for origin, units in definitions if name in units]
    known = table_unit(name)
    if known is not None:
        for origin, u in found:
            if not _agrees_with_table(u, known):
                raise InputError(f"{prefix}{origin} defines unit {name!r} as {u.describe()}, unlike drilltwin's "
                                 f"unit table ({known.describe()})")
        return known
    if not found:
        origins = ", ".join(origin for origin, _ in definitions)
        raise InputError(f"{prefix}unit {name!r} has no BaseUnit definition "
                         f"(neither in {origins + ' nor in ' if origins else ''}drilltwin's unit table)")
    origin, first = found[0]
    for other, u in found[1:]:
        if u.exponents != first.exponents or not _same_scale(u, first):
            raise InputError(f"{prefix}unit {name!r} is {first.describe()} in {origin} but {u.describe()} in {other}")
    return first


def conversion(src: Unit, dst: Unit) -> tuple[float, float] | None:
    """(factor, offset) taking a value in ``src`` to ``dst``; None if their dimensions differ."""
    if src.exponents != dst.exponents:
        return None
    return src.factor / dst.factor, (src.offset - dst.offset) / dst.factor
