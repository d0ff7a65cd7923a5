"""The posterior of every calibrated parameter: a regression surrogate of the statistics, sampled by emcee.

Each evaluation costs seconds of co-simulation, so the posterior is not sampled on the simulator
itself: pyabc's ABC-SMC needed about 4300 evaluations to bring three motor parameters within 1 %,
which this surrogate does in 40 (``tests/benchmarks/bench_posterior_methods.py``).  Instead a
ridge regression of every statistic on all calibrated parameters (scaled to ``[0, 1]`` over their
priors) is fitted to the evaluations made so far, and emcee's affine-invariant ensemble samples
the posterior it implies:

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
    (columns of ``u``), ``residual_`` (weighted residual rms of each statistic, shape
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
        self.regression_ = Ridge(alpha=self.alpha).fit(x, y - self.mean_, sample_weight=w)
        resid = y - self.predict(u)
        dof = max(n_eff - x.shape[1] - 1, 1.0)
        self.residual_ = np.sqrt(np.sum(w[:, None] * resid**2, axis=0) / w.sum() * n_eff / dof)
        return self

    def predict(self, u: np.ndarray) -> np.ndarray:
        """Statistics at ``u``, shape (n_points, n_statistics)."""
        return self.regression_.predict(self._features(np.atleast_2d(u))) + self.mean_


def log_posterior(surrogate: Surrogate, observed: np.ndarray, sigma: np.ndarray):
    """The vectorised log posterior ``f(u)`` of points ``u`` (shape (n, d)) emcee samples."""

    def f(u):
        u = np.atleast_2d(u)
        inside = np.all((u >= 0.0) & (u <= 1.0), axis=1)
        r = (surrogate.predict(np.clip(u, 0.0, 1.0)) - observed) / sigma
        return np.where(inside, -0.5 * np.sum(r**2, axis=1), -np.inf)

    return f


def sample_posterior(surrogate: Surrogate, observed: np.ndarray, sigma: np.ndarray, seed: int,
                     start: np.ndarray | None = None, steps: int = 6000, keep: int = 2000) -> tuple[np.ndarray, dict]:
    """``keep`` draws of the posterior in ``[0, 1]^d``, ``d`` the surrogate's columns (emcee, burn-in
    of a third of ``steps`` dropped), and the sampler's diagnostics: ``walkers``, ``steps``, the mean
    ``acceptance`` fraction and the largest integrated ``autocorrelation`` time over the parameters
    [steps] (emcee's estimate on the kept part of the chain, which should be many of them long).

    The default ``steps`` is for twenty-odd parameters against the prior's walls: there the stretch
    move accepts about a tenth of its proposals and the autocorrelation time is some 400 steps
    (on the BB-M rig's surrogate; 110 estimated from 1500 steps, which are too few to see it), so
    the burn-in spans about five of them and the kept chain ten; that costs about 7 s per round."""
    import emcee

    rng = np.random.default_rng(seed)
    dim = surrogate.dim_
    walkers = max(4 * dim, 24)  # emcee's stretch move needs more than 2 * dim walkers
    logp = log_posterior(surrogate, observed, sigma)
    # Start the walkers at the best of a space-filling cloud, spread a little around it.
    cloud = rng.uniform(size=(4000, dim)) if start is None else np.vstack([start, rng.uniform(size=(2000, dim))])
    best = cloud[np.argsort(logp(cloud))[-walkers:]]
    p0 = np.clip(best + 0.01 * rng.standard_normal(best.shape), 0.0, 1.0)
    sampler = emcee.EnsembleSampler(walkers, dim, logp, vectorize=True)
    sampler.random_state = np.random.RandomState(int(rng.integers(2**31))).get_state()  # reproducible moves
    sampler.run_mcmc(p0, steps, progress=False)
    chain = sampler.get_chain(discard=steps // 3, flat=True)
    # tol=0: the estimate is reported, not checked against the chain's length (the caller judges it)
    tau = emcee.autocorr.integrated_time(sampler.get_chain(discard=steps // 3), tol=0)
    info = {"walkers": walkers, "steps": steps, "acceptance": float(np.mean(sampler.acceptance_fraction)),
            "autocorrelation": float(np.nanmax(tau))}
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
