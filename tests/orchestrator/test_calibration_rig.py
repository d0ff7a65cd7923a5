"""The rig's calibration problem: priors from the condition's scenario and the emulator's shifts, the
nuisance left to the seed, and statistics that the acquisition chain does not move."""

import pytest

from fmus.errors import InputError
from orchestrator.calibration.rig import SHIFT, ScenarioNuisance, parameter_prior, rig_parameters, shifted_names
from orchestrator.experiments.emulate import SHIFTED
from orchestrator.experiments.scenarios import get_scenario


def test_default_parameters_are_the_varied_operating_point_and_every_shifted_one():
    ss = get_scenario("SS-M")
    params, left = rig_parameters(ss)
    names = [p.name for p in params]
    assert names[:2] == ["motor.v", "drillstring.wob"] and not left
    assert set(names[2:]) == {f"{c}.{p}" for c, p in SHIFTED} | {"drillstring.cam_step"}
    assert len(shifted_names()) == len(SHIFTED) + 1
    # SS-M varies the supply voltage by 2 % (sd): three of them either side of -8.5 V
    v = parameter_prior(ss, "motor.v")
    assert (v.nominal, v.low, v.high) == pytest.approx((-8.5, -8.5 * 1.06, -8.5 * 0.94))
    # the bit friction is drawn uniformly by the scenario and shifted by the emulator: the hull of both
    brk = parameter_prior(ss, "drillstring.bit_mu_brk")
    assert (brk.nominal, brk.low, brk.high) == pytest.approx((0.40, 0.38 * (1 - SHIFT), 0.42 * (1 + SHIFT)))
    g = parameter_prior(ss, "drillstring.G")
    assert (g.low, g.high) == pytest.approx((79.3e9 * (1 - SHIFT), 79.3e9 * (1 + SHIFT)))


def test_a_flat_base_has_no_cam_step_to_calibrate():
    params, left = rig_parameters(get_scenario("NORMAL"))
    assert left == ["drillstring.cam_step"] and "drillstring.cam_step" not in [p.name for p in params]


def test_a_users_list_is_checked():
    ss = get_scenario("SS-M")
    params, _ = rig_parameters(ss, ["motor.R", "coupling.k_stop"])
    assert [p.unit for p in params] == ["Ohm", "N.m/rad"]
    with pytest.raises(InputError, match=r"did you mean drillstring\.wall_mu_c"):
        rig_parameters(ss, ["drillstring.wall_mu_x"])
    with pytest.raises(InputError, match="the model's form"):
        rig_parameters(ss, ["drillstring.n_segments"])


def test_nuisance_draws_only_what_is_not_calibrated():
    ss = get_scenario("SS-M")
    nuisance = ScenarioNuisance(ss, ("motor.v", "drillstring.wob", "drillstring.bit_mu_c"))
    a, b = nuisance(1), nuisance(2)
    assert "v" not in a.get("motor", {}) and {"wob", "bit_mu_c"}.isdisjoint(a["drillstring"])
    assert "cam_phase" in a["drillstring"] and a["drillstring"]["cam_phase"] != b["drillstring"]["cam_phase"]
    assert nuisance(1) == a
