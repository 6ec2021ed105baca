"""BIC and AIC: the textbook formulas with the documented parameter counts, and BIC finding the
number of components of data drawn from a known TP-GMM."""

import warnings

import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import multivariate_normal
from sklearn.exceptions import ConvergenceWarning

from sklearn_tpgmr import MPGMM, TPGMM, TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.frames import from_pose

TIME_CENTRES = np.array([0.2, 0.5, 0.8])
OWNER = np.array([0, 0, 1])  # the frame each component follows


def sample_tpgmm(n_demos, n_steps, random_state):
    """Demonstrations drawn from a known 3-component, 2-frame TP-GMM over [t, x, y].

    Component k follows frame ``OWNER[k]``: its points are ``N(μ_k, Σ_k)`` over [t, local x]
    in that frame. Every demonstration has a random pose for the first frame; the second is
    placed relative to it by a fixed offset plus Gaussian jitter (0.3 in position and in
    angle), so that the other frame sees each component as a broader blob (exactly Gaussian
    for the position jitter). The time stamps (shared by the demonstrations, as the estimators
    expect) are drawn from the components' time marginals, and each demonstration's point at a
    stamp from its component given t.
    """
    rng = np.random.default_rng(random_state)
    K = len(TIME_CENTRES)
    means = np.column_stack([TIME_CENTRES, rng.uniform(-1.0, 1.0, (K, 2))])
    B = rng.normal(size=(K, 3, 3)) * np.array([0.02, 0.2, 0.2])[:, None]
    covs = B @ np.swapaxes(B, -1, -2) + np.diag([0.04**2, 0.05**2, 0.05**2])
    labels = np.sort(rng.integers(0, K, n_steps))
    times = np.sort(means[labels, 0] + rng.normal(size=n_steps) * np.sqrt(covs[labels, 0, 0]))
    labels = np.argmin(np.abs(times[:, None] - TIME_CENTRES), axis=1)
    c = covs[labels]
    gain = c[:, 1:, 0] / c[:, :1, 0]
    cond = np.linalg.cholesky(c[:, 1:, 1:] - gain[:, :, None] * c[:, None, 0, 1:])
    frames, X = np.empty((n_demos, 2, 3, 3)), np.empty((n_demos, n_steps, 2))
    for m in range(n_demos):
        angle, origin = rng.uniform(-np.pi, np.pi), rng.uniform(-3.0, 3.0, 2)
        frames[m, 0] = from_pose(origin, angle)
        offset = frames[m, 0, :2, :2] @ ([2.0, 0.5] + 0.3 * rng.normal(size=2))
        frames[m, 1] = from_pose(origin + offset, angle + 0.3 * rng.normal())
        local = means[labels, 1:] + gain * (times - means[labels, 0])[:, None]
        local += np.einsum("nij,nj->ni", cond, rng.normal(size=(n_steps, 2)))
        owner = frames[m, OWNER[labels]]
        X[m] = np.einsum("nij,nj->ni", owner[:, :2, :2], local) + owner[:, :2, 2]
    return X, frames, times


def best_of_inits(n_components, X, frames, times):
    """The fit with the best EM objective over the time-based and two k-means starts."""
    inits = [("time", 0)] + [("kmeans", seed) for seed in range(2)]
    models = []
    for init, seed in inits:
        model = TPGMM(n_components, times=times, init_params=init, random_state=seed)
        try:
            models.append(model.fit(X, frames))
        except ValueError:  # a time bin with fewer than 2 stamps: no time-based start
            continue
    return max(models, key=lambda m: m.lower_bound_)


@pytest.mark.parametrize("seed", range(5))
def test_bic_picks_the_generating_number_of_components(seed):
    X, frames, times = sample_tpgmm(n_demos=8, n_steps=90, random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        models = [best_of_inits(k, X, frames, times) for k in range(1, 7)]
    bics = [model.bic(X, frames) for model in models]
    assert int(np.argmin(bics)) + 1 == 3, np.round(bics)
    # The same criterion on EM's objective (the frames' local densities multiplied, as
    # score_samples returns) keeps adding components: why bic uses the global likelihood.
    n_points = X.shape[0] * X.shape[1]
    pseudo = [
        -2.0 * m.score_samples(X, frames).sum() + m._n_parameters() * np.log(n_points)
        for m in models
    ]
    assert int(np.argmin(pseudo)) + 1 > 3, np.round(pseudo)


def _textbook(log_likelihood, p, n_points):
    return -2.0 * log_likelihood + p * np.log(n_points), -2.0 * log_likelihood + 2.0 * p


def _tpgmm_log_likelihood(model, X, frames, times):
    """Per demonstration and component: the product over frames of the moved Gaussians, with
    scipy's density, written out."""
    K, P, D = model.means_.shape
    total = 0.0
    for m in range(X.shape[0]):
        xi = np.column_stack([times, X[m]])
        log_p = np.empty((X.shape[1], K))
        for k in range(K):
            lam, eta = np.zeros((D, D)), np.zeros(D)
            for j in range(P):
                A = np.eye(D)
                A[1:, 1:] = frames[m, j, :-1, :-1]
                b = np.r_[0.0, frames[m, j, :-1, -1]]
                precision = np.linalg.inv(A @ model.covariances_[k, j] @ A.T)
                lam += precision
                eta += precision @ (A @ model.means_[k, j] + b)
            cov = np.linalg.inv(lam)
            log_p[:, k] = np.log(model.weights_[k]) + multivariate_normal(cov @ eta, cov).logpdf(xi)
        total += logsumexp(log_p, axis=1).sum()
    return total


@pytest.mark.parametrize("estimator", [TPGMM(3), TPGMR(2, fusion="gmr"), AlphaTPGMR(3, gamma=-1.0)])
def test_tpgmm_criteria_are_the_textbook_formulas(estimator):
    data = make_reaching(n_demos=4, n_steps=50, random_state=2)
    model = estimator.fit(data.X, data.frames)
    K, P, D = model.means_.shape
    p = (K - 1) + K * P * D + K * P * D * (D + 1) // 2  # the docstring's count
    ll = _tpgmm_log_likelihood(model, data.X, data.frames, model.times_)
    bic, aic = _textbook(ll, p, 4 * 50)
    assert model.bic(data.X, data.frames) == pytest.approx(bic, rel=1e-10)
    assert model.aic(data.X, data.frames) == pytest.approx(aic, rel=1e-10)


def test_mpgmm_criteria_are_the_textbook_formulas():
    data = make_reaching(n_demos=4, n_steps=50, random_state=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        model = MPGMM(2).fit(data.X, data.frames)
    K, D, L = model.centers_coef_.shape
    p = (K - 1) + K * D * L + K * D * (D + 1) // 2
    total = 0.0
    for m in range(4):
        A, b = data.frames[m, :, :2, :2], data.frames[m, :, :2, 2]
        # Ω: per frame the origin, then the columns of A; then 1.
        omega = np.r_[np.concatenate([np.r_[b[j], A[j].T.ravel()] for j in range(2)]), 1.0]
        xi = np.column_stack([model.times_, data.X[m]])
        log_p = np.column_stack(
            [
                np.log(model.weights_[k])
                + multivariate_normal(model.centers_coef_[k] @ omega, model.covariances_[k]).logpdf(
                    xi
                )
                for k in range(K)
            ]
        )
        total += logsumexp(log_p, axis=1).sum()
    bic, aic = _textbook(total, p, 200)
    assert model.bic(data.X, data.frames) == pytest.approx(bic, rel=1e-10)
    assert model.aic(data.X, data.frames) == pytest.approx(aic, rel=1e-10)


def test_criteria_check_their_input():
    data = make_reaching(n_demos=4, n_steps=50, random_state=2)
    model = TPGMR(2).fit(data.X, data.frames)
    with pytest.raises(ValueError, match="X has 10 steps, but the model was fitted on 50"):
        model.bic(data.X[:, :10], data.frames)
    with pytest.raises(ValueError, match="frames has 3 entries along axis 0, but X has 4"):
        model.aic(data.X, data.frames[:3])
    # time-varying frames that do not move give the static frames' criterion
    moving = np.broadcast_to(data.frames[:, None], (4, 50) + data.frames.shape[1:])
    assert model.bic(data.X, moving) == pytest.approx(model.bic(data.X, data.frames), rel=1e-12)
