"""TP-GMM fitted by EM: monotone likelihood, recovery, initialisation and the stopping rule."""

import warnings

import numpy as np
import pytest
from conftest import make_demos, random_frames
from numpy.testing import assert_allclose, assert_array_equal
from sklearn import config_context
from sklearn.exceptions import ConvergenceWarning

from sklearn_tpgmr import TPGMM
from sklearn_tpgmr._em_init import _init_time
from sklearn_tpgmr.frames import to_global
from sklearn_tpgmr.mixture import local_data


@pytest.mark.parametrize("init_params", ["time", "kmeans", "random"])
def test_lower_bound_never_decreases_without_regularisation(init_params):
    X, frames = make_demos(8, 60, noise=0.05)
    # A negative tol never stops early: EM runs on well past convergence, where only round-off is
    # left to move the likelihood. Parameter validation refuses it (a user's tol is >= 0), so it
    # is skipped here.
    gmm = TPGMM(4, init_params=init_params, reg_covar=0.0, tol=-1.0, max_iter=150, random_state=0)
    with pytest.warns(ConvergenceWarning), config_context(skip_parameter_validation=True):
        gmm.fit(X, frames)
    assert gmm.lower_bounds_.shape == (150,)
    assert np.min(np.diff(gmm.lower_bounds_)) >= -1e-12
    assert gmm.lower_bounds_[-1] > gmm.lower_bounds_[0]
    assert gmm.lower_bound_ == gmm.lower_bounds_[-1]


def known_model_data(n_demos=30, n_steps=150, random_state=3):
    """Demos drawn from a known 3-component model in one moving frame.

    Component k owns the k-th third of the time line; there the local state is
    ``c_k + v_k (t - t̄_k) + L_k z``. The model's exact parameters over ``[t, x]`` follow from the
    time stamps (deterministic) and the linear-Gaussian law.
    """
    rng = np.random.default_rng(random_state)
    t = np.linspace(0.0, 1.0, n_steps)
    seg = np.minimum((3 * t).astype(int), 2)
    centres = np.array([[0.0, 0.0], [2.0, 1.0], [0.0, 2.5]])
    slopes = np.array([[1.0, 0.0], [0.0, -1.0], [-1.0, 0.5]])
    L = np.array([[[0.10, 0], [0.05, 0.08]], [[0.08, 0], [-0.03, 0.12]], [[0.12, 0], [0, 0.06]]])
    t_mean = np.array([t[seg == k].mean() for k in range(3)])
    t_var = np.array([t[seg == k].var() for k in range(3)])
    noise = np.einsum("tij,mtj->mti", L[seg], rng.standard_normal((n_demos, n_steps, 2)))
    local = centres[seg] + slopes[seg] * (t - t_mean[seg])[:, None] + noise
    frames = random_frames(rng, (n_demos, 1), 2)
    X = to_global(local[:, :, None], frames)[:, :, 0]

    weights = np.bincount(seg) / n_steps
    means = np.hstack([t_mean[:, None], centres])
    covs = np.zeros((3, 3, 3))
    covs[:, 0, 0] = t_var
    covs[:, 0, 1:] = covs[:, 1:, 0] = slopes * t_var[:, None]
    covs[:, 1:, 1:] = (
        L @ np.swapaxes(L, 1, 2) + np.einsum("ki,kj->kij", slopes, slopes) * t_var[:, None, None]
    )
    return X, frames, (weights, means, covs), n_demos * n_steps / 3


@pytest.mark.parametrize("init_params", ["time", "kmeans", "random"])
def test_recovers_a_known_generating_model(init_params):
    X, frames, (weights, means, covs), n_per_component = known_model_data()
    gmm = TPGMM(3, init_params=init_params, reg_covar=1e-8, tol=1e-8, random_state=0)
    gmm.fit(X, frames)
    order = np.argsort(gmm.means_[:, 0, 0])  # label components by time
    # Tolerances: about 5 standard errors of the estimates from n_per_component = 1500 points.
    se_mean = 0.12 / np.sqrt(n_per_component)
    se_cov = 0.025 * np.sqrt(2 / n_per_component)
    assert_allclose(gmm.weights_[order], weights, atol=1e-3)
    assert_allclose(gmm.means_[order, 0, 0], means[:, 0], atol=1e-6)  # time: exact
    assert_allclose(gmm.means_[order, 0, 1:], means[:, 1:], atol=5 * se_mean)
    assert_allclose(gmm.covariances_[order, 0], covs, atol=5 * se_cov)


def test_frames_related_by_a_fixed_transform_give_transformed_models():
    X, frames, _, _ = known_model_data(n_demos=10)
    offset = random_frames(np.random.default_rng(5), (), 2)
    both = np.stack([frames[:, 0], frames[:, 0] @ offset], axis=1)
    gmm = TPGMM(3, reg_covar=0.0, random_state=0).fit(X, both)
    # Frame 1's local data is offset^-1 applied to frame 0's, so are its parameters.
    A_inv = np.linalg.inv(offset[:2, :2])
    b = offset[:2, 2]
    assert_allclose(gmm.means_[:, 1, 1:], (gmm.means_[:, 0, 1:] - b) @ A_inv.T, atol=1e-9)
    S = gmm.covariances_[:, 0, 1:, 1:]
    assert_allclose(gmm.covariances_[:, 1, 1:, 1:], A_inv @ S @ A_inv.T, atol=1e-9)


def test_demos_in_another_order_give_the_same_model(demos):
    X, frames = demos
    perm = np.random.default_rng(0).permutation(X.shape[0])
    a = TPGMM(3).fit(X, frames)
    b = TPGMM(3).fit(X[perm], frames[perm])
    assert a.n_iter_ == b.n_iter_
    for name in ("weights_", "means_", "covariances_"):
        assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-9, atol=1e-12)
    assert_allclose(b.lower_bounds_, a.lower_bounds_, rtol=1e-12)


@pytest.mark.parametrize("init_params", ["kmeans", "random"])
def test_random_state_makes_initialisation_reproducible(demos, init_params):
    X, frames = demos
    fit = lambda seed: TPGMM(3, init_params=init_params, random_state=seed).fit(X, frames)  # noqa: E731
    a, b = fit(7), fit(7)
    c = fit(np.random.RandomState(7))
    for name in ("weights_", "means_", "covariances_", "lower_bounds_"):
        assert_array_equal(getattr(a, name), getattr(b, name))
        assert_array_equal(getattr(a, name), getattr(c, name))
    if init_params == "random":
        assert not np.array_equal(a.lower_bounds_, fit(8).lower_bounds_)


def test_time_initialisation_follows_pbdlib():
    # PbDlib's init_tensorGMM_timeBased: K equal bins edge_i <= t < edge_i+1 (the last stamp falls
    # in none), unbiased covariance plus the regulariser, priors proportional to the bin counts.
    rng = np.random.default_rng(0)
    X = rng.standard_normal((3, 10, 2))
    frames = random_frames(rng, (3, 2), 2)
    times = np.linspace(0.0, 0.9, 10)
    data = local_data(X, frames, times)
    weights, means, covs = _init_time(data, 3, 1e-4)
    edges = np.linspace(0.0, 0.9, 4)
    for k in range(3):
        members = data[(data[:, 0, 0] >= edges[k]) & (data[:, 0, 0] < edges[k + 1])]
        assert_allclose(weights[k], len(members) / 27)  # 3 demos x 9 binned stamps
        for j in range(2):
            assert_allclose(means[k, j], members[:, j].mean(axis=0))
            assert_allclose(covs[k, j], np.cov(members[:, j].T) + 1e-4 * np.eye(3), rtol=1e-12)


def test_convergence_warning_at_max_iter(demos):
    X, frames = demos
    gmm = TPGMM(3, init_params="random", tol=1e-12, max_iter=6, random_state=0)
    with pytest.warns(ConvergenceWarning, match="max_iter=6"):
        gmm.fit(X, frames)
    assert not gmm.converged_
    assert gmm.n_iter_ == 6 and gmm.lower_bounds_.shape == (6,)


def test_converged_fit_raises_no_warning(demos):
    X, frames = demos
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)
        gmm = TPGMM(3, max_iter=200).fit(X, frames)
    assert gmm.converged_ and gmm.n_iter_ < 200
    assert gmm.lower_bounds_[-1] - gmm.lower_bounds_[-2] < gmm.tol


def test_pbdlib_runs_at_least_six_iterations(demos):
    # PbDlib tests convergence only once it > nbMinSteps = 5, however large tol is.
    gmm = TPGMM(3, tol=1e3).fit(*demos)
    assert gmm.converged_ and gmm.n_iter_ == 6


def test_verbose_prints_the_likelihood(demos, capsys):
    TPGMM(2, verbose=1).fit(*demos)
    out = capsys.readouterr().out
    assert "EM iteration 1: average log-likelihood" in out


def test_static_frames_equal_time_varying_constant_frames(demos):
    X, frames = demos
    moving = np.broadcast_to(frames[:, None], (X.shape[0], X.shape[1]) + frames.shape[1:])
    a = TPGMM(3).fit(X, frames)
    b = TPGMM(3).fit(X, moving)
    assert_allclose(b.means_, a.means_, rtol=1e-12)
    assert_allclose(b.covariances_, a.covariances_, rtol=1e-12)
    # Log-densities are sums of terms of both signs (some near 0): relative to their scale.
    scores = a.score_samples(X, frames)
    scale = np.abs(scores).max()
    assert_allclose(b.score_samples(X, moving), scores, rtol=1e-12, atol=1e-12 * scale)


def test_time_varying_frames_are_applied_step_by_step():
    # Demos fixed in a frame that moves over time look static in that frame.
    rng = np.random.default_rng(4)
    X_local = np.broadcast_to(np.linspace(0, 1, 20)[:, None] * [1.0, -0.5], (6, 20, 2))
    X_local = X_local + 0.01 * rng.standard_normal((6, 20, 2))
    moving = random_frames(rng, (6, 20, 1), 2)
    X = to_global(X_local[:, :, None], moving)[:, :, 0]
    moved = TPGMM(2, random_state=0).fit(X, moving)
    still = TPGMM(2, random_state=0).fit(X_local, np.broadcast_to(np.eye(3), (6, 1, 3, 3)))
    assert_allclose(moved.means_, still.means_, atol=1e-10)
    assert_allclose(moved.covariances_, still.covariances_, atol=1e-10)


def test_score_samples_prefers_the_training_data(demos):
    X, frames = demos
    gmm = TPGMM(3).fit(X, frames)
    scores = gmm.score_samples(X, frames)
    assert scores.shape == X.shape[:2]
    assert gmm.score(X, frames) == pytest.approx(scores.mean())
    assert gmm.score(X + 0.5, frames) < gmm.score(X, frames)
    assert_allclose(gmm.lower_bound_, gmm.score(X, frames), atol=1e-4)


def test_parameter_names_are_scikit_learns_and_held_per_class():
    # The estimators built on a TP-GMM keep scikit-learn's parameter names once per class
    # (they come from the signature of __init__, read at every fit otherwise).
    from sklearn.base import BaseEstimator

    from sklearn_tpgmr import TPGMR, AlphaTPGMR

    class Extended(TPGMM):
        def __init__(self, n_components=3, *, extra=0.5):
            super().__init__(n_components)
            self.extra = extra

    for cls in (TPGMM, TPGMR, AlphaTPGMR, Extended):
        assert cls._get_param_names() == BaseEstimator._get_param_names.__func__(cls)
    assert Extended._get_param_names() == ["extra", "n_components"]
    assert Extended(extra=2.0).get_params() == {"extra": 2.0, "n_components": 3}
