"""Attractor selection: the twin's ensemble members weighted by their surface statistics."""

import numpy as np
import pytest

from orchestrator.calibration.statistics import STATISTICS
from orchestrator.twin.attractors import FIGURES, ensemble_prognosis, member_weights, weighted_quantiles


def test_weighted_quantiles_follow_the_midpoint_rule():
    # cdf at the sorted values: (cumsum - w / 2) = 0.05, 0.2, 0.45, 0.8; the median lies 1/7 of the way from 3 to 4
    assert weighted_quantiles([4, 1, 3, 2], [0.4, 0.1, 0.3, 0.2], [0.5])[0] == pytest.approx(3 + 0.05 / 0.35)
    x = np.arange(10.0)
    assert weighted_quantiles(x, np.ones(10), [0.5])[0] == pytest.approx(np.median(x))


def _two_attractors(rng, n_each=8):
    """Members on two attractors of one rig: a statistic each sets (one differs by 6 noise scales),
    the rest chaos noise; the load std twice as large on the second."""
    names = [s.name for s in STATISTICS]
    centre = {"a": np.zeros(len(names)), "b": np.zeros(len(names))}
    centre["b"][names.index("axial.log_p_low")] = 6.0
    members = []
    for which, fz in (("a", 8.0), ("b", 16.0)):
        for _ in range(n_each):
            stats = centre[which] + rng.normal(size=len(names))
            members.append({"surface_statistics": dict(zip(names, stats)), "Fz": fz * (1 + 0.05 * rng.normal()),
                            "Mz": 0.07, "bending": 3e-4, "equivalent_stress_Pa": fz * 1e6, "min_life_s": 1e10 / fz**6})
    observed = dict(zip(names, centre["a"] + rng.normal(size=len(names))))
    return members, observed, {n: 1.0 for n in names}


def test_the_weights_favour_the_members_on_the_measurements_attractor(rng):
    members, observed, scale = _two_attractors(rng)
    names = [s.name for s in STATISTICS]
    y = np.array([[m["surface_statistics"][n] for n in names] for m in members])
    w = member_weights(y, np.array([observed[n] for n in names]), np.ones(len(names)))
    assert w.sum() == pytest.approx(1.0)
    print(f"weight on the measurement's attractor: {w[:8].sum():.3f}")
    assert w[:8].sum() > 0.9
    out = ensemble_prognosis(members, observed, scale)
    assert out["weighted"] and set(FIGURES) <= set(out)
    # the weighted median is the first attractor's (8 N), the unweighted one lies between the two
    assert out["Fz"]["median"] == pytest.approx(8.0, rel=0.1)
    plain = ensemble_prognosis(members, None)
    assert not plain["weighted"] and plain["effective_members"] == pytest.approx(16)
    assert 9.0 < plain["Fz"]["median"] < 15.0 and plain["Fz"]["q05"] < 8.5 and plain["Fz"]["q95"] > 15.0
    # the life's quantiles are taken on its logarithm: the median lies between the attractors' lives
    life = plain["min_life_s"]
    assert life["q05"] < 1e10 / 12.0**6 < life["q95"]


def test_a_member_without_statistics_leaves_the_ensemble_unweighted(rng):
    members, observed, scale = _two_attractors(rng)
    members[3] = {**members[3], "surface_statistics": None}
    out = ensemble_prognosis(members, observed, scale)
    assert not out["weighted"] and out["distances"] is None and out["weights"] == [1 / 16] * 16


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="must agree"):
        member_weights(np.zeros((3, 2)), np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match="needs members"):
        ensemble_prognosis([], None)


def test_the_fatigue_goes_to_the_smallest_set_holding_the_weight():
    from orchestrator.twin.attractors import carrying

    w = [0.05, 0.5, 0.02, 0.3, 0.13]
    assert carrying(w, 0.95) == [1, 3, 4, 0]  # 0.5 + 0.3 + 0.13 = 0.93 < 0.95: the 0.05 one is needed too
    assert carrying(w, 0.8) == [1, 3]
    assert carrying(w, 0.95, most=2) == [1, 3]
    assert carrying(np.full(4, 0.25), 0.95) == [0, 1, 2, 3]


def test_a_rare_attractor_found_by_a_large_search_keeps_the_weight(rng):
    """64 members, 4 on the measurement's attractor: the tempering keeps at most a few members
    effective, so the other 60 do not dilute them (a quarter of 64 would be 16 effective)."""
    members, observed, scale = _two_attractors(rng, n_each=32)
    members = members[:4] + members[32:]  # 4 on "a" (8 N), 32 on "b" (16 N) ...
    members += _two_attractors(rng, n_each=28)[0][28:]  # ... and 28 more on "b"
    for m in members[4:]:  # "b" 12 noise scales away, far beyond the other statistics' noise
        m["surface_statistics"]["axial.log_p_low"] += 6.0
    out = ensemble_prognosis(members, observed, scale)
    assert len(members) == 64 and out["effective_members"] < 4.5
    assert sum(out["weights"][:4]) > 0.9
    # a quarter of the members kept effective would have spread the weight onto "b"
    from orchestrator.twin.attractors import member_weights

    names = [s.name for s in STATISTICS]
    y = np.array([[m["surface_statistics"][n] for n in names] for m in members])
    w = member_weights(y, np.array([observed[n] for n in names]), np.ones(len(names)), kept_most=np.inf)
    assert sum(w[:4]) < 0.5
    assert out["Fz"]["median"] == pytest.approx(8.0, rel=0.1)


def _graded(rng, n=60, k=20):
    """Members whose Fz std grows smoothly with one statistic (its log by 0.1 per unit), the rest of
    the statistics noise; and a measurement whose statistic lies between members."""
    names = [s.name for s in STATISTICS][:k]
    x = rng.uniform(-6, 6, n)
    members = []
    for xi in x:
        stats = dict(zip(names, rng.normal(size=k)))
        stats[names[0]] = xi
        members.append({"surface_statistics": stats, "Fz": 10 * np.exp(0.1 * xi), "Mz": 0.07, "bending": 3e-4,
                        "equivalent_stress_Pa": 1e7, "min_life_s": 1e30})
    observed = dict(zip(names, np.zeros(k)))
    observed[names[0]] = 1.234
    return members, observed, {nm: 1.0 for nm in names}, 10 * np.exp(0.1 * 1.234)


def test_the_regression_adjustment_carries_the_members_to_the_measurement(rng):
    from orchestrator.twin.attractors import ensemble_figures

    members, observed, scale, truth = _graded(rng)
    out = ensemble_prognosis(members, observed, scale)
    assert out["Fz"]["adjusted"] and not out["min_life_s"]["adjusted"]
    kernel = ensemble_figures(members, out["weights"])  # the weights alone
    print(f"Fz: truth {truth:.3f}, adjusted {out['Fz']['median']:.3f}, weights alone {kernel['Fz']['median']:.3f}")
    # the kernel's noise statistics blur its members over a wide neighbourhood: ~5 %; the fit is exact here
    assert out["Fz"]["median"] == pytest.approx(truth, rel=0.005)
    assert abs(kernel["Fz"]["median"] / truth - 1) > 0.02
    assert out["Fz"]["q05"] <= truth <= out["Fz"]["q95"]
    # too few members for the statistics: no adjustment
    few = ensemble_prognosis(members[:30], observed, scale)
    assert not few["Fz"]["adjusted"]


def test_members_without_a_fatigue_prognosis_count_in_the_amplitudes_only(rng):
    members, observed, scale = _two_attractors(rng)
    for m in members[8:]:  # the far attractor's members got no fatigue prognosis
        m["equivalent_stress_Pa"] = m["min_life_s"] = None
    plain = ensemble_prognosis(members, None)
    assert 9.0 < plain["Fz"]["median"] < 15.0  # all 16 members
    assert plain["equivalent_stress_Pa"]["median"] == pytest.approx(8e6, rel=0.1)  # the first 8 only
    with pytest.raises(ValueError, match="no member"):
        ensemble_prognosis([{**members[8], "surface_statistics": None}], None)


def test_the_report_says_how_many_states_were_searched_and_how_many_carry_the_weight():
    from orchestrator.twin.report import ensemble_words

    band = {"draws": 15, "members": 64, "searched": 48, "prognosed": 7, "prognosed_weight": 0.962, "weighted": True,
            "effective_members": 4.2}
    assert ensemble_words(band) == ("64 runs of the calibrated rig, each from an initial state of its own: 15 posterior "
                                    "draws and 49 at the posterior medians (an attractor search), weighted by how well "
                                    "their surface statistics match the measurement's, 4.2 effective; the fatigue run "
                                    "for the 7 holding 96 % of the weight")
