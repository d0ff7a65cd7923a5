"""The packages whose internals drilltwin overrides or reaches into are installed inside the version
range pyproject.toml declares for them, which is the range tested; outside it the failure names the
package, its version and the range, before any subtler failure of the code that relies on it."""

import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]

#: Packages whose private code drilltwin relies on (see the comment above pyproject.toml's dependencies).
RELIED_ON = ("fmpy", "pythonfmu", "hmmlearn")


def _requirements() -> dict[str, Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return {(r := Requirement(line)).name: r for line in project["dependencies"]}


@pytest.mark.parametrize("name", RELIED_ON)
def test_installed_version_is_in_the_declared_range(name):
    requirement = _requirements()[name]
    assert any(spec.operator in ("<", "<=", "==", "~=") for spec in requirement.specifier), (
        f"pyproject.toml declares {requirement}: without an upper bound a release that changes the "
        f"internals drilltwin uses installs unnoticed")
    installed = metadata.version(name)
    assert requirement.specifier.contains(installed, prereleases=True), (
        f"{name} {installed} is installed, drilltwin is tested with {requirement}: install a version "
        f"in that range (pip install '{requirement}')")
