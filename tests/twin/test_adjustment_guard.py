"""The regression adjustment's guard, the fatigue of adjusted amplitudes and what the 5-95 % carries."""

import numpy as np
import pandas as pd
import pytest

from orchestrator.twin.attractors import (Z90, ensemble_figures, member_weights, regression_adjustment,
                                          scaled_history, section_stresses, weighted_quantiles)

N_STATISTICS = 20


def _weights(z):
    return member_weights(z, np.zeros(z.shape[1]), np.ones(z.shape[1]), kept_most=4.0)


def _ensemble(rng, n=64, offset=1.5):
    """Scaled differences of ``n`` members from a measurement lying ``offset`` noise scales off
    their centre on the first statistic (the others noise)."""
    z = rng.normal(size=(n, N_STATISTICS))
    z[:, 0] += offset
    return z


def test_the_guard_applies_the_adjustment_where_the_amplitude_follows_the_statistics(rng):
    z = _ensemble(rng)
    log_fz = 2.0 + 0.1 * z[:, 0] + 0.01 * rng.normal(size=len(z))  # at the measurement (z = 0): 2.0
    w = _weights(z)
    a = regression_adjustment(log_fz, z, w)
    expected_shift = -0.1 * np.average(z[:, 0], weights=w)
    print(f"shift {a.shift:+.4f} (expected {expected_shift:+.4f}), its standard error {a.shift_se:.4f}")
    assert a.applied and a.shift == pytest.approx(expected_shift, rel=0.1) and a.shift_se < 0.1 * abs(a.shift)
    adjusted = weighted_quantiles(a.values, w, [0.5])[0]
    raw = weighted_quantiles(log_fz, w, [0.5])[0]
    assert abs(adjusted - 2.0) < 0.01 < abs(raw - 2.0)
    assert a.error_var == pytest.approx(a.shift_se**2)


def test_the_guard_declines_where_the_amplitude_is_noise(rng):
    """Amplitudes that do not depend on the statistics: over 100 ensembles the fit's move stays
    within its noise (as a standard normal's would be beyond sqrt 2 in 16 % of them), and a declined
    amplitude is read by the weights alone."""
    decisions = []
    for _ in range(100):
        z = _ensemble(rng)
        log_fz = 2.0 + 0.1 * rng.normal(size=len(z))
        w = _weights(z)
        a = regression_adjustment(log_fz, z, w)
        decisions.append(a.applied)
        assert a.error_var == (a.shift_se**2 if a.applied else max(a.shift**2 - a.shift_se**2, 0.0))
    print(f"applied in {sum(decisions)} of 100 ensembles of noise")
    assert sum(decisions) <= 12
    members = [{"Fz": float(np.exp(v)), "Mz": 0.07, "bending": 3e-4, "equivalent_stress_Pa": 1e7, "min_life_s": 1e9}
               for v in log_fz]
    out = ensemble_figures(members, w, z)
    assert out["Fz"]["adjusted"] == a.applied
    if not a.applied:
        assert out["Fz"]["median"] == pytest.approx(np.exp(weighted_quantiles(log_fz, w, [0.5])[0]))


def test_the_guard_declines_an_extrapolation_along_a_direction_the_members_do_not_span(rng):
    """WH-L's failure: two statistics that move together across the members, one of which drives
    the amplitude, and a measurement off their line. The fit cannot tell their slopes apart; the
    measurement's leverage exceeds every member's, and the guard keeps the weights' reading, whose
    mean error over 20 ensembles is the smaller (the adjusted one's runs off in some of them)."""
    errors = []
    for _ in range(20):
        z = _ensemble(rng)
        z[:, 1] = z[:, 2] + 0.01 * rng.normal(size=len(z)) - 3.0  # the measurement lies 3 noise scales off the line
        log_fz = 2.0 + 0.2 * z[:, 0] + 0.2 * z[:, 2] + 0.05 * rng.normal(size=len(z))  # 2.0 at the measurement
        w = _weights(z)
        a = regression_adjustment(log_fz, z, w)
        assert not a.inside and not a.applied and a.error_var == max(a.shift**2 - a.shift_se**2, 0.0)
        raw, adjusted = (weighted_quantiles(x, w, [0.5])[0] for x in (log_fz, a.values))
        errors.append((abs(raw - 2.0), abs(adjusted - 2.0)))
    raw_error, adjusted_error = np.mean(errors, axis=0)
    print(f"mean error of the log amplitude: weights alone {raw_error:.3f}, adjusted {adjusted_error:.3f}")
    assert raw_error < 0.8 * adjusted_error


def test_the_interval_names_its_parts(rng):
    """Unweighted members with known halves and spread: each part of the width is its formula's."""
    n = 16
    log_fz = np.log(10.0) + 0.1 * rng.normal(size=n)
    halves = 0.05 * rng.normal(size=n)
    members = [{"Fz": float(np.exp(v)), "Mz": 0.07, "bending": 3e-4, "halves": {"Fz": float(d), "Mz": 0.0, "bending": 0.0},
                "equivalent_stress_Pa": 1e7, "min_life_s": 1e9} for v, d in zip(log_fz, halves)]
    w = np.full(n, 1.0 / n)
    out = ensemble_figures(members, w, record_ratio=0.4)["Fz"]
    record = np.var(halves) / 4
    spread = np.var(log_fz)
    assert out["sd"]["record"] == pytest.approx(np.sqrt(0.4 * record))
    assert out["sd"]["unresolved"] == pytest.approx(np.sqrt(spread - record))
    assert out["sd"]["median"] == pytest.approx(np.sqrt(np.pi / 2 * spread / n))
    assert out["sd"]["fit"] == 0.0
    sd = np.sqrt(0.4 * record + spread - record + np.pi / 2 * spread / n)
    assert np.log(out["q95"] / out["median"]) == pytest.approx(Z90 * sd)


def test_stress_and_life_intervals_follow_the_amplitudes_through_the_section_and_the_life_curve(rng):
    """The stress's parts are the amplitudes' weighted by their share of the squared nominal
    stresses; the life's, the stress's times the slope of log life on log stress."""
    n = 8
    fz = 10.0 * np.exp(0.1 * rng.normal(size=n))
    stress = 1e7 * (fz / 10.0) ** 0.8
    members = [{"Fz": float(f), "Mz": 0.002, "bending": 2e-4, "equivalent_stress_Pa": float(s),
                "min_life_s": float(1e9 * (s / 1e7) ** -10)} for f, s in zip(fz, stress)]
    section = section_stresses(6.35e-3)
    out = ensemble_figures(members, np.full(n, 1 / n), section=section)
    nominal = {c: section[c] * out[c]["median"] for c in ("Fz", "Mz", "bending")}
    share = nominal["Fz"] ** 2 / sum(v**2 for v in nominal.values())
    # the stress's own scatter (0.8 of Fz's) is below the amplitudes' propagated (share ~ 1 of it)
    assert share > 0.95
    assert out["equivalent_stress_Pa"]["sd"]["unresolved"] == pytest.approx(share * out["Fz"]["sd"]["unresolved"])
    assert out["min_life_s"]["slope"] == pytest.approx(-10.0)
    assert out["min_life_s"]["sd"]["unresolved"] == pytest.approx(10.0 * out["equivalent_stress_Pa"]["sd"]["unresolved"])
    # a stress that scatters beyond what the amplitudes explain widens its own interval
    for m, k in zip(members, np.exp(0.1 * rng.normal(size=n))):
        m["equivalent_stress_Pa"] *= k
    out = ensemble_figures(members, np.full(n, 1 / n), section=section)
    own = np.var(np.log([m["equivalent_stress_Pa"] for m in members]))
    assert out["equivalent_stress_Pa"]["sd"]["unresolved"] == pytest.approx(np.sqrt(max(
        own - out["equivalent_stress_Pa"]["sd"]["record"] ** 2, (share * out["Fz"]["sd"]["unresolved"]) ** 2)))


def test_scaled_history_scales_each_channels_std_about_its_mean():
    from tests.fatigue.synthetic import whirl_loads

    t, x = whirl_loads(duration=4.0, rate=500.0)
    loads = pd.DataFrame(x, columns=["Fx", "Fy", "Fz", "Mx", "My", "Mz"]).assign(time=t)
    out = scaled_history(loads, {"Fz": 1.25, "bending": 0.8})
    assert out["Fz"].std() == pytest.approx(1.25 * loads["Fz"].std()) and out["Fz"].mean() == pytest.approx(loads["Fz"].mean())
    assert out["Mz"].equals(loads["Mz"]) and out["Fx"].equals(loads["Fx"])
    bending = np.hypot(loads["Mx"], loads["My"]).std()
    assert np.hypot(out["Mx"], out["My"]).std() == pytest.approx(0.8 * bending, rel=0.01)


@pytest.mark.slow
def test_the_fatigue_of_a_real_run_follows_its_scaled_amplitudes(tmp_path):
    """A short SS-M run through the real fatigue model (a coarse mesh): its prognosis on the loads
    scaled up by 20 % on Fz has the larger equivalent stress and the shorter life, the stress by no
    more than the scale (the mean load is not scaled)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_calibrated_rig import COARSE_JOINT

    from orchestrator.twin.twin import TwinSettings, _prognose

    (tmp_path / "joint.toml").write_text(COARSE_JOINT)
    settings = TwinSettings(duration=4.0, geometry=str(tmp_path / "joint.toml"))
    raw = _prognose("SS-M", settings, None)
    up = _prognose("SS-M", settings, None, {"Fz": 1.2})
    ratio = up["equivalent_stress_Pa"] / raw["equivalent_stress_Pa"]
    print(f"equivalent stress x{ratio:.4f}, life x{up['min_life_s'] / raw['min_life_s']:.3g} for Fz's std x1.2")
    assert 1.0 < ratio <= 1.2 + 1e-9 and up["min_life_s"] < raw["min_life_s"]
    assert up["Fz"] == raw["Fz"] and up["load_scale"] == {"Fz": 1.2}  # the member's amplitudes are its run's
