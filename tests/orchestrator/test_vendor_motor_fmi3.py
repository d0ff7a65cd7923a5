"""An FMI 3.0 vendor motor in the motor slot: a hand-written C FMU compiled with gcc at test time
against fmpy's FMI 3.0 headers, with names unlike ours, speed in rpm and braking-positive load
torque, plugged in through a map file, co-simulation and model exchange; against the built-in
motor on the same system and parameters. Also the archive checks on FMI 3.0 FMUs."""

import importlib.util
import platform
import shutil
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus.errors import InputError
from fmus.physics import motor
from orchestrator.cosim.fmi3 import MESlave3, Slave3
from orchestrator.cosim.fmu import load_fmu
from orchestrator.cosim.slave import Slave
from orchestrator.system.vendor import read_map, replace_component

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("vendor_motor3_build", HERE.parent / "vendor_motor3" / "build.py")
vendor3 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(vendor3)

STOP, SETTLED = 5.0, 1.0  # [s] run length; means taken after the start-up transient
RECORD = [("drillstring", "top.w"), ("motor", "i"), ("motor", "flange.w")]

MAP = textwrap.dedent("""\
    [variables]
    v = "Voltage"
    "flange.tau" = { name = "LoadTorque", sign = -1 }
    "flange.w" = { name = "SpeedRpm", unit = "rpm" }
    "flange.phi" = "ShaftAngle"
    i = "ArmatureCurrent"
    [parameters]
    R = "R_a"
    L = "L_a"
    k = "K_m"
    J = "J_m"
    b = "B_m"
    ratio = "GearRatio"
    eta = "GearEfficiency"
    """)

PARAMS = {p.name: p.default for p in motor.PARAMETERS if p.name != "max_step"}

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None or platform.machine() != "x86_64"
                                or platform.system() != "Linux",
                                reason="the C FMI 3.0 vendor motor is built with gcc on x86_64 Linux")


@pytest.fixture(scope="module")
def vendor_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("vendor3")


@pytest.fixture(scope="module")
def map_file(vendor_dir):
    path = vendor_dir / "map.toml"
    path.write_text(MAP)
    return path


@pytest.fixture(scope="module")
def system_12v(system):
    return system.with_values({"motor": {"v": 12.0, **PARAMS}})


def run(spec, slave_kind):
    with spec.master() as m:
        r = m.run(STOP, spec.values, record=RECORD)
        assert type(m.slaves["motor"]) is slave_kind
    after = r.time >= SETTLED
    return tuple(r[key][after].mean() for key in RECORD)


@pytest.fixture(scope="module")
def builtin_means(system_12v):
    means = run(system_12v, Slave)
    assert means[0] > 5.0 and means[1] > 0.05  # a running, loaded motor: the comparison is not of zeros
    return means


@pytest.mark.parametrize("kind,slave_kind", [("cs", Slave3), ("me", MESlave3)])
def test_fmi3_vendor_motor_matches_builtin(system_12v, vendor_dir, map_file, builtin_means, kind, slave_kind):
    fmu = vendor3.build_vendor_motor3(vendor_dir, kind)
    spec = replace_component(system_12v, "motor", fmu, read_map(map_file))
    assert spec.values["motor"] == {"Voltage": 12.0, "R_a": 2.5, "L_a": 2e-3, "K_m": 0.02, "J_m": 5e-6,
                                    "B_m": 1e-6, "GearRatio": 50.0, "GearEfficiency": 0.7}
    by_target = {(c.target, c.target_var): c for c in spec.connections}
    assert by_target["coupling", "flange_a.w"].factor == pytest.approx(2 * np.pi / 60)
    speed, current, motor_speed = run(spec, slave_kind)
    print(f"FMI 3.0 {kind} vendor/builtin - 1: rotary speed {speed / builtin_means[0] - 1:+.2e}, "
          f"current {current / builtin_means[1] - 1:+.2e}, motor speed {motor_speed / builtin_means[2] - 1:+.2e}")
    assert speed == pytest.approx(builtin_means[0], rel=0.02)
    assert current == pytest.approx(builtin_means[1], rel=0.02)
    assert motor_speed == pytest.approx(builtin_means[2], rel=0.02)


def test_fmi3_instance_is_reset_and_run_again(system_12v, vendor_dir, map_file):
    """A second run on the same master resets the FMI 3.0 instance (fmi3Reset) and repeats the first."""
    spec = replace_component(system_12v, "motor", vendor3.build_vendor_motor3(vendor_dir, "cs"), read_map(map_file))
    with spec.master() as m:
        first = m.run(0.2, spec.values, record=RECORD)
        second = m.run(0.2, spec.values, record=RECORD)
    for key in RECORD:
        np.testing.assert_array_equal(first[key], second[key])


def test_fmi3_error_message_reaches_the_user(system_12v, vendor_dir, map_file):
    """The FMU's own log message (through the FMI 3.0 log callback) names the bad parameter."""
    spec = replace_component(system_12v.with_values({"motor": {"R": -1.0}}), "motor",
                             vendor3.build_vendor_motor3(vendor_dir, "cs"), read_map(map_file))
    with pytest.raises(Exception, match="parameter R_a must be positive, got -1"):
        with spec.master() as m:
            m.run(0.01, spec.values, record=RECORD)


def _repack(src: Path, dst: Path, rename=None, md=None) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml" and md is not None:
                data = md(data.decode()).encode()
            zout.writestr(rename(item.filename) if rename else item.filename, data)
    return dst


def test_fmi3_archive_checks(vendor_dir, tmp_path):
    fmu = vendor3.build_vendor_motor3(vendor_dir, "cs")
    assert load_fmu(fmu).fmi_version == "3.0"
    # FMI 2.0's platform folder does not serve an FMI 3.0 FMU
    wrong = _repack(fmu, tmp_path / "old_platform.fmu", rename=lambda n: n.replace("x86_64-linux", "linux64"))
    with pytest.raises(InputError, match=r"no binary for this platform \(x86_64-linux/VendorMotor3.so\)"):
        load_fmu(wrong)
    escaping = _repack(fmu, tmp_path / "escaping.fmu",
                       rename=lambda n: n.replace("binaries/x86_64-linux/", "binaries/x86_64-linux/../../../"))
    with pytest.raises(InputError, match="escapes the extraction folder"):
        load_fmu(escaping)
    future = _repack(fmu, tmp_path / "fmi4.fmu", md=lambda x: x.replace('fmiVersion="3.0"', 'fmiVersion="4.0"'))
    with pytest.raises(InputError, match="only FMI 2.0 and 3.0 are supported.*'4.0'"):
        load_fmu(future)
