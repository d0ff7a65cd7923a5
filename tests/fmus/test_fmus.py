"""The three FMUs: compliance, units and structure, state save/restore, two importers, bad input."""

import os
import re
import shutil
import subprocess
import sys
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmus.physics import motor, ports
from fmus.physics.params import validate
from tests.conftest import LIBCOSIM_EXECUTIONS

NAMES = ("Motor", "FlexibleCoupling", "Drillstring")


@pytest.mark.parametrize("name", NAMES)
def test_fmu_validates_without_problems(built_fmus, name):
    assert validate_fmu(str(built_fmus[name])) == []


@pytest.mark.parametrize("name", NAMES)
def test_model_description_is_complete(built_fmus, name):
    comp = {c.model_identifier: c for c in ports.COMPONENTS}[name]
    with zipfile.ZipFile(built_fmus[name]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        names = z.namelist()
    assert root.find("CoSimulation").get("needsExecutionTool") == "false"
    assert root.find("CoSimulation").get("canGetAndSetFMUstate") == "true"
    defined = {u.get("name") for u in root.find("UnitDefinitions")}
    variables = root.find("ModelVariables").findall("ScalarVariable")
    for sv in variables:
        assert sv.get("description"), sv.get("name")
        real = sv.find("Real")
        if real is not None:
            assert real.get("unit") in defined, sv.get("name")
    index = {sv.get("name"): k for k, sv in enumerate(variables, start=1)}
    outputs = {int(u.get("index")): u.get("dependencies") for u in root.find("ModelStructure/Outputs")}
    for port in comp.outputs:
        deps = outputs[index[port.name]]
        assert deps is not None
        assert {int(x) for x in deps.split()} == {index[d] for d in port.depends_on}
    initial = {int(u.get("index")) for u in root.find("ModelStructure/InitialUnknowns")}
    assert initial == {index[p.name] for p in comp.outputs}
    assert all(sv.get("name") in index for sv in variables)
    # every physical parameter is an FMU parameter with a unit
    md = read_model_description(str(built_fmus[name]))
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert set(params) == {p.name for p in comp.parameters}
    # the physics and the requirements travel inside the FMU
    assert any(n.endswith("resources/requirements.txt") for n in names)
    assert any(n.endswith("/drillstring.py") and "drilltwin_physics_" in n for n in names)


def test_motor_fmu_reaches_its_no_load_speed(built_fmus):
    r = simulate_fmu(str(built_fmus["Motor"]), stop_time=1.0, step_size=1e-3, output_interval=1e-3,
                     start_values={"v": 12.0})
    p = validate(motor.PARAMETERS, {})
    assert r["flange.w"][-1] == pytest.approx(motor.no_load_speed(p, 12.0), rel=1e-4)
    # phi is the integral of w
    assert r["flange.phi"][-1] == pytest.approx(np.trapezoid(r["flange.w"], r["time"]), rel=1e-3)


def test_coupling_fmu_follows_its_inputs(built_fmus):
    from fmus.physics import coupling

    r = simulate_fmu(str(built_fmus["FlexibleCoupling"]), stop_time=0.01, step_size=1e-3,
                     start_values={"flange_a.phi": 1.0, "flange_b.phi": 0.2, "flange_a.w": 0.5})
    tau = coupling.coupling_torque(0.8, 5.0) + 2e-3 * 0.5
    assert r["flange_b.tau"][-1] == pytest.approx(tau)
    assert r["flange_a.tau"][-1] == pytest.approx(-tau)
    assert r["shortening"][-1] == pytest.approx(coupling.coupling_shortening(0.8))


def _slave(path, name):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    unzipdir = extract(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    return md, fmu, unzipdir


def test_drillstring_state_save_and_restore_is_exact(built_fmus):
    md, fmu, unzipdir = _slave(built_fmus["Drillstring"], "drillstring")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    watch = [vr[n] for n in ("top.w", "platform.a", "bit.contact_force", "bit_joint.My", "segment[5].x")]
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.setReal([vr["bit_imbalance"], vr["lateral_disturbance"]], [2e-3, 15e-3])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        t, h = 0.0, 1e-3
        fmu.setReal([vr["top.tau"]], [0.2])
        for _ in range(50):
            fmu.doStep(t, h)
            t += h
        state = fmu.getFMUstate()
        first = []
        for k in range(30):
            fmu.doStep(t + k * h, h)
            first.append(fmu.getReal(watch))
        fmu.setFMUstate(state)
        second = []
        for k in range(30):
            fmu.doStep(t + k * h, h)
            second.append(fmu.getReal(watch))
        assert first == second
        assert np.ptp(np.array(first)[:, 0]) > 0  # it really moved
        # serialised state round-trips too
        blob = fmu.serializeFMUstate(state)
        fmu.setFMUstate(fmu.deSerializeFMUstate(blob))
        fmu.doStep(t, h)
        assert fmu.getReal(watch) == first[0]
        fmu.freeFMUstate(state)
        fmu.terminate()
    finally:
        fmu.freeInstance()


def _fresh_process(code, cwd):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_fmu_copied_alone_runs_without_the_drilltwin_package(built_fmus, tmp_path):
    lone = tmp_path / "Drillstring.fmu"
    shutil.copy(built_fmus["Drillstring"], lone)
    code = (
        "import sys\n"
        "from fmpy import simulate_fmu\n"
        "r = simulate_fmu('Drillstring.fmu', stop_time=0.05, step_size=1e-3)\n"
        "assert not any(m == 'fmus' or m.startswith('fmus.') for m in sys.modules), 'imported drilltwin'\n"
        "print(r['bit.contact_force'][-1])\n"
    )
    done = _fresh_process(code, tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert float(done.stdout.strip().splitlines()[-1]) == pytest.approx(20.0, rel=0.05)


def test_fmus_load_and_step_in_libcosim(built_fmus):
    from libcosimpy.CosimEnums import CosimExecutionState
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(step_size=int(1e6))
    LIBCOSIM_EXECUTIONS.append(ex)
    idx = {n: ex.add_local_slave(CosimLocalSlave(fmu_path=str(built_fmus[n]), instance_name=n)) for n in NAMES}
    refs = {n: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for n, i in idx.items()}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    ex.real_initial_value(idx["Motor"], refs["Motor"]["v"], 12.0)
    ex.real_initial_value(idx["FlexibleCoupling"], refs["FlexibleCoupling"]["flange_a.phi"], 0.5)
    assert ex.simulate_until(int(0.5e9))
    assert ex.status().state == CosimExecutionState.STOPPED.value
    w = obs.last_real_values(idx["Motor"], [refs["Motor"]["flange.w"]])[0]
    p = validate(motor.PARAMETERS, {})
    assert w == pytest.approx(motor.no_load_speed(p, 12.0), rel=1e-3)
    tau = obs.last_real_values(idx["FlexibleCoupling"], [refs["FlexibleCoupling"]["flange_b.tau"]])[0]
    from fmus.physics import coupling

    assert tau == pytest.approx(coupling.coupling_torque(0.5, 5.0))
    wob = obs.last_real_values(idx["Drillstring"], [refs["Drillstring"]["bit.contact_force"]])[0]
    assert wob > 0.0


def _run_expecting_error(path, start_values, stop_time=0.05):
    records = []

    def logger(component, instance, status, category, message):
        records.append((status, (category or b"").decode(), message.decode()))

    with pytest.raises(Exception) as err:
        simulate_fmu(str(path), stop_time=stop_time, step_size=1e-3, start_values=start_values,
                     logger=logger, debug_logging=True)
    assert "status 3 (error)" in str(err.value)  # fmi2Error, not fmi2Fatal (fmus/status_shim.c)
    assert all(status != 4 for status, _, _ in records), records
    return " ".join(m for status, category, m in records if status == 3 and category == "logStatusError")


@pytest.mark.parametrize("name,values,expected", [
    ("Motor", {"R": -1.0}, "R = -1"),
    ("Drillstring", {"n_segments": 61}, "n_segments"),
    ("Drillstring", {"E": -2e11}, "E = "),
    ("Drillstring", {"bit_mass": float("nan")}, "bit_mass"),
    ("FlexibleCoupling", {"k_stop": 0.0}, "k_stop"),
])
def test_non_physical_parameter_gives_error_status_naming_it(built_fmus, name, values, expected):
    log = _run_expecting_error(built_fmus[name], values)
    assert expected in log, log


def test_divergence_gives_error_with_time_and_no_nan_output(built_fmus):
    log = _run_expecting_error(built_fmus["Drillstring"], {"max_step": 2e-4}, stop_time=0.5)
    assert "diverged at t = " in log, log


def _logged_slave(path, name):
    """An instantiated FMU2Slave of ``path`` whose log records (status, category, message) are kept."""
    from fmpy.fmi1 import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)

    md, fmu, _ = _slave(path, name)
    records = []

    def logger(env, instance, status, category, message):
        records.append((status, (category or b"").decode(), message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu.instantiate(callbacks=callbacks, loggingOn=True)  # fmu.callbacks keeps them alive
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    return fmu, vr, outputs, records


def _errors_naming(records, text):
    return [m for status, category, m in records if status == 3 and category == "logStatusError" and text in m]


@pytest.mark.parametrize("name,param,value,expected", [
    ("FlexibleCoupling", "k_stop", -5.0, "k_stop = -5.0 N.m/rad is outside (0, inf)"),  # negative stiffness
    ("Drillstring", "bit_mass", -0.8, "bit_mass = -0.8 kg is outside (0, inf)"),  # negative mass
    ("Drillstring", "bit_mass", float("nan"), "bit_mass must be finite, got nan"),
    ("Drillstring", "n_segments", 61, "n_segments = 61 is outside [2, 60]"),
    ("Drillstring", "n_segments", 1, "n_segments = 1 is outside [2, 60]"),
])
def test_bad_parameter_call_returns_fmi2error_and_logs_the_parameter(built_fmus, name, param, value, expected):
    from fmpy.fmi1 import FMICallException

    fmu, vr, _, records = _logged_slave(built_fmus[name], f"bad-{param}")
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        with pytest.raises(FMICallException) as err:
            if isinstance(value, int):
                fmu.setInteger([vr[param]], [value])
            else:
                fmu.setReal([vr[param]], [value])
        assert err.value.status == 3  # fmi2Error (pythonfmu alone returns 4, fmi2Fatal)
        assert _errors_naming(records, f"bad-{param}: non-physical parameter: {expected}"), records
        assert 4 not in {status for status, _, _ in records}  # no record at fmi2Fatal
    finally:
        fmu.freeInstance()


def test_a_non_finite_input_is_refused_by_name_past_the_zero_copy_layer(built_fmus):
    # fmi2SetReal of finite inputs never enters Python (fmus/status_shim.c); a NaN must still reach
    # the Python slave, which refuses it by name
    from fmpy.fmi1 import FMICallException

    fmu, vr, outputs, records = _logged_slave(built_fmus["Motor"], "nan-input")
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal([vr["flange.tau"]], [0.25])
        fmu.doStep(0.0, 1e-3)
        assert fmu.getReal([vr["flange.tau"]]) == [0.25]  # an input written past Python, read back
        with pytest.raises(FMICallException) as err:
            fmu.setReal([vr["v"], vr["flange.tau"]], [12.0, float("nan")])
        assert err.value.status == 3
        assert _errors_naming(records, "nan-input: input flange.tau = nan is not finite"), records
        assert any("zero-copy" in m for _, _, m in records), records
    finally:
        fmu.freeInstance()


def _diverge(fmu, vr, outputs):
    """Run the drillstring with an internal step past its stability limit until doStep fails; returns
    (the exception, outputs after each accepted step, the FMU state saved after the second step)."""
    from fmpy.fmi1 import FMICallException

    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["max_step"]], [2e-4])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    accepted, saved = [], None
    with pytest.raises(FMICallException) as err:
        for k in range(500):
            fmu.doStep(k * 1e-3, 1e-3)
            accepted.append(fmu.getReal(outputs))
            if k == 1:
                saved = fmu.getFMUstate()
    return err.value, accepted, saved


def test_divergence_returns_fmi2error_naming_time_and_variable_and_keeps_outputs_finite(built_fmus):
    fmu, vr, outputs, records = _logged_slave(built_fmus["Drillstring"], "diverging")
    try:
        err, accepted, _ = _diverge(fmu, vr, outputs)
        assert err.function == "fmi2DoStep" and err.status == 3
        step_from = len(accepted) * 1e-3  # the failed step started here
        (message,) = _errors_naming(records, "diverged at t = ")
        found = re.search(r"diverged at t = (\S+) s: (output \S+|segment\[\d+\]|bit|kinetic energy) ", message)
        assert found, message  # the time and the variable
        assert step_from < float(found[1]) <= step_from + 1e-3 + 1e-12  # a time inside the failed step
        assert 4 not in {status for status, _, _ in records}
        # no NaN reaches an output: they keep the last accepted step's values
        after = fmu.getReal(outputs)
        assert np.all(np.isfinite(after)) and after == accepted[-1]
    finally:
        fmu.freeInstance()


def test_after_an_error_the_instance_runs_again_from_a_saved_state_or_a_reset(built_fmus):
    from fmpy.fmi1 import FMICallException

    fmu, vr, outputs, _ = _logged_slave(built_fmus["Drillstring"], "recovering")
    fresh, _, _, _ = _logged_slave(built_fmus["Drillstring"], "reference")
    try:
        _, accepted, saved = _diverge(fmu, vr, outputs)
        # back to the state after step 2: the next accepted step comes out the same again
        fmu.setFMUstate(saved)
        fmu.doStep(2e-3, 1e-3)
        assert fmu.getReal(outputs) == accepted[2]
        fmu.freeFMUstate(saved)
        with pytest.raises(FMICallException, match="status 3"):  # and it diverges again, as before
            for k in range(3, 500):
                fmu.doStep(k * 1e-3, 1e-3)
        assert k == len(accepted)
        # reset straight after that error: a run with the default parameters, as a fresh instance gives it
        runs = []
        for slave in (fmu, fresh):
            if slave is fmu:
                slave.reset()
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            slave.setReal([vr["top.tau"]], [0.2])
            for k in range(50):
                slave.doStep(k * 1e-3, 1e-3)
            runs.append(slave.getReal(outputs))
        assert np.all(np.isfinite(runs[0]))
        assert runs[0] == runs[1]
        assert runs[0][outputs.index(vr["bit.contact_force"])] > 0.0  # it really ran
    finally:
        fmu.freeInstance()
        fresh.freeInstance()


def test_fmus_carry_the_status_shim_in_front_of_pythonfmus_library(built_fmus):
    from importlib.metadata import distribution

    from fmus.build import PYTHONFMU_LIBRARY

    # the installed distribution's file (`import pythonfmu` may find an FMU's embedded copy, without binaries)
    original = distribution("pythonfmu").locate_file(f"pythonfmu/resources/binaries/linux64/{PYTHONFMU_LIBRARY}").read_bytes()
    for name in NAMES:
        with zipfile.ZipFile(built_fmus[name]) as z:
            assert z.read(f"binaries/linux64/{PYTHONFMU_LIBRARY}") == original
            shim = z.read(f"binaries/linux64/{name}.so")
        assert shim != original and b"drilltwin status shim" in shim


def test_without_a_compiler_the_build_keeps_pythonfmus_library_with_one_warning(monkeypatch, caplog, tmp_path):
    from fmus.build import compile_status_shim

    monkeypatch.setenv("CC", "no-such-compiler-drilltwin")
    with caplog.at_level("WARNING", logger="fmus.build"):
        assert compile_status_shim(tmp_path) is None
    (record,) = caplog.records
    assert "no C compiler (no-such-compiler-drilltwin)" in record.message
    assert "fmi2Fatal instead of fmi2Error" in record.message
    assert list(tmp_path.iterdir()) == []


def test_an_fmu_error_leaves_the_importing_process_sound(built_fmus):
    # pythonfmu (<= 0.7.0) drops its references to the instance, its class and its log queue once
    # when a call raises and once more when the instance is freed (PhysicsSlave._balance_references).
    # Unbalanced, the log queue below is freed while the instance still holds it and a later
    # garbage collection of this process crashes (it did, in about one cold CI run in two).
    import gc

    from fmpy.fmi1 import FMICallException

    md, fmu, _ = _slave(built_fmus["Motor"], "refcount-check")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException, match="status 3"):
        fmu.setReal([vr["R"]], [-1.0])
    (slave,) = [o for o in gc.get_objects()
                if type(o).__name__ == "DrilltwinMotor" and o.instance_name == "refcount-check"]
    queue = slave.log_queue
    fmu.freeInstance()
    # references to the queue now: the instance's attribute, `queue`, getrefcount's argument
    assert sys.getrefcount(queue) == 3
    queue.append("still alive")  # a freed list would not take this
    assert slave.log_queue[-1] == "still alive"
    gc.collect()


def test_documented_port_tables_are_generated_from_the_port_tables():
    from pathlib import Path

    from fmus.docs import BEGIN, END, ports_markdown

    page = (Path(__file__).parents[2] / "docs" / "fmus.md").read_text()
    assert page[page.index(BEGIN):page.index(END) + len(END)] == ports_markdown()
