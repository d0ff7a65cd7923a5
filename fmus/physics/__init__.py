"""Pure physics modules: importable and tested without building an FMU. Bundled into each FMU."""

import os


def adopt(fmu_script: str) -> None:
    """Import the modules of this package not loaded yet from the copy beside ``fmu_script`` (an
    FMU's resources folder). Every FMU of one build carries the package under the same name, so a
    process that loaded one FMU has the package from that FMU's folder, which its importer may
    have deleted since (fmpy deletes an FMU's extraction when a simulation ends); each FMU imports
    only the modules it needs, so the rest must come from a folder that is there."""
    here = os.path.join(os.path.dirname(os.path.abspath(fmu_script)), __name__.rpartition(".")[2])
    if here not in __path__:
        __path__.insert(0, here)
