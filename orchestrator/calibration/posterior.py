"""The posterior of every calibrated parameter: a regression surrogate of the statistics, sampled by emcee.

Each evaluation costs seconds of co-simulation, so the posterior is not sampled on the simulator
itself: pyabc's ABC-SMC needed about 4300 evaluations to bring three motor parameters within 1 %,
which this surrogate does in 40 (``tests/benchmarks/bench_posterior_methods.py``).  Instead a
ridge regression of every statistic on all calibrated parameters (scaled to ``[0, 1]`` over their
priors) is fitted to the evaluations made so far, and emcee's ensemble sampler (its differential-
evolution moves, :func:`sample_posterior`) samples the posterior it implies:

    log p(u | s) = -1/2 sum_j ((s_j - f_j(u)) / sigma_j)^2,  u in [0, 1]^d (the uniform prior),

with ``sigma_j^2`` the statistic's scale (chaos noise and acquisition floor) plus the surrogate's
residual variance (what the seed and the regression leave).  The regression is quadratic in the
parameters the screening found strong (``quadratic``) and linear in the others: a weak parameter
moves the statistics little over its prior, so a slope carries its effect, and as an input (rather
than residual) its effect is shared by every statistic it moves, so a parameter determined only
jointly with it (two acting through their product) gets the wide marginal along their ridge
instead of a narrow one at the weak one's nominal value.  Each round of the calibration simulates
draws of this posterior and refits the surrogate with weights that favour points near it
(:func:`local_weights`), so the regression need only hold locally.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Surrogate:
    """Ridge regression of statistics on ``u``: linear in every column, plus the squares and cross
    products of the ``quadratic`` columns when the points support them.

    The quadratic terms are fitted when the effective number of points (Kish's, of the weights) is
    at least twice the features and intercept; else the regression stays linear, so that the
    residual (with its degrees of freedom) is not an interpolation's zero.

    Fitted attributes end in ``_``: ``degree_`` (2 with the quadratic terms, else 1), ``dim_``
    (columns of ``u``), ``coef_`` and ``offset_`` (the regression: statistics are
    ``features(u) @ coef_ + offset_``), ``residual_`` (weighted residual rms of each statistic, shape
    (n_statistics,)).
    """

    alpha: float = 1e-6
    quadratic: tuple | None = None

    def _features(self, u: np.ndarray) -> np.ndarray:
        q = u[:, list(self.pairs_[:, 0])] * u[:, list(self.pairs_[:, 1])]
        return np.hstack([u, q])

    def fit(self, u: np.ndarray, y: np.ndarray, weights: np.ndarray | None = None) -> "Surrogate":
        from sklearn.linear_model import Ridge

        u = np.atleast_2d(np.asarray(u, float))
        w = np.ones(len(u)) if weights is None else np.asarray(weights, float)
        n_eff = w.sum() ** 2 / np.sum(w**2)
        self.dim_ = u.shape[1]
        cols = list(range(self.dim_) if self.quadratic is None else self.quadratic)
        pairs = np.array([(a, b) for k, a in enumerate(cols) for b in cols[k:]], int).reshape(-1, 2)
        self.degree_ = 2 if len(pairs) and n_eff >= 2 * (1 + self.dim_ + len(pairs)) else 1
        self.pairs_ = pairs if self.degree_ == 2 else pairs[:0]
        x = self._features(u)
        self.mean_ = np.average(y, axis=0, weights=w)
        ridge = Ridge(alpha=self.alpha).fit(x, y - self.mean_, sample_weight=w)
        # The sampler calls predict some 10^4 times a round: a matrix product, not Ridge.predict's checks.
        self.coef_ = ridge.coef_.T
        self.offset_ = ridge.intercept_ + self.mean_
        resid = y - self.predict(u)
        dof = max(n_eff - x.shape[1] - 1, 1.0)
        self.residual_ = np.sqrt(np.sum(w[:, None] * resid**2, axis=0) / w.sum() * n_eff / dof)
        return self

    def predict(self, u: np.ndarray) -> np.ndarray:
        """Statistics at ``u``, shape (n_points, n_statistics)."""
        return self._features(np.atleast_2d(u)) @ self.coef_ + self.offset_


def log_posterior(surrogate: Surrogate, observed: np.ndarray, sigma: np.ndarray):
    """The vectorised log posterior ``f(u)`` of points ``u`` (shape (n, d)) emcee samples."""

    def f(u):
        u = np.atleast_2d(u)
        inside = np.all((u >= 0.0) & (u <= 1.0), axis=1)
        r = (surrogate.predict(np.clip(u, 0.0, 1.0)) - observed) / sigma
        return np.where(inside, -0.5 * np.sum(r**2, axis=1), -np.inf)

    return f


def _logistic(z: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * z))  # 1 / (1 + exp(-z)) without overflow


def _unbounded(logp):
    """``logp`` of ``u`` in ``[0, 1]^d`` as a density of ``z = logit(u)``: the uniform prior's walls
    move to infinity and the Jacobian ``prod u (1 - u)`` joins the density."""

    def f(z):
        u = _logistic(np.atleast_2d(z))
        with np.errstate(divide="ignore"):  # u rounds to 0 or 1 far out: a zero density there
            return logp(u) + np.sum(np.log(u) + np.log1p(-u), axis=1)

    return f


#: Default emcee steps of :func:`sample_posterior`.
STEPS = 18000


def sample_posterior(surrogate: Surrogate, observed: np.ndarray, sigma: np.ndarray, seed: int,
                     start: np.ndarray | None = None, steps: int = STEPS, keep: int = 2000) -> tuple[np.ndarray, dict]:
    """``keep`` draws of the posterior in ``[0, 1]^d``, ``d`` the surrogate's columns (emcee, burn-in
    of a third of ``steps`` dropped), and the sampler's diagnostics: ``walkers``, ``steps``, the mean
    ``acceptance`` fraction, the largest integrated ``autocorrelation`` time over the parameters
    [steps] (emcee's estimate on the kept part of the chain) and ``chain_taus``, the kept chain's
    length in those times (emcee advises at least 50).

    The walkers move in ``logit(u)``, where the prior's walls are gone (:func:`_unbounded`), by
    emcee's differential-evolution moves (80 % DE, 20 % DE snooker, as emcee's documentation advises
    for correlated targets).  On the rigs' last-round surrogates (21 parameters, most pressed against
    a wall or along a ridge of two acting through their product) the stretch move on ``u`` (84
    walkers) accepted 8-9 % of its proposals with an autocorrelation time of 416-432 steps; these
    moves (42 walkers) accept 15-20 % with 116-236 steps, so the default ``steps`` keep 51-104 of
    them (``tests/benchmarks/bench_calibration.py``), for 15-20 CPU-s a round against the stretch
    move's 4 s for 6000 steps."""
    import emcee

    rng = np.random.default_rng(seed)
    dim = surrogate.dim_
    walkers = max(2 * dim, 16)  # DE proposes from pairs of other walkers: many more than dim are not needed
    logp = log_posterior(surrogate, observed, sigma)
    # Start the walkers at the best of a space-filling cloud, spread a little around it.
    cloud = rng.uniform(size=(4000, dim)) if start is None else np.vstack([start, rng.uniform(size=(2000, dim))])
    best = cloud[np.argsort(logp(cloud))[-walkers:]]
    p0 = np.clip(best + 0.01 * rng.standard_normal(best.shape), 1e-4, 1.0 - 1e-4)
    moves = [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]
    sampler = emcee.EnsembleSampler(walkers, dim, _unbounded(logp), vectorize=True, moves=moves)
    sampler.random_state = np.random.RandomState(int(rng.integers(2**31))).get_state()  # reproducible moves
    sampler.run_mcmc(np.log(p0 / (1.0 - p0)), steps, progress=False)
    kept = sampler.get_chain(discard=steps // 3)
    # tol=0: the estimate is reported, not checked against the chain's length (the caller judges it)
    tau = float(np.nanmax(emcee.autocorr.integrated_time(kept, tol=0)))
    chain = _logistic(kept.reshape(-1, dim))
    info = {"walkers": walkers, "steps": steps, "acceptance": float(np.mean(sampler.acceptance_fraction)),
            "autocorrelation": tau, "chain_taus": float(len(kept) / tau)}
    return chain[rng.choice(len(chain), size=min(keep, len(chain)), replace=False)], info


def local_weights(u: np.ndarray, posterior: np.ndarray, width: float = 3.0, min_points: int = 0) -> np.ndarray:
    """Weights of the points ``u`` for a local fit around ``posterior`` (draws): a Gaussian in their
    Mahalanobis distance under the draws' covariance, ``width`` of its standard deviations wide,
    widened until the effective number of points reaches ``min_points``."""
    mean = posterior.mean(axis=0)
    cov = np.atleast_2d(np.cov(posterior, rowvar=False)) + 1e-6 * np.eye(posterior.shape[1])
    inv = np.linalg.inv(cov)
    dev = u - mean
    d2 = np.einsum("ij,jk,ik->i", dev, inv, dev)
    while True:
        w = np.exp(-0.5 * d2 / width**2)
        if w.sum() ** 2 / max(np.sum(w**2), 1e-300) >= min(min_points, len(u)) or width > 1e3:
            return w
        width *= 1.5
