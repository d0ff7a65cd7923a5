"""The posterior sampler against a posterior known in closed form.

A linear surrogate with Gaussian errors has a Gaussian posterior: mean at the point that fits and
covariance ``(J^T S^-1 J)^-1``.  Here two parameters act through their sum (a ridge, correlation
-0.98, as a product does in logarithms), a third is determined alone and a fourth moves nothing,
so its posterior is its uniform prior: the sampler moves in ``logit(u)``, and without the
transform's Jacobian that marginal would not be uniform.
"""

import numpy as np

from orchestrator.calibration.posterior import Surrogate, sample_posterior

#: Statistics = u @ J: the sum and the difference of u0 and u1, and u2; u3 moves none.
J = np.array([[1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
SIGMA = np.array([0.02, 0.2, 0.05])
TRUE = np.array([0.45, 0.55, 0.5, 0.3])


def test_draws_match_the_closed_form_posterior():
    rng = np.random.default_rng(0)
    u = rng.uniform(size=(60, 4))
    surrogate = Surrogate(quadratic=()).fit(u, u @ J)
    draws, info = sample_posterior(surrogate, TRUE @ J, SIGMA, seed=1)

    precision = J[:3] @ np.diag(SIGMA**-2) @ J[:3].T
    cov = np.linalg.inv(precision)
    assert np.allclose(draws[:, :3].mean(axis=0), TRUE[:3], atol=0.2 * np.sqrt(np.diag(cov)))
    assert np.allclose(draws[:, :3].std(axis=0), np.sqrt(np.diag(cov)), rtol=0.1)
    expected_corr = cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1])
    assert abs(np.corrcoef(draws[:, 0], draws[:, 1])[0, 1] - expected_corr) < 0.01
    # the parameter no statistic moves keeps its uniform prior
    assert np.allclose(np.quantile(draws[:, 3], [0.05, 0.5, 0.95]), [0.05, 0.5, 0.95], atol=0.04)
    assert info["chain_taus"] >= 50
    assert 0.1 < info["acceptance"] < 0.9
