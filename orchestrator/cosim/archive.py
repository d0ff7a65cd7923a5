"""Extracting untrusted archives (FMUs, SSPs) within limits, into a bounded cache.

An archive is refused before anything is written when its declared sizes would expand it past

* ``DRILLTWIN_MAX_EXTRACT`` bytes in all (default 2 GiB; ``500M``, ``8G``... accepted), or
* ``DRILLTWIN_MAX_RATIO`` times the archive's own size (default 200), once it expands past
  64 MiB (small archives of text legitimately compress better than that);

and while extracting, each entry is stopped at its declared size, since a zip's headers can lie
about the sizes (a lying entry fails its checksum there and the archive is refused).

Each cache folder (one extraction per archive content) keeps at most ``DRILLTWIN_CACHE_ENTRIES``
extractions (default 32) of at most ``DRILLTWIN_CACHE_SIZE`` bytes in all (default 4 GiB): the
least recently used ones are evicted after a new extraction, except those used in the last ten
minutes (another run may be loading them). ``drilltwin cache clean`` empties the caches.
"""

from __future__ import annotations

import os
import re
import shutil
import time
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from fmus.errors import InputError

GiB = 1 << 30
MiB = 1 << 20
#: Below this many bytes expanded, the compression ratio is not checked.
RATIO_FLOOR = 64 * MiB
#: Extractions used more recently than this [s] are never evicted.
EVICTION_GRACE = 600.0
#: The marker of a complete extraction; its modification time is the extraction's last use.
COMPLETE = ".complete"
_CHUNK = MiB


def _size(text: str, variable: str) -> int:
    m = re.fullmatch(r"\s*(\d+(?:\.\d*)?)\s*([KMGT]?)(?:i?B)?\s*", text, re.IGNORECASE)
    if not m:
        raise InputError(f"{variable}={text!r} is not a size (bytes, or a number with K, M, G or T)")
    return int(float(m.group(1)) * 1024 ** " KMGT".index(m.group(2).upper() or " "))


@dataclass(frozen=True)
class Limits:
    """How far an archive may expand, and how large the extraction caches may grow."""

    max_bytes: int = 2 * GiB
    max_ratio: float = 200.0
    cache_entries: int = 32
    cache_bytes: int = 4 * GiB

    def __post_init__(self):
        for name in ("max_bytes", "max_ratio", "cache_entries", "cache_bytes"):
            if not getattr(self, name) > 0:
                raise InputError(f"archive limit {name} must be positive, got {getattr(self, name)}")

    @classmethod
    def from_environment(cls) -> "Limits":
        env = os.environ
        kwargs = {}
        if env.get("DRILLTWIN_MAX_EXTRACT"):
            kwargs["max_bytes"] = _size(env["DRILLTWIN_MAX_EXTRACT"], "DRILLTWIN_MAX_EXTRACT")
        if env.get("DRILLTWIN_CACHE_SIZE"):
            kwargs["cache_bytes"] = _size(env["DRILLTWIN_CACHE_SIZE"], "DRILLTWIN_CACHE_SIZE")
        for key, name, kind in (("DRILLTWIN_MAX_RATIO", "max_ratio", float),
                                ("DRILLTWIN_CACHE_ENTRIES", "cache_entries", int)):
            if env.get(key):
                try:
                    kwargs[name] = kind(env[key])
                except ValueError:
                    raise InputError(f"{key}={env[key]!r} is not {'a number' if kind is float else 'a whole number'}") from None
        return cls(**kwargs)


def human_size(n: float) -> str:
    """``n`` bytes for a message: 3.0 GiB, 12.5 MiB."""
    for unit, size in (("GiB", GiB), ("MiB", MiB), ("KiB", 1024)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} B"


def _refuse(path: Path, kind: str, expanded: float, limits: Limits, archive_size: int) -> None:
    """Raise if ``expanded`` bytes from an archive of ``archive_size`` bytes pass a limit."""
    if expanded > limits.max_bytes:
        raise InputError(f"{path}: this {kind} would expand to {human_size(expanded)}, more than the limit of "
                         f"{human_size(limits.max_bytes)} (raise it with DRILLTWIN_MAX_EXTRACT, e.g. 8G, if you trust it)")
    if expanded > RATIO_FLOOR and expanded > limits.max_ratio * archive_size:
        raise InputError(f"{path}: this {kind} would expand {expanded / max(archive_size, 1):.0f} times its size "
                         f"({human_size(archive_size)} to {human_size(expanded)}), more than the limit of {limits.max_ratio:g} "
                         "(a zip bomb? raise it with DRILLTWIN_MAX_RATIO if you trust it)")


def check_expansion(z: zipfile.ZipFile, path: Path, kind: str, limits: Limits | None = None) -> None:
    """Refuse ``z`` (opened from ``path``) if its declared sizes pass the limits."""
    limits = limits or Limits.from_environment()
    _refuse(path, kind, sum(i.file_size for i in z.infolist()), limits, Path(path).stat().st_size)


def extract_checked(z: zipfile.ZipFile, dest: Path, path: Path, kind: str) -> None:
    """Extract ``z``, whose declared sizes :func:`check_expansion` accepted, into ``dest``, each
    entry stopped at its declared size (the caller removes ``dest`` on error).

    CPython's zipfile already stops reading an entry at its declared size and then fails its
    checksum; the count here keeps the limits independent of that."""
    dest.mkdir(parents=True, exist_ok=True)
    for info in z.infolist():
        target = dest.joinpath(*PurePosixPath(info.filename).parts)
        if info.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        entry = 0
        try:
            with z.open(info) as src, open(target, "wb") as out:
                while chunk := src.read(_CHUNK):
                    entry += len(chunk)
                    if entry > info.file_size:
                        raise InputError(f"{path}: entry {info.filename!r} expands past its declared size "
                                         f"of {info.file_size} bytes: the archive lies about its sizes")
                    out.write(chunk)
        except (zipfile.BadZipFile, EOFError, zlib.error) as exc:  # a bad checksum, a truncated stream
            raise InputError(f"{path}: entry {info.filename!r} is corrupt ({exc}): not a valid {kind}") from None


def touch(folder: Path) -> None:
    """Mark the extraction in ``folder`` as used now (least recently used goes first)."""
    try:
        os.utime(folder / COMPLETE)
    except OSError:
        pass  # evicted or cleaned concurrently: the next use extracts again


def _folder_size(folder: Path) -> int:
    total = 0
    for root, _, files in os.walk(folder):
        for f in files:
            try:
                total += os.lstat(os.path.join(root, f)).st_size
            except OSError:
                pass
    return total


def evict(cache: Path, keep: Path, limits: Limits | None = None) -> list:
    """Remove the least recently used extractions under ``cache`` (never ``keep``, nor one used
    in the last :data:`EVICTION_GRACE` seconds) until at most ``limits.cache_entries`` remain,
    of at most ``limits.cache_bytes`` in all. Returns the folders removed."""
    limits = limits or Limits.from_environment()
    entries = []
    for folder in cache.iterdir() if cache.is_dir() else ():
        try:
            used = (folder / COMPLETE).stat().st_mtime
        except OSError:
            continue  # being extracted by another process
        entries.append((used, folder, _folder_size(folder)))
    entries.sort()
    count, total = len(entries), sum(size for _, _, size in entries)
    now = time.time()
    removed = []
    for used, folder, size in entries:
        if count <= limits.cache_entries and total <= limits.cache_bytes:
            break
        if folder == keep or now - used < EVICTION_GRACE:
            continue
        shutil.rmtree(folder, ignore_errors=True)
        count, total = count - 1, total - size
        removed.append(folder)
    return removed


def clean(cache: Path) -> tuple[int, int]:
    """Empty the extraction cache ``cache``: (extractions removed, bytes freed)."""
    if not cache.is_dir():
        return 0, 0
    count, freed = 0, 0
    for folder in cache.iterdir():
        freed += _folder_size(folder) if folder.is_dir() else folder.stat().st_size
        count += (folder / COMPLETE).exists()
        if folder.is_dir():
            shutil.rmtree(folder, ignore_errors=True)
        else:
            folder.unlink(missing_ok=True)
    return count, freed
