"""TPGMR reproduction: against the formulas written out, equivariance, batching, moving frames."""

import numpy as np
import pytest
from conftest import make_demos, random_frames
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation
from scipy.stats import norm

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.frames import from_pose, split
from sklearn_tpgmr.metrics import trajectory_rmse

FUSIONS = ["product", "gmr"]


def reference_gmr(priors, means, covs, times):
    """GMR on the first dimension, one step and one component at a time."""
    K = len(priors)
    out_mean, out_cov = [], []
    for t in times:
        h = np.array(
            [priors[k] * norm(means[k, 0], np.sqrt(covs[k, 0, 0])).pdf(t) for k in range(K)]
        )
        h /= h.sum()
        mean, second = 0.0, 0.0
        for k in range(K):
            m, S = means[k], covs[k]
            mu = m[1:] + S[1:, 0] * (t - m[0]) / S[0, 0]
            sig = S[1:, 1:] - np.outer(S[1:, 0], S[0, 1:]) / S[0, 0]
            mean = mean + h[k] * mu
            second = second + h[k] * (sig + np.outer(mu, mu))
        out_mean.append(mean)
        out_cov.append(second - np.outer(mean, mean))
    return np.array(out_mean), np.array(out_cov)


def product(means, covs):
    """Product of Gaussians over the first axis, in covariance form."""
    precisions = [np.linalg.inv(S) for S in covs]
    cov = np.linalg.inv(sum(precisions))
    return cov @ sum(precisions[j] @ means[j] for j in range(len(means))), cov


def reference_predict(model, frames, times):
    """One query, paper eq. 3 ("product") or PbDlib's demo ("gmr"), written out with loops."""
    A, b = split(frames)
    K, P, D = model.means_.shape
    d = D - 1
    if model.fusion == "product":
        means, covs = np.empty((K, D)), np.empty((K, D, D))
        for k in range(K):
            moved_means, moved_covs = [], []
            for j in range(P):
                A_t = np.eye(D)
                A_t[1:, 1:] = A[j]
                b_t = np.concatenate([[0.0], b[j]])
                moved_means.append(A_t @ model.means_[k, j] + b_t)
                moved_covs.append(A_t @ model.covariances_[k, j] @ A_t.T)
            means[k], covs[k] = product(moved_means, moved_covs)
        return reference_gmr(model.weights_, means, covs, times)
    moved_means, moved_covs = [], []
    for j in range(P):
        m, C = reference_gmr(model.weights_, model.means_[:, j], model.covariances_[:, j], times)
        C = C + model.reg_covar * np.eye(d)
        moved_means.append(m @ A[j].T + b[j])
        moved_covs.append(A[j] @ C @ A[j].T)
    out_mean, out_cov = np.empty((len(times), d)), np.empty((len(times), d, d))
    for n in range(len(times)):
        out_mean[n], out_cov[n] = product([m[n] for m in moved_means], [C[n] for C in moved_covs])
    return out_mean, out_cov


@pytest.fixture(scope="module", params=FUSIONS)
def fitted(request):
    X, frames = make_demos(5, 30)
    return TPGMR(3, fusion=request.param).fit(X, frames), X, frames


def test_reproduction_matches_the_formulas_written_out(fitted):
    model, X, frames = fitted
    new = random_frames(np.random.default_rng(9), (2, 2), 2)
    mean, cov = model.predict(new, return_cov=True)
    for q in range(2):
        ref_mean, ref_cov = reference_predict(model, new[q], model.times_)
        assert_allclose(mean[q], ref_mean, rtol=1e-8, atol=1e-10)
        assert_allclose(cov[q], ref_cov, rtol=1e-7, atol=1e-12)


def test_predict_shapes_and_covariances_are_spd(fitted):
    model, X, frames = fitted
    y = model.predict(frames)
    assert y.shape == X.shape
    y2, cov = model.predict(frames, return_cov=True)
    assert cov.shape == X.shape + (2,)
    assert_allclose(y2, y, rtol=0, atol=0)
    assert_allclose(cov, np.swapaxes(cov, -1, -2), atol=0)
    assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_many_queries_in_one_call_equal_one_at_a_time(fitted):
    model, _, _ = fitted
    new = random_frames(np.random.default_rng(2), (7, 2), 2)
    mean, cov = model.predict(new, return_cov=True)
    for q in range(7):
        m_q, c_q = model.predict(new[q : q + 1], return_cov=True)
        assert_allclose(mean[q], m_q[0], rtol=1e-12, atol=1e-14)
        assert_allclose(cov[q], c_q[0], rtol=1e-12, atol=1e-16)


def test_reproduction_reaches_the_demonstrations(fitted):
    model, X, frames = fitted
    # Far closer than the frame-blind guess (the mean demonstration: about 0.5 here).
    mean_demo = np.broadcast_to(X.mean(axis=0), X.shape)
    assert trajectory_rmse(X, model.predict(frames)) < 0.4 * trajectory_rmse(X, mean_demo)
    assert model.score(X, frames) == pytest.approx(-trajectory_rmse(X, model.predict(frames)))


@pytest.mark.parametrize("fusion", FUSIONS)
def test_one_frame_reproduction_moves_with_the_frame(fusion):
    X, frames = make_demos(4, 25, n_frames=1)
    model = TPGMR(3, fusion=fusion).fit(X, frames)
    identity = np.eye(3)[None, None]
    F = random_frames(np.random.default_rng(3), (1, 1), 2)
    A, b = split(F[0, 0])
    m_id, c_id = model.predict(identity, return_cov=True)
    m_F, c_F = model.predict(F, return_cov=True)
    assert_allclose(m_F[0], m_id[0] @ A.T + b, atol=1e-10)
    assert_allclose(c_F[0], A @ c_id[0] @ A.T, rtol=1e-8, atol=1e-14)


@pytest.mark.parametrize("fusion", FUSIONS)
def test_reproducing_at_other_time_stamps(fusion):
    X, frames = make_demos(4, 30)
    model = TPGMR(3, fusion=fusion).fit(X, frames)
    full, full_cov = model.predict(frames, return_cov=True)
    half, half_cov = model.predict(frames, times=model.times_[::2], return_cov=True)
    assert half.shape == (4, 15, 2)
    assert_allclose(half, full[:, ::2], rtol=1e-12, atol=1e-14)
    assert_allclose(half_cov, full_cov[:, ::2], rtol=1e-10, atol=1e-16)


def test_times_parameter_sets_the_time_stamps():
    X, frames = make_demos(4, 30)
    times = 0.1 * np.arange(1, 31)
    model = TPGMR(3, times=times).fit(X, frames)
    assert_allclose(model.times_, times)
    assert model.times_ is not times  # the parameter is left untouched
    default = TPGMR(3).fit(X, frames)
    assert_allclose(default.times_, np.linspace(0, 1, 30))


@pytest.mark.parametrize("fusion", FUSIONS)
def test_uniform_frame_weights_are_the_plain_product(fusion):
    X, frames = make_demos(4, 25)
    model = TPGMR(3, fusion=fusion).fit(X, frames)
    assert_allclose(model.predict(frames, frame_weights=[1.0, 1.0]), model.predict(frames))
    per_step = np.ones((2, 25))
    assert_allclose(model.predict(frames, frame_weights=per_step), model.predict(frames))


def test_gmr_fusion_with_one_frame_weighted_out_is_that_frame_alone():
    X, frames = make_demos(4, 25)
    model = TPGMR(3, fusion="gmr").fit(X, frames)
    mean, cov = model.predict(frames[:1], frame_weights=[1.0, 0.0], return_cov=True)
    m, C = reference_gmr(model.weights_, model.means_[:, 0], model.covariances_[:, 0], model.times_)
    A, b = split(frames[0, 0])
    C = C + model.reg_covar * np.eye(2)
    assert_allclose(mean[0], m @ A.T + b, rtol=1e-9, atol=1e-12)
    # The weights are scaled to sum to P = 2: the frame alone counts with twice its precision.
    assert_allclose(cov[0], A @ C @ A.T / 2, rtol=1e-8, atol=1e-14)
    # Only the ratios count: a common scale changes nothing.
    m2, c2 = model.predict(frames[:1], frame_weights=[0.5, 0.5], return_cov=True)
    m1, c1 = model.predict(frames[:1], return_cov=True)
    assert_allclose(m2, m1, rtol=1e-10, atol=1e-12)
    assert_allclose(c2, c1, rtol=1e-10)


@pytest.mark.parametrize("fusion", FUSIONS)
def test_time_varying_frames(fusion):
    X, frames = make_demos(4, 20)
    T = X.shape[1]
    constant = np.broadcast_to(frames[:, None], (4, T) + frames.shape[1:])
    model = TPGMR(3, fusion=fusion).fit(X, frames)
    moving_fit = TPGMR(3, fusion=fusion).fit(X, constant)
    assert_allclose(moving_fit.means_, model.means_, rtol=1e-12)
    assert_allclose(model.predict(constant), model.predict(frames), rtol=1e-12)
    assert_allclose(model.predict(frames[:, None]), model.predict(frames), rtol=1e-12)
    # Frames that really move: step n of the reproduction is that of the frames at step n.
    moving = random_frames(np.random.default_rng(6), (1, T, 2), 2)
    y = model.predict(moving)
    for n in (0, 7, T - 1):
        assert_allclose(y[0, n], model.predict(moving[:, n])[0, n], rtol=1e-10, atol=1e-12)


def test_three_dimensional_task_with_scipy_rotations():
    X, frames = make_demos(4, 20, n_features=3)
    model = TPGMR(3).fit(X, frames)
    assert model.n_features_in_ == 3 and model.means_.shape == (3, 2, 4)
    new = np.stack(
        [
            from_pose(np.zeros((2, 3)), Rotation.random(2, random_state=0)),
            from_pose(np.ones((2, 3)), Rotation.random(2, random_state=1)),
        ],
        axis=1,
    )
    y, cov = model.predict(new, return_cov=True)
    assert y.shape == (2, 20, 3) and cov.shape == (2, 20, 3, 3)
    assert np.all(np.isfinite(y))


def test_extra_state_dimensions_with_identity_orientation():
    # d = 3 + 1: a position and a hand signal; the frames leave the signal unchanged.
    rng = np.random.default_rng(0)
    position = rng.uniform(-1, 1, (5, 2, 3))
    frames = from_pose(
        position,
        Rotation.random(10, random_state=0).as_matrix().reshape(5, 2, 3, 3),
        n_extra_dims=1,
    )
    t = np.linspace(0, 1, 20)
    X = np.concatenate(
        [
            position[:, :1] + t[:, None] * (position[:, 1:] - position[:, :1]),
            np.broadcast_to((t > 0.5)[None, :, None], (5, 20, 1)),
        ],
        axis=-1,
    ) + 0.01 * rng.standard_normal((5, 20, 4))
    model = TPGMR(3).fit(X, frames)
    y = model.predict(frames)
    assert y.shape == (5, 20, 4)
    assert np.all(y[:, :5, 3] < 0.3) and np.all(y[:, -5:, 3] > 0.7)
