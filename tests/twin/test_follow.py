"""``follow`` on a file that a writer thread is still appending to: what it reads, what it reports,
what follow.json says at every poll, and the command line's lines."""

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "classifiers"))
sys.path.insert(0, str(Path(__file__).parent))

from live_file import append_live  # noqa: E402
from vibration_synthetic import write_dataset, synthetic_run  # noqa: E402

from orchestrator.cli import main  # noqa: E402
from orchestrator.twin.follow import AppendedRows, follow  # noqa: E402
from orchestrator.twin.twin import TwinSettings  # noqa: E402

#: Seeds of this module's data, used by no other test.
SEED = 5151


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    root = tmp_path_factory.mktemp("follow")
    data = write_dataset(root / "train", seed=SEED, runs_per_class=3, labels=("SS-M", "WH-H", "NORMAL"))
    assert main(["train", "--data", str(data), "--out", str(root / "bank"), "--iter", "8", "--restarts", "1",
                 "--jobs", "1", "--seed", str(SEED), "--daq-copies", "0"]) == 0
    return root / "bank"


def _drifting_rig() -> pd.DataFrame:
    """180 s of SS-M whose motor current rises 8 % at 100 s (more torque at the bit for the same speed)."""
    table = synthetic_run("SS-M", SEED + 1, 180.0)
    table.loc[table["time"] >= 100.0, "motor_current"] *= 1.08
    return table


def test_appended_rows_are_read_once_and_a_half_line_waits(tmp_path):
    path = tmp_path / "live.csv"
    reader = AppendedRows(path)
    assert reader.read() is None
    path.write_text("time,a\n0.0,1\n0.1,2\n0.2,")
    first = reader.read()
    assert first["a"].tolist() == [1, 2]
    assert reader.read() is None
    with path.open("a") as f:
        f.write("3\n0.3,4\n")
    assert reader.read()["a"].tolist() == [3, 4]
    path.write_text("time,a\n")
    with pytest.raises(Exception, match="shrank"):
        reader.read()


def test_follow_reports_the_drift_and_keeps_follow_json_up_to_date(model, tmp_path):
    table = _drifting_rig()
    live, out = tmp_path / "live.csv", tmp_path / "out"
    snapshots, drift_calls, lines = [], [], []
    report = out / "follow.json"
    thread = append_live(table, live, 5000, 0.06, split_lines=True,  # a last line half written, completed next
                         after_chunk=lambda: report.exists() and snapshots.append(json.loads(report.read_text())))

    def on_drift(time_s, rows, condition, before):
        drift_calls.append((time_s, rows, condition, before))
        return {"drillstring.bit_mu_c": 0.39}

    state = follow(live, model, out, TwinSettings(), poll_s=0.02, max_idle_s=1.5, echo=lines.append,
                   on_drift=on_drift, prognose=lambda condition: 123.0)
    thread.join()
    assert state["rows"] == len(table) and state["t_end"] == pytest.approx(table["time"].iloc[-1])
    assert json.loads((out / "follow.json").read_text()) == json.loads(json.dumps(state))
    # follow.json moved on with the file, not only at a change of condition
    read = [s["rows"] for s in snapshots]
    assert len(set(read)) >= 3 and read == sorted(read) and read[-1] < len(table)
    assert [c["to"] for c in state["changes"]] == ["SS-M"] and state["changes"][0]["life_hours"] == 123.0
    assert state["window"]["label"] == "SS-M" and state["window"]["start_s"] == pytest.approx(155.0)
    assert state["window"]["posterior"] == pytest.approx(state["changes"][0]["posterior"], abs=0.2)
    assert len(state["drifts"]) == 1, lines
    drift = state["drifts"][0]
    assert 95.0 <= drift["time_s"] <= 110.0 and drift["detected_s"] - 100.0 <= 30.0
    assert drift["statistics"][0]["statistic"] == "motor_current.mean"
    assert drift["parameters"] == {"drillstring.bit_mu_c": 0.39}
    (when, rows, condition, before), = drift_calls
    assert condition == "SS-M" and rows["time"].iloc[0] >= when and len(rows) > 10000
    # the rows before the onset, for a calibration of the rig as it was: up to the onset, none after
    assert before["time"].iloc[-1] < when <= before["time"].iloc[-1] + 0.01 and len(before) > 10000
    assert any("parameter drift in SS-M: motor_current.mean" in line for line in lines), lines


def test_a_drift_during_a_marginal_relabel_is_said_to_be_one():
    from classifiers.drift import Event
    from orchestrator.twin.follow import _announce

    state, lines = {"changes": [], "drifts": [], "sensor_faults": []}, []
    moved = [{"statistic": "rotary_speed.log_kurt", "reference": 1.2, "now": 1.9, "shift_sd": 6.1}]
    event = Event("drift", 88.0, 109.0, "SS-M", statistics=moved, relabel="SS-H", posterior={"SS-H": 0.5, "SS-M": 0.4})
    _announce(event, state, lines.append, None, lambda condition: 1.0, None)
    assert state["changes"] == [] and state["drifts"][0]["relabel"] == "SS-H"
    assert state["drifts"][0]["posterior"] == {"SS-H": 0.5, "SS-M": 0.4}
    assert "parameter drift in SS-M: rotary_speed.log_kurt 1.2 -> 1.9 (+6.1 sd)" in lines[0]
    assert "label SS-H (posterior 0.50 against 0.40 for SS-M) is a marginal relabel" in lines[1], lines


def test_the_command_line_prints_changes_and_drifts_with_their_time(model, tmp_path, capsys, monkeypatch):
    import orchestrator.twin.follow as following

    monkeypatch.setattr(following, "nominal_life", lambda condition, settings: 77.0)
    path = tmp_path / "done.csv"
    _drifting_rig().to_csv(path, index=False)
    assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(tmp_path / "r"),
                 "--max-idle", "0.5"]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert any(line.startswith("t =     0.00 s") and "condition - -> SS-M" in line for line in printed), printed
    drift = [line for line in printed if "parameter drift" in line]
    assert len(drift) == 1 and float(drift[0].split()[2]) == pytest.approx(100.0, abs=8.0), printed
    assert np.isfinite(json.loads((tmp_path / "r" / "follow.json").read_text())["t_end"])


def test_calibration_options_are_checked_before_any_work(model, tmp_path, capsys):
    path = tmp_path / "done.csv"
    _drifting_rig().iloc[:100].to_csv(path, index=False)
    out = tmp_path / "r"
    assert main(["twin", "--input", str(path), "--model", str(model), "--out", str(out), "--recalibrate"]) == 2
    assert "--recalibrate goes with --follow" in capsys.readouterr().err
    assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out), "--recalibrate",
                 "--budget", "50", "--max-idle", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "too small for 21 parameters" in err[0], err
    assert not (out / "follow.json").exists()
    # the budget's minimum scales with the parameters asked: 17 evaluations for one, 22 for two
    one = ["--recalibrate", "--parameters", "drillstring.bit_mu_c", "--max-idle", "0.1"]
    assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out), *one, "--budget", "16"]) == 2
    assert "too small for 1 parameters: at least 17 are needed" in capsys.readouterr().err
    two = ["--parameters", "drillstring.bit_mu_c, drillstring.bit_mu_brk", "--budget", "21"]
    assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out), *one[:1], *two]) == 2
    assert "too small for 2 parameters: at least 22 are needed" in capsys.readouterr().err
    assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out), "--recalibrate",
                 "--parameters", "drillstring.bit_mu"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown parameter 'drillstring.bit_mu'" in err[0] and "bit_mu_c" in err[0], err
    assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out),
                 "--parameters", "drillstring.bit_mu_c"]) == 2
    assert "--parameters goes with --recalibrate" in capsys.readouterr().err
    assert not out.exists()
    assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out), *one, "--budget", "17"]) == 0
    assert json.loads((out / "follow.json").read_text())["rows"] == 100  # followed: too short for a window
    out = tmp_path / "r2"
    assert main(["twin", "--input", str(path), "--model", str(model), "--out", str(out), "--calibrate",
                 "--calibration", str(tmp_path)]) == 2
    assert "give one of them" in capsys.readouterr().err
    assert main(["twin", "--input", str(path), "--model", str(model), "--out", str(out), "--budget", "300"]) == 2
    assert "--budget goes with --calibrate or --recalibrate" in capsys.readouterr().err
    assert not out.exists()


def test_the_recalibration_scheduler_is_checked_before_any_work(model, tmp_path, capsys):
    """``--scheduler`` (``calibrate``'s option) reaches ``--recalibrate``: an address where no Dask
    scheduler answers is one line and exit 2 before anything is written; a live one is followed with."""
    from distributed import LocalCluster

    path = tmp_path / "done.csv"
    _drifting_rig().iloc[:100].to_csv(path, index=False)
    out = tmp_path / "r"
    recalibrate = ["--recalibrate", "--parameters", "drillstring.bit_mu_c", "--budget", "17", "--max-idle", "0.1"]
    assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out), *recalibrate,
                 "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--scheduler tcp://127.0.0.1:1: no Dask scheduler answers" in err[0], err
    assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out), "--scheduler", "tcp://x:1"]) == 2
    assert "--scheduler goes with --recalibrate" in capsys.readouterr().err
    with pytest.raises(SystemExit) as refused:  # argparse's refusal of both
        main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out), *recalibrate,
              "--workers", "1", "--scheduler", "tcp://127.0.0.1:1"])
    assert refused.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert not out.exists()
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        assert main(["twin", "--follow", str(path), "--model", str(model), "--out", str(out), *recalibrate,
                     "--scheduler", cluster.scheduler_address]) == 0
    assert json.loads((out / "follow.json").read_text())["rows"] == 100


def test_the_prior_after_a_drift_is_centred_on_the_rig_before_it_and_wide_enough_for_the_drift():
    from orchestrator.calibration.result import Prior
    from orchestrator.twin.follow import DRIFT_RANGE, drifted_prior

    condition = Prior(0.30, 0.238, 0.368)  # SS-M's bit_mu_c
    after = drifted_prior("drillstring.bit_mu_c", condition, 0.268)
    assert after.nominal == 0.268
    assert after.low == pytest.approx(0.268 * (1 - DRIFT_RANGE)) and after.high == pytest.approx(0.268 * (1 + DRIFT_RANGE))
    assert after.high > 1.3 * 0.29  # the truth after a 30 % rise from 0.29, calibrated 8 % low before it
    wide = drifted_prior("motor.v", Prior(-8.5, -9.01, -7.99), -8.6)  # never narrower than the condition's
    assert (wide.low, wide.high) == pytest.approx((-8.6 * (1 + DRIFT_RANGE), -8.6 * (1 - DRIFT_RANGE)))
    kept = drifted_prior("drillstring.wob", Prior(1.0, 0.2, 1.8), 1.0)
    assert kept.low == 0.2 and kept.high == 1.8
    eta = drifted_prior("motor.eta", Prior(0.7, 0.56, 0.84), 0.8)  # 50 % above 0.8 would be an efficiency of 1.2
    assert eta.low == pytest.approx(0.4) and eta.high == 1.0
