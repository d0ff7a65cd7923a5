"""The system as an SSP archive: export a :class:`SystemSpec`, read any SSP back into one.

SSP 1.0 is written by default (libcosim and fmpy read only 1.0); ``version="2.0"`` writes SSP 2.0,
whose connectors and parameters carry FMI 3.0's types (``ssc:Float64``, ``ssv:Int32``, ...).
Both versions are read, with FMI 2.0 or FMI 3.0 FMUs inside, and validated against their schemas
(SSP 1.0: fmpy's copy; SSP 2.0: the copy in the ``pyssp-standard`` package).

An ``.ssp`` is a zip with ``SystemStructure.ssd`` at its root; the FMUs and one ``.ssv`` parameter
set per component live under ``resources/``. What is honoured on reading (SSP 1.0 and 2.0,
SystemStructure schemas):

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
import os
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path, PurePosixPath
from urllib.parse import unquote
from xml.etree import ElementTree as ET

from fmus.errors import InputError, a_or_an, close_names
from fmus.physics import ports
from fmus.physics.units import BASE
from fmus.signals import INPUTS, MEASUREMENTS, Signal

from orchestrator.cosim.fmu import FmuInfo, check_archive, extract_once, extraction_cache, file_sha256, load_fmu
from orchestrator.cosim.master import Connection, Output, SolverSettings
from .spec import Input, SystemSpec
from .units import Unit, conversion, fmu_definitions, resolve

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "dt": "https://drilltwin.org/SSP/Master",
}
# libcosim matches the literal prefixes (ssd:, ssc:, ssv:, osp:), so the writer must use these.
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

SSD_NAME = "SystemStructure.ssd"
#: The SSP versions read and written; the first is the default.
SSP_VERSIONS = ("1.0", "2.0")
#: Type elements that hold a floating-point value (the ones with a unit).
_FLOAT_TAGS = ("Real", "Float64", "Float32")
_INTEGER_TAGS = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
_TYPE_TAGS = _FLOAT_TAGS + _INTEGER_TAGS + ("Boolean", "String", "Enumeration")
OSP_ANNOTATION = "com.opensimulationplatform"
DRILLTWIN_ANNOTATION = "org.drilltwin.master"
SYSTEM_NAME = "DrillTwin"
#: The system's own connectors drilltwin knows, by kind: its inputs and the surface measurements.
SYSTEM_SIGNALS = {"input": {s.name: s for s in INPUTS}, "output": {s.name: s for s in MEASUREMENTS}}


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def _num(x: float) -> str:
    """Shortest text that reads back as the same double."""
    return repr(float(x))


# -- units --------------------------------------------------------------------------------------

def _compose(*maps: tuple[float, float]) -> tuple[float, float]:
    """The affine map applying ``maps`` left to right."""
    factor, offset = 1.0, 0.0
    for f, o in maps:
        factor, offset = f * factor, f * offset + o
    return factor, offset


# -- export -------------------------------------------------------------------------------------

def _variable_unit(v) -> str | None:
    if v.unit:
        return v.unit
    if v.declaredType is not None and getattr(v.declaredType, "unit", None):
        return v.declaredType.unit
    return None


def _settable(v) -> bool:
    """FMI 2.0 variables a parameter set may give a value (SSP 1.0, ParameterBinding)."""
    return v.causality == "input" or (
        v.causality == "parameter" and v.variability != "constant" and v.initial in (None, "exact", "approx"))


def _type_tag(vtype: str, version: str) -> str:
    """The SSP type element of an FMI 2.0 or 3.0 variable type: SSP 1.0 has FMI 2.0's types, SSP 2.0
    FMI 3.0's (an FMI 2.0 Real is a Float64, an Integer an Int32)."""
    if version == "1.0":
        if vtype in _FLOAT_TAGS:
            return "Real"
        if vtype in _INTEGER_TAGS or vtype == "Enumeration":
            return "Integer"
        return vtype if vtype == "Boolean" else "String"
    if vtype in _TYPE_TAGS and vtype not in ("Real", "Integer", "Enumeration"):
        return vtype
    return {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int64"}.get(vtype, "String")


def _type_element(parent: ET.Element, prefix: str, vtype: str, value=None, unit: str | None = None,
                  version: str = "1.0"):
    tag = _type_tag(vtype, version)
    attrib = {}
    if value is not None:
        if tag in _FLOAT_TAGS:
            attrib["value"] = _num(value)
        elif tag in _INTEGER_TAGS:
            attrib["value"] = str(int(float(value)))
        elif tag == "Boolean":
            attrib["value"] = "true" if str(value).lower() in ("1", "true", "1.0") else "false"
        else:
            attrib["value"] = str(value)
    if tag in _FLOAT_TAGS and unit:
        attrib["unit"] = unit
    return ET.SubElement(parent, _q(f"{prefix}:{tag}"), attrib)


def _units_element(parent: ET.Element, tag: str, used: dict) -> None:
    if not used:
        return
    units = ET.SubElement(parent, _q(tag))
    for name in sorted(used):
        u = used[name]
        el = ET.SubElement(units, _q("ssc:Unit"), name=name)
        attrib = {k: str(e) for k, e in zip(BASE, u.exponents) if e}
        if u.factor != 1.0:
            attrib["factor"] = _num(u.factor)
        if u.offset != 0.0:
            attrib["offset"] = _num(u.offset)
        ET.SubElement(el, _q("ssc:BaseUnit"), attrib)


def _fmu_units(info: FmuInfo) -> list:
    """The unit definitions of ``info``, as :func:`orchestrator.system.units.resolve` takes them."""
    return [(info.path.name, fmu_definitions(info.model_description))]


def _parameter_set(comp: str, info: FmuInfo, values: dict, version: str = "1.0") -> tuple[bytes, dict]:
    """The component's .ssv: every settable parameter at its start value, ``values`` over them."""
    variables = info.variables
    for name in values:
        if name not in variables:
            info.vr(name)  # raises, with close names
    chosen = {v.name: v.start for v in info.model_description.modelVariables
              if v.causality == "parameter" and _settable(v) and v.start is not None}
    chosen.update(values)
    fmu_units = _fmu_units(info)
    used = {}
    root = ET.Element(_q("ssv:ParameterSet"), version=version, name=f"{comp}.parameters")
    params = ET.SubElement(root, _q("ssv:Parameters"))
    for name, value in chosen.items():
        v = variables[name]
        if not _settable(v):
            raise InputError(f"{comp}.{name} is {a_or_an(v.causality)} {v.variability or ''} variable: a parameter set cannot give it a value")
        p = ET.SubElement(params, _q("ssv:Parameter"), name=name)
        unit = _variable_unit(v) if v.type in _FLOAT_TAGS else None
        if unit:
            used[unit] = resolve(unit, fmu_units, f"{comp}.{name}")
        _type_element(p, "ssv", v.type, value, unit, version)
    _units_element(root, "ssv:Units", used)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True), used


def parameter_set(spec: SystemSpec, values: dict, name: str = "parameters", version: str = "1.0") -> bytes:
    """An SSP parameter set (.ssv) giving ``values`` (``{component: {parameter: value}}``, our names:
    a system input's built-in name and a replaced component's contract names are converted onto the
    variables that play them) to ``spec``'s components, each named ``component.parameter`` as a
    parameter binding on the system addresses them; units from the FMUs."""
    converted = replace(spec, values={}).with_values(values).values
    used = {}
    root = ET.Element(_q("ssv:ParameterSet"), version=version, name=name)
    params = ET.SubElement(root, _q("ssv:Parameters"))
    for comp, vals in converted.items():
        if comp not in spec.components:
            raise InputError(f"no component {comp!r} in the system{close_names(comp, spec.components)}")
        info = load_fmu(spec.components[comp])
        for var, value in vals.items():
            if var not in info.variables:
                info.vr(var)  # raises, with close names
            v = info.variables[var]
            if not _settable(v):
                raise InputError(f"{comp}.{var} is {a_or_an(v.causality)} {v.variability or ''} variable: a parameter set cannot give it a value")
            p = ET.SubElement(params, _q("ssv:Parameter"), name=f"{comp}.{var}")
            unit = _variable_unit(v) if v.type in _FLOAT_TAGS else None
            if unit:
                used[unit] = resolve(unit, _fmu_units(info), f"{comp}.{var}")
            _type_element(p, "ssv", v.type, value, unit, version)
    _units_element(root, "ssv:Units", used)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _fmu_entries(spec: SystemSpec) -> dict:
    """Component -> archive path of its FMU; equal files stored once, clashing names disambiguated."""
    by_sha, names, entries = {}, set(), {}
    for comp, path in spec.components.items():
        path = Path(path)
        sha = file_sha256(path)
        if sha not in by_sha:
            name = path.name if path.name not in names else f"{comp}_{path.name}"
            names.add(name)
            by_sha[sha] = (f"resources/{name}", path)
        entries[comp] = by_sha[sha]
    return entries


def _system_signal(name: str, kind: str, what: str) -> Signal:
    """The system input or output (``kind``) ``name``: one of :data:`SYSTEM_SIGNALS`."""
    known = SYSTEM_SIGNALS[kind]
    if name not in known:
        raise InputError(f"{what} {name!r} is no system {kind} drilltwin knows{close_names(name, known)} "
                         f"(system {kind}s: {', '.join(known)})")
    return known[name]


def system_structure(spec: SystemSpec, fmu_sources: dict, system_connectors: bool = True,
                     version: str = "1.0") -> tuple[bytes, dict]:
    """The SSD of ``spec`` and its parameter sets {archive path: bytes}, in SSP ``version``.

    ``fmu_sources`` maps each component to its FMU's path inside the archive; ``system_connectors``
    False leaves out the system's own connectors and their connections (see :func:`export_ssp`).
    """
    _check_version(version, "SSP version")
    if not system_connectors:
        spec = replace(spec, outputs={}, inputs={})
    infos = {comp: load_fmu(path) for comp, path in spec.components.items()}
    connected = {(c.target, c.target_var) for c in spec.connections}
    connected |= {(i.component, i.variable) for i in spec.inputs.values()}
    for c in spec.connections:
        for comp, var in ((c.source, c.source_var), (c.target, c.target_var)):
            if comp not in infos:
                raise InputError(f"connection {c.source}.{c.source_var} -> {c.target}.{c.target_var}: no component {comp!r}")
            infos[comp].vr(var)
    unknown = set(spec.values) - set(infos)
    if unknown:
        raise InputError(f"values given for unknown component(s) {', '.join(sorted(unknown))}")
    own = [("input", name, i) for name, i in spec.inputs.items()] + [("output", name, o) for name, o in spec.outputs.items()]
    for kind, name, end in own:
        _system_signal(name, kind, "system connector")
        if end.component not in infos:
            raise InputError(f"system {kind} {name!r}: no component {end.component!r}")
        infos[end.component].vr(end.variable)

    used_units, ssv_files = {}, {}
    unit_of = {}
    root = ET.Element(_q("ssd:SystemStructureDescription"), version=version, name=SYSTEM_NAME,
                      generationTool="drilltwin")
    system = ET.SubElement(root, _q("ssd:System"), name=SYSTEM_NAME,
                           description="Motor + flexible coupling + drillstring co-simulation")
    # The supply voltage and the surface measurements are the system's own connectors: any SSP tool
    # sees them by name, and a component replaced in the SSD needs its connections changed only.
    if own:
        connectors = ET.SubElement(system, _q("ssd:Connectors"))
        for kind, name, _ in own:
            signal = _system_signal(name, kind, "system connector")
            c = ET.SubElement(connectors, _q("ssd:Connector"), name=name, kind=kind, description=signal.description)
            used_units[signal.unit] = resolve(signal.unit, (), f"system {kind} {name!r}")
            _type_element(c, "ssc", "Real", unit=signal.unit, version=version)
    elements = ET.SubElement(system, _q("ssd:Elements"))
    for comp, info in infos.items():
        md = info.model_description
        fmu_units = _fmu_units(info)
        el = ET.SubElement(elements, _q("ssd:Component"), name=comp, source=fmu_sources[comp],
                           type="application/x-fmu-sharedlibrary")
        if md.description:
            el.set("description", md.description)
        connectors = ET.SubElement(el, _q("ssd:Connectors"))
        # An unconnected input is no connector: importers such as fmpy's simulate_ssp set every
        # input connector from its connection each step (zero if none), which would override the
        # parameter set's value (the motor's supply voltage).
        for v in md.modelVariables:
            if v.causality == "output" or (v.causality == "input" and (comp, v.name) in connected):
                c = ET.SubElement(connectors, _q("ssd:Connector"), name=v.name, kind=v.causality)
                if v.description:
                    c.set("description", v.description)
                unit = _variable_unit(v) if v.type in _FLOAT_TAGS else None
                if unit:
                    used_units[unit] = resolve(unit, fmu_units, f"{comp}.{v.name}")
                    unit_of[(comp, v.name)] = unit
                _type_element(c, "ssc", v.type, unit=unit, version=version)
        ssv, ssv_units = _parameter_set(comp, info, spec.values.get(comp, {}), version)
        used_units.update(ssv_units)
        ssv_path = f"resources/{comp}.ssv"
        ssv_files[ssv_path] = ssv
        bindings = ET.SubElement(el, _q("ssd:ParameterBindings"))
        ET.SubElement(bindings, _q("ssd:ParameterBinding"), source=ssv_path,
                      type="application/x-ssp-parameter-set")
    # (attributes, start unit, end unit, factor, offset) of every connection
    ends = [({"startElement": c.source, "startConnector": c.source_var, "endElement": c.target,
              "endConnector": c.target_var}, unit_of.get((c.source, c.source_var)), unit_of.get((c.target, c.target_var)),
             c.factor, c.offset) for c in spec.connections]
    for kind, name, e in own:
        unit = _system_signal(name, kind, "system connector").unit
        if kind == "input":
            ends.append(({"startConnector": name, "endElement": e.component, "endConnector": e.variable},
                         unit, unit_of.get((e.component, e.variable)), e.factor, e.offset))
        else:
            ends.append(({"startElement": e.component, "startConnector": e.variable, "endConnector": name},
                         unit_of.get((e.component, e.variable)), unit, e.factor, e.offset))
    if ends:
        connections = ET.SubElement(system, _q("ssd:Connections"))
        for attrib, start_unit, end_unit, factor, offset in ends:
            units_differ = start_unit != end_unit
            if units_differ:
                # A Connection already holds the unit conversion: the transformation is all of it.
                attrib["suppressUnitConversion"] = "true"
            conn = ET.SubElement(connections, _q("ssd:Connection"), attrib)
            if factor != 1.0 or offset != 0.0 or units_differ:
                ET.SubElement(conn, _q("ssc:LinearTransformation"), factor=_num(factor), offset=_num(offset))
    _units_element(root, "ssd:Units", used_units)
    s = spec.settings
    experiment = ET.SubElement(root, _q("ssd:DefaultExperiment"), startTime=_num(s.start_time),
                               stopTime=_num(spec.stop_time))
    annotations = ET.SubElement(experiment, _q("ssd:Annotations"))
    osp = ET.SubElement(annotations, _q("ssc:Annotation"), type=OSP_ANNOTATION)
    algorithm = ET.SubElement(osp, _q("osp:Algorithm"))
    ET.SubElement(algorithm, _q("osp:FixedStepAlgorithm"), baseStepSize=_num(s.step_size))
    ours = ET.SubElement(annotations, _q("ssc:Annotation"), type=DRILLTWIN_ANNOTATION)
    master = ET.SubElement(ours, _q("dt:Master"), method=s.method)
    if s.output_interval is not None:
        master.set("outputInterval", _num(s.output_interval))
    # A component played by a vendor FMU keeps our contract's names (values, records) on reading
    # (inside dt:Master: an SSP annotation holds a single element).
    for comp, aliases in sorted(spec.aliases.items()):
        for name, a in sorted(aliases.items()):
            ET.SubElement(master, _q("dt:Alias"), component=comp, name=name, vendor=a.vendor,
                          factor=_num(a.factor), offset=_num(a.offset))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True), ssv_files


def _check_version(version: str | None, what: str) -> str:
    if version not in SSP_VERSIONS:
        raise InputError(f"{what} {version!r} is not supported (supported: {', '.join(SSP_VERSIONS)})")
    return version


def _schema_folder(version: str) -> Path:
    """The folder of the SSP ``version`` schemas: fmpy's for 1.0, pyssp-standard's for 2.0 (found
    without importing the package, which loads a unit library drilltwin does not use)."""
    import importlib.util

    if version == "1.0":
        import fmpy.ssp

        return Path(fmpy.ssp.__file__).parent / "schema"
    spec = importlib.util.find_spec("pyssp_standard")
    folder = Path(next(iter(spec.submodule_search_locations))) / "resources" / "ssp2" if spec else None
    if folder is None or not (folder / "SystemStructureDescription.xsd").is_file():
        raise InputError("the SSP 2.0 schemas come with the package pyssp-standard: pip install pyssp-standard")
    return folder


_SCHEMAS: dict = {}


def _validate(data: bytes, schema: str, version: str) -> str | None:
    """The first schema error of the XML document ``data`` against SSP ``version``'s ``schema``
    (the element and what is wrong with it, with its line), or None."""
    from lxml import etree

    key = (version, schema)
    if key not in _SCHEMAS:
        _SCHEMAS[key] = etree.XMLSchema(file=str(_schema_folder(version) / schema))
    checker = _SCHEMAS[key]
    try:
        tree = etree.fromstring(data)
    except etree.XMLSyntaxError as exc:
        return f"not well-formed XML ({exc})"
    if checker.validate(tree):
        return None
    e = checker.error_log[0]
    return f"line {e.line}: {e.message}"


def validate_archive(path: Path, version: str = "1.0") -> None:
    """Validate the SSD and its parameter sets against the SSP ``version`` schemas (1.0: with
    fmpy's reader)."""
    if version == "2.0":
        with zipfile.ZipFile(path) as z:
            for name in z.namelist():
                if name == SSD_NAME or name.endswith(".ssv"):
                    schema = "SystemStructureDescription.xsd" if name == SSD_NAME else "SystemStructureParameterValues.xsd"
                    error = _validate(z.read(name), schema, version)
                    if error:
                        raise InputError(f"{path}: {name} does not validate against the SSP 2.0 schema: {error}")
        return
    from fmpy.ssp.ssd import read_ssd

    try:
        read_ssd(str(path), validate=True)
    except Exception as exc:  # fmpy raises bare exceptions with the schema log
        lines = str(exc).splitlines()
        raise InputError(f"{path}: does not validate against the SSP 1.0 schemas: "
                         f"{' '.join(lines[1:2] or lines[:1])}") from None


def export_ssp(spec: SystemSpec, path, system_connectors: bool = True, version: str = "1.0") -> Path:
    """Write ``spec`` as an SSP ``version`` archive at ``path`` (atomically: temp file, validate, rename).

    The archive holds ``SystemStructure.ssd``, the FMUs and one parameter set per component
    (every settable parameter of the FMU at its start value, the spec's values over them). The
    supply voltage and the surface measurements are the system's own connectors (``spec.inputs``,
    ``spec.outputs``), connected to the component variables that play them; ``system_connectors``
    False leaves them out, for libcosim (as libcosimpy 0.0.6 ships it), whose SSP parser requires
    both ends of every connection to be components.
    """
    path = Path(path)
    _check_version(version, "SSP version")
    path.parent.mkdir(parents=True, exist_ok=True)
    entries = _fmu_entries(spec)
    ssd, ssv_files = system_structure(spec, {comp: arc for comp, (arc, _) in entries.items()},
                                      system_connectors, version)
    tmp = path.with_name(f".{path.name}.part{os.getpid()}")
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(SSD_NAME, ssd)
            for arc, data in ssv_files.items():
                z.writestr(arc, data)
            for arc, src in dict(entries.values()).items():
                z.write(src, arc)
        validate_archive(tmp, version)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


# -- read ---------------------------------------------------------------------------------------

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
    error = _validate(root_file.read_bytes(), schema, version)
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
        return _variable_unit(self.info.variables[var])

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
    comp = _Component(name, info, {}, [(f"{ssp.name}'s {SSD_NAME}", ssd_units), *_fmu_units(info)])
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
                    if tag in _TYPE_TAGS:
                        out.append((prefix + p.get("name"), tag, typed.get("value"), typed.get("unit"), set_units))
                        break
    return out


def _value(comp: _Component, name: str, tag: str, text: str, unit: str | None, set_units: dict, where: str):
    v = comp.info.variables.get(name)
    if v is None:
        raise InputError(f"{where}: the FMU has no variable {name!r}{close_names(name, comp.info.variables)}")
    if not _settable(v):
        raise InputError(f"{where}: {name!r} is a {v.causality} variable; a parameter set cannot give it a value")
    try:
        if tag in _FLOAT_TAGS:
            value = float(text)
            if unit:
                fmu = _variable_unit(v)
                if fmu and fmu != unit:
                    more = [("its parameter set", set_units)]
                    m = conversion(comp.unit(unit, where, more), comp.unit(fmu, where, more))
                    if m is None:
                        raise InputError(f"{where}: {name} = {text} {unit} cannot be converted to the FMU's unit {fmu!r}")
                    value = m[0] * value + m[1]
            if not math.isfinite(value):
                raise ValueError(text)
            return value
        if tag in _INTEGER_TAGS or tag == "Enumeration":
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
    return next((t for t in connector if t.tag.startswith(f"{{{NS['ssc']}}}") and t.tag.split("}")[1] in _FLOAT_TAGS),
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
        _system_signal(name, kind, f"{ssp}: system connector")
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
    version = _check_version(root.get("version"), f"{path}: {SSD_NAME}: SSP version")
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
