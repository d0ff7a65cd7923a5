"""numba's ``njit`` when numba is installed, a no-op decorator otherwise.

The physics kernels are written allocation-free with scalar arithmetic so that numba compiles them
to tight loops. Without numba they still run, as plain Python, about a hundred times slower; an FMU
copied to a machine without numba therefore works, just slowly, and says so in its log.

numba's own cache keys a compiled kernel by its file alone: a kernel that calls one from another file
of its package is not recompiled when that file changes, and gives the old results (numba issue
1833). :func:`cache_by_package` therefore keys the kernels of a package by the content of all its
files, and keeps them in drilltwin's cache (:func:`cache_root`) in a folder named by the package,
that content hash and the Python and numba versions. Inside an FMU the package is named
``drilltwin_physics_<hash of its sources>``, and an importer extracts the FMU into a new temporary
folder for every run, where numba's cache beside the sources would die with the folder: there too
every copy of the same FMU, and the three FMUs inside a container, share one compilation (~15 s).
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
from pathlib import Path

try:  # pragma: no cover - exercised by whichever environment runs the tests
    import numba

    HAVE_NUMBA = os.environ.get("DRILLTWIN_DISABLE_NUMBA", "") == ""
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

#: The name an FMU's copy of this package carries (fmus.build.bundle_name); "fmus.physics" here.
_PACKAGE = __name__.rpartition(".")[0]


def cache_root() -> Path:
    """drilltwin's cache folder, the one definition every package uses (built and extracted FMUs,
    compiled kernels, FE results, load histories): ``$DRILLTWIN_CACHE``, else ``~/.cache/drilltwin``.
    Here because an FMU carries this package alone and caches its compiled kernels there too."""
    root = os.environ.get("DRILLTWIN_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "drilltwin"


@functools.lru_cache(maxsize=None)
def package_stamp(folder: str) -> str:
    """sha256 of the content of every ``.py`` file in ``folder``: the key of its kernels' cache (the
    content, not the files' times, since every FMU extraction writes the files anew)."""
    digest = hashlib.sha256()
    for path in sorted(Path(folder).glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def kernel_cache_dir(package: str, folder: str) -> Path:
    """Where the compiled kernels of ``package``'s files in ``folder`` live: keyed by the package, the
    content of its files and the Python and numba versions."""
    version = f"py{sys.version_info[0]}{sys.version_info[1]}-numba{numba.__version__}"
    return cache_root() / "numba" / f"{package}-{package_stamp(folder)[:16]}-{version}"


def _cached_package(packages, py_file: str) -> tuple[str | None, str]:
    """The package of ``packages`` whose folders hold ``py_file``, and that folder. The folders are
    read at each kernel's definition: an FMU's copy of the package may adopt another one."""
    folder = os.path.dirname(os.path.abspath(py_file))
    for package in packages:
        if folder in {os.path.abspath(p) for p in sys.modules[package].__path__}:
            return package, folder
    return None, folder


def _package_cache_locator():
    """numba's cache locator for the packages :func:`cache_by_package` named, put first among
    numba's locators; one per process, shared by every copy of this module (the repository's and
    the FMUs'). None where numba's private caching API is not the one expected: numba then keeps
    its own per-file locators."""
    try:
        from numba.core import caching

        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
        base = caching._CacheLocator
    except (ImportError, AttributeError):  # pragma: no cover - another numba
        return None
    for cls in impl._locator_classes:
        if cls.__name__ == "_PackageCacheLocator":
            return cls

    class _PackageCacheLocator(base):
        packages: set[str] = set()

        def __init__(self, py_func, package, folder):
            self._folder = folder
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(kernel_cache_dir(package, self._folder))

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            return package_stamp(self._folder)

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            package, folder = _cached_package(cls.packages, py_file)
            if package is None:
                return None
            self = cls(py_func, package, folder)
            try:
                self.ensure_cache_path()
            except OSError:  # no writable cache: numba's other locators decide
                return None
            return self

    impl._locator_classes.insert(0, _PackageCacheLocator)
    return _PackageCacheLocator


def cache_by_package(package: str) -> None:
    """Cache the numba kernels of ``package`` (an imported package's name) by the content of all its
    files. Call it in the package's ``__init__``, before any of its modules defines a kernel."""
    if not HAVE_NUMBA:
        return
    locator = _package_cache_locator()
    if locator is not None:
        locator.packages.add(package)


if HAVE_NUMBA:
    cache_by_package(_PACKAGE)


def njit(*args, **kwargs):
    """``numba.njit`` with on-disk caching and strict IEEE arithmetic, or an identity decorator.

    No fast math: with 'reassoc' and 'contract' LLVM's choices (fused multiply-adds, reordered
    sums) depend on what got inlined where, and a kernel compiled in the process gave other bits
    than the same kernel loaded from the cache - the same seed then gave another run (the whirl
    and bounce scenarios amplify the last bit into per-cent RMS differences). Measured: strict
    arithmetic costs about 7 % of the co-simulation's speed, and cold and warm runs are bit-identical.
    """
    if HAVE_NUMBA:
        kwargs.setdefault("cache", True)
        kwargs.setdefault("error_model", "numpy")
        return numba.njit(*args, **kwargs)
    if args and callable(args[0]):
        return args[0]
    return lambda f: f
