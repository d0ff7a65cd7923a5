"""`drilltwin calibrate` on the drillstring: a tiny calibration end to end (its files read back, its
calibrated SSP runs in drilltwin and fmpy), and every bad input is one line, exit 2, DIR untouched."""

import json

import numpy as np
import pytest

from orchestrator.calibration.result import read_calibration
from orchestrator.cli import main

DURATION = 7.5  # [s]: the 2 s start-up and the 5 s the statistics need, and a little more


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    from orchestrator.experiments.emulate import emulate
    from orchestrator.experiments.scenarios import get_scenario

    root = tmp_path_factory.mktemp("calibrate")
    table, run = emulate(get_scenario("SS-M"), 31337, DURATION)
    table.to_csv(root / "meas.csv", index=False)
    table[table["time"] <= 5.0].to_csv(root / "short.csv", index=False)
    return root, run


def test_statistics_are_not_moved_by_the_acquisition_chain(measured):
    """The emulated DAQ (gain, offset, anti-alias, 1 kHz sampling, noise, 12 bits) against the ideal
    measurement of the same run: every statistic within three times its scale's floor (the floor is
    one standard deviation of what the 1 % gain error and one 12-bit step leave)."""
    import pandas as pd

    from orchestrator.calibration.statistics import STATISTICS, DrillstringStatistics

    root, run = measured
    stats = DrillstringStatistics(2.0)
    daq, ideal = stats(pd.read_csv(root / "meas.csv")), stats(run.measurements)
    for s in STATISTICS:
        floor = max(s.floor, s.relative * abs(ideal[s.name]))
        assert abs(daq[s.name] - ideal[s.name]) <= 3 * floor, (s.name, daq[s.name], ideal[s.name], floor)


@pytest.fixture(scope="module")
def calibrated(measured):
    root, run = measured
    out = root / "cal"
    assert main(["calibrate", "--input", str(root / "meas.csv"), "--condition", "SS-M", "--out", str(out),
                 "--parameters", "motor.k", "--budget", "17", "--workers", "1", "--seed", "4"]) == 0
    return out, run


def test_writes_a_calibration_the_twin_reads(calibrated):
    out, run = calibrated
    cal = read_calibration(out)
    (e,) = cal.estimates
    assert cal.condition == "SS-M" and e.name == "motor.k" and e.unit == "N.m/A"
    assert e.prior.low < e.q05 <= e.median <= e.q95 < e.prior.high
    assert len(cal.samples) == 400 and np.isclose(cal.samples["weight"].sum(), 1.0)
    doc = json.loads((out / "calibration.json").read_text())
    assert doc["sensitivity"]["strength"]["motor.k"] > doc["sensitivity"]["threshold"]  # k sets speed and current
    assert set(doc["fit"]) >= {"distance", "current.mean", "speed.log_f", "lateral.log_kurt"}
    assert doc["acquisition"] == "daq" and cal.acquisition == "daq"  # the twin's statistics take its floors
    for name in ("posterior.csv", "calibrated.ssv", "calibrated.ssp", "calibrated-libcosim.ssp", "fit.png"):
        assert (out / name).stat().st_size > 0, name
    print(f"motor.k: true {run.values['motor']['k']:.5g}, calibrated {e.median:.5g} [{e.q05:.5g}, {e.q95:.5g}]")


def test_calibrated_ssp_holds_the_calibration_and_runs_in_drilltwin_and_fmpy(calibrated):
    from fmpy.ssp.simulation import simulate_ssp

    from orchestrator.system.ssp_read import read_ssp

    out, _ = calibrated
    cal = read_calibration(out)
    system = read_ssp(out / "calibrated.ssp")
    assert system.values["motor"]["k"] == pytest.approx(cal.estimate("motor.k").median, rel=1e-12)
    assert system.values["drillstring"]["wob"] == 20.0  # the condition's operating point beside it
    master = system.master()
    try:
        result = master.run(0.3, record=["rotary_speed"])
    finally:
        master.close()
    assert np.all(np.isfinite(result["rotary_speed"]))
    fmpy = simulate_ssp(str(out / "calibrated.ssp"), stop_time=0.3, step_size=1e-3,
                        input={"supply_voltage": lambda t: -8.5})
    assert np.all(np.isfinite(fmpy["rotary_speed"]))
    libcosim = read_ssp(out / "calibrated-libcosim.ssp")
    assert not libcosim.outputs and libcosim.values["motor"]["k"] == system.values["motor"]["k"]


def test_calibrated_libcosim_ssp_runs_in_libcosim(calibrated):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from tests.conftest import LIBCOSIM_EXECUTIONS

    out, _ = calibrated
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(out / "calibrated-libcosim.ssp"), step_size=int(1e6))
    LIBCOSIM_EXECUTIONS.append(execution)
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    index = execution.slave_index_from_instance_name("drillstring")
    vr = next(v.reference for v in execution.slave_variables(index) if v.name.decode() == "top.w")
    assert observer.start_time_series(index, vr, CosimVariableType.REAL)
    assert execution.simulate_until(int(0.3e9))
    _, _, speed = observer.time_series_real_samples(index, vr, from_step=0, sample_count=300)
    # the SS-M operating point from the parameter set: -8.5 V turns the string anticlockwise
    assert np.all(np.isfinite(speed)) and np.mean(speed[-50:]) < -1.0


@pytest.mark.parametrize("args,message", [
    (["--input", "{root}/short.csv", "--condition", "SS-M"], "the statistics need 5 s after"),
    (["--input", "{root}/meas.csv", "--condition", "SS-M", "--parameters", "drillstring.bit_mu_k"],
     "unknown parameter 'drillstring.bit_mu_k' (did you mean drillstring.bit_mu_brk, drillstring.bit_mu_c"),
    (["--input", "{root}/meas.csv", "--condition", "SS-M", "--parameters", "bit_mu_c"], "component.parameter"),
    (["--input", "{root}/meas.csv", "--condition", "SS-M", "--budget", "50"],
     "a budget of 50 evaluations is too small for 21 parameters: at least 117"),
    (["--input", "{root}/meas.csv", "--condition", "SS-M", "--segments", "0"], "a segment count is in [2, 60], got 0"),
    (["--input", "{root}/meas.csv", "--condition", "SS-M", "--segments", "x"], "--segments 'x': give a segment count"),
    (["--input", "{root}/meas.csv", "--condition", "SS-M", "--budget", "125", "--segments", "auto"],
     "a budget of 125 evaluations is too small for 21 parameters and 3 candidate forms: at least 129"),
    (["--input", "{root}/meas.csv", "--condition", "SS-Q"], "unknown scenario 'SS-Q'"),
    (["--input", "{root}/meas.csv"], "give --model MODEL"),
    (["--input", "{root}/meas.csv", "--condition", "SS-M", "--acquisition", "ni-6008"],
     "unknown acquisition chain 'ni-6008': give daq"),
])
def test_bad_input_is_one_line_exit_2_and_leaves_dir_untouched(measured, capsys, args, message):
    root, _ = measured
    out = root / "previous"
    out.mkdir(exist_ok=True)
    (out / "calibration.json").write_text('{"old": true}')
    code = main(["calibrate", *[a.format(root=root) for a in args], "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert "\n" not in err and message in err, err
    assert sorted(p.name for p in out.iterdir()) == ["calibration.json"]
    assert (out / "calibration.json").read_text() == '{"old": true}'


def test_a_scheduler_that_does_not_answer_is_one_line_exit_2_and_leaves_dir_untouched(measured, capsys):
    root, _ = measured
    out = root / "unanswered"
    code = main(["calibrate", "--input", str(root / "meas.csv"), "--condition", "SS-M", "--out", str(out),
                 "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "--scheduler tcp://127.0.0.1:1: no Dask scheduler answers" in err, err
    assert not out.exists()


@pytest.fixture(scope="module")
def bank(tmp_path_factory):
    root = tmp_path_factory.mktemp("bank")
    assert main(["dataset", "--out", str(root / "data"), "--runs-per-class", "2", "--duration", "8",
                 "--classes", "SS-M", "NORMAL", "--workers", "1"]) == 0
    assert main(["train", "--data", str(root / "data"), "--out", str(root / "model"), "--window", "4",
                 "--restarts", "1", "--iter", "10", "--states", "2"]) == 0
    return root / "model"


@pytest.mark.slow  # trains a classifier bank: about 30 s of CPU
def test_unknown_measurement_has_no_condition_to_calibrate_in(measured, bank, capsys):
    import pandas as pd

    root, _ = measured
    flat = pd.read_csv(root / "meas.csv")
    flat[["axial_acceleration", "motor_current"]] = 0.0  # two dead channels: out of distribution
    flat.to_csv(root / "flat.csv", index=False)
    out = root / "unknown"
    code = main(["calibrate", "--input", str(root / "flat.csv"), "--model", str(bank), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "UNKNOWN" in err and "no condition to calibrate in" in err, err
    assert not out.exists()
