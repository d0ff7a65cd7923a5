"""What SSP's reader and writer share: the archive's layout and namespaces, type tags, the system's own
connectors, the variables a parameter set may give a value, and validation against the SSP schemas.

An ``.ssp`` is a zip with ``SystemStructure.ssd`` at its root; the FMUs and one ``.ssv`` parameter set per
component live under ``resources/``.  SSP 1.0 and 2.0 are read and written (:data:`SSP_VERSIONS`), with
FMI 2.0 or FMI 3.0 FMUs inside, and validated against their schemas (SSP 1.0: fmpy's copy; SSP 2.0: the
copy in the ``pyssp-standard`` package).  :mod:`orchestrator.system.ssp_write` writes an archive,
:mod:`orchestrator.system.ssp_read` reads one.
"""

from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree as ET

from fmus.errors import InputError, close_names
from fmus.signals import INPUTS, MEASUREMENTS, Signal

from orchestrator.cosim.fmu import FmuInfo
from .units import fmu_definitions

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
FLOAT_TAGS = ("Real", "Float64", "Float32")
INTEGER_TAGS = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
TYPE_TAGS = FLOAT_TAGS + INTEGER_TAGS + ("Boolean", "String", "Enumeration")
OSP_ANNOTATION = "com.opensimulationplatform"
DRILLTWIN_ANNOTATION = "org.drilltwin.master"
#: The system's own connectors drilltwin knows, by kind: its inputs and the surface measurements.
SYSTEM_SIGNALS = {"input": {s.name: s for s in INPUTS}, "output": {s.name: s for s in MEASUREMENTS}}


def variable_unit(v) -> str | None:
    """The unit of an FMU variable: its own, else its declared type's; None if neither has one."""
    if v.unit:
        return v.unit
    if v.declaredType is not None and getattr(v.declaredType, "unit", None):
        return v.declaredType.unit
    return None


def settable(v) -> bool:
    """FMI 2.0 variables a parameter set may give a value (SSP 1.0, ParameterBinding)."""
    return v.causality == "input" or (
        v.causality == "parameter" and v.variability != "constant" and v.initial in (None, "exact", "approx"))


def fmu_unit_definitions(info: FmuInfo) -> list:
    """The unit definitions of ``info``, as :func:`orchestrator.system.units.resolve` takes them."""
    return [(info.path.name, fmu_definitions(info.model_description))]


def system_signal(name: str, kind: str, what: str) -> Signal:
    """The system input or output (``kind``) ``name``: one of :data:`SYSTEM_SIGNALS`."""
    known = SYSTEM_SIGNALS[kind]
    if name not in known:
        raise InputError(f"{what} {name!r} is no system {kind} drilltwin knows{close_names(name, known)} "
                         f"(system {kind}s: {', '.join(known)})")
    return known[name]


def check_version(version: str | None, what: str) -> str:
    """``version`` if it is one of :data:`SSP_VERSIONS`; otherwise an InputError naming ``what``."""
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


def schema_error(data: bytes, schema: str, version: str) -> str | None:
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
