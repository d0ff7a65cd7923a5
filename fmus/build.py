"""Build the three FMUs with pythonfmu and make their modelDescription.xml complete.

pythonfmu writes no units, no InitialUnknowns and no output dependencies (so importers would see
false algebraic loops); :func:`complete_model_description` adds them from the port tables.
The physics package travels inside each FMU's resources under a name that carries its content
hash, so FMUs of different drilltwin versions loaded in one process never share modules.

pythonfmu reports every Python exception as fmi2Fatal; our errors (a bad parameter, a diverged run)
are one instance's, fmi2Error. :func:`compile_status_shim` builds a small C library
(``status_shim.c``) that goes in front of pythonfmu's in ``binaries/linux64`` (:func:`replace_library`) and says so.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmus.errors import InputError
from fmus.physics import ports, units
from fmus.physics.contract import Component
from fmus.physics.requirements import requirements_txt

log = logging.getLogger(__name__)

HERE = Path(__file__).parent
PHYSICS_DIR = HERE / "physics"
WRAPPERS = {
    "Motor": HERE / "wrappers" / "drilltwin_motor.py",
    "FlexibleCoupling": HERE / "wrappers" / "drilltwin_coupling.py",
    "Drillstring": HERE / "wrappers" / "drilltwin_drillstring.py",
}
SHIM_SOURCE = HERE / "status_shim.c"
#: The name pythonfmu's export library is stored under beside the shim (status_shim.c loads it).
PYTHONFMU_LIBRARY = "libpythonfmu-export.so"
COMPONENTS = {c.model_identifier: c for c in ports.COMPONENTS}
#: Physics modules that stay out of the FMUs: the continuous-rod theory checks the lumped model in
#: the tests and needs scipy, which no FMU declares.
NOT_BUNDLED = {"rod_theory.py"}


def physics_hash() -> str:
    """Content hash of the physics sources and FMU templates (8 hex digits)."""
    h = hashlib.sha256()
    bundled = sorted(f for f in PHYSICS_DIR.glob("*.py") if f.name not in NOT_BUNDLED)
    for f in bundled + sorted(WRAPPERS.values()) + [SHIM_SOURCE]:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:8]


def bundle_name() -> str:
    return f"drilltwin_physics_{physics_hash()}"


def build_fmus(out_dir: Path, names: tuple[str, ...] = tuple(WRAPPERS)) -> dict[str, Path]:
    """Build the named FMUs into ``out_dir``; returns {model identifier: path}.

    The build runs in a fresh interpreter: a process that has loaded a pythonfmu FMU imports that
    FMU's embedded copy of pythonfmu (which has no binaries to package), and pythonfmu's builder
    imports the FMU scripts it packages. The status shim is then compiled and installed in each
    (or, without gcc or the FMI headers, pythonfmu's library kept, with one warning).
    """
    check_names(names)
    built = build_in_fresh_interpreter("fmus.build", out_dir, names, "the FMUs")
    with tempfile.TemporaryDirectory(prefix="drilltwin_shim_") as tmp:
        shim = compile_status_shim(Path(tmp))
        if shim is not None:
            for name, fmu in built.items():
                replace_library(fmu, shim, f"binaries/linux64/{name}.so", PYTHONFMU_LIBRARY)
    return built


def check_names(names) -> None:
    """Every name is a known FMU, else an InputError."""
    for name in names:
        if name not in WRAPPERS:
            raise InputError(f"unknown FMU {name!r}; known: {', '.join(WRAPPERS)}")


def build_in_fresh_interpreter(module: str, out_dir: Path, names: tuple[str, ...], what: str) -> dict[str, Path]:
    """Run ``python -m module OUT_DIR NAMES...`` and return {model identifier: its FMU in out_dir}."""
    out_dir = Path(out_dir)
    done = subprocess.run([sys.executable, "-m", module, str(out_dir), *names], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"building {what} failed:\n{done.stderr[-3000:]}")
    return {name: out_dir / f"{name}.fmu" for name in names}


def stage_physics(stage: Path, bundle: str, leave_out: frozenset = frozenset()) -> Path:
    """Copy the bundled physics modules (not :data:`NOT_BUNDLED`, not ``leave_out``) into the package
    ``stage/bundle``, with the requirements file beside it; returns the package folder."""
    pkg = stage / bundle
    pkg.mkdir()
    for f in PHYSICS_DIR.glob("*.py"):
        if f.name not in NOT_BUNDLED | leave_out:
            shutil.copy2(f, pkg / f.name)
    (stage / "requirements.txt").write_text(requirements_txt())
    return pkg


def c_toolchain(version: int, consequence: str) -> tuple[str, Path] | None:
    """gcc (or ``$CC``) and fmpy's FMI ``version`` headers, or None after one warning that names
    what is missing and ``consequence`` (what the FMUs lose without their shim)."""
    compiler = shutil.which(os.environ.get("CC", "gcc"))
    headers = fmi_headers(version)
    missing = None
    if not (sys.platform.startswith("linux") and sys.maxsize > 2**32):
        missing = "the build host is not 64-bit Linux"
    elif compiler is None:
        missing = f"no C compiler ({os.environ.get('CC', 'gcc')}) is installed"
    elif headers is None:
        missing = f"fmpy ships no FMI {version}.0 headers (c-code/fmi{version}Functions.h)"
    if missing:
        log.warning("%s: %s", missing, consequence)
        return None
    return compiler, headers


def compile_c(cmd: list[str], what: str) -> None:
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"compiling {what} failed ({' '.join(cmd)}):\n{done.stderr}")


def replace_library(fmu: Path, shim: Path, library: str, stored_name: str) -> None:
    """Make ``shim`` the FMU's binary ``library`` (an archive path), with the original stored beside
    it under ``stored_name``, which the shim loads."""
    with zipfile.ZipFile(fmu) as z:
        entries = [(i, z.read(i.filename)) for i in z.infolist()]
    tmp = fmu.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in entries:
            if info.filename == library:
                z.writestr(f"{library.rpartition('/')[0]}/{stored_name}", data)
                data = shim.read_bytes()
            z.writestr(info, data, zipfile.ZIP_DEFLATED)
    tmp.replace(fmu)


def read_model_description(fmu: Path) -> tuple[ET.Element, dict[str, bytes]]:
    """The FMU's modelDescription.xml, parsed, and its other entries {name: bytes}."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        entries = {i.filename: z.read(i.filename) for i in z.infolist() if i.filename != "modelDescription.xml"}
    return root, entries


def write_fmu(dest: Path, root: ET.Element, entries: dict[str, bytes]) -> None:
    """Write ``root`` as modelDescription.xml and ``entries`` into ``dest``, replacing it whole."""
    ET.indent(root)
    xml = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    tmp = dest.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        for name, data in entries.items():
            z.writestr(name, data)
    tmp.replace(dest)


def fmi_headers(version: int) -> Path | None:
    """The folder of the FMI ``version`` (2 or 3) headers that fmpy ships
    (``c-code/fmi2Functions.h``, ``fmi3Functions.h``), or None."""
    try:
        import fmpy
    except ImportError:
        return None
    folder = Path(fmpy.__file__).parent / "c-code"
    return folder if (folder / f"fmi{version}Functions.h").exists() else None


def compile_status_shim(out_dir: Path) -> Path | None:
    """Compile ``status_shim.c`` into ``out_dir`` with gcc (or ``$CC``) against fmpy's FMI 2.0
    headers. Without a compiler or the headers, or off 64-bit Linux, returns None after one
    warning: the FMUs then keep pythonfmu's library and report errors as fmi2Fatal."""
    toolchain = c_toolchain(2, "the FMUs keep pythonfmu's library as it is, so a bad parameter or a diverged "
                               "run returns fmi2Fatal instead of fmi2Error (see docs/fmus.md, 'Errors and the FMI "
                               "status')")
    if toolchain is None:
        return None
    compiler, headers = toolchain
    shim = Path(out_dir) / "status_shim.so"
    compile_c([compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-fvisibility=hidden", "-Wall", "-Wextra",
               f"-I{headers}", str(SHIM_SOURCE), "-o", str(shim), "-ldl", "-pthread"], "the FMI status shim")
    return shim


def _build_here(out_dir: Path, names: tuple[str, ...]) -> dict[str, Path]:
    from pythonfmu.builder import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    bundle = bundle_name()
    built = {}
    with tempfile.TemporaryDirectory(prefix="drilltwin_fmu_") as tmp:
        stage = Path(tmp)
        pkg = stage_physics(stage, bundle)
        for name in names:
            script = stage / WRAPPERS[name].name
            script.write_text(WRAPPERS[name].read_text().replace("drilltwin_physics", bundle))
            fmu = FmuBuilder.build_FMU(
                script,
                dest=stage / "out",
                project_files=[pkg, stage / "requirements.txt"],
                needsExecutionTool="false",
                canGetAndSetFMUstate="true",
                canSerializeFMUstate="true",
                canHandleVariableCommunicationStepSize="true",
            )
            final = out_dir / f"{name}.fmu"
            complete_model_description(Path(fmu), COMPONENTS[name], final)
            built[name] = final
            log.debug("built %s", final)
    return built


def _unit_definitions(used: set[str]) -> ET.Element:
    defs = ET.Element("UnitDefinitions")
    for name in sorted(used):
        unit = ET.SubElement(defs, "Unit", name=name)
        exps = {b: e for b, e in zip(units.BASE, units.UNITS[name]) if e}
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in exps.items()})
    return defs


def complete_model_description(fmu: Path, comp: Component, dest: Path) -> None:
    """Rewrite ``fmu``'s modelDescription.xml into ``dest`` with units, structure, descriptions."""
    root, entries = read_model_description(fmu)
    unit_of = {p.name: p.unit for p in comp.parameters}
    unit_of.update({p.name: p.unit for p in comp.ports})
    cs = root.find("CoSimulation")
    cs.set("needsExecutionTool", "false")
    variables = root.find("ModelVariables")
    index = {}
    for k, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        index[name] = k
        real = sv.find("Real")
        if real is not None:
            real.set("unit", unit_of[name])
    used = {unit_of[sv.get("name")] for sv in variables.findall("ScalarVariable") if sv.find("Real") is not None}
    # UnitDefinitions go right after the root's attributes, before LogCategories (schema order).
    pos = list(root).index(cs) + 1
    root.insert(pos, _unit_definitions(used))
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outs = ET.SubElement(structure, "Outputs")
    init = ET.SubElement(structure, "InitialUnknowns")
    for port in comp.outputs:
        deps = " ".join(str(index[d]) for d in sorted(port.depends_on, key=lambda d: index[d]))
        attrib = {"index": str(index[port.name]), "dependencies": deps}
        if deps:
            attrib["dependenciesKind"] = " ".join("dependent" for _ in port.depends_on)
        ET.SubElement(outs, "Unknown", attrib)
        ET.SubElement(init, "Unknown", {"index": str(index[port.name])})
    write_fmu(dest, root, entries)


if __name__ == "__main__":
    _build_here(Path(sys.argv[1]), tuple(sys.argv[2:]) or tuple(WRAPPERS))
