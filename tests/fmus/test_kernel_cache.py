"""The compiled kernels' on-disk cache is keyed by the content of the whole package
(:func:`fmus.physics.jit.cache_by_package`): a kernel that calls one from another file of its
package gives the new result after that file changes, where numba's per-file cache gives the old one.

Each run is a fresh Python process on a two-file package written here, with its own cache folder.
"""

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

ROOT = Path(__file__).resolve().parents[2]

CALLER = """from numba import njit

from .callee import increment


@njit(cache=True)
def add(x):
    return x + increment()
"""

CALLEE = """from numba import njit


@njit(cache=True)
def increment():
    return {value}
"""

RUN = "import sys; sys.path.insert(0, sys.argv[1]); from kernels.caller import add; print(add(1.0))"


def _package(root: Path, by_package: bool) -> None:
    (root / "kernels").mkdir()
    init = "from fmus.physics.jit import cache_by_package\n\ncache_by_package(__name__)\n" if by_package else ""
    (root / "kernels" / "__init__.py").write_text(init)
    (root / "kernels" / "caller.py").write_text(CALLER)
    _callee(root, 1.0)


def _callee(root: Path, value: float) -> None:
    (root / "kernels" / "callee.py").write_text(CALLEE.format(value=value))


def _run(root: Path, cache: Path) -> float:
    env = {**os.environ, "DRILLTWIN_CACHE": str(cache), "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(cache / "own")}
    env.pop("DRILLTWIN_DISABLE_NUMBA", None)
    out = subprocess.run([sys.executable, "-c", RUN, str(root)], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


@pytest.mark.parametrize("by_package", [True, False], ids=["by package", "numba's own"])
def test_a_callee_changed_in_another_file_is_recompiled(tmp_path, by_package):
    _package(tmp_path, by_package)
    assert _run(tmp_path, tmp_path / "cache") == 2.0
    _callee(tmp_path, 5.0)
    again = _run(tmp_path, tmp_path / "cache")
    if by_package:
        assert again == 6.0
        folders = sorted(p.name for p in (tmp_path / "cache" / "numba").iterdir())
        assert len(folders) == 2 and all(f.startswith("kernels-") for f in folders)  # one per content
    else:
        assert again == 2.0  # numba's per-file cache: the stale kernel, why cache_by_package exists


def test_the_projects_kernels_are_cached_by_package():
    from fmus.physics import jit

    importlib.import_module("fatigue")  # registers itself on import

    locator = jit._package_cache_locator()
    assert {"fmus.physics", "fatigue"} <= locator.packages
    found = locator.from_function(lambda: 0, str(ROOT / "fatigue" / "criterion.py"))
    assert found.get_source_stamp() == jit.package_stamp(str(ROOT / "fatigue"))
    assert locator.from_function(lambda: 0, str(ROOT / "classifiers" / "features.py")) is None
