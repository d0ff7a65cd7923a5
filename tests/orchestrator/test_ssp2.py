"""SSP 2.0: the system with an FMI 3.0 vendor motor inside written as SSP 2.0 (validated against the
SSP 2.0 schemas that pyssp-standard ships), read back and run by our master; SSP 1.0 stays the
default and also carries FMI 3.0 components; broken 2.0 archives are refused naming the element."""

import importlib.util
import platform
import shutil
import textwrap
import zipfile
from pathlib import Path

import pytest

from fmus.errors import InputError
from fmus.physics import motor
from orchestrator.cosim.fmi3 import Slave3
from orchestrator.system.ssp_read import read_ssp
from orchestrator.system.ssp_write import export_ssp
from orchestrator.system.vendor import read_map, replace_component

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("vendor_motor3_build", HERE.parent / "vendor_motor3" / "build.py")
vendor3 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(vendor3)

STOP, SETTLED = 3.0, 1.0
RECORD = [("drillstring", "top.w"), ("motor", "i")]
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
def vendor_spec(system, tmp_path_factory):
    folder = tmp_path_factory.mktemp("ssp2")
    (folder / "map.toml").write_text(MAP)
    fmu = vendor3.build_vendor_motor3(folder, "cs")
    return replace_component(system.with_values({"motor": {"v": 12.0, **PARAMS}}), "motor", fmu,
                             read_map(folder / "map.toml"))


def means(spec):
    with spec.master() as m:
        r = m.run(STOP, spec.values, record=RECORD)
        assert type(m.slaves["motor"]) is Slave3
    after = r.time >= SETTLED
    return [r[key][after].mean() for key in RECORD]


@pytest.fixture(scope="module")
def ssp2(vendor_spec, tmp_path_factory):
    return export_ssp(vendor_spec, tmp_path_factory.mktemp("out") / "vendor2.ssp", version="2.0")


def test_ssp2_with_an_fmi3_component_round_trips_and_runs_the_same(vendor_spec, ssp2):
    with zipfile.ZipFile(ssp2) as z:
        ssd = z.read("SystemStructure.ssd").decode()
        ssv = z.read("resources/motor.ssv").decode()
    assert 'version="2.0"' in ssd and '<ssc:Float64 unit="rpm"' in ssd and "<ssc:Real" not in ssd
    assert 'version="2.0"' in ssv and '<ssv:Parameter name="R_a">' in ssv and "<ssv:Float64" in ssv
    back = read_ssp(ssp2)
    assert back.values["motor"]["R_a"] == vendor_spec.values["motor"]["R_a"] == 2.5
    assert {(c.source, c.source_var, c.target, c.target_var) for c in back.connections} == \
        {(c.source, c.source_var, c.target, c.target_var) for c in vendor_spec.connections}
    assert back.aliases["motor"]["flange.w"].vendor == "SpeedRpm"  # our contract names survive
    direct, via_ssp = means(vendor_spec), means(back)
    print(f"SSP 2.0 round trip / direct - 1: {[b / a - 1 for a, b in zip(direct, via_ssp)]}")
    assert via_ssp == pytest.approx(direct, rel=1e-9)


def test_ssp1_is_the_default_and_carries_fmi3_components(vendor_spec, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    one = export_ssp(vendor_spec, tmp_path / "vendor1.ssp")
    read_ssd(str(one), validate=True)  # fmpy's SSP 1.0 schemas
    with zipfile.ZipFile(one) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    assert 'version="1.0"' in ssd and '<ssc:Real unit="rpm"' in ssd and "Float64" not in ssd
    back = read_ssp(one)
    assert {k: back.values["motor"][k] for k in vendor_spec.values["motor"]} == vendor_spec.values["motor"]


def _edit(src: Path, dst: Path, entry: str, old: str, new: str) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == entry:
                text = data.decode()
                assert old in text
                data = text.replace(old, new, 1).encode()
            zout.writestr(item.filename, data)
    return dst


@pytest.mark.parametrize("entry,old,new,named", [
    ("SystemStructure.ssd", '<ssc:Float64 unit="rpm"', '<ssc:Float65 unit="rpm"',
     r"SystemStructure.ssd does not validate against the SSP 2.0 schema: line \d+: .*Float65"),
    ("SystemStructure.ssd", 'kind="output"', 'kind="sideways"',
     r"SSP 2.0 schema: line \d+: .*'kind'.*'sideways'"),
    ("resources/motor.ssv", "<ssv:Float64 value=", "<ssv:Float64 valu=",
     r"resources/motor.ssv does not validate against the SSP 2.0 schema: line \d+: .*valu"),
    ("SystemStructure.ssd", 'version="2.0"', 'version="3.0"', r"SSP version '3.0' is not supported"),
])
def test_broken_ssp2_is_refused_naming_the_element(ssp2, tmp_path, entry, old, new, named):
    bad = _edit(ssp2, tmp_path / "bad.ssp", entry, old, new)
    with pytest.raises(InputError, match=named):
        read_ssp(bad)


def test_cli_writes_ssp2_and_refuses_an_unknown_version(tmp_path, capsys):
    from orchestrator.cli import main

    out = tmp_path / "cli2.ssp"
    assert main(["ssp", "export", "--out", str(out), "--ssp-version", "2.0"]) == 0
    with zipfile.ZipFile(out) as z:
        assert 'version="2.0"' in z.read("SystemStructure.ssd").decode()
    assert main(["ssp", "show", str(out)]) == 0
    assert main(["ssp", "export", "--out", str(tmp_path / "x.ssp"), "--ssp-version", "1.1"]) == 2
    assert "SSP version '1.1' is not supported (supported: 1.0, 2.0)" in capsys.readouterr().err
    assert not (tmp_path / "x.ssp").exists()
