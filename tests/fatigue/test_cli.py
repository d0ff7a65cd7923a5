"""drilltwin fatigue through the CLI: a coarse end-to-end run and every bad input of the brief."""

import json

import meshio
import numpy as np
import pytest

from orchestrator.cli import main
from tests.fatigue.synthetic import whirl_loads

JOINT = """
[geometry]
string_diameter = 6.35e-3
shank_diameter = 9.525e-3
fillet_radius = {r}
string_length = 19.05e-3
shank_length = 14.2875e-3
[mesh]
fillet_size = 1.0
far_size = 1.0
"""

MUD = "fatigue/materials/aisi4145h_mud.toml"


def write_loads(path, time, loads, header="time,Fx,Fy,Fz,Mx,My,Mz"):
    np.savetxt(path, np.column_stack([time, loads]), delimiter=",", header=header, comments="")
    return path


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    (d / "joint.toml").write_text(JOINT.format(r=0.635e-3))
    t, x = whirl_loads(duration=1.0, rate=500.0, scale=8.0)
    write_loads(d / "loads.csv", t, x)
    return d


def run(workdir, *extra, loads="loads.csv", out="out"):
    return main(["fatigue", "--loads", str(workdir / loads), "--geometry", str(workdir / "joint.toml"),
                 "--out", str(workdir / out), "--cache-dir", str(workdir / "cache"), "--quiet", *extra])


def test_end_to_end_run_writes_consistent_outputs(workdir):
    assert run(workdir, "--material", MUD, "--rotary-speed", "5.0") == 0
    out = workdir / "out"
    summary = json.loads((out / "summary.json").read_text())
    life = summary["minimum_life"]
    assert not life["infinite"] and life["seconds"] > 0
    # 1 s block: life in seconds = blocks; hours and revolutions from the same number
    assert life["seconds"] == pytest.approx(life["load_blocks"] * 1.0, rel=1e-6)
    assert life["hours"] == pytest.approx(life["seconds"] / 3600)
    assert life["revolutions"] == pytest.approx(life["seconds"] * 5.0 / (2 * np.pi))
    assert summary["rotary_speed_source"] == "--rotary-speed"
    assert summary["material"]["name"].startswith("AISI 4145H")
    assert summary["geometry_m"]["fillet_radius"] == 0.635e-3
    assert abs(np.linalg.norm(summary["critical_plane"]["normal"]) - 1) < 1e-9
    mesh = meshio.read(out / "life.vtu")
    damage = mesh.point_data["damage_per_block"]
    assert np.nanmax(damage) == pytest.approx(life["damage_per_block"])
    # the minimum life sits at the fillet (z between -r and 0)
    z = summary["location"]["xyz_m"][2]
    assert -0.7e-3 < z < 0.05e-3
    for name in ("life.xdmf", "life_map.png", "loads.png"):
        assert (out / name).stat().st_size > 1000
    assert not list(out.glob(".fatigue-*"))


def test_skip_leaves_the_start_of_the_history_out(workdir, capsys):
    assert run(workdir, "--material", MUD, "--rotary-speed", "5.0", "--skip", "0.5", out="skipped") == 0
    summary = json.loads((workdir / "skipped" / "summary.json").read_text())
    life = summary["minimum_life"]
    # the block is now the last 0.5 s: life in seconds = blocks x 0.5 s
    assert life["seconds"] == pytest.approx(life["load_blocks"] * 0.5, rel=1e-6)
    assert summary["skipped_s"] == 0.5
    assert run(workdir, "--skip", "5", out="skipped") == 2
    assert "--skip 5 s leaves no load history" in capsys.readouterr().err


def test_apparatus_loads_below_the_knee_give_a_long_finite_life(workdir):
    # Every cycle of the lab loads lies below the apparatus steel's (estimated) endurance limit;
    # Haibach's second slope k2 = 2k - 1 below it makes them damaging, very little.
    t, x = whirl_loads(duration=1.0, rate=500.0)
    write_loads(workdir / "lab.csv", t, x)
    assert run(workdir, loads="lab.csv", out="lab") == 0
    summary = json.loads((workdir / "lab" / "summary.json").read_text())
    life = summary["minimum_life"]
    print(f"apparatus steel, lab loads: {life['hours']:.3g} h")
    assert life["infinite"] is False and 1e6 < life["hours"] < np.inf
    assert 10e6 < summary["critical_plane"]["equivalent_stress_Pa"] < 197e6  # below the endurance limit
    assert summary["rotary_speed_source"] == "default 100 rpm"


def bad_case(workdir, name, transform):
    t, x = whirl_loads(duration=0.2, rate=500.0)
    t, x, header = transform(t.copy(), x.copy())
    return write_loads(workdir / name, t, x, header=header)


@pytest.mark.parametrize("name, transform, message", [
    ("missing.csv", lambda t, x: (t, x[:, :5], "time,Fx,Fy,Fz,Mx,My"), "missing column(s): Mz"),
    ("nan.csv", lambda t, x: (t, np.where(np.arange(len(t))[:, None] == 7, np.nan, x),
                              "time,Fx,Fy,Fz,Mx,My,Mz"), "column Fx has NaN"),
    ("unsorted.csv", lambda t, x: (t[[0, 2, 1, *range(3, len(t))]], x, "time,Fx,Fy,Fz,Mx,My,Mz"), "not sorted"),
    ("duplicate.csv", lambda t, x: (np.r_[t[:5], t[4], t[6:]], x, "time,Fx,Fy,Fz,Mx,My,Mz"), "duplicate time"),
])
def test_bad_loads_exit_2_with_one_line(workdir, capsys, name, transform, message):
    path = bad_case(workdir, name, transform)
    (workdir / "keep").mkdir(exist_ok=True)
    (workdir / "keep" / "summary.json").write_text("previous result")
    assert run(workdir, loads=path.name, out="keep") == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and err.startswith("drilltwin fatigue: error:")
    assert (workdir / "keep" / "summary.json").read_text() == "previous result"


def test_non_monotonic_woehler_table_exits_2(workdir, capsys, tmp_path):
    material = tmp_path / "bad.toml"
    material.write_text("""
name = "bad"
[elasticity]
youngs_modulus = 200e9
poissons_ratio = 0.3
[woehler]
kind = "table"
amplitudes = [100e6, 200e6, 300e6]
cycles = [1e6, 2e6, 1e4]
[criteria]
matake_a = 0.15
coef_flex_tors = 1.7
d_van_a = 0.2
coef_cisa_trac = 1.7
fatsoc_a = 1e-9
""")
    assert run(workdir, "--material", str(material), out="bad-material") == 2
    err = capsys.readouterr().err.strip()
    assert "not monotonic" in err and "\n" not in err
    assert not (workdir / "bad-material").exists()


def test_unfittable_fillet_exits_2(workdir, capsys, tmp_path):
    (workdir / "joint_bad.toml").write_text(JOINT.format(r=2.0e-3))
    code = main(["fatigue", "--loads", str(workdir / "loads.csv"), "--geometry", str(workdir / "joint_bad.toml"),
                 "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "fillet radius 0.002 m cannot fit" in err and "\n" not in err
