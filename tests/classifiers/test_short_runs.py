"""Runs too short for the default window: `dataset` warns, `train` names both ways out."""

import logging
from pathlib import Path

from vibration_synthetic import SEED, write_dataset

from orchestrator.cli import main
from orchestrator.experiments.dataset import DatasetSpec, generate

BOUNCE = Path(__file__).parents[1] / "orchestrator" / "bounce_test.toml"  # settle 1 s


def test_dataset_warns_when_its_runs_hold_less_than_the_default_window(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="orchestrator.experiments.dataset"):
        generate(DatasetSpec(out=str(tmp_path / "set"), classes=(str(BOUNCE),), runs_per_class=1, duration=1.5),
                 workers=1, progress=False)
    warning = [r.getMessage() for r in caplog.records if "default" in r.getMessage()]
    assert len(warning) == 1
    assert "hold 0.5 s after their 1 s start-up" in warning[0]
    assert "--window 0.5" in warning[0] and "--duration 21" in warning[0]


def test_train_on_runs_shorter_than_the_window_names_both_ways_out(tmp_path, capsys):
    data = write_dataset(tmp_path / "set", seed=SEED, runs_per_class=2, duration=8.0, labels=("BB-M", "NORMAL"))
    code = main(["train", "--data", str(data), "--out", str(tmp_path / "model")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    # The synthetic runs have no start-up (settle 0): 8 s of frames, a 20 s window.
    assert "8 s of data, shorter than one 20 s window" in err[0]
    assert "--window 8" in err[0] and "--duration 20" in err[0]
    assert not (tmp_path / "model" / "model.json").exists()
