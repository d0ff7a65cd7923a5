"""Start-up: of a single `drilltwin simulate`, and of the FMUs run standalone by `fmpy simulate`.

    python tests/benchmarks/bench_startup.py

`drilltwin simulate`: warm (FMUs built, compiled physics cached) and cold (a fresh cache folder:
the FMUs are built, extracted and their kernels compiled). Prints the wall time of a 2.1 s
simulation (the shortest past the scenario's settling time; its own stepping takes about 0.2 s),
so the figure bounds the start-up overhead: interpreter, imports, FMU checks and extraction,
instantiation, compilation.

Standalone FMUs: `fmpy simulate Drillstring.fmu --stop-time 1` and the same for the container
FMU, each in a new process and a fresh cache folder: the first run after the build (fmpy extracts
the FMU into a new temporary folder and the kernels compile into the user cache), then a second
(a new extraction again; the compiled kernels come from the cache). Targets: second <= 2 s, first
<= 20 s.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time


def _timed(cmd, env):
    """Wall and CPU time [s] of one command (CPU: of the process and its children, what a shared
    machine does not inflate by waiting for a core)."""
    t0, c0 = time.perf_counter(), os.times()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    elapsed, c1 = time.perf_counter() - t0, os.times()
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
    return elapsed, (c1.children_user + c1.children_system) - (c0.children_user + c0.children_system)


def run(env):
    """One `drilltwin simulate` of 2.1 s."""
    with tempfile.TemporaryDirectory() as out:
        return _timed([sys.executable, "-m", "orchestrator.cli", "simulate", "--scenario", "NORMAL",
                       "--duration", "2.1", "--out", f"{out}/run.csv"], env)


def _fmpy():
    found = shutil.which("fmpy")
    return [found] if found else [sys.executable, "-c", "from fmpy.command.cli import main; main()"]


def standalone(env, what: str) -> tuple:
    """(first, second) `fmpy simulate ... --stop-time 1` of the Drillstring FMU (``what`` =
    "Drillstring") or the container FMU ("container"), built into a fresh cache folder."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(env, DRILLTWIN_CACHE=cache)
        if what == "container":
            fmu = f"{cache}/DrillTwinSystem.fmu"
            _timed([sys.executable, "-m", "orchestrator.cli", "fmus", "container", "--out", fmu], env)
        else:
            _timed([sys.executable, "-m", "orchestrator.cli", "fmus", "build", "--out", f"{cache}/fmus",
                    "--only", what], env)
            fmu = f"{cache}/fmus/{what}.fmu"
        # the FMU alone: nothing of the worktree on the path
        alone = {k: v for k, v in env.items() if k != "PYTHONPATH"}
        cmd = _fmpy() + ["simulate", fmu, "--stop-time", "1", "--output-file", f"{cache}/out.csv"]
        return _timed(cmd, alone), _timed(cmd, alone)


def main():
    env = dict(os.environ)
    run(env)  # make sure the default cache is warm
    warm = min(run(env) for _ in range(3))
    with tempfile.TemporaryDirectory() as cache:
        cold = run(dict(env, DRILLTWIN_CACHE=cache))
    print(f"warm start-up of `drilltwin simulate` (2.1 s simulated): {warm[0]:.2f} s wall, {warm[1]:.2f} s CPU (target <= 3 s)")
    print(f"cold start-up (fresh cache: build, extract, compile):     {cold[0]:.2f} s wall, {cold[1]:.2f} s CPU (target <= 30 s)")
    for what in ("Drillstring", "container"):
        first, second = standalone(env, what)
        label = "Drillstring.fmu" if what == "Drillstring" else "container FMU  "
        print(f"`fmpy simulate` {label} --stop-time 1, first run after the build: {first[0]:.2f} s wall, "
              f"{first[1]:.2f} s CPU (target <= 20 s)")
        print(f"`fmpy simulate` {label} --stop-time 1, second run, new process:   {second[0]:.2f} s wall, "
              f"{second[1]:.2f} s CPU (target <= 2 s)")


if __name__ == "__main__":
    main()
