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


def test_a_set_made_for_a_window_it_holds_does_not_warn_and_one_it_does_not_hold_says_so(tmp_path, caplog):
    """The demo trains its 12 s runs with an 8 s window: the default window's warning is not its."""
    with caplog.at_level(logging.WARNING, logger="orchestrator.experiments.dataset"):
        generate(DatasetSpec(out=str(tmp_path / "set"), classes=(str(BOUNCE),), runs_per_class=1, duration=1.5),
                 workers=1, progress=False, train_window=0.5)
        assert not [r for r in caplog.records if "window" in r.getMessage()]
        generate(DatasetSpec(out=str(tmp_path / "set"), classes=(str(BOUNCE),), runs_per_class=1, duration=1.5),
                 workers=1, progress=False, train_window=0.6)
    warning = [r.getMessage() for r in caplog.records if "window" in r.getMessage()]
    assert warning == ["runs of 1.5 s hold 0.5 s after their 1 s start-up, shorter than the 0.6 s training window"]


def test_train_on_runs_shorter_than_the_window_names_both_ways_out(tmp_path, capsys):
    data = write_dataset(tmp_path / "set", seed=SEED, runs_per_class=2, duration=8.0, labels=("BB-M", "NORMAL"))
    code = main(["train", "--data", str(data), "--out", str(tmp_path / "model")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    # The synthetic runs have no start-up (settle 0): 8 s of frames, a 20 s window.
    assert "8 s of data, shorter than one 20 s window" in err[0]
    assert "--window 8" in err[0] and "--duration 20" in err[0]
    assert not (tmp_path / "model" / "model.json").exists()
