"""Writing the system as an SSP archive: :func:`export_ssp` of a :class:`SystemSpec`, and SSP parameter sets.

SSP 1.0 is written by default (libcosim and fmpy read only 1.0); ``version="2.0"`` writes SSP 2.0,
whose connectors and parameters carry FMI 3.0's types (``ssc:Float64``, ``ssv:Int32``, ...).  The
archive is validated against the schemas before it replaces anything (:mod:`orchestrator.system.ssp_format`);
:mod:`orchestrator.system.ssp_read` reads it back.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import replace
from pathlib import Path
from xml.etree import ElementTree as ET

from fmus.errors import InputError, a_or_an, close_names
from fmus.physics.units import BASE

from orchestrator.cosim.fmu import FmuInfo, file_sha256, load_fmu
from .spec import SystemSpec
from .ssp_format import (DRILLTWIN_ANNOTATION, FLOAT_TAGS, INTEGER_TAGS, NS, OSP_ANNOTATION, SSD_NAME, TYPE_TAGS,
                         check_version, fmu_unit_definitions, schema_error, settable, system_signal, variable_unit)
from .units import resolve

SYSTEM_NAME = "DrillTwin"


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def _num(x: float) -> str:
    """Shortest text that reads back as the same double."""
    return repr(float(x))


def _type_tag(vtype: str, version: str) -> str:
    """The SSP type element of an FMI 2.0 or 3.0 variable type: SSP 1.0 has FMI 2.0's types, SSP 2.0
    FMI 3.0's (an FMI 2.0 Real is a Float64, an Integer an Int32)."""
    if version == "1.0":
        if vtype in FLOAT_TAGS:
            return "Real"
        if vtype in INTEGER_TAGS or vtype == "Enumeration":
            return "Integer"
        return vtype if vtype == "Boolean" else "String"
    if vtype in TYPE_TAGS and vtype not in ("Real", "Integer", "Enumeration"):
        return vtype
    return {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int64"}.get(vtype, "String")


def _type_element(parent: ET.Element, prefix: str, vtype: str, value=None, unit: str | None = None,
                  version: str = "1.0"):
    tag = _type_tag(vtype, version)
    attrib = {}
    if value is not None:
        if tag in FLOAT_TAGS:
            attrib["value"] = _num(value)
        elif tag in INTEGER_TAGS:
            attrib["value"] = str(int(float(value)))
        elif tag == "Boolean":
            attrib["value"] = "true" if str(value).lower() in ("1", "true", "1.0") else "false"
        else:
            attrib["value"] = str(value)
    if tag in FLOAT_TAGS and unit:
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


def _parameter_set(comp: str, info: FmuInfo, values: dict, version: str = "1.0") -> tuple[bytes, dict]:
    """The component's .ssv: every settable parameter at its start value, ``values`` over them."""
    variables = info.variables
    for name in values:
        if name not in variables:
            info.vr(name)  # raises, with close names
    chosen = {v.name: v.start for v in info.model_description.modelVariables
              if v.causality == "parameter" and settable(v) and v.start is not None}
    chosen.update(values)
    fmu_units = fmu_unit_definitions(info)
    used = {}
    root = ET.Element(_q("ssv:ParameterSet"), version=version, name=f"{comp}.parameters")
    params = ET.SubElement(root, _q("ssv:Parameters"))
    for name, value in chosen.items():
        v = variables[name]
        if not settable(v):
            raise InputError(f"{comp}.{name} is {a_or_an(v.causality)} {v.variability or ''} variable: a parameter set cannot give it a value")
        p = ET.SubElement(params, _q("ssv:Parameter"), name=name)
        unit = variable_unit(v) if v.type in FLOAT_TAGS else None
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
            if not settable(v):
                raise InputError(f"{comp}.{var} is {a_or_an(v.causality)} {v.variability or ''} variable: a parameter set cannot give it a value")
            p = ET.SubElement(params, _q("ssv:Parameter"), name=f"{comp}.{var}")
            unit = variable_unit(v) if v.type in FLOAT_TAGS else None
            if unit:
                used[unit] = resolve(unit, fmu_unit_definitions(info), f"{comp}.{var}")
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


def system_structure(spec: SystemSpec, fmu_sources: dict, system_connectors: bool = True,
                     version: str = "1.0") -> tuple[bytes, dict]:
    """The SSD of ``spec`` and its parameter sets {archive path: bytes}, in SSP ``version``.

    ``fmu_sources`` maps each component to its FMU's path inside the archive; ``system_connectors``
    False leaves out the system's own connectors and their connections (see :func:`export_ssp`).
    """
    check_version(version, "SSP version")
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
        system_signal(name, kind, "system connector")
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
            signal = system_signal(name, kind, "system connector")
            c = ET.SubElement(connectors, _q("ssd:Connector"), name=name, kind=kind, description=signal.description)
            used_units[signal.unit] = resolve(signal.unit, (), f"system {kind} {name!r}")
            _type_element(c, "ssc", "Real", unit=signal.unit, version=version)
    elements = ET.SubElement(system, _q("ssd:Elements"))
    for comp, info in infos.items():
        md = info.model_description
        fmu_units = fmu_unit_definitions(info)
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
                unit = variable_unit(v) if v.type in FLOAT_TAGS else None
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
        unit = system_signal(name, kind, "system connector").unit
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


def validate_archive(path: Path, version: str = "1.0") -> None:
    """Validate the SSD and its parameter sets against the SSP ``version`` schemas (1.0: with
    fmpy's reader)."""
    if version == "2.0":
        with zipfile.ZipFile(path) as z:
            for name in z.namelist():
                if name == SSD_NAME or name.endswith(".ssv"):
                    schema = "SystemStructureDescription.xsd" if name == SSD_NAME else "SystemStructureParameterValues.xsd"
                    error = schema_error(z.read(name), schema, version)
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
    check_version(version, "SSP version")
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
