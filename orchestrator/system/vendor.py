"""Replacing a component of the system by a vendor's FMU through a map file.

The map file (TOML) says, for every port of our component's contract (:mod:`fmus.physics.ports`),
which variable of the vendor's FMU plays that role, and optionally how its value converts::

    # map.toml: our motor contract name = the vendor's variable (optionally unit / factor / offset / sign)
    [variables]
    v = "U_supply"
    "flange.tau" = { name = "T_load", sign = -1 }        # the vendor counts the load braking-positive
    "flange.w" = { name = "omega_rpm", unit = "rpm" }
    "flange.phi" = "angle"
    i = "I_armature"
    [parameters]
    R = "Ra"
    L = "La"
    k = "Kt"
    J = "Jrotor"
    b = "Bvisc"
    ratio = "gear"
    eta = "efficiency"

An entry is the vendor's variable name, or a table with ``name`` and optionally:

``unit``
    the vendor variable's unit: one of :data:`fmus.physics.units.UNITS` or
    :data:`~fmus.physics.units.DERIVED` (``rpm``, ``deg``, ``mA``...), or a unit the vendor FMU
    defines with a BaseUnit (resolved as an SSP's units are, :mod:`orchestrator.system.units`). It must
    measure the same quantity as our port and agree with the unit the vendor FMU declares for the
    variable. Omitted: the FMU's declared unit, else our port's.
``factor``, ``offset``
    an explicit conversion instead of a unit (not both).
``sign``
    +1 or -1, for a vendor that counts the quantity the other way.

With all of them, our value = sign * (factor * vendor value + offset), where factor and offset
come from the unit when not given. Every port of the contract must be mapped except the ones the
contract marks optional (the coupling's expansion outputs, the motor's expansion inputs
``flange.stiffness``, ``flange.damping``, ``flange.twist_rate``: all or none); parameters are
optional (an unmapped one keeps the vendor's default), but a value the system sets on the
component must reach a mapped port or parameter.
"""

from __future__ import annotations

import logging
import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from fmus.errors import InputError, a_or_an, close_names
from fmus.physics import ports

from orchestrator.cosim.fmu import REAL_TYPES, FmuInfo, load_fmu
from orchestrator.cosim.master import Connection, Output
from .units import Unit, conversion, fmu_definitions, resolve

log = logging.getLogger(__name__)

_ENTRY_KEYS = {"name", "unit", "factor", "offset", "sign"}


@dataclass(frozen=True)
class MapEntry:
    """One contract name mapped onto a vendor variable, as written in the map file."""

    name: str
    unit: str | None = None
    factor: float | None = None
    offset: float | None = None
    sign: float = 1.0


@dataclass(frozen=True)
class Mapping:
    """A parsed map file: contract port name -> entry, contract parameter name -> entry."""

    variables: dict
    parameters: dict
    source: str = "map"


@dataclass(frozen=True)
class Linear:
    """A resolved mapping: our value = factor * vendor value + offset."""

    vendor: str
    factor: float = 1.0
    offset: float = 0.0

    def to_vendor(self, ours: float) -> float:
        return (ours - self.offset) / self.factor


def _entry(source: str, section: str, key: str, raw) -> MapEntry:
    where = f"{source}: [{section}] {key}"
    if isinstance(raw, str):
        return MapEntry(raw)
    if not isinstance(raw, dict):
        raise InputError(f"{where}: expected a variable name or a table with 'name', got {raw!r}")
    unknown = set(raw) - _ENTRY_KEYS
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} (allowed: {', '.join(sorted(_ENTRY_KEYS))})")
    if not isinstance(raw.get("name"), str) or not raw["name"]:
        raise InputError(f"{where}: 'name' (the vendor's variable) is missing")
    numbers = {}
    for k in ("factor", "offset", "sign"):
        if k in raw:
            v = raw[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"{where}: {k} must be a finite number, got {v!r}")
            numbers[k] = float(v)
    if numbers.get("factor") == 0.0:
        raise InputError(f"{where}: factor must not be zero")
    if numbers.get("sign", 1.0) not in (1.0, -1.0):
        raise InputError(f"{where}: sign must be 1 or -1, got {raw['sign']!r}")
    unit = raw.get("unit")
    if unit is not None and not isinstance(unit, str):
        raise InputError(f"{where}: unit must be a string, got {unit!r}")
    if unit is not None and ("factor" in numbers or "offset" in numbers):
        raise InputError(f"{where}: give either a unit or factor/offset, not both")
    return MapEntry(raw["name"], unit, numbers.get("factor"), numbers.get("offset"), numbers.get("sign", 1.0))


def read_map(path: Path) -> Mapping:
    """Read a map file (format in the module docstring).

    Raises
    ------
    InputError
        Unreadable TOML, an unknown section or key, or a malformed entry, naming it.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such map file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a valid TOML map file: {exc}") from None
    unknown = set(data) - {"variables", "parameters"}
    if unknown:
        raise InputError(f"{path}: unknown section(s) {', '.join(sorted(unknown))} (expected [variables] and [parameters])")
    sections = {}
    for section in ("variables", "parameters"):
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise InputError(f"{path}: [{section}] must be a table")
        sections[section] = {key: _entry(path.name, section, key, raw) for key, raw in table.items()}
    return Mapping(sections["variables"], sections["parameters"], path.name)


def _contract(name: str) -> ports.Component:
    for c in ports.COMPONENTS:
        if c.instance == name:
            return c
    raise InputError(f"no port contract for component {name!r} (known: {', '.join(c.instance for c in ports.COMPONENTS)})")


def _declared_unit(variable) -> str | None:
    unit = getattr(variable, "unit", None)
    if unit is None and getattr(variable, "declaredType", None) is not None:
        unit = getattr(variable.declaredType, "unit", None)
    return unit


def _unit(unit: str, info: FmuInfo, where: str) -> Unit:
    """``unit`` as the resolver shared with the SSP reader gives it in ``info``'s context."""
    return resolve(unit, [(info.path.name, fmu_definitions(info.model_description))], where)


def _resolve(entry: MapEntry, want_unit: str, want_causality: str, info: FmuInfo, where: str) -> Linear:
    variable = info.variables.get(entry.name)
    if variable is None:
        raise InputError(f"{where}: {info.path.name} has no variable {entry.name!r}{close_names(entry.name, info.variables)}")
    if variable.causality != want_causality:
        raise InputError(f"{where}: {info.path.name}'s {entry.name!r} is {a_or_an(variable.causality)}, not a {want_causality}")
    if variable.type not in REAL_TYPES:
        raise InputError(f"{where}: {info.path.name}'s {entry.name!r} is {variable.type}, not Real (FMI 3.0: Float64)")
    declared = _declared_unit(variable)
    if entry.unit is not None and declared is not None and entry.unit != declared:
        raise InputError(f"{where}: the map gives unit {entry.unit!r} but {info.path.name} declares "
                         f"{entry.name!r} in {declared!r}")
    if entry.factor is not None or entry.offset is not None:
        factor, offset = (entry.factor if entry.factor is not None else 1.0), (entry.offset or 0.0)
    else:
        unit = entry.unit or declared or want_unit
        m = conversion(_unit(unit, info, where), _unit(want_unit, info, where))
        if m is None:
            raise InputError(f"{where}: unit {unit!r} of {info.path.name}'s {entry.name!r} does not measure "
                             f"what {want_unit!r} measures")
        factor, offset = m
    return Linear(entry.name, entry.sign * factor, entry.sign * offset)


def resolve_ports(info: FmuInfo, mapping: Mapping, component: str = "motor") -> tuple[dict, dict]:
    """Check ``mapping`` against the vendor FMU and our contract of ``component``.

    Returns
    -------
    ports, parameters : dict of str to Linear
        Contract name -> the vendor variable and the conversion our value = factor * vendor + offset.
        Use ``ports`` to read recorded vendor signals in our units.

    Raises
    ------
    InputError
        A contract port left unmapped, a map name that is no port or parameter of the contract,
        a vendor variable the FMU lacks (or of the wrong causality), or a unit that disagrees
        with the FMU's or measures another quantity; the message names it.
    """
    contract = _contract(component)
    src = mapping.source
    names = {p.name for p in contract.ports}
    extra = sorted(set(mapping.variables) - names)
    if extra:
        raise InputError(f"{src}: [variables] {extra[0]!r} is no port of the {component} contract "
                         f"(ports: {', '.join(p.name for p in contract.ports)})")
    missing = [p.name for p in contract.ports if p.name not in mapping.variables and not p.optional]
    if missing:
        raise InputError(f"{src}: {component} port(s) {', '.join(missing)} left unmapped: every port of the "
                         "contract needs a vendor variable under [variables]")
    optional = [p.name for p in contract.ports if p.optional]
    given = [n for n in optional if n in mapping.variables]
    if given and len(given) != len(optional):
        raise InputError(f"{src}: {component} port(s) {', '.join(n for n in optional if n not in given)} left unmapped: "
                         f"the optional ports ({', '.join(optional)}) go together, map all or none of them")
    params = {p.name: p for p in contract.parameters}
    extra = sorted(set(mapping.parameters) - set(params))
    if extra:
        raise InputError(f"{src}: [parameters] {extra[0]!r} is no parameter of the {component} contract "
                         f"(parameters: {', '.join(params)})")
    resolved_ports = {
        p.name: _resolve(mapping.variables[p.name], p.unit, p.causality, info, f"{src}: {component} port {p.name!r}")
        for p in contract.ports if p.name in mapping.variables
    }
    resolved_params = {
        name: _resolve(entry, params[name].unit, "parameter", info, f"{src}: {component} parameter {name!r}")
        for name, entry in mapping.parameters.items()
    }
    return resolved_ports, resolved_params


def _warn_vendor_defaults(name: str, info: FmuInfo, param_maps: dict, given: dict) -> None:
    """Say which mapped parameters run on the vendor FMU's own start values rather than the
    built-in component's defaults (a vendor model's data is its own; set them to compare)."""
    defaults = {p.name: p for p in _contract(name).parameters}
    differ = []
    for ours, m in sorted(param_maps.items()):
        start = info.variables[m.vendor].start
        if ours in given or ours not in defaults or start is None:
            continue
        try:
            theirs = m.factor * float(start) + m.offset  # in our units
        except (TypeError, ValueError):
            continue
        p = defaults[ours]
        if not math.isclose(theirs, p.default, rel_tol=1e-9, abs_tol=1e-12):
            unit = "" if p.unit == "1" else f" {p.unit}"
            differ.append(f"{ours} {theirs:g} (built-in {p.default:g}){unit}")
    if differ:
        log.warning(
            "%s: %s runs on its own start values for %s; give --set %s.NAME=VALUE to run it with the built-in "
            "%s's values", name, info.path.name, ", ".join(differ), name, name)


def replace_component(spec, name: str, fmu: Path, mapping: Mapping):
    """The system ``spec`` with component ``name`` played by the vendor's ``fmu`` through ``mapping``.

    Every connection of the component is re-targeted to the vendor's variable with the mapping's
    conversion folded into its factor and offset (a connection from or to an optional port the map
    leaves out is dropped: the input it fed keeps its start value, e.g. the drillstring's
    coupling-expansion inputs stay 0 and the coupling torque is held over each step, and a vendor
    motor without the expansion inputs gets the torque held), and the component's values
    (parameters and input start values, in our units) are converted onto the vendor's names, and
    the system outputs it feeds (``motor_current``) read the vendor's variable. The returned
    system's ``aliases`` keep our contract names usable: values given later through
    ``with_values`` and signals recorded by its master (``("motor", "i")``) are converted.

    Parameters
    ----------
    spec : SystemSpec
    name : str
        The component to replace (it must have a port contract, e.g. ``"motor"``).
    fmu : Path
        The vendor's FMU (checked and extracted here).
    mapping : Mapping
        From :func:`read_map`.

    Raises
    ------
    InputError
        See :func:`resolve_ports`; also a value set on the component that the map does not reach.
    """
    if name not in spec.components:
        raise InputError(f"the system has no component {name!r} (components: {', '.join(spec.components)})")
    fmu = Path(fmu)
    info = load_fmu(fmu)
    port_maps, param_maps = resolve_ports(info, mapping, name)
    connections = []
    # (the "+ 0.0" below keeps a sign flip from writing offsets of -0.0)
    optional = {p.name for p in _contract(name).ports if p.optional}
    for c in spec.connections:
        if c.source == name and c.source_var in optional and c.source_var not in port_maps:
            continue  # an optional output the vendor does not provide: the target keeps its start value
        if c.target == name and c.target_var in optional and c.target_var not in port_maps:
            continue  # an optional input the vendor does not take (a motor without the coupling's expansion)
        for comp, var in ((c.source, c.source_var), (c.target, c.target_var)):
            if comp == name and var not in port_maps:
                raise InputError(f"connection {c.source}.{c.source_var} -> {c.target}.{c.target_var}: {name}.{var} "
                                 f"is no port of the {name} contract (was {name} replaced already?)")
        if c.source == name:
            m = port_maps[c.source_var]
            # target = f (factor vendor + offset) + o
            c = Connection(c.source, m.vendor, c.target, c.target_var, c.factor * m.factor, c.factor * m.offset + c.offset + 0.0)
        if c.target == name:
            m = port_maps[c.target_var]
            # vendor = (ours - offset) / factor with ours = f source + o
            c = Connection(c.source, c.source_var, c.target, m.vendor, c.factor / m.factor, (c.offset - m.offset) / m.factor + 0.0)
        connections.append(c)
    outputs = {}
    for key, o in spec.outputs.items():
        if o.component == name:
            if o.variable not in port_maps:
                raise InputError(f"system output {key!r}: {name}.{o.variable} is no mapped port of the {name} contract")
            m = port_maps[o.variable]
            o = Output(name, m.vendor, o.factor * m.factor, o.factor * m.offset + o.offset + 0.0)
        outputs[key] = o
    system_inputs = {}
    for key, i in spec.inputs.items():
        if i.component == name:
            if i.variable not in port_maps:
                raise InputError(f"system input {key!r}: {name}.{i.variable} is no mapped port of the {name} contract")
            m = port_maps[i.variable]
            i = replace(i, variable=m.vendor, factor=i.factor / m.factor, offset=(i.offset - m.offset) / m.factor + 0.0)
        system_inputs[key] = i
    values = {}
    inputs = {p.name for p in _contract(name).inputs}
    for key, value in spec.values.get(name, {}).items():
        m = param_maps.get(key) or (port_maps.get(key) if key in inputs else None)
        if m is None:
            raise InputError(f"{name}.{key} = {value} has no counterpart in {fmu.name}: map it in {mapping.source} "
                             "or leave it unset")
        values[m.vendor] = m.to_vendor(float(value))
    _warn_vendor_defaults(name, info, param_maps, spec.values.get(name, {}))
    return replace(spec, components={**spec.components, name: fmu}, connections=tuple(connections),
                   values={**spec.values, name: values},
                   aliases={**spec.aliases, name: {**port_maps, **param_maps}}, outputs=outputs, inputs=system_inputs)
