"""The posterior-method benchmark names its optional extra when pyabc is missing, and its ABC-SMC
arm, given the motor problem, returns a posterior that has learned from the measurement."""

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_posterior_methods as bench  # noqa: E402


def test_missing_pyabc_is_one_line_naming_the_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pyabc", None)  # import pyabc raises ImportError
    assert bench.main(["--truths", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ".[abc]" in err[0]


@pytest.mark.slow  # about 8 CPU-s, pyabc's per-generation overhead included; over 30 s wall on a shared machine
@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed: cannot build the C vendor motor")
def test_abc_smc_posterior_narrows_around_the_truth(tmp_path):
    pytest.importorskip("pyabc")
    problem = bench.motor_problem("motor", tmp_path / "motor", 0.0, 1)
    estimates, spent = bench.run_abc(problem, 0, 150, 1, tmp_path)
    assert 150 <= spent < 300  # pyabc ends the generation it is in when the budget runs out
    for p, (median, q05, q95) in zip(problem.parameters, estimates):
        truth = problem.truths[0][p.name]
        print(p.name, truth, median, q05, q95)
        assert q05 <= truth <= q95
        assert q95 - q05 < 0.7 * 0.9 * (p.prior.high - p.prior.low)  # narrower than the prior's 90 %
