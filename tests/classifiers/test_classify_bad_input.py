"""Bad input reaches the user as exit code 2 and one line naming the column, row or value."""

import numpy as np
import pandas as pd
import pytest
from vibration_synthetic import SEED, synthetic_run

from orchestrator.cli import main


def _run(capsys, argv):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _classify(capsys, model_dir, table: pd.DataFrame, path, extra=()):
    table.to_csv(path, index=False)
    return _run(capsys, ["classify", "--model", str(model_dir), "--input", str(path), *extra])


def _assert_one_line_error(code, err, *fragments):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


@pytest.fixture
def run():
    return synthetic_run("BB-M", SEED + 50, duration=25.0)


def test_missing_column(capsys, model_dir, run, tmp_path):
    code, _, err = _classify(capsys, model_dir, run.drop(columns=["rotary_speed"]), tmp_path / "m.csv")
    _assert_one_line_error(code, err, "missing column 'rotary_speed'")


def test_misnamed_column(capsys, model_dir, run, tmp_path):
    code, _, err = _classify(capsys, model_dir, run.rename(columns={"motor_current": "current"}), tmp_path / "m.csv")
    _assert_one_line_error(code, err, "'motor_current'", "'current'")


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_value(capsys, model_dir, run, tmp_path, bad):
    run.loc[1234, "axial_acceleration"] = bad
    code, _, err = _classify(capsys, model_dir, run, tmp_path / "m.csv")
    # Data row 1234 is line 1236 of the CSV (header on line 1).
    _assert_one_line_error(code, err, "'axial_acceleration'", "line 1236", f"value {float(bad)!r} is not a finite number")
    assert "np.float64" not in err


@pytest.mark.parametrize("column", ["motor_current", "time"])
def test_text_in_a_numeric_column(capsys, model_dir, run, tmp_path, column):
    run = run.astype({column: object})
    run.loc[321, column] = "abc"
    code, _, err = _classify(capsys, model_dir, run, tmp_path / "m.csv")
    _assert_one_line_error(code, err, f"'{column}'", "line 323", "value 'abc' is not a number")


def test_non_monotonic_time(capsys, model_dir, run, tmp_path):
    run.loc[500, "time"] = run.loc[498, "time"]
    code, _, err = _classify(capsys, model_dir, run, tmp_path / "m.csv")
    _assert_one_line_error(code, err, "'time'", "line 502", "does not increase")
    assert "np.float64" not in err


def test_irregular_sampling_beyond_tolerance(capsys, model_dir, run, tmp_path):
    run = run.drop(index=[700]).reset_index(drop=True)  # one dropped sample: a 2 ms step
    code, _, err = _classify(capsys, model_dir, run, tmp_path / "m.csv")
    _assert_one_line_error(code, err, "'time'", "line 702", "differs by 100.0 %")


def test_small_jitter_is_resampled_with_a_warning(capsys, model_dir, run, tmp_path, caplog):
    rng = np.random.default_rng(SEED)
    run["time"] = run["time"] + rng.uniform(-2e-5, 2e-5, size=len(run))  # 2 % of the step
    code, out, _ = _classify(capsys, model_dir, run, tmp_path / "m.csv")
    assert code == 0
    assert "resampled" in caplog.text
    assert "BB-M" in out


def test_too_short_for_one_window(capsys, model_dir, run, tmp_path):
    code, _, err = _classify(capsys, model_dir, run.iloc[:5000], tmp_path / "m.csv")
    _assert_one_line_error(code, err, "shorter than one 20 s window")


def test_shorter_than_one_frame_is_the_same_one_line_without_numpy_warnings(capsys, model_dir, run, tmp_path):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a divide-by-zero on no frames used to warn before the error
        code, _, err = _classify(capsys, model_dir, run.iloc[:200], tmp_path / "m.csv")
    _assert_one_line_error(code, err, "shorter than one 20 s window")


def test_model_and_data_paths_of_the_wrong_kind(capsys, model_dir, run, tmp_path):
    run.to_csv(tmp_path / "m.csv", index=False)
    code, _, err = _run(capsys, ["classify", "--model", str(tmp_path / "m.csv"), "--input", str(tmp_path / "m.csv")])
    _assert_one_line_error(code, err, "m.csv: is a file, not a model directory")
    code, _, err = _run(capsys, ["train", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "model")])
    _assert_one_line_error(code, err, "none: no such training-set folder")
    assert not (tmp_path / "model").exists()


def test_window_shorter_than_a_frame(capsys, model_dir, run, tmp_path):
    code, _, err = _classify(capsys, model_dir, run, tmp_path / "m.csv", ["--window", "0.1"])
    _assert_one_line_error(code, err, "window of 0.1 s")


def test_train_on_bad_manifest(capsys, tmp_path):
    (tmp_path / "manifest.csv").write_text("run_id,scenario,seed,status,label,file\n")
    code, _, err = _run(capsys, ["train", "--data", str(tmp_path), "--out", str(tmp_path / "m")])
    _assert_one_line_error(code, err, "missing column 'label_ok'")


def test_train_into_a_file_is_refused_before_training(capsys, train_dir, tmp_path):
    model = tmp_path / "model"
    model.write_text("precious\n")
    code, _, err = _run(capsys, ["train", "--data", str(train_dir), "--out", str(model)])
    _assert_one_line_error(code, err, "model: is a file, not a folder")
    assert model.read_text() == "precious\n"


def test_train_on_bad_run_file(capsys, train_dir, tmp_path):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(train_dir, data)
    manifest = pd.read_csv(data / "manifest.csv")
    bad = data / manifest.loc[3, "file"]
    table = pd.read_parquet(bad)
    table.loc[10, "lateral_acceleration"] = np.nan
    table.to_parquet(bad, index=False)
    code, _, err = _run(capsys, ["train", "--data", str(data), "--out", str(tmp_path / "m")])
    _assert_one_line_error(code, err, str(bad), "'lateral_acceleration'", "row 10")


def test_evaluate_on_unknown_label(capsys, model_dir, test_dir, tmp_path):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(test_dir, data)
    manifest = pd.read_csv(data / "manifest.csv")
    manifest.loc[2, "label"] = "WH-X"
    manifest.to_csv(data / "manifest.csv", index=False)
    code, _, err = _run(capsys, ["evaluate", "--model", str(model_dir), "--data", str(data)])
    _assert_one_line_error(code, err, "line 4", "unknown class label 'WH-X'")
