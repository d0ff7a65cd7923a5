"""Reading an SSP archive into a :class:`SystemSpec`: :func:`read_ssp`, and :func:`load_system`, the system
to simulate (the built-in one or an archive).

SSP 1.0 and 2.0 are read, with FMI 2.0 or FMI 3.0 FMUs inside, and validated against their schemas
(:mod:`orchestrator.system.ssp_format`). What is honoured on reading (SystemStructure schemas):

* connections, with ``ssc:LinearTransformation`` (factor, offset) and unit conversion between the
  connectors' units through their ``BaseUnit`` definitions (factor, offset, exponents; names
  resolved by :mod:`orchestrator.system.units`), applied before the transformation unless
  ``suppressUnitConversion="true"``;
* a connector's unit is the unit the SSD speaks in; values cross the FMU boundary in the FMU
  variable's unit, converted when the two differ (the dimensions must agree);
* parameter bindings (``.ssv`` files or inline parameter sets) on components and on the system
  (``component.variable`` names), with values converted from their unit to the FMU variable's;
* the default experiment, with the communication step from the Open Simulation Platform's
  ``osp:FixedStepAlgorithm`` annotation (which libcosim reads too).
* the system's own connectors: outputs that name surface measurements
  (:data:`fmus.signals.MEASUREMENTS`: ``motor_current``, ``rotary_speed``...) and inputs of
  :data:`fmus.signals.INPUTS` (``supply_voltage``), each with one connection from or to a component
  variable (units and transformation as above, the signal's unit on the system side): drilltwin
  records the measurements through them and sends a value for an input's built-in name (a
  scenario's ``motor.v``) where the input goes, so a component replaced in the SSD needs its
  connections changed only. A signal the system does not declare is read or set by its built-in
  name (archives written before the system had connectors of its own).

Anything that names an element the archive or an FMU does not have is rejected with a one-line
:class:`InputError` naming it; stricter than SSP's "ignore unmatched parameters", on purpose: a
misspelt parameter in a training-set system must not pass silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from urllib.parse import unquote
from xml.etree import ElementTree as ET

from fmus.errors import InputError, a_or_an, close_names
from fmus.physics import ports
from fmus.physics.units import BASE

from orchestrator.cosim.fmu import FmuInfo, check_archive, extract_once, extraction_cache, file_sha256, load_fmu
from orchestrator.cosim.master import Connection, Output, SolverSettings
from .spec import Input, SystemSpec
from .ssp_format import (DRILLTWIN_ANNOTATION, FLOAT_TAGS, INTEGER_TAGS, NS, OSP_ANNOTATION, SSD_NAME,
                         SYSTEM_SIGNALS, TYPE_TAGS, check_version, fmu_unit_definitions, schema_error, settable,
                         system_signal, variable_unit)
from .units import Unit, conversion, resolve


def _compose(*maps: tuple[float, float]) -> tuple[float, float]:
    """The affine map applying ``maps`` left to right."""
    factor, offset = 1.0, 0.0
    for f, o in maps:
        factor, offset = f * factor, f * offset + o
    return factor, offset


def _extract(path: Path) -> Path:
    """Check the archive and extract it once per content hash under ``extraction_cache("SSP")``."""
    with check_archive(path, "SSP") as z:
        if SSD_NAME not in z.namelist():
            raise InputError(f"{path}: not a valid SSP (no {SSD_NAME} at the archive root)")
        return extract_once(z, path, extraction_cache("SSP") / file_sha256(path)[:20], "SSP")


def _inside(folder: Path, reference: str, what: str, ssp: Path) -> Path:
    """The file an archive-relative reference names; it must stay inside the extraction folder."""
    ref = unquote(reference[len("file:"):] if reference.startswith("file:") else reference)
    pure = PurePosixPath(ref.replace("\\", "/"))
    if "://" in reference or pure.is_absolute() or ".." in pure.parts:
        raise InputError(f"{ssp}: {what}: source {reference!r} is not a path inside the archive")
    target = folder / pure
    if not target.is_file():
        raise InputError(f"{ssp}: {what}: source {reference!r} is missing from the archive")
    return target


def _parse(file: Path, what: str, ssp: Path) -> ET.Element:
    try:
        return ET.parse(file).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{ssp}: {what}: not well-formed XML ({exc})") from None


def _schema_check(root_file: Path, schema: str, ssp: Path, what: str, version: str = "1.0") -> None:
    error = schema_error(root_file.read_bytes(), schema, version)
    if error:
        raise InputError(f"{ssp}: {what} does not validate against the SSP {version} schema: {error}")


def _units(element: ET.Element | None, tag: str) -> dict:
    out = {}
    if element is None:
        return out
    for u in element.findall(f"{tag}/ssc:Unit", NS):
        b = u.find("ssc:BaseUnit", NS)
        b = b.attrib if b is not None else {}
        out[u.get("name")] = Unit(u.get("name"), tuple(int(b.get(k, 0)) for k in BASE),
                                  float(b.get("factor", 1.0)), float(b.get("offset", 0.0)))
    return out


@dataclass
class _Component:
    name: str
    info: FmuInfo
    connectors: dict  # name -> (kind, unit or None)
    units: list  # the unit definitions in force for this component: [(who, {name: Unit})]

    def unit(self, name: str, where: str, more=()) -> Unit:
        return resolve(name, [*self.units, *more], where)

    def fmu_unit(self, var: str) -> str | None:
        return variable_unit(self.info.variables[var])

    def boundary(self, var: str, unit: str | None, where: str, to_fmu: bool) -> tuple[float, float]:
        """The map between the FMU variable's unit and ``unit`` (to the FMU when ``to_fmu``)."""
        fmu = self.fmu_unit(var)
        if unit is None or fmu is None or unit == fmu:
            return 1.0, 0.0
        a, b = self.unit(unit, where), self.unit(fmu, where)
        m = conversion(a, b) if to_fmu else conversion(b, a)
        if m is None:
            raise InputError(f"{where}: unit {unit!r} is incompatible with the FMU variable's unit {fmu!r}")
        return m


def _component(el: ET.Element, folder: Path, ssp: Path, ssd_units: dict) -> _Component:
    name = el.get("name")
    source = el.get("source")
    what = f"component {name!r}"
    fmu_type = el.get("type", "application/x-fmu-sharedlibrary")
    if fmu_type != "application/x-fmu-sharedlibrary":
        raise InputError(f"{ssp}: {what}: type {fmu_type!r} is not supported (FMUs only)")
    fmu = _inside(folder, source, what, ssp)
    try:
        info = load_fmu(fmu)
    except InputError as exc:  # name the user's archive and the entry, not the extraction folder
        raise InputError(f"{ssp}: {what}: {str(exc).replace(str(fmu), source)}") from None
    comp = _Component(name, info, {}, [(f"{ssp.name}'s {SSD_NAME}", ssd_units), *fmu_unit_definitions(info)])
    variables = info.variables
    for c in el.findall("ssd:Connectors/ssd:Connector", NS):
        cname, kind = c.get("name"), c.get("kind")
        where = f"{ssp}: {what}, connector {cname!r}"
        if cname not in variables:
            raise InputError(f"{where}: the FMU {Path(source).name} has no such variable{close_names(cname, variables)}")
        v = variables[cname]
        if kind in ("input", "output") and v.causality != kind:
            raise InputError(f"{where}: declared {kind} but the FMU's variable is {a_or_an(v.causality)}")
        real = _float_type(c)
        unit = real.get("unit") if real is not None else None
        if unit is not None:
            comp.boundary(cname, unit, where, to_fmu=True)  # checks the dimensions agree
        comp.connectors[cname] = (kind, unit)
    return comp


def _parameter_values(binding_parent: ET.Element, folder: Path, ssp: Path, what: str, version: str) -> list:
    """[(name, type, value text, unit or None, units of that set)] of every binding, in order."""
    out = []
    for b in binding_parent.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        btype = b.get("type", "application/x-ssp-parameter-set")
        if btype != "application/x-ssp-parameter-set":
            raise InputError(f"{ssp}: {what}: parameter binding type {btype!r} is not supported")
        if b.find("ssd:ParameterMapping", NS) is not None:
            raise InputError(f"{ssp}: {what}: parameter mappings (.ssm) are not supported")
        if b.get("source"):
            file = _inside(folder, b.get("source"), f"{what}, parameter binding", ssp)
            _schema_check(file, "SystemStructureParameterValues.xsd", ssp, b.get("source"), version)
            sets = [_parse(file, b.get("source"), ssp)]
        else:
            sets = b.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
        prefix = b.get("prefix", "")
        for pset in sets:
            set_units = _units(pset, "ssv:Units")
            for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
                for typed in p:
                    tag = typed.tag.split("}")[1]
                    if tag in TYPE_TAGS:
                        out.append((prefix + p.get("name"), tag, typed.get("value"), typed.get("unit"), set_units))
                        break
    return out


def _value(comp: _Component, name: str, tag: str, text: str, unit: str | None, set_units: dict, where: str):
    v = comp.info.variables.get(name)
    if v is None:
        raise InputError(f"{where}: the FMU has no variable {name!r}{close_names(name, comp.info.variables)}")
    if not settable(v):
        raise InputError(f"{where}: {name!r} is a {v.causality} variable; a parameter set cannot give it a value")
    try:
        if tag in FLOAT_TAGS:
            value = float(text)
            if unit:
                fmu = variable_unit(v)
                if fmu and fmu != unit:
                    more = [("its parameter set", set_units)]
                    m = conversion(comp.unit(unit, where, more), comp.unit(fmu, where, more))
                    if m is None:
                        raise InputError(f"{where}: {name} = {text} {unit} cannot be converted to the FMU's unit {fmu!r}")
                    value = m[0] * value + m[1]
            if not math.isfinite(value):
                raise ValueError(text)
            return value
        if tag in INTEGER_TAGS or tag == "Enumeration":
            return int(text)
        if tag == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError(text)
            return text in ("true", "1")
        return text
    except InputError:  # (an InputError is a ValueError: not a malformed number)
        raise
    except ValueError:
        raise InputError(f"{where}: {name} = {text!r} is not a valid {tag}") from None


def _settings(root: ET.Element) -> tuple[SolverSettings, float | None]:
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is None:
        return SolverSettings(), None
    kwargs = {"start_time": float(exp.get("startTime", 0.0))}
    for a in exp.findall("ssd:Annotations/ssc:Annotation", NS):
        if a.get("type") == OSP_ANNOTATION:
            fixed = a.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
            if fixed is not None and fixed.get("baseStepSize"):
                kwargs["step_size"] = float(fixed.get("baseStepSize"))
        elif a.get("type") == DRILLTWIN_ANNOTATION:
            master = a.find("dt:Master", NS)
            if master is not None:
                if master.get("method"):
                    kwargs["method"] = master.get("method")
                if master.get("outputInterval"):
                    kwargs["output_interval"] = float(master.get("outputInterval"))
    stop = exp.get("stopTime")
    return SolverSettings(**kwargs), float(stop) if stop is not None else None


def _aliases(root: ET.Element, comps: dict, ssp: Path) -> dict:
    """Our contract names on vendor components (``dt:Alias`` in the drilltwin annotation), checked
    against the components and their FMUs' variables."""
    from .vendor import Linear

    out: dict = {}
    for a in root.findall(f"ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='{DRILLTWIN_ANNOTATION}']"
                          "/dt:Master/dt:Alias", NS):
        comp, name, vendor = a.get("component"), a.get("name"), a.get("vendor")
        where = f"{ssp}: alias {comp}.{name}"
        if comp not in comps:
            raise InputError(f"{where}: no component {comp!r}{close_names(comp or '', comps)}")
        if not name or vendor not in comps[comp].info.variables:
            raise InputError(f"{where}: {comps[comp].info.path.name} has no variable {vendor!r}")
        try:
            factor, offset = float(a.get("factor", 1.0)), float(a.get("offset", 0.0))
        except ValueError:
            raise InputError(f"{where}: factor and offset must be numbers") from None
        if not (math.isfinite(factor) and math.isfinite(offset)) or factor == 0.0:
            raise InputError(f"{where}: factor must be finite and non-zero and offset finite")
        out.setdefault(comp, {})[name] = Linear(vendor, factor, offset)
    return out


class _System(_Component):
    """The SSD system's own connectors as ends of connections, seen from inside the system: an
    output connector takes a value in (kind "input") and an input connector gives one (kind
    "output"), in the connector's unit, which converts to the signal's unit as a component's
    connector does to its FMU variable's."""

    def fmu_unit(self, var: str) -> str | None:
        kind = "output" if self.connectors[var][0] == "input" else "input"
        return SYSTEM_SIGNALS[kind][var].unit


def _float_type(connector: ET.Element) -> ET.Element | None:
    """The connector's floating-point type element: ssc:Real in SSP 1.0, ssc:Float64 or Float32 in 2.0."""
    return next((t for t in connector if t.tag.startswith(f"{{{NS['ssc']}}}") and t.tag.split("}")[1] in FLOAT_TAGS),
                None)


def _system_connectors(system: ET.Element, ssp: Path, ssd_units: dict) -> _System:
    """The system's own connectors: each must be a system input or output drilltwin knows, in a
    unit of its signal's dimension."""
    out = _System(system.get("name"), None, {}, [(f"{ssp.name}'s {SSD_NAME}", ssd_units)])
    for c in system.findall("ssd:Connectors/ssd:Connector", NS):
        name, kind = c.get("name"), c.get("kind")
        where = f"{ssp}: system connector {name!r}"
        if kind not in SYSTEM_SIGNALS:
            raise InputError(f"{where}: kind {kind!r} is not supported (the system's own connectors are its "
                             "inputs and outputs)")
        system_signal(name, kind, f"{ssp}: system connector")
        real = _float_type(c)
        unit = real.get("unit") if real is not None else None
        out.connectors[name] = ("input" if kind == "output" else "output", unit)
        if unit is not None:
            out.boundary(name, unit, where, to_fmu=True)  # checks the dimensions agree
    return out


def _connection(c: ET.Element, comps: dict, system: _System, ssp: Path) -> Connection | tuple:
    """A connection between components, or (kind, name, Input or Output) for one from a system
    input or into a system output."""
    ends = []
    for side in ("start", "end"):
        elem, conn = c.get(f"{side}Element"), c.get(f"{side}Connector")
        ends.append((elem, conn))
    label = " -> ".join(f"{e}.{n}" if e else n for e, n in ends)
    where = f"{ssp}: connection {label}"
    comps = {**comps, None: system}
    for elem, conn in ends:
        if elem not in comps:
            raise InputError(f"{where}: no component {elem!r}{close_names(elem, [k for k in comps if k])}")
        if conn not in comps[elem].connectors:
            owner = "the system" if elem is None else f"component {elem!r}"
            raise InputError(f"{where}: {owner} has no connector {conn!r}{close_names(conn, comps[elem].connectors)}"
                             f"{_optional_hint(elem, conn)}")
    kinds = [comps[e].connectors[n][0] for e, n in ends]
    if sorted(kinds) != ["input", "output"] or ends[0][0] is None and ends[1][0] is None:
        raise InputError(f"{where}: must join an output to an input, not {kinds[0]} to {kinds[1]}")
    (src_el, src_var), (dst_el, dst_var) = ends if kinds[0] == "output" else ends[::-1]
    src, dst = comps[src_el], comps[dst_el]
    src_unit = src.connectors[src_var][1] or src.fmu_unit(src_var)
    dst_unit = dst.connectors[dst_var][1] or dst.fmu_unit(dst_var)
    t = c.find("ssc:LinearTransformation", NS)
    transform = (float(t.get("factor", 1.0)), float(t.get("offset", 0.0))) if t is not None else None
    for other in ("ssc:BooleanMappingTransformation", "ssc:IntegerMappingTransformation",
                  "ssc:EnumerationMappingTransformation"):
        if c.find(other, NS) is not None:
            raise InputError(f"{where}: {other.split(':')[1]} is not supported")
    between = (1.0, 0.0)
    suppress = c.get("suppressUnitConversion", "false") in ("true", "1")
    if not suppress and src_unit and dst_unit and src_unit != dst_unit:
        m = conversion(src.unit(src_unit, where), dst.unit(dst_unit, where))
        if m is not None:
            between = m
        elif transform is None:
            raise InputError(f"{where}: units {src_unit!r} and {dst_unit!r} are incompatible "
                             "and no LinearTransformation is given")
        # incompatible units with a transformation: the transformation is the whole mapping
    factor, offset = _compose(
        src.boundary(src_var, src.connectors[src_var][1], where, to_fmu=False),
        between,
        transform or (1.0, 0.0),
        dst.boundary(dst_var, dst.connectors[dst_var][1], where, to_fmu=True),
    )
    if src_el is None:
        return "input", src_var, Input(dst_el, dst_var, factor, offset)
    if dst_el is None:
        return "output", dst_var, Output(src_el, src_var, factor, offset)
    return Connection(src_el, src_var, dst_el, dst_var, factor, offset)


def _optional_hint(elem: str | None, conn: str) -> str:
    """Why a connection may name a connector the component lacks: an optional port of our
    contract (the coupling's expansion into the motor), which a vendor FMU need not have."""
    for contract in ports.COMPONENTS:
        if contract.instance == elem and conn in {p.name for p in contract.ports if p.optional}:
            return (f" ({conn!r} is an optional port of the built-in {elem}: remove the connection if the "
                    "FMU does not take it)")
    return ""


def read_ssp(path) -> SystemSpec:
    """Read an SSP 1.0 or 2.0 archive into a :class:`SystemSpec` (FMUs under the extraction folder).

    Raises
    ------
    InputError
        The archive is not a zip, has an entry escaping the extraction folder, has no SSD, does
        not validate, names a component source, connector or variable that does not exist, or
        connects incompatible units without a transformation: one line naming the element.
    """
    path = Path(path)
    folder = _extract(path)
    ssd_file = folder / SSD_NAME
    root = _parse(ssd_file, SSD_NAME, path)
    version = check_version(root.get("version"), f"{path}: {SSD_NAME}: SSP version")
    _schema_check(ssd_file, "SystemStructureDescription.xsd", path, SSD_NAME, version)
    ssd_units = _units(root, "ssd:Units")
    system = root.find("ssd:System", NS)
    elements = system.find("ssd:Elements", NS)
    comps, comp_elements = {}, {}
    for el in list(elements) if elements is not None else []:
        kind = el.tag.split("}")[1]
        if kind != "Component":
            raise InputError(f"{path}: {kind} {el.get('name')!r}: nested systems and signal dictionaries are not supported")
        comps[el.get("name")] = _component(el, folder, path, ssd_units)
        comp_elements[el.get("name")] = el
    if not comps:
        raise InputError(f"{path}: the system has no components")
    own = _system_connectors(system, path, ssd_units)
    connections, ends = [], {"input": {}, "output": {}}
    for c in system.findall("ssd:Connections/ssd:Connection", NS):
        joined = _connection(c, comps, own, path)
        if isinstance(joined, Connection):
            connections.append(joined)
            continue
        kind, name, end = joined
        if name in ends[kind]:
            raise InputError(f"{path}: system {kind} {name!r} has more than one connection "
                             "(drilltwin reads one component variable for each)")
        ends[kind][name] = end
    for name, (side, _) in own.connectors.items():
        kind = "output" if side == "input" else "input"
        if name not in ends[kind]:
            raise InputError(f"{path}: system {kind} {name!r} is connected to no component")
    values = {name: {} for name in comps}
    for name, comp in comps.items():
        for pname, tag, text, unit, set_units in _parameter_values(comp_elements[name], folder, path,
                                                                   f"component {name!r}", version):
            values[name][pname] = _value(comp, pname, tag, text, unit, set_units, f"{path}: component {name!r}")
    # System-level bindings take precedence (SSP 1.0) and name variables as component.variable.
    for pname, tag, text, unit, set_units in _parameter_values(system, folder, path, "system", version):
        comp_name, _, var = pname.partition(".")
        if comp_name not in comps or not var:
            raise InputError(f"{path}: system parameter {pname!r} names no component{close_names(comp_name, comps)}")
        values[comp_name][var] = _value(comps[comp_name], var, tag, text, unit, set_units, f"{path}: system parameter")
    settings, stop = _settings(root)
    return SystemSpec(
        components={name: c.info.path for name, c in comps.items()},
        connections=tuple(connections),
        values={k: v for k, v in values.items() if v},
        settings=settings,
        stop_time=stop if stop is not None else SystemSpec.__dataclass_fields__["stop_time"].default,
        aliases=_aliases(root, comps, path),
        outputs=ends["output"],
        inputs=ends["input"],
    )


def load_system(path=None) -> SystemSpec:
    """The system to simulate: the built-in one (``path`` None) or the SSP archive at ``path``."""
    if path is None:
        from .spec import builtin_system

        return builtin_system()
    return read_ssp(path)
