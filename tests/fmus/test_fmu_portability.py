"""The FMUs away from drilltwin: a fresh venv holding only what they declare, a host written in C."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu

from fmus.build import fmi_headers
from fmus.hostenv import host_environment
from fmus.physics import coupling, motor
from fmus.physics.params import validate
from fmus.physics.requirements import REQUIREMENTS

HOST_SOURCE = Path(__file__).with_name("fmi2_host.c")
NAMES = ("Motor", "FlexibleCoupling", "Drillstring")
STOP, STEP = 1.0, 1e-3


@pytest.fixture(scope="module")
def container_fmu(built_fmus, tmp_path_factory):
    """The built-in system as one container FMU, over this session's FMUs."""
    from orchestrator.system.container import export_container
    from orchestrator.system.spec import BUILTIN, SystemSpec, builtin_connections

    spec = SystemSpec(components={inst: built_fmus[ident] for inst, ident in BUILTIN.items()},
                      connections=builtin_connections(), values={"motor": {"v": 12.0}})
    return export_container(spec, tmp_path_factory.mktemp("container") / "DrillTwinSystem.fmu")


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    """tests/fmus/fmi2_host.c compiled against the FMI 2.0 headers fmpy ships."""
    gcc, headers = shutil.which("gcc"), fmi_headers(2)
    if gcc is None or headers is None:
        pytest.skip("needs gcc and fmpy's FMI 2.0 headers")
    exe = tmp_path_factory.mktemp("host") / "fmi2_host"
    subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", f"-I{headers}", str(HOST_SOURCE), "-o", str(exe),
                    "-ldl"], check=True, capture_output=True, text=True)
    return exe


def _clean_env(**extra):
    """This process's environment without the test's PYTHONPATH (the worktree), plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "LD_PRELOAD")}
    env.update(extra)
    return env


def run_c_host(host, fmu, tmp_path, env, start=None, read=()):
    """Run the C host on ``fmu``: set ``start`` {name: value}, step STOP s at STEP, read ``read``.
    Returns (completed process, {name: value})."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(str(fmu), unzipdir=str(tmp_path / Path(fmu).stem))
    args = [f"{vr[n]}={v!r}" for n, v in (start or {}).items()] + [str(vr[n]) for n in read]
    done = subprocess.run([str(host), unzipdir, md.coSimulation.modelIdentifier, md.guid, repr(STOP), repr(STEP),
                           *args], env=env, capture_output=True, text=True, timeout=600)
    by_vr = {int(k[2:]): float(v) for k, v in (line.split("=") for line in done.stdout.splitlines()
                                                  if line.startswith("vr"))}
    return done, {n: by_vr[vr[n]] for n in read if vr[n] in by_vr}


def _in_process(fmu, start, read):
    # fmpy steps a co-simulation FMU at its output interval
    r = simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP, output_interval=STEP, start_values=start or {},
                     output=list(read))
    return {n: float(r[n][-1]) for n in read}


#: The physics modules each FMU imports (its bundle's package, the FMU script imports it).
OWN_PHYSICS = {
    "Motor": {"requirements", "motor", "coupling", "contract", "params", "jit", "slave", "slave_checks"},
    "FlexibleCoupling": {"requirements", "coupling", "contract", "params", "jit", "slave", "slave_checks"},
    "Drillstring": {"requirements", "drillstring", "drillstring_layout", "drillstring_kernels", "modal", "motor",
                    "coupling", "friction", "contract", "params", "jit", "slave", "slave_checks"},
}

LOADED_MODULES = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
md = read_model_description(sys.argv[1])
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(sys.argv[1]), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="probe")
fmu.instantiate()
print(" ".join(sorted(m.partition(".")[2] for m in sys.modules if m.startswith("drilltwin_physics_") and "." in m)))
"""


@pytest.mark.parametrize("name", NAMES)
def test_each_fmu_imports_its_own_physics_only(built_fmus, name, tmp_path):
    done = subprocess.run([sys.executable, "-c", LOADED_MODULES, str(built_fmus[name])], env=_clean_env(),
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert set(done.stdout.split()) == OWN_PHYSICS[name]


#: name -> (start values, outputs read at STOP)
C_HOST_CASES = {
    "Motor": ({}, ("flange.w", "flange.phi", "i")),
    "FlexibleCoupling": ({"flange_a.phi": 1.0, "flange_b.phi": 0.2, "flange_a.w": 0.5}, ("flange_b.tau", "shortening")),
    "Drillstring": ({"top.tau": 0.2}, ("top.w", "bit.contact_force", "platform.a")),
    "container": ({}, ("rotary_speed", "motor_current")),
}


@pytest.mark.parametrize("name", ["Motor", "FlexibleCoupling",
                                  pytest.param("Drillstring", marks=pytest.mark.slow),
                                  pytest.param("container", marks=pytest.mark.slow)])
def test_c_host_runs_the_fmu_twice_unloads_it_and_exits_cleanly(built_fmus, container_fmu, c_host, tmp_path, name):
    fmu = container_fmu if name == "container" else built_fmus[name]
    start, read = C_HOST_CASES[name]
    done, got = run_c_host(c_host, fmu, tmp_path, _clean_env(**host_environment().variables), start, read)
    assert done.returncode == 0, (done.returncode, done.stdout[-2000:], done.stderr[-2000:])
    assert done.stdout.rstrip().endswith("done"), done.stdout[-2000:]
    assert set(got) == set(read), done.stdout[-2000:]
    if name == "Motor":
        p = validate(motor.PARAMETERS, {})
        assert got["flange.w"] == pytest.approx(motor.no_load_speed(p, 12.0), rel=1e-4)
    elif name == "FlexibleCoupling":
        c = validate(coupling.PARAMETERS, {})
        assert got["flange_b.tau"] == pytest.approx(coupling.coupling_torque(0.8, c["k_stop"]) + c["c_t"] * 0.5,
                                                    rel=1e-12)
        assert got["shortening"] == pytest.approx(coupling.coupling_shortening(0.8), rel=1e-12)
    else:
        # the numbers fmpy gets stepping the same FMU in this Python process (platform.a, a mean
        # acceleration over the step from a difference of speeds, agrees to 1.5e-8 only)
        assert got == pytest.approx(_in_process(fmu, start, read), rel=1e-6, abs=1e-12)
        if name == "container":
            assert abs(got["rotary_speed"]) > 1.0  # the system really turned


def _stdlib_only_python(root: Path) -> Path:
    """A Python home with this interpreter's standard library and no third-party package."""
    lib = Path(sys.base_prefix) / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
    home_lib = root / "lib" / lib.name
    (home_lib / "site-packages").mkdir(parents=True)
    for entry in lib.iterdir():
        if entry.name != "site-packages":
            (home_lib / entry.name).symlink_to(entry)
    return root


def test_a_missing_requirement_fails_instantiate_with_an_error_naming_it(built_fmus, c_host, tmp_path):
    home = _stdlib_only_python(tmp_path / "python")
    env = _clean_env(**host_environment().variables)
    env.update(PYTHONHOME=str(home))
    env.pop("PYTHONPATH", None)
    done, _ = run_c_host(c_host, built_fmus["Motor"], tmp_path, env)
    assert done.returncode == 1 and "fmi2Instantiate failed" in done.stdout, done.stdout
    logged = done.stdout.split("\nlog ")[0]  # the first message, over its lines
    assert logged.startswith("log 3 "), done.stdout  # 3: fmi2Error
    assert "'numpy'" in logged and REQUIREMENTS["numpy"][0] in logged, logged


@pytest.mark.slow
def test_each_fmu_runs_in_a_fresh_venv_holding_only_fmpy_and_its_requirements(built_fmus, container_fmu, tmp_path):
    fmus = {**built_fmus, "container": container_fmu}
    venvs = {}  # requirements.txt text -> venv: the FMUs that declare the same share one
    for name, fmu in fmus.items():
        with zipfile.ZipFile(fmu) as z:
            requirements = z.read("resources/requirements.txt").decode()
        if requirements not in venvs:
            folder = tmp_path / f"venv{len(venvs)}"
            subprocess.run([sys.executable, "-m", "venv", str(folder)], check=True)
            (folder / "requirements.txt").write_text(requirements)
            subprocess.run([str(folder / "bin" / "pip"), "install", "--quiet", "fmpy", "-r",
                            str(folder / "requirements.txt")], check=True, env=_clean_env())
            venvs[requirements] = folder
        python = venvs[requirements] / "bin" / "python"
        # nothing the FMUs do not declare: no scipy, no drilltwin
        for absent in ("scipy", "fmus", "orchestrator"):
            probe = subprocess.run([str(python), "-c", f"import {absent}"], env=_clean_env(), cwd=tmp_path,
                                   capture_output=True)
            assert probe.returncode != 0, (name, absent)
        out = tmp_path / f"{name}.csv"
        done = subprocess.run([str(venvs[requirements] / "bin" / "fmpy"), "simulate", str(fmu), "--stop-time",
                               repr(STOP), "--output-file", str(out)], env=_clean_env(), cwd=tmp_path,
                              capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, (name, done.stdout[-2000:], done.stderr[-2000:])
        rows = np.genfromtxt(out, delimiter=",", names=True)
        assert rows["time"][-1] == pytest.approx(STOP)
        assert np.isfinite(rows[-1].tolist()).all(), name
        if name == "Motor":
            p = validate(motor.PARAMETERS, {})
            assert rows["flangew"][-1] == pytest.approx(motor.no_load_speed(p, 12.0), rel=1e-4)
        if name == "container":
            assert abs(rows["rotary_speed"][-1]) > 1.0
