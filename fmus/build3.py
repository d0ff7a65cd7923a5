"""Build the three FMUs as FMI 3.0 co-simulation FMUs with pythonfmu3 (``fmus build --fmi-version 3.0``).

The same physics package and component classes as the FMI 2.0 build (:mod:`fmus.build`), on
:class:`fmus.physics.slave3.PhysicsSlave3`. pythonfmu3 writes no output dependencies (importers
would see false algebraic loops): :func:`add_output_dependencies` adds them from the port tables.

pythonfmu3's library crashes a non-Python importer's process at exit; :func:`compile_exit_shim`
builds a small C library (``exit_shim3.c``, which says why) that goes in front of it in
``binaries/x86_64-linux``.
"""

from __future__ import annotations

import logging
import sys
import tempfile
from pathlib import Path

from fmus.build import (COMPONENTS, HERE, WRAPPERS, build_in_fresh_interpreter, bundle_name, c_toolchain, check_names,
                        compile_c, read_model_description, replace_library, stage_physics, write_fmu)
from fmus.errors import InputError
from fmus.physics.ports import Component

log = logging.getLogger(__name__)

EXIT_SHIM_SOURCE = HERE / "exit_shim3.c"
#: The name pythonfmu3's export library is stored under beside the shim (exit_shim3.c needs it).
PYTHONFMU3_LIBRARY = "libpythonfmu3-export.so"


def build_fmus3(out_dir: Path, names: tuple[str, ...] = tuple(WRAPPERS)) -> dict[str, Path]:
    """Build the named FMUs as FMI 3.0 into ``out_dir``; returns {model identifier: path}.

    In a fresh interpreter, for the reason :func:`fmus.build.build_fmus` gives.
    """
    check_names(names)
    try:
        import pythonfmu3  # noqa: F401
    except ImportError:
        raise InputError("FMI 3.0 FMUs are built with pythonfmu3: pip install pythonfmu3") from None
    built = build_in_fresh_interpreter("fmus.build3", out_dir, names, "the FMI 3.0 FMUs")
    with tempfile.TemporaryDirectory(prefix="drilltwin_shim3_") as tmp:
        shim = compile_exit_shim(Path(tmp))
        if shim is not None:
            for name, fmu in built.items():
                replace_library(fmu, shim, f"binaries/x86_64-linux/{name}.so", PYTHONFMU3_LIBRARY)
    return built


def compile_exit_shim(out_dir: Path) -> Path | None:
    """Compile ``exit_shim3.c`` into ``out_dir`` with gcc (or ``$CC``) against fmpy's FMI 3.0
    headers, needing a library named PYTHONFMU3_LIBRARY found beside it at run time. Without a
    compiler or the headers, or off 64-bit Linux, returns None after one warning: the FMUs then
    keep pythonfmu3's library, which runs in Python importers but crashes other processes at exit."""
    toolchain = c_toolchain(3, "the FMI 3.0 FMUs keep pythonfmu3's library as it is, so a non-Python importer's "
                               "process crashes at exit")
    if toolchain is None:
        return None
    compiler, headers = toolchain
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
        compile_c(cmd, "the FMI 3.0 exit shim")
    return shim


def _build_here(out_dir: Path, names: tuple[str, ...]) -> dict[str, Path]:
    from pythonfmu3.builder import FmuBuilder

    out_dir.mkdir(parents=True, exist_ok=True)
    # A package name of its own: in an importer's process that loads the FMI 2.0 FMUs too, each
    # finds its own modules (the FMI 2.0 wrapper base, slave.py, is not in this one).
    bundle = bundle_name() + "_fmi3"
    built = {}
    with tempfile.TemporaryDirectory(prefix="drilltwin_fmu3_") as tmp:
        stage = Path(tmp)
        pkg = stage_physics(stage, bundle, leave_out=frozenset({"slave.py"}))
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
    root, entries = read_model_description(fmu)
    vr = {v.get("name"): v.get("valueReference") for v in root.find("ModelVariables")}
    by_vr = {vr[p.name]: p for p in comp.outputs}
    for out in root.find("ModelStructure").findall("Output"):
        port = by_vr[out.get("valueReference")]
        deps = sorted(port.depends_on, key=lambda d: int(vr[d]))
        out.set("dependencies", " ".join(vr[d] for d in deps))
        if deps:
            out.set("dependenciesKind", " ".join("dependent" for _ in deps))
    write_fmu(dest, root, entries)


if __name__ == "__main__":
    _build_here(Path(sys.argv[1]), tuple(sys.argv[2:]) or tuple(WRAPPERS))
