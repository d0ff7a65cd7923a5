"""What an FMU needs of the Python that runs it, and the message an importer sees when it is missing.

One table: :mod:`fmus.build` writes it into every FMU as ``resources/requirements.txt``, and the
FMU scripts import their physics inside :func:`required`, so that a missing package fails
fmi2Instantiate with a message that names it and its requirement (pythonfmu logs the exception at
fmi2Fatal; the status shim in front of it makes that fmi2Error). Standard library only: this module
must import where nothing else does.
"""

from __future__ import annotations

import contextlib
import sys

#: Top-level module -> (pip requirement, why). The physics imports nothing else outside the
#: standard library; pythonfmu's Python part travels inside the FMU.
REQUIREMENTS = {
    "numpy": ("numpy>=1.26,<3", "arrays of the states, inputs and outputs"),
    "numba": ("numba>=0.59,<1", "compiles the physics; without it the FMU runs, about 100x slower"),
}


def requirements_txt() -> str:
    """The FMU's ``resources/requirements.txt``: one pip requirement a line, its reason as a comment."""
    return "".join(f"{spec}  # {why}\n" for spec, why in REQUIREMENTS.values())


@contextlib.contextmanager
def required(model_identifier: str):
    """Turn a ModuleNotFoundError raised inside the block into one that says which requirement
    of ``model_identifier``.fmu is missing from which Python."""
    try:
        yield
    except ModuleNotFoundError as exc:
        top = (exc.name or "").split(".")[0]
        where = f"the Python at {sys.prefix} (Python {sys.version.split()[0]})"
        if top in REQUIREMENTS:
            message = (f"{model_identifier}.fmu needs the Python package '{top}', missing from {where}: "
                       f"install its requirement '{REQUIREMENTS[top][0]}' (the FMU's resources/requirements.txt)")
        else:
            message = (f"{model_identifier}.fmu: {exc} in {where}; the FMU's requirements are "
                       f"{', '.join(spec for spec, _ in REQUIREMENTS.values())}")
        raise ModuleNotFoundError(message, name=exc.name) from exc
