"""The digital twin end to end on a short run: small training set, training, an emulated
measurement, classification, reconfigured simulation, fatigue and the report."""

import json
import re

import numpy as np
import pandas as pd
import pytest

from orchestrator.cli import main

CLASSES = ("BB-M", "WH-H", "NORMAL")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("twin")
    data, model = root / "data", root / "model"
    assert main(["dataset", "--out", str(data), "--runs-per-class", "3", "--duration", "8",
                 "--classes", *CLASSES]) == 0
    assert main(["train", "--data", str(data), "--out", str(model), "--window", "4", "--restarts", "1",
                 "--iter", "15", "--states", "3"]) == 0
    return root, model


@pytest.fixture(scope="module")
def measurement(trained):
    root, _ = trained
    out = root / "meas.csv"
    assert main(["simulate", "--scenario", "BB-M", "--seed", "777", "--duration", "8", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def report(trained, measurement):
    root, model = trained
    out = root / "report"
    assert main(["twin", "--input", str(measurement), "--model", str(model), "--out", str(out),
                 "--window", "4", "--sim-duration", "6"]) == 0
    return out, json.loads((out / "report.json").read_text())


def test_identifies_the_condition_with_confidence(report):
    out, rep = report
    assert rep["condition"] == "BB-M"
    assert rep["posterior"]["BB-M"] > 0.5
    assert abs(sum(rep["posterior"].values()) - 1.0) < 1e-6


def test_prognosis_is_finite_positive_and_consistent(report):
    out, rep = report
    p = rep["prognosis"]
    assert p["identified"] == "BB-M"
    # The lab rig's joint loads sit below the apparatus steel's endurance limit; its second slope
    # (Haibach, k2 = 2k - 1, variable amplitude) still makes them damaging: a long, finite life.
    for key in ("identified_life_s", "weighted_life_s", "worst_life_s"):
        assert 0 < p[key] < np.inf, (key, p[key])
    print(f"twin life (identified condition): {p['identified_life_s'] / 3600:.3g} h")
    crit = p["conditions"]["BB-M"]
    assert 1e5 < crit["equivalent_stress_Pa"] < 5e8 and len(crit["critical_point_m"]) == 3
    assert p["worst_life_s"] <= p["identified_life_s"]
    assert p["conditions"]["BB-M"]["label_by_truth"] == "BB-M"
    loads = pd.read_csv(out / "loads.csv")
    assert list(loads.columns) == ["time", "Fx", "Fy", "Fz", "Mx", "My", "Mz"]
    assert loads["Fz"].std() > 0.1  # bit bounce fluctuates the axial load


def test_report_has_every_figure_and_links_only_existing_files(report):
    out, rep = report
    assert set(rep["figures"]) >= {"measurements", "log_likelihoods", "training_curves", "timeline", "loads", "life_map"}
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 6
    for ref in re.findall(r'(?:href|src)="([^"]+)"', page):
        if ref.startswith("data:"):
            continue
        assert (out / ref).exists(), ref
    import meshio

    vtu = meshio.read(out / "fatigue" / "life.vtu")
    assert len(vtu.points) > 100  # the life map covers the joint surface
    assert any("life" in k for k in vtu.point_data)


def test_load_history_database_is_reused(trained, measurement, report, tmp_path):
    from orchestrator.twin.twin import load_database

    _, model = trained
    first = report[1]["prognosis"]["conditions"]["BB-M"]
    # the session's cache (tests/conftest.py) started empty: the first twin run simulated
    assert first["load_history_reused"] is False
    assert len(list(load_database().glob("BB-M_*.parquet"))) == 1
    out = tmp_path / "again"
    assert main(["twin", "--input", str(measurement), "--model", str(model), "--out", str(out),
                 "--window", "4", "--sim-duration", "6"]) == 0
    again = json.loads((out / "report.json").read_text())["prognosis"]["conditions"]["BB-M"]
    assert again["load_history_reused"] is True
    # the stored history is the one simulated: the same life to the last digit
    assert again["min_life_s"] == first["min_life_s"]


def test_out_of_distribution_measurement_stops_the_prognosis(trained, measurement, tmp_path):
    _, model = trained
    flat = pd.read_csv(measurement)
    # two dropped channels (one alone is marginalised out and the rest classified, issue 14)
    flat[["axial_acceleration", "motor_current"]] = 0.0
    bad = tmp_path / "flat.csv"
    flat.to_csv(bad, index=False)
    out = tmp_path / "flat_report"
    # a previous report in the same folder left its loads and life field
    (out / "fatigue").mkdir(parents=True)
    (out / "loads.csv").write_text("time,Fx\n0,1\n")
    (out / "fatigue" / "life.vtu").write_text("old")
    assert main(["twin", "--input", str(bad), "--model", str(model), "--out", str(out), "--window", "4"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["condition"] == "UNKNOWN" and rep["prognosis"] is None
    assert "no prognosis" in rep["statement"]
    assert (out / "report.html").exists()
    assert not (out / "loads.csv").exists() and not (out / "fatigue").exists()  # not this report's


@pytest.mark.parametrize("mutate,message", [
    (lambda df: df.drop(columns=["motor_current"]), "motor_current"),
    (lambda df: df.assign(rotary_speed=np.where(df.index == 50, np.nan, df["rotary_speed"])), "rotary_speed"),
])
def test_bad_input_gives_exit_code_2_and_one_line(trained, measurement, tmp_path, capsys, mutate, message):
    _, model = trained
    bad = tmp_path / "bad.csv"
    mutate(pd.read_csv(measurement)).to_csv(bad, index=False)
    rc = main(["twin", "--input", str(bad), "--model", str(model), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("mutate,message", [
    (lambda df: df.drop(columns=["motor_current"]), "motor_current"),
    (lambda df: df.assign(rotary_speed=np.where(df.index == 50, np.nan, df["rotary_speed"])), "rotary_speed"),
    (lambda df: df.iloc[::-1], "time"),
])
def test_follow_refuses_a_bad_file_rather_than_waiting_for_it(trained, measurement, tmp_path, capsys, mutate,
                                                             message):
    _, model = trained
    bad = tmp_path / "bad.csv"
    mutate(pd.read_csv(measurement)).to_csv(bad, index=False)
    rc = main(["twin", "--follow", str(bad), "--model", str(model), "--out", str(tmp_path / "r"),
               "--max-idle", "1"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and len(err.splitlines()) == 1


def test_follow_of_a_file_that_never_appears_is_an_error(trained, tmp_path, capsys):
    _, model = trained
    rc = main(["twin", "--follow", str(tmp_path / "never.csv"), "--model", str(model), "--out", str(tmp_path / "r"),
               "--max-idle", "0.5"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "never.csv: no such file (waited 0.5 s for it)" in err


def test_model_for_another_signal_set_is_rejected(trained, measurement, tmp_path, capsys):
    import shutil

    _, model = trained
    other = tmp_path / "other_model"
    shutil.copytree(model, other)
    meta = json.loads((other / "model.json").read_text())
    meta["feature_names"] = [n.replace("motor_current", "hook_load") for n in meta["feature_names"]]
    (other / "model.json").write_text(json.dumps(meta))
    rc = main(["twin", "--input", str(measurement), "--model", str(other), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1


def test_follow_reports_the_change_of_condition(trained, tmp_path):
    from live_file import append_live
    from orchestrator.twin.follow import follow
    from orchestrator.twin.twin import TwinSettings

    root, model = trained
    a = tmp_path / "normal.csv"
    b = tmp_path / "bounce.csv"
    assert main(["simulate", "--scenario", "NORMAL", "--seed", "5", "--duration", "10", "--out", str(a)]) == 0
    assert main(["simulate", "--scenario", "BB-M", "--seed", "5", "--duration", "8", "--out", str(b)]) == 0
    first, second = pd.read_csv(a), pd.read_csv(b)
    # The rig is already running when the twin starts following: the motor start-up (the first
    # 2 s, left out of the training windows) is not in the stream; NORMAL still lasts 8 s.
    first = first[first["time"] >= 2.0].reset_index(drop=True)
    first["time"] -= 2.0
    second["time"] += first["time"].iloc[-1] + 1e-3
    stream = pd.concat([first, second], ignore_index=True)
    live = tmp_path / "live.csv"
    t = append_live(stream, live, 2000, 0.3)
    lines = []
    state = follow(live, model, tmp_path / "follow", TwinSettings(window_s=4, hop_s=2, duration=6),
                   poll_s=0.2, max_idle_s=3.0, echo=lines.append)
    t.join()
    changes = state["changes"]
    assert state["rows"] == len(stream) and state["t_end"] == pytest.approx(stream["time"].iloc[-1])
    assert json.loads((tmp_path / "follow" / "follow.json").read_text()) == json.loads(json.dumps(state))
    labels = [c["to"] for c in changes]
    assert labels[0] == "NORMAL" and "BB-M" in labels, lines
    change = next(c for c in changes if c["to"] == "BB-M")
    assert 4.0 <= change["time_s"] <= 12.0  # the switch happens at 8 s
    assert 0 < change["life_hours"] < np.inf


@pytest.mark.slow  # five reconfigured runs and prognoses, two of them in a process pool: 293 s on a loaded machine
def test_twin_on_a_calibrated_rig(trained, measurement, tmp_path, capsys):
    """--calibration: an oracle calibration of an emulated BB-M rig (its true values, 12 segments) makes
    the twin prognose that rig, beside the nominal one, with a life interval from two posterior draws."""
    import base64

    from orchestrator.calibration.oracle import oracle_calibration
    from orchestrator.calibration.result import FIT_FIGURE, save_estimates
    from orchestrator.experiments.emulate import read_rig

    _, model = trained
    assert main(["emulate", "--scenario", "BB-M", "--seed", "4343", "--duration", "4", "--out", str(tmp_path / "m.csv"),
                 "--rig", str(tmp_path / "rig.json")]) == 0
    cal = save_estimates(oracle_calibration(read_rig(tmp_path / "rig.json"), "BB-M", n=50), tmp_path / "cal")
    png = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAQAAAC1HAwCAAAAC0lEQVR42mNkYAAAAAYAAjCB0C8AAAAASUVORK5CYII=")
    (cal / FIT_FIGURE).write_bytes(png)
    (tmp_path / "joint.toml").write_text("[mesh]\nfillet_size = 1.0\nfar_size = 1.0\n")
    out = tmp_path / "calibrated"
    capsys.readouterr()
    assert main(["twin", "--input", str(measurement), "--model", str(model), "--out", str(out), "--window", "4",
                 "--sim-duration", "5", "--calibration", str(cal), "--life-draws", "2", "--workers", "2",
                 "--geometry", str(tmp_path / "joint.toml")]) == 0
    printed = capsys.readouterr().out
    p = json.loads((out / "report.json").read_text())["prognosis"]
    assert p["rig"] == "calibrated" and p["conditions"]["BB-M"]["rig"] == "calibrated"
    assert p["calibration"]["condition"] == "BB-M" and p["calibration"]["n_segments"] == 12
    assert p["calibration"]["warning"] is None
    band = p["life_interval"]
    assert band["draws"] == 2 and 0 < band["q05_s"] <= band["median_s"] <= band["q95_s"] < np.inf
    # the run at the medians and the two draws; 5 s runs are too short for the surface statistics that weigh them
    assert band["members"] == 3 and not band["weighted"] and band["effective_members"] == pytest.approx(3)
    assert p["identified_life_s"] == band["median_s"]
    assert 0 < p["nominal_life_s"] < np.inf and p["nominal_life_s"] != p["identified_life_s"]
    assert p["nominal_and_interval_cost"]["prognoses"] == 3
    names = {row["name"] for row in p["calibration"]["parameters"]}
    assert {"motor.v", "drillstring.wob", "drillstring.cam_step", "motor.R", "coupling.c_t"} <= names
    assert "calibration_fit" in json.loads((out / "report.json").read_text())["figures"]
    page = (out / "report.html").read_text()
    assert "The calibrated rig" in page and "posterior median" in page and "on the nominal rig" in page
    assert "calibrated rig (" in printed and "on the nominal rig" in printed and "5-95 %" in printed
