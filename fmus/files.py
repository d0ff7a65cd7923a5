"""File helpers shared by every package."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def file_sha256(path) -> str:
    """SHA-256 of a file's content, read in 1 MiB blocks (hex digest)."""
    h = hashlib.sha256()
    with open(Path(path), "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_output_file(path, suffixes: tuple[str, ...]) -> Path:
    """Refuse, before any work, an output file ``path`` that cannot be written: another ending
    than ``suffixes``, a folder, or a place where no file can be made (probed with an empty file
    next to it, removed again). Missing parent folders are made."""
    from .errors import InputError

    path = Path(path)
    if path.suffix not in suffixes:
        raise InputError(f"{path}: output must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a file")
    probe = path.with_name(f".{path.name}.probe{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise InputError(f"{path}: cannot be written ({exc.strerror or exc})") from None
    return path


def check_output_dir(path, make: bool = True) -> Path:
    """Refuse, before any work, an output folder ``path`` that is a file or (``make``) cannot be
    made; with ``make`` it is made."""
    from .errors import InputError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{path}: is a file, not a folder")
    if not make:
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{path}: cannot be made ({exc.strerror or exc})") from None
    return path
