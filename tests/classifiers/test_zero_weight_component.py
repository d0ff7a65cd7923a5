"""A mixture component EM drove to weight 0 scores like hmmlearn's own GMMHMM, not as NaN (the cause
of the "startprob_ must sum to 1 (got nan)" restarts)."""

import numpy as np
from hmmlearn.hmm import GMMHMM

from classifiers.gmmhmm import build_gmmhmm


def test_a_component_of_weight_zero_leaves_the_likelihood_finite(rng):
    n_states, n_mix, n_features = 3, 2, 4
    arrays = {
        "startprob": np.full(n_states, 1 / n_states),
        "transmat": np.full((n_states, n_states), 1 / n_states),
        "weights": np.array([[0.0, 1.0], [0.3, 0.7], [1.0, 0.0]]),  # the first component of state 0 is empty
        "means": rng.normal(size=(n_states, n_mix, n_features)),
        "covars": rng.uniform(0.5, 2.0, size=(n_states, n_mix, n_features)),
    }
    X = rng.normal(size=(50, n_features))
    ours = build_gmmhmm(arrays, "diag")
    theirs = GMMHMM(n_components=n_states, n_mix=n_mix, covariance_type="diag", init_params="", params="")
    for name, value in arrays.items():
        setattr(theirs, name + "_", value)
    theirs.n_features = n_features
    with np.errstate(divide="ignore"):
        ll = ours._compute_log_likelihood(X)
        expected = theirs._compute_log_likelihood(X)
    assert np.isfinite(ll).all()
    np.testing.assert_allclose(ll, expected, rtol=1e-12, atol=1e-12)
    assert np.isfinite(ours.score(X))
