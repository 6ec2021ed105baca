"""User-set frame weights in ``TPGMR.predict`` (confidence weighting, paper eq. 5)."""

import numpy as np
import pytest

from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr import _gaussian as G
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.frames import split

FUSIONS = ["product", "gmr"]


@pytest.fixture(scope="module")
def reaching():
    return make_reaching(n_demos=4, n_steps=60, random_state=0)


@pytest.fixture(scope="module", params=FUSIONS)
def fitted(request, reaching):
    return TPGMR(n_components=3, fusion=request.param).fit(reaching.X, reaching.frames)


def _affine(mean, cov, A, b):
    """Distribution of ``A x + b`` for ``x ~ N(mean, cov)``, written out (covariance form)."""
    return np.einsum("...ij,...j->...i", A, mean) + b, A @ cov @ np.swapaxes(A, -1, -2)


def _frame_alone(model, frames, j):
    """Reproduction from frame ``j`` only, computed directly from the fitted local models.

    Weights are scaled per step to sum to P (as αTP-GMR's ``P · α``), so frame j alone counts
    with P times its precision. ``"product"``: move frame j's components to global
    coordinates, divide their covariances by P, then GMR on time. ``"gmr"``: GMR on time in
    frame j, then move every step's Gaussian (covariance plus reg_covar, as the fusion does,
    divided by P).
    """
    P = frames.shape[1]
    A, b = split(frames[:, j])  # (Q, d, d), (Q, d)
    Q, d = b.shape
    times = model.times_
    log_w = np.log(model.weights_)
    means, covs = model.means_[:, j], model.covariances_[:, j]  # (K, D), (K, D, D)
    if model.fusion == "product":
        A_t = np.zeros((Q, 1, d + 1, d + 1))
        A_t[:, 0, 0, 0] = 1.0
        A_t[:, 0, 1:, 1:] = A
        b_t = np.concatenate([np.zeros((Q, 1)), b], axis=1)[:, None]
        g_means, g_covs = _affine(means, covs, A_t, b_t)  # (Q, K, D)
        return G.gmr(log_w, g_means[:, None], g_covs[:, None] / P, times[None, :, None])
    mean, cov = G.gmr(log_w, means, covs, times[:, None])  # (T, d)
    cov = (cov + model.reg_covar * np.eye(d)) / P
    return _affine(mean[None], cov[None], A[:, None], b[:, None])


def test_ones_give_tpgmr_output(fitted, reaching):
    plain, plain_cov = fitted.predict(reaching.frames, return_cov=True)
    for weights in (np.ones(2), np.ones((2, len(reaching.times)))):
        y, cov = fitted.predict(reaching.frames, frame_weights=weights, return_cov=True)
        np.testing.assert_allclose(y, plain, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cov, plain_cov, rtol=0, atol=1e-12)


@pytest.mark.parametrize("j, weights", [(0, [1.0, 0.0]), (1, [0.0, 1.0])])
def test_a_zero_weight_leaves_the_other_frame_alone(fitted, reaching, j, weights):
    y, cov = fitted.predict(reaching.frames, frame_weights=weights, return_cov=True)
    alone, alone_cov = _frame_alone(fitted, reaching.frames, j)
    np.testing.assert_allclose(y, alone, rtol=0, atol=1e-10)
    np.testing.assert_allclose(cov, alone_cov, rtol=1e-8, atol=1e-12)
    # And it is not the plain product (the test would pass vacuously otherwise).
    assert np.abs(y - fitted.predict(reaching.frames)).max() > 1e-2


def test_per_step_weights_switch_frames_step_by_step(fitted, reaching):
    T = len(reaching.times)
    first = np.arange(T) < T // 2
    weights = np.stack([first, ~first]).astype(float)  # frame 0 first, then frame 1
    y = fitted.predict(reaching.frames, frame_weights=weights)
    expected = np.where(
        first[None, :, None],
        _frame_alone(fitted, reaching.frames, 0)[0],
        _frame_alone(fitted, reaching.frames, 1)[0],
    )
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-10)


@pytest.mark.parametrize("scale", [0.5, 2.0, 1e-300, 1e100])
def test_only_the_ratios_of_the_weights_count_in_both_fusion_orders(fitted, reaching, scale):
    # One meaning in both orders: each step's weights are scaled to sum to P. Before, with
    # fusion="product", [0.5, 0.5] and [1, 1] gave trajectories 0.05 apart on these data, since
    # the scaled precisions include time and so change the GMR's responsibilities.
    T = len(reaching.times)
    weights = np.stack([np.linspace(0.2, 1.0, T), np.linspace(1.0, 0.1, T)])
    y, cov = fitted.predict(reaching.frames, frame_weights=weights, return_cov=True)
    y2, cov2 = fitted.predict(reaching.frames, frame_weights=scale * weights, return_cov=True)
    np.testing.assert_allclose(y2, y, rtol=0, atol=1e-10)
    np.testing.assert_allclose(cov2, cov, rtol=1e-9, atol=1e-14)
    plain, plain_cov = fitted.predict(reaching.frames, return_cov=True)
    y3, cov3 = fitted.predict(reaching.frames, frame_weights=[scale, scale], return_cov=True)
    np.testing.assert_allclose(y3, plain, rtol=0, atol=1e-10)
    np.testing.assert_allclose(cov3, plain_cov, rtol=1e-9, atol=1e-14)


def test_alpha_tpgmr_weights_given_back_reproduce_its_own_output(reaching):
    # AlphaTPGMR fuses with P · α; passing α (which sums to 1) as user weights is the same.
    for fusion in FUSIONS:
        model = AlphaTPGMR(3, gamma=-2.0, fusion=fusion).fit(reaching.X, reaching.frames)
        y = model.predict(reaching.frames, frame_weights=model.frame_weights_)
        np.testing.assert_allclose(y, model.predict(reaching.frames), rtol=0, atol=1e-10)


@pytest.mark.parametrize("weights", [[5e-324, 5e-324], [1.0, 5e-324], [1e-310, 3e-310]])
def test_subnormal_weights_give_finite_trajectories(fitted, reaching, weights):
    y, cov = fitted.predict(reaching.frames, frame_weights=weights, return_cov=True)
    assert np.all(np.isfinite(y)) and np.all(np.isfinite(cov))
    w = np.asarray(weights) / max(weights)  # computed without the subnormal sum
    expected = fitted.predict(reaching.frames, frame_weights=np.where(w < 1e-300, 0.0, w))
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-10)


def test_weights_follow_new_times(fitted, reaching):
    times = np.linspace(0.0, 1.0, 25)
    weights = np.ones((2, 25))
    y = fitted.predict(reaching.frames, times=times, frame_weights=weights)
    np.testing.assert_allclose(y, fitted.predict(reaching.frames, times=times), atol=1e-12)


def test_user_weights_override_alpha_tpgmr_relevance(reaching):
    params = {"n_components": 3, "fusion": "gmr"}
    alpha = AlphaTPGMR(gamma=-1.0, **params).fit(reaching.X, reaching.frames)
    plain = TPGMR(**params).fit(reaching.X, reaching.frames)
    np.testing.assert_allclose(
        alpha.predict(reaching.frames, frame_weights=np.ones(2)),
        plain.predict(reaching.frames),
        rtol=0,
        atol=1e-12,
    )
    assert np.abs(alpha.predict(reaching.frames) - plain.predict(reaching.frames)).max() > 1e-3


@pytest.mark.parametrize(
    "weights, match",
    [
        ([1.0, -0.5], "frame_weights must be non-negative; found minimum -0.5"),
        ([0.0, 0.0], "frame_weights are all zero at step 0"),
        ([1.0, 1.0, 1.0], r"frame_weights must have shape \(2,\); found \(3,\)"),
        (np.ones((2, 59)), r"frame_weights must have shape \(2,\) or \(2, 60\); found \(2, 59\)"),
        (np.ones((60, 2)), r"frame_weights must have shape \(2,\) or \(2, 60\); found \(60, 2\)"),
        (np.ones((2, 60, 1)), r"frame_weights must have shape .*; found \(2, 60, 1\)"),
        ([1.0, np.nan], "frame_weights must be finite"),
    ],
)
def test_bad_weights(fitted, reaching, weights, match):
    with pytest.raises(ValueError, match=match):
        fitted.predict(reaching.frames, frame_weights=weights)


def test_all_zero_at_one_step_is_refused(fitted, reaching):
    weights = np.ones((2, 60))
    weights[:, 17] = 0.0
    with pytest.raises(ValueError, match="frame_weights are all zero at step 17"):
        fitted.predict(reaching.frames, frame_weights=weights)


def test_non_numeric_weights(fitted, reaching):
    with pytest.raises(TypeError, match="frame_weights must be an array of numbers"):
        fitted.predict(reaching.frames, frame_weights=["high", "low"])
