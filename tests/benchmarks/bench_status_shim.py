"""Per-call cost of the FMI status shim (fmus/status_shim.c): the built Motor FMU, called through
its shim and straight through pythonfmu's library beside it, alternately.

    python tests/benchmarks/bench_status_shim.py [--calls 5000] [--rounds 30]

The master's hot calls (fmi2SetReal, fmi2DoStep, fmi2GetReal of one value, through ctypes.PyDLL as
orchestrator.cosim.master calls a pythonfmu FMU) are timed in both, per call, best of the rounds; prints
the times and their ratio (target: no measurable difference, ratio 1.00 within the noise).
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmus.build import PYTHONFMU_LIBRARY
from orchestrator.system.spec import builtin_fmu_dir


def instance(unzipdir: Path, md, name):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir), modelIdentifier="Motor", instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def hot_calls(fmu, vr_in, vr_out):
    dll = ctypes.PyDLL(fmu.dll._name)
    comp = fmu.component
    vin, vout = (ctypes.c_uint * 1)(vr_in), (ctypes.c_uint * 1)(vr_out)
    x, y = (ctypes.c_double * 1)(12.0), (ctypes.c_double * 1)()
    set_real, do_step, get_real = dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2GetReal
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    for f in (set_real, get_real):
        f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
    state = {"t": 0.0}

    def run(n):
        t = state["t"]
        t0 = time.process_time()
        for _ in range(n):
            set_real(comp, vin, 1, x)
            do_step(comp, t, 1e-3, 1)
            get_real(comp, vout, 1, y)
            t += 1e-3
        state["t"] = t
        return (time.process_time() - t0) / n

    return run


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=5000, help="steps (setReal + doStep + getReal) per round")
    ap.add_argument("--rounds", type=int, default=30, help="timed rounds of each, the best counts")
    args = ap.parse_args()
    path = builtin_fmu_dir() / "Motor.fmu"
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with tempfile.TemporaryDirectory(prefix="bench_shim_") as tmp:
        shimmed = Path(extract(str(path), unzipdir=str(Path(tmp) / "shimmed")))
        plain = Path(extract(str(path), unzipdir=str(Path(tmp) / "plain")))
        lib = plain / "binaries" / "linux64"
        if not (lib / PYTHONFMU_LIBRARY).exists():
            raise SystemExit(f"{path} carries no status shim (built without gcc?)")
        shutil.copyfile(lib / PYTHONFMU_LIBRARY, lib / "Motor.so")  # the FMU as pythonfmu builds it
        runs = {"shim": hot_calls(instance(shimmed, md, "shim"), vr["v"], vr["flange.w"]),
                "pythonfmu": hot_calls(instance(plain, md, "plain"), vr["v"], vr["flange.w"])}
        for run in runs.values():
            run(1000)  # warm-up
        best = {k: float("inf") for k in runs}
        for r in range(args.rounds):  # alternately, each first in turn, so the machine's load hits both
            for k in sorted(runs, reverse=r % 2 == 1):
                best[k] = min(best[k], runs[k](args.calls))
    print(f"setReal + doStep + getReal, CPU per step (best of {args.rounds} rounds of {args.calls}):")
    print(f"  through the status shim : {best['shim'] * 1e6:7.3f} us")
    print(f"  pythonfmu's library     : {best['pythonfmu'] * 1e6:7.3f} us")
    print(f"  ratio shim / pythonfmu  : {best['shim'] / best['pythonfmu']:.3f} (target: 1.00 within the noise)")


if __name__ == "__main__":
    main()
