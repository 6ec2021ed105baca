"""sample(): per-step means and covariances converge to predict(return_cov=True), and the steps
are correlated as the documented kernel says."""

import numpy as np
import pytest

from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching

N_SAMPLES = 20000


@pytest.fixture(scope="module")
def data():
    return make_reaching(n_demos=4, n_steps=40, random_state=0)


@pytest.mark.parametrize(
    "estimator", [TPGMR(3), AlphaTPGMR(3, gamma=-1.0, fusion="gmr", smoothing_window=5)]
)
def test_sample_moments_converge_to_predict(estimator, data):
    model = estimator.fit(data.X, data.frames)
    queries = data.frames[:2]
    mean, cov = model.predict(queries, return_cov=True)
    samples = model.sample(queries, N_SAMPLES, random_state=0)
    assert samples.shape == (2, N_SAMPLES, 40, 2)
    # Means within 5 standard errors, at every step and coordinate.
    err = samples.mean(axis=1) - mean
    se = np.sqrt(np.diagonal(cov, axis1=-2, axis2=-1) / N_SAMPLES)
    assert np.all(np.abs(err) < 5 * se)
    # Covariances within 5 standard errors of a sample covariance, sqrt((S_aa S_bb + S_ab^2)/n).
    dev = samples - mean[:, None]
    sample_cov = np.einsum("qnti,qntj->qtij", dev, dev) / N_SAMPLES
    var = np.diagonal(cov, axis1=-2, axis2=-1)
    se_cov = np.sqrt((var[..., :, None] * var[..., None, :] + cov**2) / N_SAMPLES)
    assert np.all(np.abs(sample_cov - cov) < 5 * se_cov)
    # The whitened steps are correlated by exp(-(t - t')^2 / (2 l^2)).
    z = np.linalg.solve(np.linalg.cholesky(cov)[:, None], dev[..., None])[..., 0]
    ell = model._default_length_scale()
    for lag in (1, 5, 15):
        expected = np.exp(-0.5 * ((model.times_[lag] - model.times_[0]) / ell) ** 2)
        corr = np.mean(z[:, :, :-lag] * z[:, :, lag:], axis=1)  # unit variances
        assert np.all(np.abs(corr - expected) < 5 / np.sqrt(N_SAMPLES)), (lag, expected)


def test_sample_is_seeded_and_checks_its_arguments(data):
    model = TPGMR(2).fit(data.X, data.frames)
    a = model.sample(data.frames[:1], 3, random_state=1)
    np.testing.assert_array_equal(a, model.sample(data.frames[:1], 3, random_state=1))
    assert not np.allclose(a, model.sample(data.frames[:1], 3, random_state=2))
    # a very long length scale moves each trajectory by one draw: whitened steps all equal
    rigid = model.sample(data.frames[:1], 2, length_scale=1e6, random_state=0)
    mean, cov = model.predict(data.frames[:1], return_cov=True)
    whitened = (rigid - mean[:, None])[..., None]
    z = np.linalg.solve(np.linalg.cholesky(cov)[:, None], whitened)[..., 0]  # (1, 2, T, d)
    # (to about sqrt(round-off): the factor holds the square roots of eigenvalues near 1e-16)
    np.testing.assert_allclose(z, np.broadcast_to(z[:, :, :1], z.shape), atol=1e-5)
    # other time stamps
    assert model.sample(data.frames[:1], 2, times=np.linspace(0, 1, 7)).shape == (1, 2, 7, 2)
    with pytest.raises(ValueError, match="n_samples must be an int >= 1; found 0"):
        model.sample(data.frames, 0)
    with pytest.raises(ValueError, match="length_scale must be a positive float or 'auto'"):
        model.sample(data.frames, 2, length_scale=-1.0)
    with pytest.raises(ValueError, match="shaped like demonstrations"):
        model.sample(data.X, 2)
