"""drilltwin's version: the installed distribution's, else the source tree's pyproject.toml."""

from __future__ import annotations

import tomllib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path


def package_version() -> str:
    """The version recorded with every run, model and load history, and printed by ``--version``."""
    try:
        return version("drilltwin")
    except PackageNotFoundError:  # run from a source tree that was never pip-installed
        pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
        try:
            return tomllib.loads(pyproject.read_text())["project"]["version"] + "+source"
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "unknown"
