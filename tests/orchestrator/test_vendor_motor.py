"""A vendor motor in the motor slot: a hand-written C FMU (not pythonfmu), compiled with gcc at test
time, with its own variable names, rpm speed and braking-positive load torque, plugged in through a
map file; against the built-in motor on the same system and parameters."""

import importlib.util
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fmus.errors import InputError
from fmus.physics import motor
from orchestrator.cosim.isolation import needs_isolation, run_isolated
from orchestrator.cosim.me_slave import MESlave
from orchestrator.cosim.slave import Slave
from orchestrator.experiments.run import run_values
from orchestrator.system.vendor import read_map, replace_component

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("vendor_motor_build", HERE.parent / "vendor_motor" / "build.py")
vendor_build = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(vendor_build)

STOP, SETTLED = 5.0, 1.0  # [s] run length; means taken after the start-up transient
SPEED, CURRENT, MOTOR_SPEED = ("drillstring", "top.w"), ("motor", "i"), ("motor", "flange.w")
RECORD = [SPEED, CURRENT, MOTOR_SPEED]

MAP = textwrap.dedent("""\
    [variables]
    v = "U_supply"
    "flange.tau" = { name = "T_load", sign = -1 }
    "flange.w" = { name = "omega_rpm", unit = "rpm" }
    "flange.phi" = "angle"
    i = "I_armature"
    [parameters]
    R = "Ra"
    L = "La"
    k = "Kt"
    J = "Jrotor"
    b = "Bvisc"
    ratio = "gear"
    eta = "efficiency"
    """)

# Our motor's parameters, set explicitly so the vendor FMU (whose own defaults differ) gets them.
PARAMS = {p.name: p.default for p in motor.PARAMETERS if p.name != "max_step"}

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed: cannot build the C vendor motor")


@pytest.fixture(scope="module")
def vendor_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("vendor")


@pytest.fixture(scope="module")
def map_file(vendor_dir):
    path = vendor_dir / "map.toml"
    path.write_text(MAP)
    return path


@pytest.fixture(scope="module")
def system_12v(system):
    """The built-in system at 12 V with our motor's parameters written out."""
    return system.with_values({"motor": {"v": 12.0, **PARAMS}})


def settled_means(result):
    after = result.time >= SETTLED
    return tuple(result[key][after].mean() for key in RECORD)


def run(spec, check=None):
    """Settled means of RECORD (contract names, also on the vendor motor); ``check(master)`` is
    called after the run, before the instances are freed."""
    with spec.master() as m:
        r = m.run(STOP, spec.values, record=RECORD)
        if check is not None:
            check(m)
    return settled_means(r)


@pytest.fixture(scope="module")
def builtin_means(system_12v):
    speed, current, motor_speed = run(system_12v, lambda m: assert_slave_kind(m, Slave))
    assert speed > 5.0 and current > 0.05  # a running, loaded motor: the comparison is not of zeros
    return speed, current, motor_speed


def assert_slave_kind(master, kind):
    assert type(master.slaves["motor"]) is kind


def vendor_system(system, vendor_dir, map_file, **variant):
    fmu = vendor_build.build_vendor_motor(vendor_dir, **variant)
    return replace_component(system, "motor", fmu, read_map(map_file))


def assert_within_2_percent(vendor, builtin):
    speed, current, motor_speed = vendor
    print(f"vendor/builtin - 1: rotary speed {speed / builtin[0] - 1:+.2e}, current {current / builtin[1] - 1:+.2e}, "
          f"motor speed {motor_speed / builtin[2] - 1:+.2e}")
    assert speed == pytest.approx(builtin[0], rel=0.02)
    assert current == pytest.approx(builtin[1], rel=0.02)
    assert motor_speed == pytest.approx(builtin[2], rel=0.02)


def test_cosimulation_vendor_motor_matches_builtin(system_12v, vendor_dir, map_file, builtin_means):
    spec = vendor_system(system_12v, vendor_dir, map_file, kind="cs")
    assert spec.values["motor"] == {"U_supply": 12.0, "Ra": 2.5, "La": 2e-3, "Kt": 0.02, "Jrotor": 5e-6,
                                    "Bvisc": 1e-6, "gear": 50.0, "efficiency": 0.7}
    by_target = {(c.target, c.target_var): c for c in spec.connections}
    assert by_target["coupling", "flange_a.w"].source_var == "omega_rpm"
    assert by_target["coupling", "flange_a.w"].factor == pytest.approx(2 * np.pi / 60)
    assert by_target["motor", "T_load"].factor == -1.0
    assert not needs_isolation(spec)
    assert_within_2_percent(run(spec, lambda m: assert_slave_kind(m, Slave)), builtin_means)


def test_model_exchange_vendor_motor_is_integrated_by_the_master(system_12v, vendor_dir, map_file, builtin_means):
    spec = vendor_system(system_12v, vendor_dir, map_file, kind="me")
    assert_within_2_percent(run(spec, lambda m: assert_slave_kind(m, MESlave)), builtin_means)


def test_contract_names_reach_the_vendor_motor(system_12v, vendor_dir, map_file):
    """Values given later in our names (a scenario's supply voltage) are converted too."""
    spec = vendor_system(system_12v, vendor_dir, map_file, kind="cs").with_values({"motor": {"v": -6.0}})
    assert spec.values["motor"]["U_supply"] == -6.0 and "v" not in spec.values["motor"]


def test_vendor_motor_without_fmu_state_runs(system_12v, vendor_dir, map_file, builtin_means):
    """canGetAndSetFMUstate=false: the master never needs the FMU state; the build really refuses it."""
    spec = vendor_system(system_12v, vendor_dir, map_file, kind="cs", state=False)
    assert spec.master().fmus["motor"].interface.canGetAndSetFMUstate is False

    def refuses_state(master):
        with pytest.raises(Exception, match="fmi2GetFMUstate"):
            master.slaves["motor"].fmu.getFMUstate()

    assert_within_2_percent(run(spec, refuses_state), builtin_means)


@pytest.mark.slow  # one process per run: 55 s on the shared machine
def test_once_per_process_vendor_motor_runs_in_processes_of_its_own(system_12v, vendor_dir, map_file, builtin_means):
    spec = vendor_system(system_12v, vendor_dir, map_file, kind="cs", once_per_process=True)
    assert needs_isolation(spec) and not needs_isolation(system_12v)
    first = settled_means(run_isolated(spec, STOP, record=RECORD))
    assert_within_2_percent(first, builtin_means)
    # The high-level run isolates it by itself, and again gives the same run.
    measurements, _, _ = run_values(spec, {}, STOP)
    after = measurements["time"].to_numpy() >= SETTLED
    assert measurements["rotary_speed"].to_numpy()[after].mean() == pytest.approx(first[0], rel=1e-9)
    assert measurements["motor_current"].to_numpy()[after].mean() == pytest.approx(first[1], rel=1e-9)
    # Neither run instantiated it here: the first instance in this process is accepted, a second refused.
    with spec.master() as m:
        m.run(0.01, spec.values)
        with pytest.raises(InputError, match="VendorMotor_cs_state_once.fmu.*canBeInstantiatedOnlyOncePerProcess"):
            with spec.master() as again:
                again.run(0.01, spec.values)


def bad_map(map_file, old, new):
    text = MAP.replace(old, new)
    assert text != MAP
    path = map_file.with_name("bad.toml")
    path.write_text(text)
    return path


@pytest.mark.parametrize("old,new,named", [
    ('i = "I_armature"', 'i = "I_arm"', "'I_arm'.*did you mean I_armature"),
    ('"flange.phi" = "angle"\n', "", "flange.phi left unmapped"),
    ('unit = "rpm"', 'unit = "rad/s"', "unit 'rad/s'.*declares 'omega_rpm' in 'rpm'"),
    ('i = "I_armature"', 'i = { name = "I_armature", unit = "rpm" }', "unit 'rpm'.*declares 'I_armature' in 'A'"),
    ('R = "Ra"', 'R = "Rarm"', "parameter 'R'.*no variable 'Rarm'"),
    ('R = "Ra"', 'R = "U_supply"', "'U_supply' is an input, not a parameter"),
    ('i = "I_armature"', 'i = "I_armature"\nomega = "omega_rpm"', "'omega' is no port of the motor contract"),
    ("sign = -1", "sign = 2", "sign must be 1 or -1"),
])
def test_bad_map_is_rejected_naming_the_culprit(system_12v, vendor_dir, map_file, old, new, named):
    fmu = vendor_build.build_vendor_motor(vendor_dir, kind="cs")
    with pytest.raises(InputError, match=named):
        replace_component(system_12v, "motor", fmu, read_map(bad_map(map_file, old, new)))


def test_value_without_counterpart_is_rejected(system_12v, vendor_dir, map_file):
    fmu = vendor_build.build_vendor_motor(vendor_dir, kind="cs")
    with pytest.raises(InputError, match="motor.max_step"):
        replace_component(system_12v.with_values({"motor": {"max_step": 1e-5}}), "motor", fmu, read_map(map_file))


def test_replacing_a_replaced_motor_is_refused(system_12v, vendor_dir, map_file):
    fmu = vendor_build.build_vendor_motor(vendor_dir, kind="cs")
    once = replace_component(system_12v, "motor", fmu, read_map(map_file))
    with pytest.raises(InputError, match="motor.angle is no port of the motor contract"):
        replace_component(once, "motor", fmu, read_map(map_file))


def test_parameters_reach_the_vendor_motor(system, vendor_dir, map_file, builtin_means, caplog):
    """Without our parameters the vendor motor runs on its own defaults (k ratio 1.6 V.s/rad, not
    1.0), and says so: the 2 % agreement above is the parameter mapping's doing."""
    spec = vendor_system(system, vendor_dir, map_file, kind="cs")
    assert "runs on its own start values for" in caplog.text and "R 1 (built-in 2.5) Ohm" in caplog.text
    assert spec.values["motor"] == {"U_supply": 12.0}
    speed, _, _ = run(spec)
    assert speed < 0.8 * builtin_means[0]


def test_replaced_system_round_trips_through_ssp(system_12v, vendor_dir, map_file, tmp_path):
    """What `--replace` writes for the user: the SSD carries the vendor motor, its sign and rpm."""
    from orchestrator.system.ssp_read import read_ssp
    from orchestrator.system.ssp_write import export_ssp

    spec = vendor_system(system_12v, vendor_dir, map_file, kind="cs")
    back = read_ssp(export_ssp(spec, tmp_path / "vendor.ssp"))
    assert back.values["motor"] == pytest.approx(spec.values["motor"])
    assert back.aliases == spec.aliases  # our names (v, i, R, ...) still reach the vendor's variables
    runs = []
    for s in (spec, back):
        with s.master() as m:
            runs.append(m.run(1.5, s.values, record=[SPEED, ("motor", "I_armature"), CURRENT]))
    for key in (SPEED, ("motor", "I_armature"), CURRENT):
        np.testing.assert_allclose(runs[1][key], runs[0][key], rtol=1e-9, atol=1e-12)


def test_simulate_replace_cli_runs_the_vendor_motor_and_writes_its_ssp(vendor_dir, map_file, bounce, tmp_path):
    import pandas as pd

    from orchestrator.cli import main
    from orchestrator.system.ssp_read import read_ssp

    fmu = vendor_build.build_vendor_motor(vendor_dir / "cli", kind="cs")
    out, ours, ssp = tmp_path / "vendor.csv", tmp_path / "ours.csv", tmp_path / "vendor.ssp"
    args = ["simulate", "--scenario", str(bounce), "--duration", "2", "--seed", "1"]
    same = [x for k, v in PARAMS.items() for x in ("--set", f"motor.{k}={v}")]  # our names, mapped
    assert main(args + same + ["--replace", f"motor={fmu}", "--map", str(map_file), "--write-ssp", str(ssp),
                               "--out", str(out)]) == 0
    assert main(args + ["--out", str(ours)]) == 0
    a, b = pd.read_csv(out), pd.read_csv(ours)
    assert a["motor_current"].iloc[1000:].mean() == pytest.approx(b["motor_current"].iloc[1000:].mean(), rel=0.02)
    assert a["rotary_speed"].iloc[1000:].mean() == pytest.approx(b["rotary_speed"].iloc[1000:].mean(), rel=0.02)
    assert Path(read_ssp(ssp).components["motor"]).name.startswith("VendorMotor")
    # the SSP it wrote runs the same system again, with the scenario's motor.v and our names
    again = tmp_path / "again.csv"
    assert main(args + same + ["--system", str(ssp), "--out", str(again)]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(again), a)
    assert main(args + ["--replace", f"motor={fmu}", "--out", str(out)]) == 2  # --map missing
