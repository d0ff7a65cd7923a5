"""Build the hand-written vendor motor FMU (VendorMotor.c) with gcc against the FMI 2.0 headers
that fmpy ships, and zip it into an FMU.

One C source gives every variant: the interface the modelDescription declares (co-simulation or
model exchange) and the capability flags are chosen per build, the matching behaviour by
preprocessor macros (see the header of VendorMotor.c).
"""

from __future__ import annotations

import platform
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path
from string import Template

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "VendorMotor.c"
TEMPLATE = HERE / "modelDescription.xml"
MODEL_IDENTIFIER = "VendorMotor"


def fmi_headers() -> Path:
    """The folder of fmi2Functions.h inside the installed fmpy (the one the FMU build uses)."""
    from fmus.build import fmi_headers as fmpy_headers

    folder = fmpy_headers(2)
    if folder is None:
        raise FileNotFoundError("the installed fmpy ships no FMI 2.0 headers (c-code/fmi2Functions.h)")
    return folder


def gcc() -> str | None:
    """Path of gcc, or None when it is not installed."""
    return shutil.which("gcc")


def _interface(kind: str, state: bool, once_per_process: bool) -> str:
    flags = (f'modelIdentifier="{MODEL_IDENTIFIER}" '
             f'canGetAndSetFMUstate="{str(state).lower()}" '
             f'canBeInstantiatedOnlyOncePerProcess="{str(once_per_process).lower()}" '
             'canNotUseMemoryManagementFunctions="false" canSerializeFMUstate="false"')
    if kind == "cs":
        return f'<CoSimulation {flags} canHandleVariableCommunicationStepSize="true"/>'
    return f'<ModelExchange {flags}/>'


def build_vendor_motor(out_dir: Path, kind: str = "cs", state: bool = True, once_per_process: bool = False) -> Path:
    """Compile and package one variant of the vendor motor.

    Parameters
    ----------
    out_dir : Path
        Folder for the FMU (created if needed).
    kind : {"cs", "me"}
        The interface the modelDescription declares: co-simulation (fixed-step RK4 inside doStep)
        or model exchange (the importer integrates the three states).
    state : bool
        ``canGetAndSetFMUstate``; when False the FMU-state functions return fmi2Error.
    once_per_process : bool
        ``canBeInstantiatedOnlyOncePerProcess``; when True a second fmi2Instantiate in one process
        returns NULL.

    Returns
    -------
    Path
        ``out_dir / "VendorMotor_<variant>.fmu"``.
    """
    if kind not in ("cs", "me"):
        raise ValueError(f"kind must be 'cs' or 'me', got {kind!r}")
    if platform.system() != "Linux":
        raise OSError("the vendor motor test FMU is built for Linux only")
    compiler = gcc()
    if compiler is None:
        raise FileNotFoundError("gcc is not installed")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    variant = f"{kind}{'_state' if state else '_nostate'}{'_once' if once_per_process else ''}"
    fmu = out_dir / f"{MODEL_IDENTIFIER}_{variant}.fmu"
    defines = (["-DVENDOR_FMU_STATE"] if state else []) + (["-DVENDOR_ONCE_PER_PROCESS"] if once_per_process else [])
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / f"{MODEL_IDENTIFIER}.so"
        cmd = [compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", *defines,
               f"-I{fmi_headers()}", str(SOURCE), "-o", str(library), "-lm"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"gcc failed ({' '.join(cmd)}):\n{done.stderr}")
        xml = Template(TEMPLATE.read_text()).substitute(interface=_interface(kind, state, once_per_process))
        # Fixed timestamps: the same build gives the same bytes, so the extraction cache (keyed
        # by content) is reused by every build of the same variant.
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in (("modelDescription.xml", xml.encode()),
                               (f"binaries/linux{bits}/{MODEL_IDENTIFIER}.so", library.read_bytes()),
                               (f"sources/{SOURCE.name}", SOURCE.read_bytes())):
                info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
                info.external_attr = 0o644 << 16
                z.writestr(info, data, zipfile.ZIP_DEFLATED)
    return fmu
