"""What the user reads: the version, error lines, warnings, the report's summary and figures."""

import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.cli import main

ROOT = Path(__file__).parents[2]


def test_version_is_the_installed_distributions(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"drilltwin {metadata.version('drilltwin')}"


def test_version_from_a_source_tree_that_was_never_installed(monkeypatch):
    from fmus import version

    def not_installed(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(version, "version", not_installed)
    expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert version.package_version() == f"{expected}+source"


@pytest.mark.parametrize("scenario, message", [
    ("nofile.toml", "scenario file not found: nofile.toml"),
    ("ss-h", "unknown scenario 'ss-h' (did you mean SS-H?)"),
    ("Normal", "(did you mean NORMAL?)"),
])
def test_a_scenario_that_is_not_there_is_named_in_one_line(tmp_path, capsys, scenario, message):
    rc = main(["simulate", "--scenario", scenario, "--out", str(tmp_path / "run.csv")])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "run.csv").exists()


def test_a_diverging_run_is_one_line_with_exit_status_3(tmp_path):
    """pythonfmu's own report of the exception ("Fatal py exception encountered ... unknown error")
    and the FMU's log record would repeat the error the master raises: the user reads it once."""
    done = subprocess.run([sys.executable, "-m", "orchestrator.cli", "simulate", "--scenario", "SS-M",
                           "--set", "motor.v=1e9", "--duration", "3", "--out", str(tmp_path / "run.csv")],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 3, done.stderr
    assert len(lines) == 1 and "diverged" in lines[0], done.stderr
    assert "Fatal py exception" not in done.stderr and "unknown error" not in done.stderr
    assert not (tmp_path / "run.csv").exists()
    from orchestrator.cli import build_parser

    assert "3 a simulation failed or diverged" in build_parser().epilog  # the status is documented


def test_simulate_shorter_than_the_settling_time_runs_and_warns(tmp_path, capsys, caplog, bounce):
    out = tmp_path / "run.csv"
    rc = main(["simulate", "--scenario", str(bounce), "--duration", "0.4", "--out", str(out)])
    assert rc == 0
    assert "gives no truth label" in caplog.text and "settling time of 1 s" in caplog.text
    assert "no truth label" in capsys.readouterr().out
    assert pd.read_csv(out)["time"].iloc[-1] == pytest.approx(0.4, abs=1e-3)


def test_class_names_are_spelled_out():
    from classifiers.labels import CLASSES, spelled_out

    assert spelled_out("BB-M") == "BB-M: bit bounce, medium"
    assert spelled_out("SS-H") == "SS-H: stick-slip, high"
    assert spelled_out("WH-L") == "WH-L: whirl, low"
    assert spelled_out("NORMAL") == "NORMAL: normal drilling"
    assert spelled_out("UNKNOWN") == "UNKNOWN: out of distribution"
    assert len({spelled_out(c) for c in CLASSES}) == len(CLASSES)


def _classification(labels, starts, window):
    from classifiers.classification import Classification
    from classifiers.labels import CLASSES

    n = len(labels)
    starts = np.asarray(starts, dtype=float)
    return Classification(CLASSES, starts, starts + window, list(labels), ["BB-M"] * n,
                          np.zeros((n, len(CLASSES))), np.full((n, len(CLASSES)), 0.1),
                          ["" if x != "UNKNOWN" else "spikes" for x in labels], [])


def test_unknown_windows_are_merged_into_stretches_and_counted():
    from orchestrator.twin.report import unknown_share, unknown_stretches

    result = _classification(["UNKNOWN", "UNKNOWN", "BB-M", "BB-M", "UNKNOWN"], [0, 2, 4, 6, 8], 4.0)
    assert unknown_stretches(result) == [(0.0, 6.0), (8.0, 12.0)]
    assert unknown_share(result.labels) == "3 of 5 windows (60 %) UNKNOWN"
    assert unknown_share(["BB-M"] * 2) == "0 of 2 windows (0 %) UNKNOWN"


def test_signal_panels_are_not_scaled_by_the_start_up_spike():
    from orchestrator.twin.report import signal_limits

    t = np.arange(0, 10, 1e-3)
    current = 0.17 + 0.02 * np.sin(2 * np.pi * 3 * t)
    current[t < 0.2] = 2.5  # a motor starting from rest draws many times its running current
    lo, hi = signal_limits(t, current, settle=2.0)
    assert 0.14 < lo < 0.15 and 0.19 < hi < 0.20
    assert signal_limits(t[:1], current[:1], settle=2.0) is None


def _report(condition="BB-M", labels=("UNKNOWN", "BB-M", "BB-M")):
    windows = [{"label": x} for x in labels]
    assessment = {"verdict": "no fatigue concern: the life exceeds any service life",
                  "text": "no fatigue concern: the life exceeds any service life; fatigue safety factor 34.6"}
    prognosis = {"identified": condition, "identified_life_hours": 1.074e35, "weighted_life_s": 3.9e38,
                 "worst_life_s": 3.9e38, "worst_condition": condition,
                 "conditions": {condition: {"assessment": assessment}}, "calibration": None}
    return {"condition": condition, "posterior": {condition: 0.997}, "classification": {"windows": windows},
            "prognosis": prognosis}


def test_the_last_line_gives_the_condition_and_the_life():
    from orchestrator.twin.twin import summary_lines

    lines = summary_lines(_report())
    assert lines[0].startswith("1 of 3 windows (33 %) UNKNOWN")
    assert "fatigue safety factor 34.6" in lines[1]
    assert lines[-1] == ("condition BB-M: bit bounce, medium (posterior 1.00); remaining life of the bit joint "
                         "1.074e+35 h: no fatigue concern: the life exceeds any service life")
    unknown = dict(_report(labels=("UNKNOWN",) * 3), condition="UNKNOWN", prognosis=None, statement="no prognosis")
    assert summary_lines(unknown) == ["3 of 3 windows (100 %) UNKNOWN", "condition UNKNOWN: out of distribution: no prognosis"]
    calibrated = _report()
    calibrated["prognosis"].update(
        calibration={"directory": "cal", "warning": None}, nominal_life_s=3600 * 2.0e33,
        life_interval={"q05_s": 3600 * 5.0e34, "q95_s": 3600 * 4.0e35, "draws": 8, "members": 9, "weighted": True,
                       "effective_members": 3.2})
    lines = summary_lines(calibrated)
    assert lines[0] == ("calibrated rig (cal): life 1.074e+35 h, 5-95 % 5e+34 to 4e+35 h over 9 runs of the calibrated "
                        "rig (8 posterior draws, each from an initial state of its own, and the posterior medians), "
                        "weighted by how well their surface statistics match the measurement's, 3.2 effective; "
                        "on the nominal rig 2e+33 h")
    assert lines[-1].startswith("condition BB-M: bit bounce, medium")


class _Terminal:
    """A stderr that says it is a terminal, keeping what is written."""

    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, text):
        self.text += text

    def flush(self):
        pass


def test_a_simulation_shows_its_progress_on_a_terminal_only(monkeypatch):
    from orchestrator.experiments.run import progress_bar

    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    update = progress_bar("re-running BB-M")
    update(250, 1000)
    update(1000, 1000)
    assert "re-running BB-M:  25%" in terminal.text and "re-running BB-M: 100%" in terminal.text

    log = _Terminal()
    log.isatty = lambda: False
    monkeypatch.setattr(sys, "stderr", log)
    quiet = progress_bar("dataset run")
    quiet(500, 1000)
    quiet(1000, 1000)
    assert log.text == ""
