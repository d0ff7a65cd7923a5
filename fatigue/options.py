"""Names of the Code_Aster POST_FATIGUE options supported (light module: the CLI imports it)."""

from enum import IntEnum


class CriterionKind(IntEnum):
    """The critical-plane criteria, with the fixed codes the numba kernels branch on."""

    MATAKE_MODI_AV = 0
    DANG_VAN_MODI_AV = 1
    FATESOCI_MODI_AV = 2


CRITERIA = tuple(kind.name for kind in CriterionKind)
PROJECTIONS = ("UN_AXE", "DEUX_AXES")
