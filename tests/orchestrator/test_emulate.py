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
