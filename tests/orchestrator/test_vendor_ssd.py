"""A vendor motor by editing the SSD alone (the README's "Way 2"), and the one unit resolver that
the SSD way and the map-file way share.

The vendor motor is the hand-written C FMU of tests/vendor_motor, compiled with gcc at test time;
its ``rpm`` is defined the way many tools write it, without ``rad`` in the BaseUnit.
"""

import importlib.util
import math
import shutil
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pandas as pd
import pytest

from fmus.errors import InputError
from fmus.physics import motor
from orchestrator.system.ssp_format import NS, SSD_NAME
from orchestrator.system.ssp_read import read_ssp
from orchestrator.system.ssp_write import export_ssp
from orchestrator.system.units import Unit, conversion, resolve
from orchestrator.system.vendor import read_map, replace_component

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("vendor_motor_build", HERE.parent / "vendor_motor" / "build.py")
vendor_build = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(vendor_build)

gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed: cannot build the C vendor motor")

RPM_WITH_RAD = '<Unit name="rpm"><BaseUnit s="-1" rad="1" factor="0.10471975511965977"/></Unit>'
RPM_WITHOUT_RAD = '<Unit name="rpm"><BaseUnit s="-1" factor="0.10471975511965977"/></Unit>'
RPM_WRONG = '<Unit name="rpm"><BaseUnit s="-1" rad="1" factor="1"/></Unit>'

#: Way 2's renaming: the built-in motor's connector -> the vendor's variable.
RENAMED = {"v": "U_supply", "flange.tau": "T_load", "flange.w": "omega_rpm", "flange.phi": "angle", "i": "I_armature"}
VENDOR_PARAMETERS = {"R": "Ra", "L": "La", "k": "Kt", "J": "Jrotor", "b": "Bvisc", "ratio": "gear", "eta": "efficiency"}
VENDOR_UNITS = {"U_supply": "V", "T_load": "N.m", "omega_rpm": "rpm", "angle": "rad", "I_armature": "A"}
EXPANSION = ("flange.stiffness", "flange.damping", "flange.twist_rate")

MAP = """\
[variables]
v = "U_supply"
"flange.tau" = { name = "T_load", sign = -1 }
"flange.w" = { name = "omega_rpm", unit = "rpm" }
"flange.phi" = "angle"
i = "I_armature"
"""


def with_rpm(fmu: Path, definition: str, out: Path) -> Path:
    """A copy of the vendor FMU whose UnitDefinitions give ``rpm`` as ``definition``."""
    with zipfile.ZipFile(fmu) as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist()}
    xml = entries["modelDescription.xml"].decode()
    assert RPM_WITH_RAD in xml
    entries["modelDescription.xml"] = xml.replace(RPM_WITH_RAD, definition).encode()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0)), data, zipfile.ZIP_DEFLATED)
    return out


@pytest.fixture(scope="module")
def vendor_fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("vendor")
    built = vendor_build.build_vendor_motor(folder, kind="cs")
    return {kind: with_rpm(built, definition, folder / f"VendorDCMotor_{kind}.fmu")
            for kind, definition in (("without_rad", RPM_WITHOUT_RAD), ("wrong", RPM_WRONG))}


@pytest.fixture(scope="module")
def builtin_ssp(system, tmp_path_factory):
    """What `drilltwin ssp export` writes."""
    return export_ssp(system, tmp_path_factory.mktemp("ssp") / "system.ssp")


def q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def edit_way2(ssp: Path, fmu: Path, out: Path) -> Path:
    """The README's Way 2, as XML edits of the exported archive and nothing else: the motor's
    source, its connectors renamed (speed in rpm), the load torque's sign on its connection, the
    built-in motor's expansion connections removed, the vendor's parameters in the motor's
    parameter set. No drilltwin annotation is added."""
    with zipfile.ZipFile(ssp) as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist()}
    root = ET.fromstring(entries[SSD_NAME])
    system = root.find("ssd:System", NS)
    comp = next(c for c in system.find("ssd:Elements", NS) if c.get("name") == "motor")
    old_source = comp.get("source")
    comp.set("source", f"resources/{fmu.name}")
    comp.attrib.pop("description", None)
    connectors = comp.find("ssd:Connectors", NS)
    for c in list(connectors):
        connectors.remove(c)
    for name, unit in VENDOR_UNITS.items():
        kind = "input" if name in ("U_supply", "T_load") else "output"
        c = ET.SubElement(connectors, q("ssd:Connector"), name=name, kind=kind)
        ET.SubElement(c, q("ssc:Real"), unit=unit)
    connections = system.find("ssd:Connections", NS)
    for c in list(connections):
        for side in ("start", "end"):
            if c.get(f"{side}Element") == "motor":
                if c.get(f"{side}Connector") in EXPANSION:
                    connections.remove(c)
                    break
                c.set(f"{side}Connector", RENAMED[c.get(f"{side}Connector")])
        if c.get("endElement") == "motor" and c.get("endConnector") == "T_load":
            ET.SubElement(c, q("ssc:LinearTransformation"), factor="-1", offset="0")
    assert root.find(".//dt:Alias", NS) is None  # no drilltwin annotation names the vendor's variables
    # the vendor's parameters at the built-in motor's values
    pset = ET.Element(q("ssv:ParameterSet"), version="1.0", name="motor.parameters")
    params = ET.SubElement(pset, q("ssv:Parameters"))
    values = {VENDOR_PARAMETERS[p.name]: p.default for p in motor.PARAMETERS if p.name in VENDOR_PARAMETERS}
    for name, value in {"U_supply": 12.0, **values}.items():
        p = ET.SubElement(params, q("ssv:Parameter"), name=name)
        ET.SubElement(p, q("ssv:Real"), value=repr(value))
    entries["resources/motor.ssv"] = ET.tostring(pset, encoding="UTF-8", xml_declaration=True)
    entries[SSD_NAME] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    del entries[old_source]
    entries[f"resources/{fmu.name}"] = fmu.read_bytes()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data)
    return out


@gcc
def test_way2_vendor_motor_by_ssd_edits_alone_runs_like_the_builtin_motor(builtin_ssp, vendor_fmus, bounce, tmp_path):
    from orchestrator.cli import main

    fmu = vendor_fmus["without_rad"]
    edited = edit_way2(builtin_ssp, fmu, tmp_path / "vendor.ssp")
    spec = read_ssp(edited)
    assert spec.aliases == {}  # nothing but the standard SSD
    assert (spec.outputs["motor_current"].component, spec.outputs["motor_current"].variable) == ("motor", "I_armature")
    by_target = {(c.target, c.target_var): c for c in spec.connections}
    assert by_target["coupling", "flange_a.w"].factor == pytest.approx(math.pi / 30, rel=1e-12)  # rpm -> rad/s
    assert by_target["motor", "T_load"].factor == -1.0
    assert not any(c.target == "motor" and c.target_var in EXPANSION for c in spec.connections)
    # the scenario's motor.v reaches U_supply through the system's supply_voltage
    assert spec.with_values({"motor": {"v": -6.0}}).values["motor"]["U_supply"] == -6.0

    args = ["simulate", "--scenario", str(bounce), "--duration", "3", "--seed", "1"]
    vendor, ours = tmp_path / "vendor.csv", tmp_path / "ours.csv"
    assert main(args + ["--system", str(edited), "--out", str(vendor)]) == 0
    assert main(args + ["--out", str(ours)]) == 0
    a, b = pd.read_csv(vendor), pd.read_csv(ours)
    after = b["time"] >= 1.0
    figures = {name: a[name][after].mean() / b[name][after].mean() - 1 for name in ("rotary_speed", "motor_current")}
    print("Way 2 vendor motor / built-in motor - 1, means after 1 s:", figures)
    assert b["rotary_speed"][after].mean() > 5.0 and b["motor_current"][after].mean() > 0.05
    for name, f in figures.items():
        assert abs(f) < 0.02, (name, f)


@gcc
def test_expansion_connection_to_a_vendor_motor_is_named_as_removable(builtin_ssp, vendor_fmus, tmp_path):
    edited = edit_way2(builtin_ssp, vendor_fmus["without_rad"], tmp_path / "vendor.ssp")
    with zipfile.ZipFile(edited) as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist()}
    ssd = entries[SSD_NAME].decode()
    kept = ('<ssd:Connection startElement="coupling" startConnector="stiffness" endElement="motor" '
            'endConnector="flange.stiffness" />')
    entries[SSD_NAME] = ssd.replace("</ssd:Connections>", kept + "</ssd:Connections>").encode()
    broken = tmp_path / "kept.ssp"
    with zipfile.ZipFile(broken, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)
    with pytest.raises(InputError, match="optional port of the built-in motor: remove the connection"):
        read_ssp(broken)


# -- one unit resolver ------------------------------------------------------------------------------

@gcc
def test_rpm_without_rad_passes_both_ways_and_a_wrong_rpm_fails_both(system, builtin_ssp, vendor_fmus, tmp_path):
    map_file = tmp_path / "map.toml"
    map_file.write_text(MAP)
    factors = {}
    replaced = replace_component(system, "motor", vendor_fmus["without_rad"], read_map(map_file))
    factors["map"] = next(c.factor for c in replaced.connections if c.target_var == "flange_a.w")
    edited = read_ssp(edit_way2(builtin_ssp, vendor_fmus["without_rad"], tmp_path / "ok.ssp"))
    factors["ssd"] = next(c.factor for c in edited.connections if c.target_var == "flange_a.w")
    assert factors["map"] == pytest.approx(math.pi / 30, rel=1e-12)
    assert factors["ssd"] == pytest.approx(math.pi / 30, rel=1e-12)
    # a definition of rpm that contradicts the table is refused the same way on both paths
    with pytest.raises(InputError, match="defines unit 'rpm' as s-1 rad1, factor 1"):
        replace_component(system, "motor", vendor_fmus["wrong"], read_map(map_file))
    with pytest.raises(InputError, match="defines unit 'rpm' as s-1 rad1, factor 1"):
        read_ssp(edit_way2(builtin_ssp, vendor_fmus["wrong"], tmp_path / "wrong.ssp"))


def test_resolver_rules():
    without_rad = Unit("rpm", (0, 0, -1, 0, 0, 0, 0, 0), 0.10471975511965977)
    assert resolve("rpm", [("Vendor.fmu", {"rpm": without_rad})]).exponents == (0, 0, -1, 0, 0, 0, 0, 1)
    # equal exponents are needed to convert, rad included: a torque is no stiffness
    assert conversion(resolve("N.m"), resolve("N.m/rad")) is None
    assert conversion(resolve("rpm"), resolve("rad/s")) == pytest.approx((math.pi / 30, 0.0), rel=1e-15)
    # a unit drilltwin does not know is its definition, and two definitions must agree
    mv = Unit("mV", (1, 2, -3, -1, 0, 0, 0, 0), 1e-3)
    assert resolve("mV", [("a.ssd", {"mV": mv}), ("b.fmu", {"mV": mv})]) == mv
    with pytest.raises(InputError, match="'mV' is .* in a.ssd but .*factor 1, .* in b.fmu"):
        resolve("mV", [("a.ssd", {"mV": mv}), ("b.fmu", {"mV": Unit("mV", mv.exponents)})])
    with pytest.raises(InputError, match="'furlong' has no BaseUnit definition"):
        resolve("furlong", [("b.fmu", {})])
