"""numba's ``njit`` when numba is installed, a no-op decorator otherwise.

The physics kernels are written allocation-free with scalar arithmetic so that numba compiles them
to tight loops. Without numba they still run, as plain Python, about a hundred times slower; an FMU
copied to a machine without numba therefore works, just slowly, and says so in its log.
"""

from __future__ import annotations

import os

try:  # pragma: no cover - exercised by whichever environment runs the tests
    import numba

    HAVE_NUMBA = os.environ.get("DRILLTWIN_DISABLE_NUMBA", "") == ""
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False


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
