"""drilltwin's cache folder, the one definition every package uses (built and extracted FMUs, compiled
kernels, FE results, load histories). Here, in the physics package, because an FMU carries this package
alone and its compiled kernels are cached there too."""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """``$DRILLTWIN_CACHE``, else ``~/.cache/drilltwin``."""
    root = os.environ.get("DRILLTWIN_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "drilltwin"
