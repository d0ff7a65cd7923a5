"""The reading of a fatigue life: safety factor against the endurance limit, verdict, estimated data."""

import math

import numpy as np
import pytest

from fatigue.assessment import SERVICE_LIFE_HOURS, assess, endurance_limit
from fatigue.curves import LifeCurve
from fatigue.materials import load_material
from fatigue.prognosis import Prognosis

BASQUIN = LifeCurve.basquin(737.5e6, -0.09, endurance_limit=197e6)


def _prognosis(damage, amplitude, criterion="MATAKE_MODI_AV", searched=None):
    n = len(damage)
    searched = np.ones(n, bool) if searched is None else np.asarray(searched)
    return Prognosis(nodes=np.arange(n), damage=np.asarray(damage, float), searched=searched,
                     normal=np.tile([0.0, 0.0, 1.0], (n, 1)), equivalent_stress=np.asarray(amplitude, float),
                     block_duration=10.0, rotary_speed=10.0, criterion=load_material().criterion(criterion)[0])


def test_safety_factor_is_the_endurance_limit_over_the_largest_amplitude():
    # the largest amplitude is not the most damaged node's; screened nodes (NaN) do not count
    p = _prognosis([1e-30, 1e-25, 0.0, 1e-40], [8e6, 5e6, np.nan, 2e6], searched=[True, True, False, True])
    a = assess(p, BASQUIN, "steel X", "ESTIMATE: textbook values")
    assert a.amplitude_Pa == 8e6 and a.endurance_limit_Pa == 197e6
    assert a.safety_factor == pytest.approx(197 / 8)
    assert a.life_hours == pytest.approx(10.0 / 1e-25 / 3600)
    assert a.no_concern and a.estimated_data
    text = a.text()
    assert text.startswith("no fatigue concern: the life exceeds any service life")
    assert "8 MPa against the endurance limit 197 MPa: fatigue safety factor 24.6" in text
    assert "material data are estimates (steel X)" in text


def test_a_life_within_a_service_life_is_a_concern():
    block_damage = 10.0 / (3600 * SERVICE_LIFE_HOURS / 2)  # half the service life
    a = assess(_prognosis([block_damage], [400e6]), BASQUIN, "steel Y", "measured S-N data")
    assert not a.no_concern and a.life_hours == pytest.approx(SERVICE_LIFE_HOURS / 2)
    assert a.safety_factor == pytest.approx(197 / 400)
    assert a.text().startswith("fatigue concern: the joint may fail within its service life")
    assert "estimates" not in a.text()


def test_no_damage_anywhere_is_an_infinite_life_and_json_ready():
    a = assess(_prognosis([0.0, 0.0], [1e6, 3e6]), BASQUIN, "steel", "estimate")
    assert math.isinf(a.life_hours) and a.no_concern
    d = a.to_dict()
    assert d["life_hours"] is None and d["safety_factor"] == pytest.approx(197 / 3) and d["text"] == a.text()


def test_endurance_limit_of_each_kind_of_curve():
    assert endurance_limit(BASQUIN) == 197e6
    assert endurance_limit(BASQUIN.with_second_slope()) == 197e6  # the knee, below which Haibach's slope runs
    haibach = assess(_prognosis([1e-30], [5e6]), BASQUIN.with_second_slope(), "steel", "")
    assert haibach.damage_below_limit and "(below it the curve continues on a second, flatter slope)" in haibach.text()
    assert not assess(_prognosis([1e-30], [5e6]), BASQUIN, "steel", "").damage_below_limit
    assert endurance_limit(LifeCurve.basquin(737.5e6, -0.09)) is None  # one slope all the way down
    assert endurance_limit(LifeCurve.from_table([100e6, 200e6], [1e7, 1e5])) == 100e6
    single = assess(_prognosis([1e-20], [5e6]), LifeCurve.basquin(737.5e6, -0.09), "steel", "")
    assert single.safety_factor is None and "has no endurance limit" in single.text()


def test_a_strain_criterion_gets_no_stress_safety_factor():
    a = assess(_prognosis([1e-20], [1e-4], criterion="FATESOCI_MODI_AV"), BASQUIN, "steel", "")
    assert a.amplitude_Pa is None and a.safety_factor is None
