"""What a non-Python FMI importer needs to run drilltwin's FMUs with this machine's Python.

pythonfmu's library embeds Python without linking it: the importer's process must have libpython
loaded before the FMU's library (``LD_PRELOAD``), and the interpreter it starts must find its
standard library (``PYTHONHOME``: it cannot derive it from the host executable) and the packages
the FMUs declare (``PYTHONPATH``: a venv's site-packages is not the base interpreter's).
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

from fmus.physics.jit import cache_root
from fmus.physics.requirements import REQUIREMENTS


@dataclass(frozen=True)
class HostEnvironment:
    """The environment variables an importer sets, and the state of the FMUs' requirements."""

    libpython: Path | None  # None: this Python has no shared libpython
    variables: dict  # name -> value
    packages: tuple  # (requirement, installed version or None)


def libpython() -> Path | None:
    """The shared libpython of this interpreter, or None when it is linked statically."""
    name = sysconfig.get_config_var("LDLIBRARY") or ""
    if not name.endswith(".so") and ".so." not in name:
        return None
    for folder in (sysconfig.get_config_var("LIBDIR"), os.path.join(sys.base_prefix, "lib")):
        if folder and (Path(folder) / name).exists():
            return Path(folder) / name
    return None


def _package_folders() -> list[str]:
    """The site folders the FMUs' requirements are installed in (the venv's first)."""
    folders = []
    for module in REQUIREMENTS:
        spec = importlib.util.find_spec(module)
        if spec is not None and spec.origin:
            folder = str(Path(spec.origin).parent.parent)
            if folder not in folders:
                folders.append(folder)
    return folders


def host_environment() -> HostEnvironment:
    lib = libpython()
    variables = {}
    if lib is not None:
        variables["LD_PRELOAD"] = str(lib)
    variables["PYTHONHOME"] = sys.base_prefix
    folders = _package_folders()
    if folders:
        variables["PYTHONPATH"] = os.pathsep.join(folders)
    packages = []
    for module, (spec, _) in REQUIREMENTS.items():
        try:
            version = importlib.metadata.version(module)
        except importlib.metadata.PackageNotFoundError:
            version = None
        packages.append((spec, version))
    return HostEnvironment(lib, variables, tuple(packages))


def describe(env: HostEnvironment) -> str:
    """``env`` as shell lines: the exports an importer's process needs, the rest as comments."""
    lines = ["# What a non-Python FMI importer (OMSimulator, Dymola, a C program) needs in its environment",
             f"# to run drilltwin's FMUs with this Python ({sys.version.split()[0]}, {sys.base_prefix}):"]
    if env.libpython is None:
        lines.append("# this Python has no shared libpython: pythonfmu's FMUs need one (build Python with "
                     "--enable-shared, or use another, e.g. the distribution's python3)")
    lines += [f"export {name}={value}" for name, value in env.variables.items()]
    lines.append("# packages every FMU declares (resources/requirements.txt), in this Python:")
    for spec, version in env.packages:
        lines.append(f"#   {spec}: " + (f"{version} installed" if version else "NOT INSTALLED (pip install "
                                                                               f"'{spec}')"))
    lines.append(f"# compiled physics are cached in {cache_root() / 'numba'} (DRILLTWIN_CACHE moves it); "
                 "the first run of a build compiles them")
    return "\n".join(lines)
