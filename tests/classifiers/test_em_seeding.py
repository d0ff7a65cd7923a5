"""EM restarts draw only from their own seeds: hmmlearn's GMMHMM draws the start of a state whose
k-means cluster is sparse from numpy's global generator, the bank's class models never do."""

import logging

import numpy as np
import pytest
from hmmlearn.hmm import GMMHMM

from classifiers.gmmhmm import covariance_prior, fit_class

SIZES = dict(n_states=3, n_mix=2, covariance_type="diag", n_iter=10, tol=1e-3, covariance_floor=1e-2)


@pytest.fixture
def sparse_cluster_data(rng):
    """Two blobs and one far frame: k-means gives that frame a state of its own, fewer frames than n_mix."""
    X = np.vstack([rng.normal(0.0, 1.0, size=(150, 4)), rng.normal(6.0, 1.0, size=(150, 4)), np.full((1, 4), 20.0)])
    return X, [len(X)]


def _global_state():
    return np.random.get_state()[1].copy()


def test_the_data_takes_hmmlearns_global_generator_path(sparse_cluster_data):
    # Without this the tests below would not reach the sparse-cluster start they are about.
    X, lengths = sparse_cluster_data
    logging.getLogger("hmmlearn.base").setLevel(logging.ERROR)
    before = _global_state()
    GMMHMM(n_components=3, n_mix=2, covariance_type="diag", n_iter=1, random_state=1,
           **covariance_prior("diag", 1e-2, X.shape[1], 2)).fit(X, lengths)
    assert not np.array_equal(before, _global_state()), (
        "hmmlearn's GMMHMM no longer draws from numpy's global generator here: BankGMMHMM._init "
        "may go back to hmmlearn's")


def test_restarts_are_deterministic_and_leave_the_global_generator_alone(sparse_cluster_data):
    X, lengths = sparse_cluster_data
    seeds = [11, 12]
    before = _global_state()
    first = fit_class(X, lengths, SIZES, seeds)
    assert np.array_equal(before, _global_state())
    np.random.standard_normal(5)  # whatever else used the global generator in between
    again = fit_class(X, lengths, SIZES, seeds)
    other = fit_class(X, lengths, SIZES, [13, 14])
    assert first is not None and first.failed_restarts == []
    for name, value in first.arrays.items():
        np.testing.assert_array_equal(value, again.arrays[name], err_msg=name)
    np.testing.assert_array_equal(first.history, again.history)
    assert not np.array_equal(first.arrays["means"], other.arrays["means"])
