"""The physical-twin emulator: a perturbed rig recorded through the DAQ model."""

import numpy as np
import pandas as pd
import pytest

from fmus.signals import MEASUREMENT_COLUMNS
from orchestrator.cli import main
from orchestrator.experiments.emulate import SHIFTED, Perturbation


def test_perturbation_shifts_within_bounds_and_changes_model_form():
    base = {"drillstring": {"wob": 20.0, "cam_step": 0.004}}
    a = Perturbation().apply(base, seed=1)
    b = Perturbation().apply(base, seed=2)
    assert a["drillstring"]["n_segments"] == 12
    assert a != b
    from fmus.physics import ports

    defaults = {c.instance: {p.name: p.default for p in c.parameters} for c in ports.COMPONENTS}
    for comp, name in SHIFTED:
        ratio = a[comp][name] / defaults[comp][name]
        assert 0.85 <= ratio <= 1.15, (comp, name, ratio)
    assert 0.85 * 0.004 <= a["drillstring"]["cam_step"] <= 1.15 * 0.004
    assert a["drillstring"]["wob"] == 20.0  # the scenario's own values are kept


def test_emulate_writes_quantised_measurements(tmp_path, bounce, capsys):
    out = tmp_path / "meas.csv"
    sim = tmp_path / "sim.csv"
    assert main(["emulate", "--scenario", str(bounce), "--seed", "1", "--duration", "2", "--out", str(out)]) == 0
    assert main(["simulate", "--scenario", str(bounce), "--seed", "1", "--duration", "2", "--out", str(sim)]) == 0
    m, s = pd.read_csv(out), pd.read_csv(sim)
    assert tuple(m.columns) == MEASUREMENT_COLUMNS
    assert len(m) == len(s)
    # 12-bit quantisation: the current takes values on its 10 A / 4096 grid
    step = 10.0 / 4096
    q = (m["motor_current"] + 5.0) / step - 0.5  # mid-tread levels
    assert np.allclose(q, np.round(q), atol=1e-3)
    # the emulated rig is not the training model
    assert not np.allclose(m["rotary_speed"], s["rotary_speed"], atol=0.05)
    assert m["rotary_speed"].iloc[-500:].mean() == pytest.approx(s["rotary_speed"].iloc[-500:].mean(), rel=0.3)


def test_emulate_writes_the_rigs_true_loads_and_parameters(tmp_path, bounce):
    """The rig file holds every value the emulated run was given: simulating the scenario with them
    reproduces the rig's true loads, so a twin can be judged against the asset's own truth."""
    import json

    from fmus.physics import ports

    meas, loads, rig = tmp_path / "meas.csv", tmp_path / "loads.parquet", tmp_path / "rig.json"
    assert main(["emulate", "--scenario", str(bounce), "--seed", "3", "--duration", "2", "--out", str(meas),
                 "--loads", str(loads), "--rig", str(rig)]) == 0
    values = json.loads(rig.read_text())
    defaults = {f"{c.instance}.{p.name}": p.default for c in ports.COMPONENTS for p in c.parameters}
    shifted = [f"{c}.{n}" for c, n in SHIFTED]
    assert set(shifted) | {"drillstring.cam_step", "drillstring.wob", "motor.v", "drillstring.n_segments"} <= set(values)
    assert values["drillstring.n_segments"] == 12
    moved = [abs(values[n] / defaults[n] - 1.0) for n in shifted]
    assert max(moved) <= 0.15 and np.mean(moved) > 0.02  # shifted, within the emulator's bounds
    true_loads = pd.read_parquet(loads)
    assert list(true_loads.columns) == ["time", "Fx", "Fy", "Fz", "Mx", "My", "Mz"]
    again = tmp_path / "again.csv"
    sets = [a for name, v in values.items() for a in ("--set", f"{name}={v!r}")]
    assert main(["simulate", "--scenario", str(bounce), "--seed", "0", "--duration", "2", "--out", str(tmp_path / "s.csv"),
                 "--loads", str(again), *sets]) == 0
    np.testing.assert_allclose(pd.read_csv(again)["Fz"], true_loads["Fz"], rtol=1e-6, atol=1e-6)


def test_emulate_outputs_are_checked_before_the_run_and_left_alone(tmp_path, bounce, capsys):
    meas = tmp_path / "meas.csv"
    meas.write_text("kept\n")
    (tmp_path / "dir.json").mkdir()
    for extra, message in ((["--rig", str(tmp_path / "rig.txt")], "must end in .json"),
                           (["--rig", str(tmp_path / "dir.json")], "is a folder"),
                           (["--loads", str(meas)], "must name different files")):
        assert main(["emulate", "--scenario", str(bounce), "--duration", "2", "--out", str(meas), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    assert meas.read_text() == "kept\n"
