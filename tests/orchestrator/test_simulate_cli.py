"""`drilltwin simulate` and `drilltwin scenarios` from the command line: outputs and bad input."""

import pandas as pd
import pytest

from fmus.signals import LOAD_COLUMNS, MEASUREMENT_COLUMNS
from orchestrator.cli import main


def test_simulate_writes_measurements_loads_and_truth(tmp_path, capsys, bounce):
    out, loads, truth = tmp_path / "run.csv", tmp_path / "loads.csv", tmp_path / "truth.parquet"
    rc = main(["simulate", "--scenario", str(bounce), "--duration", "2", "--seed", "3", "--out", str(out),
               "--loads", str(loads), "--truth", str(truth)])
    assert rc == 0
    m = pd.read_csv(out)
    assert tuple(m.columns) == MEASUREMENT_COLUMNS
    assert len(m) == 2001 and m["time"].iloc[-1] == pytest.approx(2.0)
    assert m["rotary_speed"].iloc[-500:].mean() > 5.0  # clockwise, turning
    assert tuple(pd.read_csv(loads).columns) == LOAD_COLUMNS
    t = pd.read_parquet(truth)
    assert "bit_speed" in t and "segment9_wall_force" in t and "segment10_x" not in t
    assert "downhole truth says" in capsys.readouterr().out


def test_set_reaches_structural_parameters(tmp_path, bounce):
    out, truth = tmp_path / "run.csv", tmp_path / "truth.csv"
    rc = main(["simulate", "--scenario", str(bounce), "--duration", "1.5", "--set", "drillstring.n_segments=12",
               "--out", str(out), "--truth", str(truth)])
    assert rc == 0
    cols = pd.read_csv(truth).columns
    assert "segment12_x" in cols and "segment13_x" not in cols


@pytest.mark.parametrize("args,message", [
    (["--scenario", "SS-MEDIUM"], "unknown scenario 'SS-MEDIUM'"),
    (["--set", "drillstring.n_segmnts=18"], "did you mean drillstring.n_segments"),
    (["--set", "drillstring.n_segments=99"], "n_segments = 99.0 is outside [2, 60]"),
    (["--set", "drillstring.E=-1"], "E = -1.0 Pa is outside"),
    (["--set", "motor.R=abc"], "'abc' is not a number"),
    (["--set", "pump.q=1"], "no component 'pump'"),
    (["--out", "run.txt"], "must end in .csv or .parquet"),
    (["--set", "motor.r=1"], "did you mean motor.R?"),
    (["--duration", "0"], "the duration must be a positive number of seconds, got 0"),
    (["--duration", "nan"], "the duration must be a positive number of seconds, got nan"),
    (["--seed", "-1"], "the seed must be a non-negative integer, got -1"),
    # outputs that cannot be written are refused before the run, not after it
    (["--loads", "run.csv/loads.csv"], "run.csv/loads.csv: cannot be written"),
    (["--truth", "folder.csv"], "folder.csv: is a folder, not a file"),
])
def test_bad_input_is_one_line_and_exit_code_2(tmp_path, capsys, monkeypatch, bounce, args, message):
    monkeypatch.chdir(tmp_path)
    full = ["simulate", "--scenario", str(bounce), "--duration", "1.5", "--out", "run.csv"]
    for k in range(0, len(args), 2):
        if args[k] in full:
            full[full.index(args[k]) + 1] = args[k + 1]
        else:
            full += args[k:k + 2]
    existing = tmp_path / "run.csv"
    existing.write_text("precious\n")
    (tmp_path / "folder.csv").mkdir()
    rc = main(full)
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert message in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert existing.read_text() == "precious\n"  # nothing already written is lost


def test_scenarios_lists_thresholds(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "Truth thresholds" in out and "min_contact_duty" in out
    # with units and the settling time a run must outlast
    assert "motor.v = 12 V" in out and "drillstring.wob = 40 N" in out
    assert "duration 20 s, truth measured after the settling time 2 s" in out


def test_tables_of_a_run_are_written_all_or_none(tmp_path):
    """A table that cannot be written leaves the others' existing files as they were."""
    from orchestrator.experiments.io import write_tables

    old = tmp_path / "run.csv"
    old.write_text("precious\n")
    (tmp_path / "blocker").write_text("a file where a folder is needed")
    df = pd.DataFrame({"time": [0.0, 1e-3], "motor_current": [0.1, 0.2]})
    with pytest.raises(OSError):
        write_tables([(df, old), (df, tmp_path / "blocker" / "loads.csv")])
    assert old.read_text() == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocker", "run.csv"]  # no temporary left
    write_tables([(df, old), (df, tmp_path / "loads.csv")])
    assert pd.read_csv(old).equals(df) and pd.read_csv(tmp_path / "loads.csv").equals(df)


def test_a_coarse_communication_step_is_warned_about(tmp_path, caplog, bounce):
    rc = main(["simulate", "--scenario", str(bounce), "--duration", "1.5", "--step", "0.01",
               "--out", str(tmp_path / "run.csv")])
    assert rc == 0
    assert "10 ms communication step is coarse" in caplog.text
    assert len(pd.read_csv(tmp_path / "run.csv")) == 151


@pytest.mark.parametrize("args,message", [
    (["fmus", "build", "--out", "afile"], "afile: is a file, not a folder"),
    (["fmus", "container", "--out", "afolder.fmu"], "afolder.fmu: is a folder, not a file"),
    (["fmus", "container", "--out", "system.zip"], "system.zip: output must end in .fmu"),
    (["ssp", "export", "--out", "afolder.ssp"], "afolder.ssp: is a folder, not a file"),
    (["ssp", "export", "--out", "afile/system.ssp"], "afile/system.ssp: cannot be written"),
    (["dataset", "--out", "afile", "--runs-per-class", "1", "--duration", "3"], "afile: is a file, not a folder"),
    (["twin", "--input", "m.csv", "--model", "model", "--out", "afile"], "afile: is a file, not a folder"),
])
def test_an_output_of_the_wrong_kind_is_refused_before_any_work(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("precious\n")
    (tmp_path / "afolder.fmu").mkdir()
    (tmp_path / "afolder.ssp").mkdir()
    rc = main(args)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and len(err.splitlines()) == 1, err
    assert (tmp_path / "afile").read_text() == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "afolder.fmu", "afolder.ssp"]
