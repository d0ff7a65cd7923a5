"""numba's ``njit`` when numba is installed, a no-op decorator otherwise.

The physics kernels are written allocation-free with scalar arithmetic so that numba compiles them
to tight loops. Without numba they still run, as plain Python, about a hundred times slower; an FMU
copied to a machine without numba therefore works, just slowly, and says so in its log.

Inside an FMU the package is named ``drilltwin_physics_<hash of its sources>``, and an importer
extracts the FMU into a new temporary folder for every run: numba's own cache, beside the sources,
would die with that folder (and its place is keyed by the folder's path), so every run would
compile the physics again (~15 s). :class:`_BundleCacheLocator` keeps the compiled kernels of such
a package in the user's cache instead, in a folder named by the package (so by the physics'
content hash) and the Python and numba versions: every copy of the same FMU, and the three FMUs
inside a container, share one compilation.
"""

from __future__ import annotations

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
BUNDLED = _PACKAGE.startswith("drilltwin_physics_")


def cache_root() -> Path:
    """drilltwin's cache folder, the one definition every package uses (built and extracted FMUs,
    compiled kernels, FE results, load histories): ``$DRILLTWIN_CACHE``, else ``~/.cache/drilltwin``.
    Here because an FMU carries this package alone and caches its compiled kernels there too."""
    root = os.environ.get("DRILLTWIN_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "drilltwin"


def kernel_cache_dir() -> Path:
    """Where an FMU's compiled kernels live: keyed by the bundled package (its content hash) and the
    Python and numba versions."""
    version = f"py{sys.version_info[0]}{sys.version_info[1]}-numba{numba.__version__}"
    return cache_root() / "numba" / f"{_PACKAGE}-{version}"


def _install_bundle_cache_locator() -> None:
    """Put :class:`_BundleCacheLocator` first among numba's cache locators. It answers only for this
    package's files; numba's private caching API differs across versions, and where it is not the
    one expected numba keeps its own locators (the kernels then compile once per extraction)."""
    try:
        from numba.core import caching

        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
        base = caching._CacheLocator
    except (ImportError, AttributeError):  # pragma: no cover - another numba
        return

    class _BundleCacheLocator(base):
        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(kernel_cache_dir())

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            # the content, not the file's time: every extraction writes the files anew
            with open(self._py_file, "rb") as f:
                return hashlib.sha256(f.read()).hexdigest()

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            # this package's files, from any FMU's copy of it (see the package's adopt)
            folders = {os.path.abspath(p) for p in sys.modules[_PACKAGE].__path__}
            if os.path.dirname(os.path.abspath(py_file)) not in folders:
                return None
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:  # no writable cache: numba's other locators decide
                return None
            return self

    if not any(c.__name__ == "_BundleCacheLocator" and c.__module__ == __name__ for c in impl._locator_classes):
        impl._locator_classes.insert(0, _BundleCacheLocator)


if HAVE_NUMBA and BUNDLED:
    _install_bundle_cache_locator()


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
