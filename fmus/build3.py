"""Build the three FMUs as FMI 3.0 co-simulation FMUs with pythonfmu3 (``fmus build --fmi-version 3.0``).

The same physics package and component classes as the FMI 2.0 build (:mod:`fmus.build`), on
:class:`fmus.physics.slave3.PhysicsSlave3`. pythonfmu3 writes no output dependencies (importers
would see false algebraic loops): :func:`add_output_dependencies` adds them from the port tables.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmus.build import COMPONENTS, NOT_BUNDLED, PHYSICS_DIR, WRAPPERS, bundle_name
from fmus.errors import InputError
from fmus.physics.ports import Component
from fmus.physics.requirements import requirements_txt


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
    return {name: out_dir / f"{name}.fmu" for name in names}


def _build_here(out_dir: Path, names: tuple[str, ...]) -> dict[str, Path]:
    import shutil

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
