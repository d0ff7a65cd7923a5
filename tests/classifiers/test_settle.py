"""Training and evaluation windows leave out each run's start-up transient (its scenario's settle)."""

import pandas as pd
import pytest
from vibration_synthetic import SEED, synthetic_run

from fmus.errors import InputError
from orchestrator.experiments.scenarios import library, library_settle

from classifiers.measurements import drop_settle, read_manifest


def test_drop_settle_keeps_the_sample_at_the_settling_time():
    table = synthetic_run("WH-M", SEED, duration=22.001)  # 22001 samples, 0 .. 22.000 s
    kept = drop_settle(table, 2.0)
    assert len(kept) == 20001
    assert kept["time"].iloc[0] == pytest.approx(2.0, abs=1e-12)
    assert kept["time"].iloc[-1] == pytest.approx(22.0, abs=1e-12)
    assert drop_settle(table, 0.0) is table
    with pytest.raises(InputError, match="settling time"):
        drop_settle(table, -1.0)


def test_manifest_settle_from_column_or_scenario_library(train_dir, tmp_path):
    assert set(read_manifest(train_dir)["settle"]) == {0.0}
    manifest = pd.read_csv(train_dir / "manifest.csv")
    old = tmp_path / "old"
    (old / "runs").mkdir(parents=True)
    for f in (train_dir / "runs").iterdir():
        (old / "runs" / f.name).symlink_to(f)
    # A set written before the column existed: the scenario file's settle, 0 for an unknown scenario.
    manifest = manifest.drop(columns="settle")
    manifest.loc[manifest.index[1], "scenario"] = "not-a-scenario"
    manifest.to_csv(old / "manifest.csv", index=False)
    runs = read_manifest(old, library_settle)
    assert set(read_manifest(old)["settle"]) == {0.0}
    expected = [library()[s].settle if s in library() else 0.0 for s in runs["scenario"]]
    assert list(runs["settle"]) == expected
    assert runs["settle"].iloc[0] == library()["SS-H"].settle == 2.0
    assert runs["settle"].iloc[1] == 0.0
    manifest["settle"] = "2.0"
    manifest.loc[manifest.index[2], "settle"] = "soon"
    manifest.to_csv(old / "manifest.csv", index=False)
    with pytest.raises(InputError, match="line 4: settle 'soon'"):
        read_manifest(old, library_settle)
