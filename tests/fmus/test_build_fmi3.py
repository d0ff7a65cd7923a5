"""FMI 3.0 builds (`fmus build --fmi-version 3.0`, pythonfmu3): the same physics as the FMI 2.0
build, so the two agree to 1e-9 through fmpy on the same inputs, and through our master on the
whole system; bad input is reported by the FMU in its log; a C host runs them and exits cleanly."""

import gc
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

pytest.importorskip("pythonfmu3")

STEP = 1e-3


@pytest.fixture(scope="module")
def fmi3_fmus(tmp_path_factory):
    """The FMI 3.0 FMUs, built through the CLI."""
    from orchestrator.cli import main

    out = tmp_path_factory.mktemp("fmi3")
    assert main(["fmus", "build", "--fmi-version", "3.0", "--out", str(out)]) == 0
    return {name: out / f"{name}.fmu" for name in ("Motor", "FlexibleCoupling", "Drillstring")}


def _inputs(t, columns):
    """A structured input table for simulate_fmu: smooth, non-trivial signals per input."""
    rows = np.zeros(len(t), dtype=[("time", float)] + [(c, float) for c in columns])
    rows["time"] = t
    for k, c in enumerate(columns):
        rows[c] = (k + 1) * 0.3 * np.sin((k + 2) * 3.0 * t) + (12.0 if c == "v" else 0.0)
    return rows


def _both(built_fmus, fmi3_fmus, name, stop, inputs=()):
    t = np.arange(0.0, stop + STEP / 2, STEP)
    table = _inputs(t, inputs) if inputs else None
    runs = [simulate_fmu(str(f[name]), stop_time=stop, step_size=STEP, output_interval=STEP, input=table)
            for f in (built_fmus, fmi3_fmus)]
    return runs


def _assert_agree(fmi2, fmi3, name):
    assert fmi2.dtype.names == fmi3.dtype.names
    worst = 0.0
    for col in fmi2.dtype.names:
        a, b = fmi2[col], fmi3[col]
        scale = max(1.0, float(np.max(np.abs(a))))
        worst = max(worst, float(np.max(np.abs(a - b))) / scale)
    print(f"{name}: FMI 3.0 vs 2.0 build, largest difference / max(1, |signal|): {worst:.1e}")
    assert worst <= 1e-9


def test_fmi3_builds_validate_and_declare_units_and_dependencies(fmi3_fmus):
    for name, fmu in fmi3_fmus.items():
        assert validate_fmu(str(fmu)) == [], name
        md = read_model_description(str(fmu))
        assert md.fmiVersion == "3.0"
        by_name = {v.name: v for v in md.modelVariables}
        assert by_name["time"].causality == "independent"
        assert all(v.unit for v in md.modelVariables if v.type == "Float64"), name
    coupling = read_model_description(str(fmi3_fmus["FlexibleCoupling"]))
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in coupling.outputs}
    assert "flange_a.phi" in deps["flange_a.tau"]  # feedthrough declared: no false algebraic loop
    motor = read_model_description(str(fmi3_fmus["Motor"]))
    assert all(u.dependencies == [] for u in motor.outputs)  # integral causality


def test_motor_fmi3_build_agrees_with_fmi2_through_fmpy(built_fmus, fmi3_fmus):
    fmi2, fmi3 = _both(built_fmus, fmi3_fmus, "Motor", 0.5, inputs=("v", "flange.tau"))
    assert np.max(np.abs(fmi2["i"])) > 0.1  # a driven, loaded motor
    _assert_agree(fmi2, fmi3, "Motor")


@pytest.mark.slow
def test_coupling_and_drillstring_fmi3_builds_agree_with_fmi2_through_fmpy(built_fmus, fmi3_fmus):
    fmi2, fmi3 = _both(built_fmus, fmi3_fmus, "FlexibleCoupling", 0.2,
                       inputs=("flange_a.phi", "flange_a.w", "flange_b.phi", "flange_b.w"))
    assert np.max(np.abs(fmi2["flange_a.tau"])) > 0.0
    _assert_agree(fmi2, fmi3, "FlexibleCoupling")
    fmi2, fmi3 = _both(built_fmus, fmi3_fmus, "Drillstring", 0.2, inputs=("top.tau",))
    _assert_agree(fmi2, fmi3, "Drillstring")


@pytest.mark.slow
def test_system_of_fmi3_builds_runs_in_our_master_as_the_fmi2_one(built_fmus, fmi3_fmus):
    from dataclasses import replace

    from orchestrator.cosim.fmi3 import Slave3
    from orchestrator.system.spec import BUILTIN, builtin_system

    fmi2 = replace(builtin_system(), components={name: built_fmus[ident] for name, ident in BUILTIN.items()})
    fmi3 = replace(fmi2, components={name: fmi3_fmus[ident] for name, ident in BUILTIN.items()})
    record = [("motor", "i"), ("drillstring", "top.w"), ("drillstring", "platform.a")]
    runs = []
    for spec in (fmi2, fmi3):
        with spec.master() as m:
            runs.append(m.run(1.0, spec.values, record=record))
            kinds = {type(s) for s in m.slaves.values()}
    assert kinds == {Slave3}
    for key in record:
        np.testing.assert_allclose(runs[1][key], runs[0][key], rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(runs[0][key]))))


def test_bad_parameter_is_refused_by_the_fmi3_fmu_naming_it(fmi3_fmus):
    """The FMU's own message, through the FMI 3.0 log callback, reaches the master's error."""
    from fmus.errors import SimulationError
    from orchestrator.cosim.fmu import load_fmu
    from orchestrator.cosim.master import Master

    # pythonfmu3 returns fmi3Fatal for it (no status shim for FMI 3.0, see fmus/physics/slave3.py)
    with pytest.raises(SimulationError, match=r"motor: setting R = -1.0 failed: motor: non-physical parameter: "
                                              r"R = -1.0 Ohm is outside \(0, inf\).*status 4 \(fatal\)"):
        with Master({"motor": load_fmu(fmi3_fmus["Motor"])}, []) as m:
            m.run(0.01, {"motor": {"R": -1.0}})
    gc.collect()  # the references pythonfmu3 releases twice on an exception are balanced: no crash here


def test_a_non_finite_input_is_refused_by_the_fmi3_fmu(fmi3_fmus):
    from fmus.errors import SimulationError
    from orchestrator.cosim.fmu import load_fmu
    from orchestrator.cosim.master import Master

    with pytest.raises(SimulationError, match=r"input v = nan is not finite"):
        with Master({"motor": load_fmu(fmi3_fmus["Motor"])}, []) as m:
            m.run(0.01, {"motor": {"v": float("nan")}})
    gc.collect()


def test_cli_refuses_an_unknown_fmi_version(tmp_path, capsys):
    from orchestrator.cli import main

    assert main(["fmus", "build", "--fmi-version", "2.1", "--out", str(tmp_path / "x")]) == 2
    assert "--fmi-version '2.1': expected 2.0 or 3.0" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


HOST3_SOURCE = Path(__file__).with_name("fmi3_host.c")


@pytest.fixture(scope="module")
def c_host3(tmp_path_factory):
    """tests/fmus/fmi3_host.c compiled against the FMI 3.0 headers fmpy ships."""
    from fmus.build import fmi_headers

    gcc, headers = shutil.which("gcc"), fmi_headers(3)
    if gcc is None or headers is None:
        pytest.skip("needs gcc and fmpy's FMI 3.0 headers")
    exe = tmp_path_factory.mktemp("host3") / "fmi3_host"
    subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", f"-I{headers}", str(HOST3_SOURCE), "-o",
                    str(exe), "-ldl"], check=True, capture_output=True, text=True)
    return exe


#: name -> (start values, outputs read at 1 s), as test_fmu_portability's C host cases
C_HOST3_CASES = {
    "Motor": ({}, ("flange.w", "flange.phi", "i")),
    "FlexibleCoupling": ({"flange_a.phi": 1.0, "flange_b.phi": 0.2, "flange_a.w": 0.5},
                         ("flange_b.tau", "shortening")),
    "Drillstring": ({"top.tau": 0.2}, ("top.w", "bit.contact_force", "platform.a")),
}


@pytest.mark.parametrize("name", ["Motor", "FlexibleCoupling", pytest.param("Drillstring", marks=pytest.mark.slow)])
def test_c_host_runs_the_fmi3_fmu_twice_unloads_it_and_exits_cleanly(fmi3_fmus, c_host3, tmp_path, name):
    """A fresh compile cache: pythonfmu3's library alone crashes at exit after numba compiled
    (status 134, "free(): corrupted unsorted chunks"; see fmus/exit_shim3.c)."""
    from fmus.hostenv import host_environment
    from fmus.physics import coupling, motor
    from fmus.physics.params import validate

    fmu = fmi3_fmus[name]
    start, read = C_HOST3_CASES[name]
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(str(fmu), unzipdir=str(tmp_path / name))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "LD_PRELOAD")}
    env.update(host_environment().variables, DRILLTWIN_CACHE=str(tmp_path / "cache"))
    args = [f"{vr[n]}={v!r}" for n, v in start.items()] + [str(vr[n]) for n in read]
    done = subprocess.run([str(c_host3), unzipdir, md.coSimulation.modelIdentifier, md.instantiationToken, "1.0",
                           repr(STEP), *args], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, (done.returncode, done.stdout[-2000:], done.stderr[-2000:])
    assert done.stdout.rstrip().endswith("done"), done.stdout[-2000:]
    by_vr = {int(k[2:]): float(v) for k, v in (line.split("=") for line in done.stdout.splitlines()
                                                  if line.startswith("vr"))}
    got = {n: by_vr[vr[n]] for n in read if vr[n] in by_vr}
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
        r = simulate_fmu(str(fmu), stop_time=1.0, step_size=STEP, output_interval=STEP, start_values=start,
                         output=list(read))
        assert got == pytest.approx({n: float(r[n][-1]) for n in read}, rel=1e-6, abs=1e-12)
