"""Build the three FMUs as FMI 3.0 co-simulation FMUs with pythonfmu3 (``fmus build --fmi-version 3.0``).

The same physics package and component classes as the FMI 2.0 build (:mod:`fmus.build`), on
:class:`fmus.physics.slave3.PhysicsSlave3`. pythonfmu3 writes no output dependencies (importers
would see false algebraic loops): :func:`add_output_dependencies` adds them from the port tables.

pythonfmu3's library crashes a non-Python importer's process at exit; :func:`install_exit_shim`
puts a small C library (``exit_shim3.c``, which says why) in front of it in
``binaries/x86_64-linux``.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmus.build import COMPONENTS, HERE, NOT_BUNDLED, PHYSICS_DIR, WRAPPERS, bundle_name, fmi_headers
from fmus.errors import InputError
from fmus.physics.ports import Component
from fmus.physics.requirements import requirements_txt

log = logging.getLogger(__name__)

EXIT_SHIM_SOURCE = HERE / "exit_shim3.c"
#: The name pythonfmu3's export library is stored under beside the shim (exit_shim3.c needs it).
PYTHONFMU3_LIBRARY = "libpythonfmu3-export.so"

def build_fmus3(out_dir: Path, names: tuple[str, ...] = tuple(WRAPPERS)) -> dict[str, Path]:
    """Build the named FMUs as FMI 3.0 into ``out_dir``; returns {model identifier: path}.

    In a fresh interpreter, for the reason :func:`fmus.build.build_fmus` gives.
    """
    for name in names:
        if name not in WRAPPERS:
            raise InputError(f"unknown FMU {name!r}; known: {', '.join(WRAPPERS)}")
    try:
        import pythonfmu3  # noqa: F401
    except ImportError:
        raise InputError("FMI 3.0 FMUs are built with pythonfmu3: pip install pythonfmu3") from None
    out_dir = Path(out_dir)
    done = subprocess.run([sys.executable, "-m", "fmus.build3", str(out_dir), *names], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"building the FMI 3.0 FMUs failed:\n{done.stderr[-3000:]}")
    built = {name: out_dir / f"{name}.fmu" for name in names}
    with tempfile.TemporaryDirectory(prefix="drilltwin_shim3_") as tmp:
        shim = compile_exit_shim(Path(tmp))
        if shim is not None:
            for name, fmu in built.items():
                install_exit_shim(fmu, shim, name)
    return built


def compile_exit_shim(out_dir: Path) -> Path | None:
    """Compile ``exit_shim3.c`` into ``out_dir`` with gcc (or ``$CC``) against fmpy's FMI 3.0
    headers, needing a library named PYTHONFMU3_LIBRARY found beside it at run time. Without a
    compiler or the headers, or off 64-bit Linux, returns None after one warning: the FMUs then
    keep pythonfmu3's library, which runs in Python importers but crashes other processes at exit."""
    compiler = shutil.which(os.environ.get("CC", "gcc"))
    headers = fmi_headers(3)
    missing = None
    if not (sys.platform.startswith("linux") and sys.maxsize > 2**32):
        missing = "the build host is not 64-bit Linux"
    elif compiler is None:
        missing = f"no C compiler ({os.environ.get('CC', 'gcc')}) is installed"
    elif headers is None:
        missing = "fmpy ships no FMI 3.0 headers (c-code/fmi3Functions.h)"
    if missing:
        log.warning("%s: the FMI 3.0 FMUs keep pythonfmu3's library as it is, so a non-Python importer's "
                    "process crashes at exit", missing)
        return None
    out_dir = Path(out_dir)
    # An empty library of that name to link against: the shim then records the name, not the
    # soname pythonfmu3's library carries (which FMI 2.0 FMUs' pythonfmu library carries too).
    stub_source = out_dir / "stub.c"
    stub_source.write_text("")
    stub = out_dir / PYTHONFMU3_LIBRARY
    shim = out_dir / "exit_shim3.so"
    cmds = [[compiler, "-shared", "-fPIC", str(stub_source), "-o", str(stub)],
            [compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-fvisibility=hidden", "-Wall", "-Wextra",
             f"-I{headers}", str(EXIT_SHIM_SOURCE), "-o", str(shim), f"-L{out_dir}", "-Wl,--no-as-needed",
             f"-l:{PYTHONFMU3_LIBRARY}", "-Wl,-rpath,$ORIGIN", "-ldl", "-pthread"]]
    for cmd in cmds:
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"compiling the FMI 3.0 exit shim failed ({' '.join(cmd)}):\n{done.stderr}")
    return shim


def install_exit_shim(fmu: Path, shim: Path, model_identifier: str) -> None:
    """Make ``shim`` the FMU's Linux library, with pythonfmu3's beside it as PYTHONFMU3_LIBRARY."""
    library = f"binaries/x86_64-linux/{model_identifier}.so"
    with zipfile.ZipFile(fmu) as z:
        entries = [(i, z.read(i.filename)) for i in z.infolist()]
    tmp = fmu.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in entries:
            if info.filename == library:
                z.writestr(f"binaries/x86_64-linux/{PYTHONFMU3_LIBRARY}", data)
                data = shim.read_bytes()
            z.writestr(info, data, zipfile.ZIP_DEFLATED)
    tmp.replace(fmu)


def _build_here(out_dir: Path, names: tuple[str, ...]) -> dict[str, Path]:
    from pythonfmu3.builder import FmuBuilder

    out_dir.mkdir(parents=True, exist_ok=True)
    # A package name of its own: in an importer's process that loads the FMI 2.0 FMUs too, each
    # finds its own modules (the FMI 2.0 wrapper base, slave.py, is not in this one).
    bundle = bundle_name() + "_fmi3"
    built = {}
    with tempfile.TemporaryDirectory(prefix="drilltwin_fmu3_") as tmp:
        stage = Path(tmp)
        pkg = stage / bundle
        pkg.mkdir()
        for f in PHYSICS_DIR.glob("*.py"):
            if f.name not in NOT_BUNDLED | {"slave.py"}:
                shutil.copy2(f, pkg / f.name)
        (stage / "requirements.txt").write_text(requirements_txt())
        for name in names:
            # A module name of its own: an importer that loads the FMI 2.0 FMU too (one Python
            # in its process) must not get this one's class from sys.modules.
            script = stage / f"{WRAPPERS[name].stem}_fmi3.py"
            source = WRAPPERS[name].read_text()
            # The component class on the FMI 3.0 base in place of the FMI 2.0 one, under the name
            # pythonfmu3's builder finds the FMU class by (a base named Fmi3Slave).
            source = source.replace("from drilltwin_physics.slave import PhysicsSlave\n",
                                    "from drilltwin_physics.slave3 import PhysicsSlave3 as Fmi3Slave\n")
            source = source.replace("(PhysicsSlave):", "(Fmi3Slave):")
            script.write_text(source.replace("drilltwin_physics", bundle))
            fmu = FmuBuilder.build_FMU(script, dest=stage / "out", project_files=[pkg, stage / "requirements.txt"],
                                       needsExecutionTool="false", canHandleVariableCommunicationStepSize="true")
            final = out_dir / f"{name}.fmu"
            add_output_dependencies(Path(fmu), COMPONENTS[name], final)
            built[name] = final
    return built


def add_output_dependencies(fmu: Path, comp: Component, dest: Path) -> None:
    """Rewrite ``fmu`` into ``dest`` with every Output's dependencies (by value reference) from the
    port table: none for the integral-causality outputs, the inputs they follow for feedthrough."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        entries = {i.filename: z.read(i.filename) for i in z.infolist() if i.filename != "modelDescription.xml"}
    vr = {v.get("name"): v.get("valueReference") for v in root.find("ModelVariables")}
    by_vr = {vr[p.name]: p for p in comp.outputs}
    for out in root.find("ModelStructure").findall("Output"):
        port = by_vr[out.get("valueReference")]
        deps = sorted(port.depends_on, key=lambda d: int(vr[d]))
        out.set("dependencies", " ".join(vr[d] for d in deps))
        if deps:
            out.set("dependenciesKind", " ".join("dependent" for _ in deps))
    ET.indent(root)
    xml = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    tmp = dest.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        for name, data in entries.items():
            z.writestr(name, data)
    tmp.replace(dest)


if __name__ == "__main__":
    _build_here(Path(sys.argv[1]), tuple(sys.argv[2:]) or tuple(WRAPPERS))
