"""Batched Gaussian algebra against direct formulas and scipy.stats."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.stats import multivariate_normal

from sklearn_tpgmr import _gaussian as G


def random_spd(rng, shape, D):
    M = rng.standard_normal(tuple(shape) + (D, D))
    return M @ np.swapaxes(M, -1, -2) + 0.5 * np.eye(D)


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def test_log_pdf_matches_scipy_with_broadcasting(rng):
    means = rng.standard_normal((3, 4))
    covs = random_spd(rng, (3,), 4)
    x = rng.standard_normal((5, 1, 4))
    got = G.log_pdf(x, means, covs)  # (5, 3)
    assert got.shape == (5, 3)
    for k in range(3):
        expected = multivariate_normal(means[k], covs[k]).logpdf(x[:, 0])
        assert_allclose(got[:, k], expected, rtol=1e-12)


def test_log_pdf_stays_finite_far_from_the_mean(rng):
    cov = random_spd(rng, (), 2) * 1e-3
    got = G.log_pdf(np.array([1e3, -1e3]), np.zeros(2), cov)
    assert np.isfinite(got)
    assert_allclose(got, multivariate_normal(np.zeros(2), cov).logpdf([1e3, -1e3]), rtol=1e-12)


def test_cholesky_names_a_matrix_that_is_not_spd():
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        G.cholesky(np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(ValueError, match="product precision"):
        G.inv_spd(-np.eye(3), "product precision")


def test_inv_spd_is_the_inverse(rng):
    S = random_spd(rng, (2, 3), 4)
    assert_allclose(G.inv_spd(S) @ S, np.broadcast_to(np.eye(4), S.shape), atol=1e-10)


@pytest.mark.parametrize("n_in", [1, 2])
def test_condition_matches_scipy_conditional_density(rng, n_in):
    D = 4
    mean, cov = rng.standard_normal(D), random_spd(rng, (), D)
    x_in = rng.standard_normal(n_in)
    mean_out, cov_out, log_marg = G.condition(mean, cov, x_in, n_in)
    assert mean_out.shape == (D - n_in,) and cov_out.shape == (D - n_in, D - n_in)
    marginal = multivariate_normal(mean[:n_in], cov[:n_in, :n_in])
    assert_allclose(log_marg, marginal.logpdf(x_in), rtol=1e-12)
    # p(y | x_in) = p(x_in, y) / p(x_in), checked at several y.
    y = rng.standard_normal((5, D - n_in))
    joint = multivariate_normal(mean, cov).logpdf(np.hstack([np.tile(x_in, (5, 1)), y]))
    conditional = multivariate_normal(mean_out, cov_out).logpdf(y)
    assert_allclose(conditional, joint - marginal.logpdf(x_in), rtol=1e-10)


def test_responsibilities_survive_extreme_log_weights():
    log_w = np.array([[-1000.0, -1001.0, -2000.0], [0.0, 0.0, 0.0]])
    resp = G.responsibilities(log_w)
    assert np.all(np.isfinite(resp))
    assert_allclose(resp.sum(axis=1), 1.0, rtol=1e-12)
    assert_allclose(resp[0, 1] / resp[0, 0], np.exp(-1.0), rtol=1e-12)
    assert_allclose(resp[1], 1 / 3, rtol=1e-15)


def test_gmr_matches_the_mixture_conditional_written_out(rng):
    K, D = 3, 3
    priors = rng.dirichlet(np.ones(K))
    means = rng.standard_normal((K, D))
    covs = random_spd(rng, (K,), D)
    t = np.linspace(-1.0, 1.0, 4)
    mean, cov = G.gmr(np.log(priors), means, covs, t[:, None])
    assert mean.shape == (4, D - 1) and cov.shape == (4, D - 1, D - 1)
    for n, tn in enumerate(t):
        h = np.array(
            [
                priors[k] * multivariate_normal(means[k, :1], covs[k, :1, :1]).pdf(tn)
                for k in range(K)
            ]
        )
        h /= h.sum()
        mu = [
            means[k, 1:] + covs[k, 1:, :1] @ (tn - means[k, :1]) / covs[k, 0, 0] for k in range(K)
        ]
        sig = [
            covs[k, 1:, 1:] - np.outer(covs[k, 1:, 0], covs[k, 0, 1:]) / covs[k, 0, 0]
            for k in range(K)
        ]
        expected_mean = sum(h[k] * mu[k] for k in range(K))
        second_moment = sum(h[k] * (sig[k] + np.outer(mu[k], mu[k])) for k in range(K))
        assert_allclose(mean[n], expected_mean, rtol=1e-10)
        assert_allclose(cov[n], second_moment - np.outer(expected_mean, expected_mean), rtol=1e-9)


def test_gmr_without_covariances(rng):
    means, covs = rng.standard_normal((2, 3)), random_spd(rng, (2,), 3)
    mean, cov = G.gmr(np.log([0.5, 0.5]), means, covs, np.array([[0.1]]), return_cov=False)
    assert cov is None
    assert_allclose(mean, G.gmr(np.log([0.5, 0.5]), means, covs, np.array([[0.1]]))[0])
