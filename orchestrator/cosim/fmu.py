"""Loading FMUs safely: checks before use, one extraction per FMU content, value references resolved once.

An FMU runs its own native code in this process: only load FMUs you trust. The checks here protect
the file system and give clear errors for broken archives; they cannot make a malicious binary safe.
"""

from __future__ import annotations

import os
import platform
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from fmus.errors import InputError, close_names
from fmus.files import file_sha256
from fmus.physics.jit import cache_root

from .archive import COMPLETE, check_expansion, evict, extract_checked, touch


#: The FMI versions an FMU may declare.
FMI_VERSIONS = ("2.0", "3.0")
#: The variable types the master exchanges as doubles: FMI 2.0's Real, FMI 3.0's Float64.
REAL_TYPES = ("Real", "Float64")


def _platform_folder(fmi_version: str = "2.0") -> str:
    """The folder under ``binaries/`` holding this platform's library: FMI 2.0 names it by system
    and word size (``linux64``), FMI 3.0 by architecture and system (``x86_64-linux``)."""
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}.get(platform.system(), "linux")
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    if fmi_version == "2.0":
        return system + bits
    machine = platform.machine().lower()
    arch = "aarch64" if machine in ("aarch64", "arm64") else ("x86_64" if bits == "64" else "x86")
    return f"{arch}-{system if system != 'win' else 'windows'}"


def _library_suffix() -> str:
    return {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")


def _declared_version(head: str) -> str | None:
    """The fmiVersion attribute in the first bytes of a modelDescription.xml."""
    import re

    m = re.search(r"""fmiVersion\s*=\s*["']([^"']*)["']""", head)
    return m.group(1) if m else None


def extraction_cache(kind: str) -> Path:
    """The folder of extracted FMUs (``kind`` "FMU") or SSPs ("SSP"): one extraction per
    archive content, bounded (:func:`orchestrator.cosim.archive.evict`)."""
    return cache_root() / {"FMU": "extracted", "SSP": "ssp"}[kind]


def check_archive(path: Path, kind: str = "FMU") -> zipfile.ZipFile:
    """Open ``path`` as a zip whose every entry stays inside the extraction folder and whose
    declared sizes stay within the extraction limits (:mod:`orchestrator.cosim.archive`)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such {kind} file")
    if not zipfile.is_zipfile(path):
        raise InputError(f"{path}: not a valid {kind} (not a zip archive)")
    z = zipfile.ZipFile(path)
    for name in z.namelist():
        pure = PurePosixPath(name.replace("\\", "/"))
        if pure.is_absolute() or ".." in pure.parts or (pure.parts and ":" in pure.parts[0]):
            z.close()
            raise InputError(f"{path}: archive entry {name!r} escapes the extraction folder")
    try:
        check_expansion(z, path, kind)
    except InputError:
        z.close()
        raise
    return z


def extract_once(z: zipfile.ZipFile, path: Path, folder: Path, kind: str = "FMU") -> Path:
    """Extract the checked archive ``z`` into ``folder`` unless a complete copy is there already:
    into a temporary folder first, within the extraction limits, renamed when complete (a
    concurrent process's copy wins); then the least recently used extractions beside it are
    evicted if the cache is over its bounds."""
    if (folder / COMPLETE).exists():
        touch(folder)
        return folder
    tmp = folder.with_name(folder.name + f".part{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        extract_checked(z, tmp, path, kind)
        (tmp / COMPLETE).write_text(str(path))
        tmp.rename(folder)
    except OSError:
        if not (folder / COMPLETE).exists():
            raise
        # another process won the race: use its copy
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    evict(folder.parent, keep=folder)
    return folder


@dataclass(frozen=True)
class FmuInfo:
    """What the master needs of an FMU, read once from its model description."""

    path: Path
    sha256: str
    model_description: object  # fmpy.model_description.ModelDescription
    unzipdir: Path
    kind: str  # "cs" or "me"

    @property
    def variables(self) -> dict:
        return {v.name: v for v in self.model_description.modelVariables}

    @property
    def fmi_version(self) -> str:
        """``"2.0"`` or ``"3.0"``."""
        return self.model_description.fmiVersion

    @property
    def interface(self):
        """The CoSimulation or ModelExchange element this FMU is used through."""
        md = self.model_description
        return md.coSimulation if self.kind == "cs" else md.modelExchange

    @property
    def once_per_process(self) -> bool:
        """The FMU declares canBeInstantiatedOnlyOncePerProcess: one process per run."""
        return bool(self.interface.canBeInstantiatedOnlyOncePerProcess)

    def vr(self, name: str) -> int:
        try:
            return self.variables[name].valueReference
        except KeyError:
            close = close_names(name, self.variables)
            raise InputError(f"{self.path.name}: no variable {name!r}{close}") from None


def load_fmu(path: Path, prefer: str = "cs") -> FmuInfo:
    """Check and extract an FMU (once per content hash) and read its model description.

    Raises
    ------
    InputError
        Not a zip, no modelDescription.xml, neither FMI 2.0 nor 3.0, no binary for this platform
        (``binaries/linux64`` in FMI 2.0, ``binaries/x86_64-linux`` in FMI 3.0), or an entry
        whose path escapes the extraction folder: one line naming the file and the reason.
    """
    from fmpy import read_model_description

    path = Path(path)
    with check_archive(path) as z:
        names = set(z.namelist())
        if "modelDescription.xml" not in names:
            raise InputError(f"{path}: not a valid FMU (no modelDescription.xml)")
        head = z.read("modelDescription.xml")[:2000].decode("utf-8", "replace")
        declared = _declared_version(head)
        if declared not in FMI_VERSIONS:
            raise InputError(f"{path}: only FMI 2.0 and 3.0 are supported, modelDescription.xml declares "
                             f"fmiVersion {declared!r}")
        sha = file_sha256(path)
        unzipdir = extract_once(z, path, extraction_cache("FMU") / sha[:20])
    try:
        md = read_model_description(str(unzipdir / "modelDescription.xml"), validate=False)
    except Exception as exc:  # fmpy raises bare exceptions on malformed XML
        raise InputError(f"{path}: invalid modelDescription.xml: {exc}") from None
    if md.fmiVersion not in FMI_VERSIONS:
        raise InputError(f"{path}: only FMI 2.0 and 3.0 are supported, this FMU is FMI {md.fmiVersion}")
    kinds = {"cs": md.coSimulation, "me": md.modelExchange}
    kind = prefer if kinds[prefer] is not None else ("me" if prefer == "cs" else "cs")
    if kinds[kind] is None:
        raise InputError(f"{path}: declares neither co-simulation nor model exchange")
    ident = kinds[kind].modelIdentifier
    plat = _platform_folder(md.fmiVersion)
    ext = _library_suffix()
    if not (unzipdir / "binaries" / plat / (ident + ext)).is_file():
        raise InputError(f"{path}: no binary for this platform ({plat}/{ident}{ext})")
    return FmuInfo(path, sha, md, unzipdir, kind)
