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
