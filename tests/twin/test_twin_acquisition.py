"""The twin weighs its members against the measurement with the floors of the chain its calibration
assumed: the measurement's statistics and every member's take the same ones."""

import numpy as np
import pandas as pd
import pytest

from fmus.errors import InputError
from orchestrator.calibration.result import Calibration, Estimate, Prior
from orchestrator.calibration.statistics import STATISTICS, DrillstringStatistics
from orchestrator.twin.twin import TwinSettings, observed_statistics, statistics_key


def _calibration(acquisition):
    samples = pd.DataFrame({"motor.k": [0.5, 0.51], "weight": [0.5, 0.5]})
    est = (Estimate("motor.k", "N.m/A", Prior(0.5, 0.4, 0.6), 0.505, 0.5, 0.51, True),)
    fit = {s.name: {"measured": 0.0, "scale": 1.0} for s in STATISTICS}
    return Calibration("WH-L", est, samples, fit, acquisition=acquisition)


def _measurement():
    t = np.arange(10001) / 1000.0
    rng = np.random.default_rng(2)
    return pd.DataFrame({"time": t, "motor_current": 0.2 + 1e-4 * np.sin(2 * np.pi * 3 * t),
                         "axial_acceleration": 1e-4 * np.sin(2 * np.pi * 40 * t),
                         "rotary_speed": 13.0 + 0.01 * np.sin(2 * np.pi * 2 * t),
                         "lateral_acceleration": 0.05 * rng.standard_normal(len(t))})


@pytest.mark.parametrize("acquisition,chain", [("none", "none"), ("daq", "daq"), (None, "daq")])
def test_the_measurement_takes_the_calibrations_floors(acquisition, chain):
    """A calibration written before chains were named (None) was a DAQ measurement's."""
    meas = _measurement()
    observed, scale = observed_statistics(_calibration(acquisition), "WH-L", meas)
    assert observed == DrillstringStatistics(2.0, chain)(meas) and scale is not None
    other = DrillstringStatistics(2.0, "daq" if chain == "none" else "none")(meas)
    assert abs(observed["axial.log_std"] - other["axial.log_std"]) > 1.0  # 0.07 mm/s2 rms against a 48 mm/s2 step


def test_members_statistics_are_kept_per_chain_and_a_bad_chain_is_one_line():
    assert statistics_key("daq") == "surface_statistics"  # the load-history records made before chains
    assert statistics_key("none") == "surface_statistics_none"
    with pytest.raises(InputError, match="unknown acquisition chain 'raw'"):
        TwinSettings(acquisition="raw")
