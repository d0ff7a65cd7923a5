"""The system as an SSP archive and as one container FMU, run by three importers besides our master.

Step order matters for the comparisons: libcosim steps every component on the previous step's
outputs (Jacobi); fmpy's container FMU exchanges values after all components stepped, but it
passes the coupling's feedthrough outputs on within the same exchange, which makes it our
Gauss-Seidel order (motor, drillstring, then the coupling). Each is compared with the matching
setting of our master; the Gauss-Seidel/Jacobi gap itself is printed, not asserted.
"""

import math
import zipfile
from xml.etree import ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fmus.errors import InputError
from fmus.signals import INPUTS, MEASUREMENTS
from orchestrator.cosim.master import Connection, Output
from orchestrator.system.ssp_format import NS
from orchestrator.system.ssp_read import load_system, read_ssp
from orchestrator.system.ssp_write import export_ssp
from orchestrator.system.spec import Input, builtin_system
from tests.conftest import LIBCOSIM_EXECUTIONS

SURFACE = (("motor", "i"), ("drillstring", "platform.a"), ("drillstring", "top.w"), ("drillstring", "top.a_lat"))
CONTAINER_NAMES = ("motor_current", "axial_acceleration", "rotary_speed", "lateral_acceleration")
DURATION = 5.0
# A small bit imbalance so that the lateral accelerometer reads something to compare.
VALUES = {"drillstring": {"bit_imbalance": 0.002}}


def rel_rms(a, b) -> float:
    """Relative difference of the RMS values of a and b (the issue's "within 1 % RMS").

    Waveforms are not compared sample by sample: the bit-bounce dynamics amplify differences at
    the last digit (the .ssv text, library call order) into phase drift within seconds, while the
    RMS of each signal stays put."""
    ra, rb = np.sqrt(np.mean(a ** 2)), np.sqrt(np.mean(b ** 2))
    return float(abs(ra - rb) / rb)


@pytest.fixture(scope="module")
def spec():
    return builtin_system().with_values(VALUES)


@pytest.fixture(scope="module")
def ssp_file(spec, tmp_path_factory):
    return export_ssp(spec, tmp_path_factory.mktemp("ssp") / "system.ssp")


@pytest.fixture(scope="module")
def libcosim_ssp_file(spec, tmp_path_factory):
    """libcosim's SSP parser takes only connections between two components."""
    return export_ssp(spec, tmp_path_factory.mktemp("ssp") / "system.ssp", system_connectors=False)


@pytest.fixture(scope="module")
def master_runs(ssp_file):
    """Our master on the exported SSP, both step orders. Also imports the FMUs' physics once, so
    the other importers in this process reuse the compiled kernels."""
    system = read_ssp(ssp_file)
    runs = {}
    for method in ("gauss-seidel", "jacobi"):
        with system.master(replace(system.settings, method=method)) as m:
            runs[method] = m.run(DURATION, system.values, record=SURFACE)
    return runs


def test_exported_archive_validates_and_describes_the_system(ssp_file, spec):
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp_file), validate=True)  # raises on any schema violation (SSD and .ssv)
    comps = {c.name: c for c in ssd.system.elements}
    assert set(comps) == set(spec.components)
    with zipfile.ZipFile(ssp_file) as z:
        names = set(z.namelist())
    for c in comps.values():
        assert c.source in names and c.source.startswith("resources/") and c.source.endswith(".fmu")
        assert [b.source for b in c.parameterBindings] == [f"resources/{c.name}.ssv"]
    kinds = {(c.name, k.name): k.kind for c in comps.values() for k in c.connectors}
    assert kinds[("motor", "flange.tau")] == "input" and kinds[("motor", "i")] == "output"
    assert kinds[("motor", "v")] == "input"  # driven by the system's supply_voltage
    # the supply voltage and the surface measurements are the system's own connectors
    own = [(s.name, "input") for s in INPUTS] + [(s.name, "output") for s in MEASUREMENTS]
    assert [(k.name, k.kind) for k in ssd.system.connectors] == own
    with zipfile.ZipFile(ssp_file) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    units_of = [r.get("unit") for r in root.findall("ssd:System/ssd:Connectors/ssd:Connector/ssc:Real", NS)]
    assert units_of == [s.unit for s in INPUTS + MEASUREMENTS]
    to_system = {c.endConnector: (c.startElement, c.startConnector) for c in ssd.system.connections if c.endElement is None}
    assert to_system == {s.name: s.source for s in MEASUREMENTS}
    from_system = {c.startConnector: (c.endElement, c.endConnector) for c in ssd.system.connections if c.startElement is None}
    assert from_system == {s.name: s.source for s in INPUTS}
    assert len(ssd.system.connections) == len(spec.connections) + len(INPUTS) + len(MEASUREMENTS)
    units = {u.name: u for u in ssd.units}
    assert (units["rad/s"].rad, units["rad/s"].s, units["rad/s"].m) == (1, -1, 0)
    assert (units["N.m"].kg, units["N.m"].m, units["N.m"].s) == (1, 2, -2)
    assert (units["V"].kg, units["V"].m, units["V"].s, units["V"].A) == (1, 2, -3, -1)
    ssv = {p.name: p for p in comps["drillstring"].parameterBindings[0].parameterValues[0].parameters}
    assert float(ssv["bit_imbalance"].value) == 0.002 and ssv["bit_imbalance"].unit == "m"
    assert ssv["n_segments"].type == "Integer"


def test_round_trip_keeps_connections_values_and_experiment(ssp_file, spec, tmp_path):
    from fmus.physics.jit import cache_root

    back = read_ssp(ssp_file)
    assert all(cache_root() / "ssp" in p.parents for p in back.components.values())
    assert back.connections == spec.connections
    assert back.outputs == spec.outputs == {s.name: Output(*s.source) for s in MEASUREMENTS}
    assert back.inputs == spec.inputs == {s.name: Input(*s.source) for s in INPUTS}
    assert back.values["drillstring"]["bit_imbalance"] == 0.002
    assert back.values["motor"]["v"] == 12.0
    assert back.values["drillstring"]["n_segments"] == 9 and isinstance(back.values["drillstring"]["n_segments"], int)
    assert back.settings == spec.settings and back.stop_time == spec.stop_time
    # a non-identity connection and other settings survive too
    odd = replace(spec, connections=spec.connections[:-1] + (
        Connection("coupling", "shortening_rate", "drillstring", "top.shortening_rate", -0.5, 1e-4),),
        settings=replace(spec.settings, step_size=5e-4, method="jacobi", output_interval=2e-3), stop_time=3.0)
    again = read_ssp(export_ssp(odd, tmp_path / "odd.ssp"))
    assert again.connections == odd.connections
    assert again.settings == odd.settings and again.stop_time == 3.0
    assert load_system(None).components.keys() == spec.components.keys()
    assert load_system(ssp_file).connections == spec.connections


def test_runs_in_fmpy_simulate_ssp(ssp_file, master_runs):
    from fmpy.ssp.simulation import simulate_ssp

    # the system's input drives the motor (fmpy sets every input connector from its connection)
    result = simulate_ssp(str(ssp_file), stop_time=0.5, step_size=1e-3, input={"supply_voltage": lambda t: 12.0})
    w = result["motor.flange.w"]
    assert np.all(np.isfinite(w))
    # 12 V on the gear motor (no-load ~ 11.5 rad/s): spinning near that after 0.5 s
    assert 5.0 < w[-1] < 15.0
    assert np.all(np.isfinite(result["drillstring.top.w"]))
    # fmpy sees the measurements by name, through the system's output connectors
    np.testing.assert_array_equal(result["rotary_speed"], result["drillstring.top.w"])
    np.testing.assert_array_equal(result["motor_current"], result["motor.i"])


def test_libcosim_matches_our_master(libcosim_ssp_file, master_runs):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(libcosim_ssp_file), step_size=int(1e6))
    LIBCOSIM_EXECUTIONS.append(execution)
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    refs = {}
    for comp, var in SURFACE:
        index = execution.slave_index_from_instance_name(comp)
        vr = next(v.reference for v in execution.slave_variables(index) if v.name.decode() == var)
        assert observer.start_time_series(index, vr, CosimVariableType.REAL)
        refs[(comp, var)] = (index, vr)
    execution.simulate_until(int(DURATION * 1e9))
    n = int(round(DURATION / 1e-3)) + 1
    figures = {}
    for key, (index, vr) in refs.items():
        times, _, values = observer.time_series_real_samples(index, vr, from_step=0, sample_count=n)
        t = np.asarray(times) * 1e-9
        ours = master_runs["jacobi"]
        assert np.allclose(t, ours.time[:len(t)], atol=1e-12, rtol=0)
        late = ours.time[:len(t)] > 1.0
        figures[key] = {m: rel_rms(np.asarray(values)[late], run[key][:len(t)][late]) for m, run in master_runs.items()}
    print("libcosim vs our master, relative difference of the RMS after 1 s:", figures)
    for key, f in figures.items():
        assert f["jacobi"] < 0.01, (key, f)


def test_container_fmu_matches_our_master(spec, master_runs, tmp_path):
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    from orchestrator.system.container import export_container

    from orchestrator.system.container import inner_platforms
    from orchestrator.cosim.fmu import load_fmu

    fmu = export_container(spec, tmp_path / "DrillTwinSystem.fmu")
    assert validate_fmu(str(fmu)) == []
    # it claims only the platforms every inner FMU has a binary for (fmpy's own come for three)
    with zipfile.ZipFile(fmu) as z:
        claimed = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/") and n.count("/") >= 2}
    common = set.intersection(*(inner_platforms(load_fmu(p).unzipdir) for p in spec.components.values()))
    assert claimed == common and "linux64" in claimed
    result = simulate_fmu(str(fmu), stop_time=DURATION, step_size=1e-3, output_interval=1e-3,
                          output=list(CONTAINER_NAMES))
    ours = master_runs["gauss-seidel"]
    assert np.allclose(result["time"], ours.time, atol=1e-9, rtol=0)
    late = ours.time > 1.0
    figures = {name: {m: rel_rms(result[name][late], run[key][late]) for m, run in master_runs.items()}
               for name, key in zip(CONTAINER_NAMES, SURFACE)}
    print("container FMU vs our master, relative difference of the RMS after 1 s:", figures)
    for name, f in figures.items():
        assert f["gauss-seidel"] < 0.01, (name, f)


# -- a hand-written SSD: motor and coupling only, speeds in rpm, angle in degrees, voltage in mV --

HAND_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="Hand"
    xmlns:ssd="{ssd}" xmlns:ssc="{ssc}" xmlns:ssv="{ssv}">
  <ssd:System name="Hand">
    <ssd:Elements>
      <ssd:Component name="m" source="resources/Motor.fmu">
        <ssd:Connectors>
          <ssd:Connector name="flange.w" kind="output"><ssc:Real unit="rpm"/></ssd:Connector>
          <ssd:Connector name="flange.phi" kind="output"><ssc:Real unit="deg"/></ssd:Connector>
          <ssd:Connector name="flange.tau" kind="input"><ssc:Real unit="N.m"/></ssd:Connector>
          <ssd:Connector name="i" kind="output"><ssc:Real unit="A"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="supply">
                <ssv:Parameters>
                  <ssv:Parameter name="v"><ssv:Real value="{voltage}" unit="mV"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="c" source="resources/FlexibleCoupling.fmu">
        <ssd:Connectors>
          <ssd:Connector name="flange_a.w" kind="input"><ssc:Real unit="rpm"/></ssd:Connector>
          <ssd:Connector name="flange_a.phi" kind="input"><ssc:Real unit="rad"/></ssd:Connector>
          <ssd:Connector name="flange_a.tau" kind="output"><ssc:Real unit="N.m"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="m" startConnector="flange.w" endElement="c" endConnector="flange_a.w">
        <ssc:LinearTransformation factor="1.0" offset="60.0"/>
      </ssd:Connection>
      <ssd:Connection startElement="m" startConnector="flange.phi" endElement="c" endConnector="flange_a.phi"/>
      <ssd:Connection startElement="c" startConnector="flange_a.tau" endElement="m" endConnector="flange.tau"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="mV"><ssc:BaseUnit kg="1" m="2" s="-3" A="-1" factor="0.001"/></ssc:Unit>
    <ssc:Unit name="rpm"><ssc:BaseUnit s="-1" rad="1" factor="0.10471975511965977"/></ssc:Unit>
    <ssc:Unit name="deg"><ssc:BaseUnit rad="1" factor="0.017453292519943295"/></ssc:Unit>
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0" stopTime="0.05"/>
</ssd:SystemStructureDescription>
"""


def hand_ssd(**kw) -> str:
    return HAND_SSD.format(ssd=NS["ssd"], ssc=NS["ssc"], ssv=NS["ssv"], **{"voltage": "6000", **kw})


def write_ssp(path: Path, ssd: str, fmus: dict, extra: dict | None = None) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        for arc, src in fmus.items():
            z.write(src, arc)
        for arc, data in (extra or {}).items():
            z.writestr(arc, data)
    return path


@pytest.fixture(scope="module")
def hand_fmus(spec):
    return {"resources/Motor.fmu": spec.components["motor"],
            "resources/FlexibleCoupling.fmu": spec.components["coupling"]}


def test_hand_written_ssd_converts_units_and_applies_the_transformation(hand_fmus, tmp_path, master_runs):
    system = read_ssp(write_ssp(tmp_path / "hand.ssp", hand_ssd(), hand_fmus))
    by_target = {(c.target, c.target_var): c for c in system.connections}
    # 60 rpm offset given in the coupling connector's unit: 2 pi rad/s at the FMU; rpm -> rpm is 1
    w = by_target[("c", "flange_a.w")]
    assert (w.source, w.source_var) == ("m", "flange.w")
    assert w.factor == pytest.approx(1.0, rel=1e-15) and w.offset == pytest.approx(2 * math.pi, rel=1e-12)
    # deg on the motor side, rad on the coupling side: converted twice, back to the identity
    assert by_target[("c", "flange_a.phi")].factor == pytest.approx(1.0, rel=1e-15)
    assert system.values == {"m": {"v": pytest.approx(6.0, rel=1e-15)}}
    assert system.stop_time == 0.05
    with system.master() as m:
        run = m.run(system.stop_time, system.values, record=[("m", "flange.w"), ("c", "flange_a.w"), ("m", "i")])
    motor_w, coupling_w = run[("m", "flange.w")], run[("c", "flange_a.w")]
    assert np.max(np.abs(motor_w)) > 1.0  # the motor runs up at 6 V
    np.testing.assert_allclose(coupling_w[1:], motor_w[1:] + 2 * math.pi, rtol=0, atol=1e-12)


def test_suppressed_unit_conversion_passes_the_number(hand_fmus, tmp_path):
    ssd = hand_ssd().replace('endConnector="flange_a.phi"/>', 'endConnector="flange_a.phi" suppressUnitConversion="true"/>')
    system = read_ssp(write_ssp(tmp_path / "suppress.ssp", ssd, hand_fmus))
    phi = next(c for c in system.connections if c.target_var == "flange_a.phi")
    # rad out of the FMU, in degrees on its connector, taken as rad by the coupling
    assert phi.factor == pytest.approx(180 / math.pi, rel=1e-12)


# -- untrusted and broken archives ------------------------------------------------------------------

def outside_files(root: Path, cache: Path) -> set:
    return {p for p in root.rglob("*") if p.is_file() and cache not in p.parents}


BROKEN = {
    "missing source": (lambda s: s.replace("resources/FlexibleCoupling.fmu", "resources/Nope.fmu"), "Nope.fmu"),
    "unknown connector": (lambda s: s.replace('name="flange_a.w" kind="input"', 'name="flange_a.omega" kind="input"'),
                          "flange_a.omega"),
    "undeclared connector in a connection": (lambda s: s.replace('endConnector="flange_a.phi"', 'endConnector="flange_b.phi"'),
                                             "flange_b.phi"),
    "incompatible units": (lambda s: s.replace('startConnector="flange.w" endElement', 'startConnector="i" endElement')
                           .replace('<ssc:LinearTransformation factor="1.0" offset="60.0"/>', ""), "m.i -> c.flange_a.w"),
    "incompatible connector unit": (lambda s: s.replace('name="flange.phi" kind="output"><ssc:Real unit="deg"',
                                                        'name="flange.phi" kind="output"><ssc:Real unit="m"'), "flange.phi"),
    "unknown parameter": (lambda s: s.replace('ssv:Parameter name="v"', 'ssv:Parameter name="vv"'), "vv"),
    "no such component": (lambda s: s.replace('startElement="c"', 'startElement="cc"'), "cc"),
    "schema violation": (lambda s: s.replace('kind="input"', 'kind="sideways"', 1), "sideways"),
}


@pytest.mark.parametrize("case", list(BROKEN))
def test_broken_ssd_is_rejected_naming_the_element(case, hand_fmus, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("DRILLTWIN_CACHE", str(cache))
    edit, name = BROKEN[case]
    ssd = edit(hand_ssd())
    assert ssd != hand_ssd()
    path = write_ssp(tmp_path / "broken.ssp", ssd, hand_fmus)
    before = outside_files(tmp_path, cache)
    with pytest.raises(InputError) as err:
        read_ssp(path)
    message = str(err.value)
    assert name in message and "\n" not in message, message
    assert outside_files(tmp_path, cache) == before


def test_zip_slip_and_non_zip_archives_are_rejected(hand_fmus, tmp_path, monkeypatch):
    cache = tmp_path / "work" / "cache"
    monkeypatch.setenv("DRILLTWIN_CACHE", str(cache))
    for evil in ("../evil", "resources/../../evil", "/tmp/evil_absolute"):
        path = write_ssp(tmp_path / "evil.ssp", hand_ssd(), hand_fmus, {evil: b"owned"})
        with pytest.raises(InputError, match="escapes the extraction folder"):
            read_ssp(path)
    assert not (tmp_path / "evil").exists() and not (tmp_path.parent / "evil").exists()
    assert not Path("/tmp/evil_absolute").exists()
    assert not cache.exists()  # rejected before anything was extracted
    text = tmp_path / "notes.ssp"
    text.write_text("not a zip")
    with pytest.raises(InputError, match="not a zip"):
        read_ssp(text)
    no_ssd = tmp_path / "empty.ssp"
    with zipfile.ZipFile(no_ssd, "w") as z:
        z.writestr("resources/readme.txt", "no SSD here")
    with pytest.raises(InputError, match="SystemStructure.ssd"):
        read_ssp(no_ssd)


def test_a_broken_fmu_inside_an_ssp_is_named_by_the_archive_and_its_entry(hand_fmus, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("DRILLTWIN_CACHE", str(cache))
    fmus = {"resources/FlexibleCoupling.fmu": hand_fmus["resources/FlexibleCoupling.fmu"]}
    path = write_ssp(tmp_path / "user.ssp", hand_ssd(), fmus, {"resources/Motor.fmu": b"not an FMU"})
    with pytest.raises(InputError) as err:
        read_ssp(path)
    message = str(err.value)
    assert message.startswith(f"{path}: component 'm': resources/Motor.fmu: ") and "not a zip" in message, message
    assert str(cache) not in message  # the extraction folder is ours, not the user's


def test_cli_exports_a_valid_archive_and_reports_bad_input(tmp_path, capsys):
    from fmpy.ssp.ssd import read_ssd

    from orchestrator.cli import main

    out = tmp_path / "cli.ssp"
    assert main(["ssp", "export", "--out", str(out)]) == 0
    read_ssd(str(out), validate=True)
    assert main(["ssp", "show", str(out)]) == 0
    # 8 efforts and motions, 8 of the coupling's expansion into the drillstring, 3 into the motor
    assert "19 connections, system connectors: 1 in, 4 out" in capsys.readouterr().out
    flat = tmp_path / "libcosim.ssp"
    assert main(["ssp", "export", "--no-system-connectors", "--out", str(flat)]) == 0
    assert main(["ssp", "show", str(flat)]) == 0
    assert "19 connections, system connectors: 0 in, 0 out" in capsys.readouterr().out
    bad = tmp_path / "bad.ssp"
    bad.write_text("nope")
    assert main(["ssp", "show", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "not a zip" in err and err.count("\n") == 1
    assert not any(p.name.startswith(".cli.ssp.part") for p in tmp_path.iterdir())


def test_an_archive_without_system_connectors_is_read_by_the_builtin_names(libcosim_ssp_file, ssp_file):
    """Archives written before the system had connectors of its own (and libcosim's) still run:
    the measurements are read, and a scenario's motor.v set, by their built-in names."""
    import pandas as pd

    from orchestrator.experiments.run import run_values

    old, new = read_ssp(libcosim_ssp_file), read_ssp(ssp_file)
    assert old.outputs == {} and old.inputs == {} and new.outputs and new.inputs
    assert old.with_values({"motor": {"v": -6.0}}).values["motor"]["v"] == -6.0
    tables = [run_values(s, {"motor": {"v": 10.0}}, 0.2)[0] for s in (old, new)]
    assert tables[0]["motor_current"].abs().max() > 0.1
    pd.testing.assert_frame_equal(tables[0], tables[1])


def edited_ssd(ssp: Path, out: Path, old: str, new: str) -> Path:
    with zipfile.ZipFile(ssp) as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist()}
    ssd = entries["SystemStructure.ssd"].decode()
    assert old in ssd
    entries["SystemStructure.ssd"] = ssd.replace(old, new, 1).encode()
    with zipfile.ZipFile(out, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)
    return out


SPEED_OUT = '<ssd:Connection startElement="drillstring" startConnector="top.w" endConnector="rotary_speed" />'
SPEED_CONNECTOR = '<ssd:Connector name="rotary_speed" kind="output"'


def test_system_connectors_convert_into_the_signal_unit_and_are_checked(ssp_file, tmp_path):
    def read(old, new):
        return read_ssp(edited_ssd(ssp_file, tmp_path / "edited.ssp", old, new))

    # a connector in rpm: converted into it and back out, the measurement stays in rad/s
    rpm = read('<ssc:Real unit="rad/s" />\n      </ssd:Connector>\n      <ssd:Connector name="lateral_acceleration"',
               '<ssc:Real unit="rpm" />\n      </ssd:Connector>\n      <ssd:Connector name="lateral_acceleration"')
    assert rpm.outputs["rotary_speed"].factor == pytest.approx(1.0, rel=1e-15)
    doubled = read(SPEED_OUT, SPEED_OUT[:-3] + '><ssc:LinearTransformation factor="2" offset="0"/></ssd:Connection>')
    assert doubled.outputs["rotary_speed"] == Output("drillstring", "top.w", 2.0, 0.0)
    for old, new, message in [
        ('name="motor_current" kind="output"', 'name="motor_curent" kind="output"', "did you mean motor_current"),
        (SPEED_OUT, "", "system output 'rotary_speed' is connected to no component"),
        (SPEED_OUT, SPEED_OUT + SPEED_OUT.replace("top.w", "bit.w"), "'rotary_speed' has more than one connection"),
        (SPEED_CONNECTOR, SPEED_CONNECTOR.replace("output", "parameter"), "kind 'parameter' is not supported"),
        ('<ssc:Real unit="A" />', '<ssc:Real unit="V" />', "unit 'V' is incompatible"),
    ]:
        with pytest.raises(InputError, match=message):
            read(old, new)
