"""Training-set generation: manifest, resumability after a kill, a failing run, a Dask cluster."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from fmus.errors import InputError
from orchestrator.experiments.dataset import DatasetSpec, generate, run_id

HERE = Path(__file__).parent


def spec(out, runs=2, duration=1.5, classes=None):
    return DatasetSpec(out=str(out), classes=tuple(classes or (str(HERE / "bounce_test.toml"),)),
                       runs_per_class=runs, duration=duration)


def test_manifest_records_every_run(tmp_path):
    manifest = generate(spec(tmp_path), workers=1, progress=False)
    assert list(manifest["run_id"]) == ["BB-M_0000", "BB-M_0001"]
    assert set(manifest["status"]) == {"ok"}
    for col in ("scenario", "seed", "label", "label_ok", "file", "package_version", "drillstring.wob",
                "truth.stick_slip_index", "fmu_sha256.drillstring"):
        assert col in manifest.columns, col
    run = pd.read_parquet(tmp_path / manifest["file"][0])
    assert list(run.columns) == ["time", "motor_current", "axial_acceleration", "rotary_speed", "lateral_acceleration"]
    assert len(run) == 1501
    # the sampled values differ between the runs and are those written in the record
    rec = json.loads((tmp_path / "runs" / "BB-M_0001.json").read_text())
    assert rec["values"]["drillstring"]["wob"] == pytest.approx(manifest["drillstring.wob"][1])
    assert manifest["drillstring.wob"][0] != manifest["drillstring.wob"][1]


def test_a_set_is_only_completed_with_the_settings_its_runs_were_made_with(tmp_path):
    generate(spec(tmp_path, runs=1), workers=1, progress=False)
    before = {p.name: p.read_bytes() for p in (tmp_path / "runs").iterdir()}
    info = (tmp_path / "dataset.json").read_text()
    with pytest.raises(InputError, match=r"holds runs made with other settings: duration 1.5 \(asked: 2.0\)"):
        generate(spec(tmp_path, runs=2, duration=2.0), workers=1, progress=False)
    assert {p.name: p.read_bytes() for p in (tmp_path / "runs").iterdir()} == before
    assert (tmp_path / "dataset.json").read_text() == info
    # more runs of the same settings complete it
    manifest = generate(spec(tmp_path, runs=2), workers=1, progress=False)
    assert list(manifest["run_id"]) == ["BB-M_0000", "BB-M_0001"]


@pytest.mark.parametrize("kwargs,message", [
    ({"duration": 0.9}, "must exceed BB-M's settling time of 1 s"),
    ({"first_seed": -1}, "--first-seed must be a non-negative integer, got -1"),
])
def test_a_set_that_cannot_run_is_refused_before_any_work(tmp_path, kwargs, message):
    out = tmp_path / "set"
    with pytest.raises(InputError, match=message):
        generate(DatasetSpec(out=str(out), classes=(str(HERE / "bounce_test.toml"),), runs_per_class=1,
                             **{"duration": 1.5, **kwargs}), workers=1, progress=False)
    assert not out.exists()


def test_a_failing_run_is_recorded_and_the_others_complete(tmp_path):
    bad = tmp_path / "diverging.toml"
    bad.write_text((HERE / "bounce_test.toml").read_text().replace('name = "BB-M"', 'name = "BAD"')
                   + '"drillstring.max_step" = { uniform = [2e-4, 3e-4] }\n')
    manifest = generate(spec(tmp_path / "set", runs=1, classes=[str(HERE / "bounce_test.toml"), str(bad)]),
                        workers=1, progress=False)
    status = dict(zip(manifest["run_id"], manifest["status"]))
    assert status == {"BB-M_0000": "ok", "BAD_0000": "failed"}
    err = manifest.set_index("run_id").loc["BAD_0000", "error"]
    assert "diverged at t = " in err


@pytest.mark.slow  # a batch killed and completed in processes of its own: 62 s on the shared machine
def test_killed_batch_is_completed_without_redoing_finished_runs(tmp_path):
    out = tmp_path / "set"
    cmd = [sys.executable, "-m", "orchestrator.cli", "dataset", "--out", str(out), "--runs-per-class", "4",
           "--duration", "1.5", "--workers", "1", "--classes", str(HERE / "bounce_test.toml")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 240
    while time.time() < deadline and not (out.exists() and list((out / "runs").glob("*.json"))):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    first = {f.name: f.stat().st_mtime_ns for f in (out / "runs").glob("*.json")}
    assert 1 <= len(first) < 4
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr[-2000:]
    manifest = pd.read_csv(out / "manifest.csv")
    assert sorted(manifest["run_id"]) == [run_id("BB-M", k) for k in range(4)]
    assert set(manifest["status"]) == {"ok"}
    for name, mtime in first.items():
        assert (out / "runs" / name).stat().st_mtime_ns == mtime  # not redone
    assert not [p for p in (out / "runs").iterdir() if ".part" in p.name]


def test_dask_cluster_on_loopback_survives_a_killed_worker(tmp_path):
    distributed = pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    out = tmp_path / "set"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        import threading

        done_at_kill = []

        def kill_one_worker_when_a_run_is_done():
            deadline = time.time() + 300
            while time.time() < deadline:
                if (out / "runs").exists() and list((out / "runs").glob("*.json")):
                    os.kill(pids[0], signal.SIGKILL)
                    done_at_kill.append(len(list((out / "runs").glob("*.json"))))
                    return
                time.sleep(0.05)

        killer = threading.Thread(target=kill_one_worker_when_a_run_is_done)
        killer.start()
        manifest = generate(spec(out, runs=4), scheduler=cluster.scheduler_address, progress=False)
        killer.join()
    assert done_at_kill and done_at_kill[0] < 4  # the worker died in the middle of the batch
    assert sorted(manifest["run_id"]) == [run_id("BB-M", k) for k in range(4)]
    assert set(manifest["status"]) == {"ok"}


def test_emulated_set_is_the_emulator_recorded_in_the_training_layout(tmp_path):
    """`dataset --emulate`: same manifest and files as a training set, each run the emulated rig
    (its own segment count and parameter shifts, the DAQ's 12-bit grid), labelled by its truth."""
    from orchestrator.cli import main
    from orchestrator.experiments.emulate import emulate
    from orchestrator.experiments.scenarios import get_scenario

    out = tmp_path / "emu"
    assert main(["dataset", "--out", str(out), "--classes", str(HERE / "bounce_test.toml"), "--runs-per-class", "2",
                 "--duration", "1.5", "--first-seed", "7", "--emulate", "--workers", "1"]) == 0
    manifest = pd.read_csv(out / "manifest.csv")
    assert list(manifest["run_id"]) == ["BB-M_0007", "BB-M_0008"]
    assert manifest["emulated"].all()
    assert (manifest["drillstring.n_segments"] == 12).all()
    run = pd.read_parquet(out / manifest["file"][1])
    q = (run["motor_current"] + 5.0) / (10.0 / 4096) - 0.5
    assert abs(q - q.round()).max() < 1e-6  # on the ADC's grid
    # the very run `drilltwin emulate` gives for that scenario and seed, and its truth label
    measured, result = emulate(get_scenario(str(HERE / "bounce_test.toml")), 8, 1.5)
    assert run["rotary_speed"].to_numpy() == pytest.approx(measured["rotary_speed"].to_numpy(), abs=1e-12)
    assert manifest["label"][1] == result.label
    assert bool(manifest["label_ok"][1]) == (result.label == "BB-M")
    assert manifest["truth.load_fluctuation"][1] == pytest.approx(result.metrics["load_fluctuation"])


def test_model_variation_spreads_the_parameters_on_the_training_models_form(tmp_path):
    from orchestrator.experiments.emulate import SHIFTED

    nominal = generate(spec(tmp_path / "a", runs=2), workers=1, progress=False)
    varied = generate(DatasetSpec(out=str(tmp_path / "b"), classes=(str(HERE / "bounce_test.toml"),), runs_per_class=2,
                                  duration=1.5, model_variation=0.1), workers=1, progress=False)
    assert "drillstring.n_segments" not in varied.columns or varied["drillstring.n_segments"].isna().all()
    for comp, name in SHIFTED[:3]:
        column = f"{comp}.{name}"
        assert varied[column].nunique() == 2, column
    ratio = varied["drillstring.cam_step"] / nominal["drillstring.cam_step"]
    assert ((ratio > 0.9) & (ratio < 1.1)).all() and (ratio != 1.0).all()
    # the same seed gives the same scenario sample below the variation
    assert list(varied["drillstring.wob"]) == pytest.approx(list(nominal["drillstring.wob"]))


def test_emulated_set_refuses_a_model_variation(tmp_path):
    from fmus.errors import InputError

    with pytest.raises(InputError, match="model-variation"):
        DatasetSpec(out=str(tmp_path), classes=("BB-M",), runs_per_class=1, duration=1.0, emulate=True,
                    model_variation=0.1)


def test_fill_runs_further_seeds_until_the_class_is_full_or_the_limit(tmp_path):
    """A scenario named WH-H that really bounces never fills its class: fill stops at the limit, and
    every extra run keeps the label its truth gives."""
    from orchestrator.experiments.dataset import FILL_LIMIT

    text = (HERE / "bounce_test.toml").read_text()
    text = text.replace('name = "BB-M"', 'name = "WH-H"').replace('mechanism = "bit-bounce"', 'mechanism = "whirl"')
    text = text.replace('severity = "M"', 'severity = "H"')
    scenario = tmp_path / "not_whirl.toml"
    scenario.write_text(text)
    manifest = generate(DatasetSpec(out=str(tmp_path / "set"), classes=(str(scenario),), runs_per_class=1,
                                    duration=1.5, fill=True), workers=1, progress=False)
    assert len(manifest) == FILL_LIMIT
    assert list(manifest["seed"]) == list(range(FILL_LIMIT))
    assert not manifest["label_ok"].any() and "WH-H" not in set(manifest["label"])


def test_a_set_made_under_another_truth_rule_is_relabelled_from_its_stored_metrics(tmp_path):
    """Running the command again on a finished set relabels records whose label the current truth
    rule no longer gives (here a record carrying a stale whirl label), without simulating again."""
    from orchestrator.experiments.dataset import relabel
    from orchestrator.experiments.truth import label_from_truth

    out = tmp_path / "set"
    first = generate(spec(out, runs=2), workers=1, progress=False)
    record_file = out / "runs" / "BB-M_0001.json"
    rec = json.loads(record_file.read_text())
    truth_label = label_from_truth(rec["metrics"])
    assert truth_label == first["label"][1] != "WH-H"
    rec.update(label="WH-H", label_ok=False)
    record_file.write_text(json.dumps(rec))
    data_file = out / rec["file"]
    written = data_file.stat().st_mtime_ns
    again = generate(spec(out, runs=2), workers=1, progress=False)
    assert list(again["label"]) == list(first["label"])
    assert list(again["label_ok"]) == list(first["label_ok"])
    assert json.loads(record_file.read_text())["label"] == truth_label
    assert data_file.stat().st_mtime_ns == written  # not simulated again
    assert relabel(out) == 0
