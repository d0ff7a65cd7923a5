"""Build the hand-written FMI 3.0 vendor motor FMU (VendorMotor3.c) with gcc against the FMI 3.0
headers that fmpy ships, and zip it into an FMU with the FMI 3.0 platform folder
(``binaries/x86_64-linux``).

One C source gives both variants: the modelDescription of each build declares the co-simulation
or the model exchange interface.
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
SOURCE = HERE / "VendorMotor3.c"
TEMPLATE = HERE / "modelDescription.xml"
MODEL_IDENTIFIER = "VendorMotor3"
PLATFORM = "x86_64-linux"  # FMI 3.0's platform tuple for 64-bit Linux on x86


def fmi3_headers() -> Path:
    """The folder of fmi3Functions.h inside the installed fmpy (the one the FMU build uses)."""
    from fmus.build import fmi_headers

    folder = fmi_headers(3)
    if folder is None:
        raise FileNotFoundError("the installed fmpy ships no FMI 3.0 headers (c-code/fmi3Functions.h)")
    return folder


def _interface(kind: str) -> str:
    flags = (f'modelIdentifier="{MODEL_IDENTIFIER}" canGetAndSetFMUState="false" '
             'canSerializeFMUState="false" canBeInstantiatedOnlyOncePerProcess="false"')
    if kind == "cs":
        return f'<CoSimulation {flags} canHandleVariableCommunicationStepSize="true"/>'
    return f'<ModelExchange {flags} needsCompletedIntegratorStep="false"/>'


def build_vendor_motor3(out_dir: Path, kind: str = "cs") -> Path:
    """Compile and package one variant of the FMI 3.0 vendor motor.

    Parameters
    ----------
    out_dir : Path
        Folder for the FMU (created if needed).
    kind : {"cs", "me"}
        The interface the modelDescription declares: co-simulation (fixed-step RK4 inside
        fmi3DoStep) or model exchange (the importer integrates the three states).

    Returns
    -------
    Path
        ``out_dir / "VendorMotor3_<kind>.fmu"``.
    """
    if kind not in ("cs", "me"):
        raise ValueError(f"kind must be 'cs' or 'me', got {kind!r}")
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        raise OSError("the FMI 3.0 vendor motor test FMU is built for x86_64 Linux only")
    compiler = shutil.which("gcc")
    if compiler is None:
        raise FileNotFoundError("gcc is not installed")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / f"{MODEL_IDENTIFIER}_{kind}.fmu"
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / f"{MODEL_IDENTIFIER}.so"
        cmd = [compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", f"-I{fmi3_headers()}",
               str(SOURCE), "-o", str(library), "-lm"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"gcc failed ({' '.join(cmd)}):\n{done.stderr}")
        xml = Template(TEMPLATE.read_text()).substitute(interface=_interface(kind))
        # Fixed timestamps: the same build gives the same bytes (the extraction cache is keyed by content).
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in (("modelDescription.xml", xml.encode()),
                               (f"binaries/{PLATFORM}/{MODEL_IDENTIFIER}.so", library.read_bytes()),
                               (f"sources/{SOURCE.name}", SOURCE.read_bytes())):
                info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
                info.external_attr = 0o644 << 16
                z.writestr(info, data, zipfile.ZIP_DEFLATED)
    return fmu
