"""The class model of the HMM bank: a Gaussian-mixture HMM (:class:`hmmlearn.hmm.GMMHMM`) and what is done with it.

:class:`BankGMMHMM` is hmmlearn's model with its diagonal-covariance terms vectorised and a seeded
initialisation; :func:`fit_class` trains one class by EM restarts with the covariance prior and floor;
:func:`build_gmmhmm` rebuilds a scoring-ready model from its saved arrays, :func:`marginal_arrays` the model
of some features alone (a channel marginalised out), and :func:`average_log_likelihood` scores windows.
:class:`classifiers.hmm_bank.HMMBank` holds one such model per class.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from hmmlearn.base import BaseHMM
from hmmlearn.hmm import GMMHMM
from sklearn.cluster import KMeans
from sklearn.utils import check_random_state
from threadpoolctl import threadpool_limits

from classifiers.bank_state import HMM_ARRAYS
from classifiers.features import FEATURE_CHANNEL
from classifiers.measurements import CHANNELS


def kept_features(absent: tuple[str, ...]) -> np.ndarray:
    """Features left when the ``absent`` channels are marginalised out, boolean shape (n_features,)."""
    return ~np.isin(FEATURE_CHANNEL, [CHANNELS.index(c) for c in absent])


def _log_sum_exp(a: np.ndarray, axis: int) -> np.ndarray:
    """``logsumexp(a, axis)`` keeping the axis, in numpy (scipy's logsumexp costs ~0.3 ms a call)."""
    peak = a.max(axis=axis, keepdims=True)
    peak = np.where(np.isfinite(peak), peak, 0.0)
    with np.errstate(under="ignore", divide="ignore"):
        return np.log(np.exp(a - peak).sum(axis=axis, keepdims=True)) + peak


def _log_normalise(a: np.ndarray, axis: int) -> np.ndarray:
    """``a - logsumexp(a, axis)``."""
    return a - _log_sum_exp(a, axis)


class BankGMMHMM(GMMHMM):
    """hmmlearn's GMMHMM with its diagonal-covariance emission terms vectorised over states.

    Same model, same EM and the same numbers to rounding (``tests/classifiers`` compares them);
    hmmlearn loops over states and calls scipy's ``logsumexp`` about ten times per sequence and
    EM iteration, which was 60-85 % of the training time on 80-frame windows (measured with
    cProfile).  Other covariance types use hmmlearn's code unchanged.

    The initialisation is GMMHMM's k-means start with every random draw from ``random_state``:
    hmmlearn draws the means of a state whose k-means cluster holds fewer frames than ``n_mix``
    from numpy's global generator, so training depended on whatever had used it before.

    The methods overridden are hmmlearn's hooks for its model classes (``BaseHMM``), underscored
    and not covered by its deprecation policy: pyproject.toml bounds hmmlearn to the tested
    releases and ``tests/test_dependency_range.py`` names the mismatch.
    """

    def _init(self, X, lengths=None):
        BaseHMM._init(self, X, lengths)  # start probabilities and transitions, from random_state
        self._init_covar_priors()
        self._fix_priors_shape()
        rng = check_random_state(self.random_state)
        n_states, n_mix, n_features = self.n_components, self.n_mix, self.n_features
        data_cov = np.atleast_2d(np.cov(X.T)) + self.min_covar * np.eye(n_features)
        states = KMeans(n_clusters=n_states, random_state=self.random_state, n_init=10)
        state_of_frame = states.fit_predict(X)
        centre = states.cluster_centers_.mean(axis=0)
        means = np.empty((n_states, n_mix, n_features))
        for s in range(n_states):
            members = X[state_of_frame == s]
            if len(members) >= n_mix:
                mixture = KMeans(n_clusters=n_mix, random_state=self.random_state, n_init=10).fit(members)
                means[s] = mixture.cluster_centers_
            else:
                means[s] = rng.multivariate_normal(centre, data_cov, size=n_mix)
        if self._needs_init("w", "weights_"):
            self.weights_ = np.full((n_states, n_mix), 1.0 / n_mix)
        if self._needs_init("m", "means_"):
            self.means_ = means
        if self._needs_init("c", "covars_"):
            # every component starts at the covariance of all the frames (its diagonal, its mean)
            start = {"tied": (data_cov, (n_states, n_features, n_features)),
                     "full": (data_cov, (n_states, n_mix, n_features, n_features)),
                     "diag": (np.diag(data_cov), (n_states, n_mix, n_features)),
                     "spherical": (data_cov.mean(), (n_states, n_mix))}
            value, shape = start[self.covariance_type]
            self.covars_ = np.broadcast_to(value, shape).copy()

    def _log_weighted_densities(self, X: np.ndarray) -> np.ndarray:
        # (n_samples, n_states, n_mix): log w_sm + log N(x | mu_sm, diag(var_sm))
        var = np.maximum(self.covars_, np.finfo(float).tiny)
        precision = 1.0 / var
        n_features = X.shape[1]
        constant = -0.5 * (n_features * np.log(2 * np.pi) + np.log(var).sum(axis=-1)
                           + (self.means_ ** 2 * precision).sum(axis=-1))
        quadratic = (np.einsum("tf,smf->tsm", X ** 2, precision)
                     - 2.0 * np.einsum("tf,smf->tsm", X, self.means_ * precision))
        with np.errstate(divide="ignore"):
            return constant - 0.5 * quadratic + np.log(self.weights_)

    def _compute_log_likelihood(self, X):
        if self.covariance_type != "diag":
            return super()._compute_log_likelihood(X)
        # Directly, not as log_dens - _log_normalise(log_dens): a mixture component whose weight EM
        # drove to 0 has log density -inf, and -inf - -inf is the NaN that ended such restarts.
        return _log_sum_exp(self._log_weighted_densities(X), axis=2)[:, :, 0]

    def _compute_posteriors_log(self, fwdlattice, bwdlattice):
        with np.errstate(under="ignore"):
            return np.exp(_log_normalise(fwdlattice + bwdlattice, axis=1))

    def _accumulate_sufficient_statistics(self, stats, X, lattice, post_comp, fwdlattice, bwdlattice):
        if self.covariance_type != "diag":
            return super()._accumulate_sufficient_statistics(stats, X, lattice, post_comp, fwdlattice, bwdlattice)
        # the transition statistics of BaseHMM, then GMMHMM's mixture statistics for all states at once
        BaseHMM._accumulate_sufficient_statistics(self, stats, X, lattice, post_comp, fwdlattice, bwdlattice)
        with np.errstate(under="ignore"):
            post_mix = np.exp(_log_normalise(self._log_weighted_densities(X), axis=2))
            post_comp_mix = post_comp[:, :, None] * post_mix
        stats["post_mix_sum"] += post_comp_mix.sum(axis=0)
        stats["post_sum"] += post_comp.sum(axis=0)
        if "m" in self.params:
            stats["m_n"] += np.einsum("ijk,il->jkl", post_comp_mix, X)
        if "c" in self.params:
            centered2 = np.square(X[:, None, None, :] - self.means_)
            stats["c_n"] += np.einsum("ijk,ijkl->jkl", post_comp_mix, centered2)


def floor_covariances(covars: np.ndarray, covariance_type: str, floor: float) -> np.ndarray:
    """Covariances with every variance (eigenvalue for full/tied) at least ``floor``.

    Parameters
    ----------
    covars : numpy.ndarray
        hmmlearn GMMHMM ``covars_`` in its native shape: (n_states, n_mix) spherical,
        (n_states, n_mix, n_features) diag, (n_states, n_mix, n_features, n_features) full,
        (n_states, n_features, n_features) tied.
    covariance_type : str
    floor : float
        Smallest variance, in scaled feature units squared.
    """
    covars = np.asarray(covars, dtype=float)
    if covariance_type in ("spherical", "diag"):
        return np.maximum(covars, floor)
    values, vectors = np.linalg.eigh(covars)
    values = np.maximum(values, floor)
    return np.einsum("...ij,...j,...kj->...ik", vectors, values, vectors)


#: Smallest mixture weight kept after fitting.
MIN_MIX_WEIGHT = 1e-10


@dataclass(frozen=True)
class ClassFit:
    """The EM restart kept for one class: its fitted arrays (:data:`classifiers.bank_state.HMM_ARRAYS`),
    training curve, whether it converged, and the restarts dropped."""

    arrays: dict[str, np.ndarray]
    history: np.ndarray
    converged: bool
    failed_restarts: list[str]


def covariance_prior(covariance_type: str, floor: float, n_features: int, n_mix: int) -> dict:
    """GMMHMM prior arguments that keep every M-step covariance away from zero.

    hmmlearn's default priors give the plain ML update ``S / N``, which is 0/0 for a mixture
    component that loses all its frames and collapses onto a point for discrete-valued features
    (quantised signals).  These priors turn the update into ``(S + floor) / (N + 2)`` (diag,
    spherical) or ``(S + floor I) / (N + 1)`` (full, tied): the ML value for well-populated
    components, a positive variance for empty ones.
    """
    if covariance_type in ("diag", "spherical"):
        # c_d = N + 1 + 2 (alpha + 1), c_n = S + 2 beta  (hmmlearn GMMHMM._do_mstep)
        return {"covars_prior": -0.5, "covars_weight": floor / 2}
    psi = floor * np.eye(n_features)
    if covariance_type == "full":
        # c_d = N + 1 + nu + n_features + 1
        return {"covars_prior": psi, "covars_weight": -(n_features + 1.0)}
    # tied: c_d = N + n_mix + nu + n_features + 1
    return {"covars_prior": psi, "covars_weight": -(n_mix + n_features + 0.0)}


def fit_class(X: np.ndarray, lengths: list[int], sizes: dict, seeds: list[int]) -> ClassFit | None:
    """EM restarts for one class; keep the best after flooring covariances.

    A restart that fails numerically (non-finite parameters or likelihood) is dropped and named
    in ``failed_restarts``; ``None`` if every restart failed.
    """
    # With the covariance prior EM maximises the posterior, so the monitored likelihood may dip by
    # a hair near convergence; hmmlearn logs every dip as "not converging".  The curve is kept.
    logging.getLogger("hmmlearn.base").setLevel(logging.ERROR)
    best, failed = None, []
    prior = covariance_prior(sizes["covariance_type"], sizes["covariance_floor"], X.shape[1], sizes["n_mix"])
    for seed in seeds:
        model = BankGMMHMM(
            n_components=sizes["n_states"], n_mix=sizes["n_mix"], covariance_type=sizes["covariance_type"],
            n_iter=sizes["n_iter"], tol=sizes["tol"], random_state=seed, **prior,
        )
        try:
            with threadpool_limits(1), np.errstate(all="ignore"):
                model.fit(X, lengths)
                model.covars_ = floor_covariances(model.covars_, sizes["covariance_type"], sizes["covariance_floor"])
                # A component EM emptied has weight 0 and log 0 at every scoring: give it a trace.
                weights = np.maximum(model.weights_, MIN_MIX_WEIGHT)
                model.weights_ = weights / weights.sum(axis=1, keepdims=True)
                score = model.score(X, lengths)
        except (ValueError, np.linalg.LinAlgError) as exc:
            failed.append(f"seed {seed}: {exc}")
            continue
        if not np.isfinite(score):
            failed.append(f"seed {seed}: log-likelihood {score}")
            continue
        if best is None or score > best[0]:
            best = (score, model)
    if best is None:
        return None
    model = best[1]
    arrays = {name: np.asarray(getattr(model, name + "_"), dtype=float) for name in HMM_ARRAYS}
    return ClassFit(arrays, np.asarray(model.monitor_.history, dtype=float), bool(model.monitor_.converged), failed)


def build_gmmhmm(arrays: dict[str, np.ndarray], covariance_type: str) -> GMMHMM:
    """A scoring-ready GMMHMM from its fitted arrays (no EM, no initialisation)."""
    n_states, n_mix, n_features = arrays["means"].shape
    model = BankGMMHMM(n_components=n_states, n_mix=n_mix, covariance_type=covariance_type, init_params="", params="")
    model.n_features = n_features
    for name in HMM_ARRAYS:
        setattr(model, name + "_", np.array(arrays[name], dtype=float))
    model._check()
    return model


def marginal_arrays(arrays: dict[str, np.ndarray], covariance_type: str, keep: np.ndarray) -> dict[str, np.ndarray]:
    """Fitted arrays of the model of the features ``keep`` (boolean, shape (n_features,)) alone.

    The marginal of a Gaussian over some of its dimensions is the Gaussian of those dimensions'
    means and covariance block, so every state's emission mixture loses the absent dimensions and
    nothing else; transitions and mixture weights stay.
    """
    out = dict(arrays)
    out["means"] = arrays["means"][..., keep]
    covars = arrays["covars"]
    if covariance_type == "diag":
        out["covars"] = covars[..., keep]
    elif covariance_type in ("full", "tied"):
        out["covars"] = covars[..., keep, :][..., keep]
    return out


def average_log_likelihood(models: list[GMMHMM], scaled: np.ndarray, starts: np.ndarray, window_frames: int) -> np.ndarray:
    """Average log-likelihood per frame (nats), shape (n_windows, n_models), of windows of scaled frames."""
    out = np.empty((len(starts), len(models)))
    with threadpool_limits(1):
        for i, s in enumerate(starts):
            window = scaled[s : s + window_frames]
            for j, model in enumerate(models):
                out[i, j] = model.score(window) / window_frames
    return out
