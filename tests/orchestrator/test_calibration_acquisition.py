"""The acquisition chain decides the statistics' floors: the paper's DAQ hides an axial vibration far
below one 12-bit step, a record with no chain (simulated) keeps it, so the recovery test can read
the weight on bit from it."""

import numpy as np
import pandas as pd
import pytest

from fmus.errors import InputError
from orchestrator.calibration.statistics import (STATISTICS, DrillstringStatistics, floor_rms,
                                                 statistics_table)

FS = 1000.0  # [Hz]
SPAN = 10.0  # [s]: the 2 s start-up and 8 s of statistics


def _table(axial_amplitude: float) -> pd.DataFrame:
    """Noise-free channels of known rms: the axial one a 30 Hz sine of ``axial_amplitude`` [m/s2]."""
    t = np.arange(int(SPAN * FS) + 1) / FS
    rng = np.random.default_rng(16)
    return pd.DataFrame({"time": t, "motor_current": 1.5 + 0.2 * np.sin(2 * np.pi * 0.7 * t),
                         "axial_acceleration": axial_amplitude * np.sin(2 * np.pi * 30.0 * t),
                         "rotary_speed": 10.0 + 2.0 * np.sin(2 * np.pi * 0.7 * t + 0.3),
                         "lateral_acceleration": 0.5 * np.sin(2 * np.pi * 12.0 * t) + 0.01 * rng.standard_normal(len(t))})


def test_the_daq_floors_are_one_step_of_the_daq_and_the_documented_scales():
    from classifiers.daq import DAQSettings
    from classifiers.measurements import CHANNELS

    assert floor_rms("daq") == dict(zip(CHANNELS, DAQSettings().lsb()))
    assert floor_rms()["motor_current"] == 10.0 / 4096  # +-5 A at 12 bits
    assert floor_rms("daq")["axial_acceleration"] == pytest.approx(2 * 98.0665 / 4096, rel=1e-15)
    assert statistics_table() is STATISTICS
    daq = {s.name: s for s in STATISTICS}
    assert (daq["current.mean"].floor, daq["current.mean"].relative) == (0.003, 0.01)
    assert daq["axial.log_p_mid"].floor == 0.02 and daq["axial.log_std"].floor == 0.01
    # the evaluation cache keys on the repr: the DAQ's keeps the one its cached evaluations have
    assert repr(DrillstringStatistics(2.0)) == "DrillstringStatistics(settle=2.0)"
    assert repr(DrillstringStatistics(2.0, "none")) == "DrillstringStatistics(settle=2.0, acquisition='none')"


def test_the_exact_chain_floors_at_the_numerical_level_only():
    exact = statistics_table("none")
    assert [s.name for s in exact] == [s.name for s in STATISTICS]
    assert max(max(s.floor, s.relative) for s in exact) == 1e-9
    assert max(floor_rms("none").values()) < 1e-6  # [channel units] 1e-9 of a full scale


def test_the_exact_chain_keeps_an_axial_vibration_the_daq_floor_hides():
    """A 30 Hz axial sine of 1 and 2 mm/s2 rms-amplitude (40x below one 12-bit step of 48 mm/s2):
    with no chain its log std is the sine's, log10(A / sqrt 2), and moves by log10 2 when the
    amplitude doubles; through the DAQ's floor it moves by less than 1e-3."""
    exact, daq = DrillstringStatistics(2.0, "none"), DrillstringStatistics(2.0)
    small, large = _table(1e-3), _table(2e-3)
    e1, e2 = exact(small), exact(large)
    assert e1["axial.log_std"] == pytest.approx(np.log10(1e-3 / np.sqrt(2)), abs=2e-3)
    assert e2["axial.log_std"] - e1["axial.log_std"] == pytest.approx(np.log10(2.0), abs=1e-3)
    # its power sits in the 20-50 Hz band, A^2 / 2; the silent bands keep only what leaks around it
    assert 10 ** e1["axial.log_p_mid"] == pytest.approx(0.5e-6, rel=0.01)
    assert e1["axial.log_p_low"] < e1["axial.log_p_mid"] - 3 and np.isfinite(e1["axial.log_p_high"])
    assert e1["axial.log_kurt"] == pytest.approx(np.log10(1.5), abs=2e-3)  # a sine's kurtosis is 1.5
    d1, d2 = daq(small), daq(large)
    assert abs(d2["axial.log_std"] - d1["axial.log_std"]) < 1e-3
    assert d1["axial.log_std"] == pytest.approx(np.log10(floor_rms()["axial_acceleration"]), abs=1e-3)
    # what is well above the floor is the chain's either way
    for name in ("current.mean", "speed.mean", "speed.log_f", "lateral.log_std"):
        assert e1[name] == pytest.approx(d1[name], abs=0.01), name


@pytest.mark.parametrize("chain", ["daq", "none"])
def test_the_daq_takes_white_noise_out_and_no_chain_keeps_it(chain):
    """A lateral channel of white noise alone, 0.2 m/s2 rms: its in-band rms (the feature band's noise
    bandwidth of the 500 Hz Nyquist band) is 84 mm/s2.  The DAQ reads it in the top band as its own
    noise and takes it out, down to its floor of one step; with no chain it is signal and stays."""
    from classifiers.features import BAND_WIDTH_HZ

    t = _table(1e-3)
    noisy = t.assign(lateral_acceleration=0.2 * np.random.default_rng(4).standard_normal(len(t)))
    log_std = DrillstringStatistics(2.0, chain)(noisy)["lateral.log_std"]
    if chain == "daq":
        assert log_std == pytest.approx(np.log10(floor_rms()["lateral_acceleration"]), abs=0.05)
    else:
        assert log_std == pytest.approx(0.5 * np.log10(0.2**2 * BAND_WIDTH_HZ / 500.0), abs=0.005)


def test_an_unknown_chain_is_one_line():
    with pytest.raises(InputError, match="unknown acquisition chain 'ni-6008': give daq .* or none"):
        DrillstringStatistics(2.0, "ni-6008")
    with pytest.raises(InputError, match="unknown acquisition chain"):
        statistics_table("exact")


@pytest.fixture(scope="module")
def wob_runs():
    """One WH-L rig simulated for 7.5 s at its nominal weight on bit and 10 % above it, one seed."""
    from orchestrator.calibration.rig import rig_model, rig_parameters
    from orchestrator.experiments.scenarios import get_scenario
    from orchestrator.system.spec import builtin_system

    scenario = get_scenario("WH-L")
    params, _ = rig_parameters(scenario, ["drillstring.wob"])
    model = rig_model(builtin_system(), scenario, params, 7.5)
    wob = params[0].prior.nominal
    return [model.simulate({"drillstring.wob": w}, 5) for w in (wob, 1.1 * wob)]


def test_axial_std_moves_with_wob_with_no_chain_and_not_through_the_daq(wob_runs):
    """WH-L's axial vibration is far below one 12-bit step: through the DAQ's floors its statistics
    do not see a 10 % heavier bit, with no chain they do."""
    nominal, heavier = wob_runs
    moves = {}
    for chain in ("daq", "none"):
        stats = DrillstringStatistics(2.0, chain)
        a, b = stats(nominal), stats(heavier)
        moves[chain] = {k: b[k] - a[k] for k in ("axial.log_std", "axial.log_p_high", "axial.log_kurt")}
    print(moves)
    assert all(abs(v) < 1e-4 for v in moves["daq"].values())
    assert abs(moves["none"]["axial.log_std"]) > 0.01 and abs(moves["none"]["axial.log_p_high"]) > 0.02
