"""The ``"product"`` order of the pose model against per-cell references: GMR on the manifold,
the weighted Fréchet mean from the chordal mean, and whole predictions with three rotated frames
(``benchmarks/reference_pose.py``, scipy's rotations)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import sklearn_tpgmr._manifold_soa as S
from benchmarks.reference_pose import frechet, pose_gmr, pose_product
from sklearn_tpgmr import TPGMR
from sklearn_tpgmr._manifold_gmr import manifold_gmr
from sklearn_tpgmr.datasets import make_pick
from sklearn_tpgmr.frames import from_pose
from sklearn_tpgmr.manifold import geodesic_angle


def _clusters(rng, n_points, n_batches, spread, half_turns=0.5):
    """Unit quaternions ``(n_points, n_batches, 4)`` around random centres (a share of them
    near half a turn), either sign, and weights summing to one over the points."""
    k = int(half_turns * n_batches)
    centre = Rotation.from_rotvec(
        np.r_[np.tile([[0.0, np.pi - 1e-4, 0.0]], (k, 1)), rng.normal(size=(n_batches - k, 3))]
    )
    q = np.stack(
        [
            (centre * Rotation.from_rotvec(spread * rng.normal(size=(n_batches, 3)))).as_quat()
            for _ in range(n_points)
        ]
    )
    q *= rng.choice([-1.0, 1.0], size=(n_points, n_batches, 1))
    w = rng.dirichlet(np.ones(n_points), size=n_batches).T
    return q, w


def _reference_means(q, w):
    out = []
    for b in range(q.shape[1]):
        rots = Rotation.from_quat(q[:, b])
        out.append(frechet(rots, w[:, b], rots[int(np.argmax(w[:, b]))]).as_quat())
    return np.array(out)


@pytest.mark.parametrize("n_points", [2, 3, 5, 8])
@pytest.mark.parametrize("spread", [1e-3, 0.1, 0.6])
def test_frechet_mean_is_the_gauss_newton_reference(n_points, spread):
    """Means of points spread by ``spread`` rad (around half a turn in half the batches, random
    signs): within 1e-12 rad of the reference's Gauss-Newton from the heaviest point."""
    q, w = _clusters(np.random.default_rng(n_points), n_points, 60, spread)
    mean = S.frechet_mean(np.moveaxis(q, -1, 0), w).T
    assert np.abs(np.linalg.norm(mean, axis=-1) - 1.0).max() < 1e-14
    ref = _reference_means(q, w)
    # A stationary point of Σ w θ² everywhere (the weighted tangent vectors sum to zero) ...
    n = q.shape[0]
    tangents = Rotation.from_quat(np.tile(mean, (n, 1))).inv() * Rotation.from_quat(
        q.reshape(-1, 4)
    )
    grad = np.einsum("nb,nbi->bi", w, tangents.as_rotvec().reshape(q.shape[:2] + (3,)))
    assert np.abs(grad).max() < 1e-12
    # ... and the reference's, except where points up to ~1.6 rad apart make the cost
    # multimodal: from the chordal mean rather than the heaviest point, a lower minimum.
    other = geodesic_angle(mean, ref) > 1e-12
    assert other.mean() < 0.05
    cost = [np.sum(w * geodesic_angle(m[None], q) ** 2, axis=0) for m in (mean, ref)]
    assert np.all(cost[0][other] < cost[1][other])


def test_one_newton_step_from_the_chordal_mean_finishes_tight_clusters():
    """Within 0.05 rad the chordal mean is within ~1e-5 rad of the Fréchet mean and one Newton
    step (``max_iter=1``) lands within 1e-12 rad of it: the acceptance rule's premise."""
    q, w = _clusters(np.random.default_rng(3), 5, 200, 0.02)
    ref = _reference_means(q, w)
    chordal = S.chordal_mean(np.moveaxis(q, -1, 0), w).T
    assert geodesic_angle(chordal, ref).max() < 1e-4
    one = S.frechet_mean(np.moveaxis(q, -1, 0), w, max_iter=1).T
    assert geodesic_angle(one, ref).max() < 1e-12


def test_chordal_mean_is_the_normalised_sum_on_one_side():
    """For points within a quarter turn of each other on S^3, the chordal mean is the normalised
    weighted sum of the points each signed towards the first one, whatever their input signs."""
    rng = np.random.default_rng(4)
    q, w = _clusters(rng, 6, 50, 0.3)
    signs = np.sign(np.sum(q * q[:1], axis=-1, keepdims=True))
    expected = np.sum(w[..., None] * signs * q, axis=0)
    expected /= np.linalg.norm(expected, axis=-1, keepdims=True)
    got = S.chordal_mean(np.moveaxis(q, -1, 0), w).T
    got *= np.sign(np.sum(got * expected, axis=-1, keepdims=True))
    assert np.abs(got - expected).max() < 1e-15


def _random_model(rng, K, e, near_half_turn):
    """A mixture over ``[t, e, ω]`` with spread time means, random couplings and orientations."""
    D = 1 + e + 3
    X = rng.normal(scale=0.3, size=(K, D, D))
    cov = X @ np.swapaxes(X, -1, -2) + 0.05 * np.eye(D)
    cov[:, 0, 0] += 0.02
    centre = Rotation.from_rotvec([0.0, 0.0, np.pi - 1e-3] if near_half_turn else [0.3, -0.2, 1])
    quats = (centre * Rotation.from_rotvec(0.5 * rng.normal(size=(K, 3)))).as_quat()
    quats *= rng.choice([-1.0, 1.0], size=(K, 1))
    means = np.column_stack([np.sort(rng.uniform(0, 1, K)), rng.normal(size=(K, e))])
    weights = rng.dirichlet(np.ones(K))
    return {"weights": weights, "means": means, "quats": quats, "covariances": cov}


@pytest.mark.parametrize("K, e", [(1, 2), (3, 1), (4, 4), (7, 3)])
def test_manifold_gmr_is_the_per_step_reference(K, e):
    """Batches of three mixtures (two near half a turn, random signs), 37 stamps beyond the
    components' time range: means and covariances of the per-step GMR of reference_pose.py."""
    rng = np.random.default_rng(10 * K + e)
    models = [_random_model(rng, K, e, near_half_turn=i < 2) for i in range(3)]
    times = np.linspace(-0.2, 1.2, 37)
    stack = {key: np.stack([m[key] for m in models])[:, None] for key in models[0]}
    # One set of weights for the batch (as the fitted model has): each reference gets the same.
    for m in models:
        m["weights"] = models[0]["weights"]
    log_w = np.log(models[0]["weights"])
    mean_e, mean_q, cov = manifold_gmr(
        log_w, stack["means"], stack["quats"], stack["covariances"], times
    )
    assert mean_e.shape == (3, 37, e) and mean_q.shape == (3, 37, 4) and cov.shape[-1] == e + 3
    e_only, q_only, none = manifold_gmr(
        log_w, stack["means"], stack["quats"], stack["covariances"], times, return_cov=False
    )
    assert none is None and np.array_equal(e_only, mean_e) and np.array_equal(q_only, mean_q)
    for b, model in enumerate(models):
        ref_e, ref_q, ref_cov = pose_gmr(model, times)
        assert np.abs(mean_e[b] - ref_e).max() < 1e-10
        assert geodesic_angle(mean_q[b], ref_q).max() < 1e-10
        assert np.abs(cov[b] - ref_cov).max() < 1e-10 * np.abs(ref_cov).max()


POS, QUAT, HAND = [0, 1, 2], [3, 4, 5, 6], [7]


@pytest.fixture(scope="module")
def three_frames():
    """make_pick's demonstrations with a third frame (a random pose per demo), K = 3."""
    demos = make_pick(n_demos=6, n_steps=40, random_state=1)
    rng = np.random.default_rng(5)

    def third(n):
        rot = Rotation.from_rotvec(rng.normal(scale=1.0, size=(n, 3)))
        return from_pose(rng.normal(scale=0.3, size=(n, 3)), rot, n_extra_dims=5)

    frames = np.concatenate([demos.frames, third(6)[:, None]], axis=1)
    model = TPGMR(n_components=3, orientation=3, fusion="product").fit(demos.X, frames)
    queries = make_pick(n_demos=4, n_steps=40, random_state=7).frames
    return model, np.concatenate([queries, third(4)[:, None]], axis=1)


def _reference_predict(model, frames, step_weights=None, times=None):
    """The product order written out per cell: each local component moved by each frame with
    scipy's rotations (body-frame tangents: the rotation block unchanged), the per-cell product
    over frames of reference_pose.py (weighted by ``step_weights`` ``(P,)``), then its per-step GMR
    at ``times_[times]``; outputs over [p, h], q, [p, h, ω]."""
    K, P = model.means_.shape[:2]
    eu = [0, 1, 2, 3, 8]  # [t, p, h] of the user-layout means [t, p, q, h]
    perm = [0, 1, 2, 3, 7, 4, 5, 6]  # covariances [t, p, ω, h] -> [t, p, h, ω]
    cov = model.covariances_[..., perm, :][..., perm]
    outputs = []
    for F in frames:
        means_e, quats, precs = np.empty((K, P, 5)), np.empty((K, P, 4)), np.empty((K, P, 8, 8))
        for p in range(P):
            A, b = F[p, :-1, :-1][np.ix_([0, 1, 2, 7], [0, 1, 2, 7])], F[p, :-1, -1][[0, 1, 2, 7]]
            rot = Rotation.from_matrix(A[:3, :3])
            M = np.eye(8)
            M[1:5, 1:5] = A
            for k in range(K):
                mean = model.means_[k, p]
                means_e[k, p] = np.r_[mean[0], A @ mean[eu[1:]] + b]
                quats[k, p] = (rot * Rotation.from_quat(mean[4:8])).as_quat()
                precs[k, p] = np.linalg.inv(M @ cov[k, p] @ M.T)
        w = None if step_weights is None else np.broadcast_to(step_weights, (K, P))
        mu_e, mu_q, mu_cov = pose_product(means_e, quats, precs, w)
        gmm = {"weights": model.weights_, "means": mu_e, "quats": mu_q, "covariances": mu_cov}
        outputs.append(pose_gmr(gmm, model.times_ if times is None else model.times_[times]))
    return outputs


@pytest.mark.parametrize("n_queries", [1, 4])
def test_product_order_with_three_rotated_frames_is_the_per_cell_reference(three_frames, n_queries):
    model, queries = three_frames
    y, cov = model.predict(queries[:n_queries], return_cov=True)
    out = [0, 1, 2, 6, 3, 4, 5]  # [p, ω, h] -> [p, h, ω]
    for i, (ref_e, ref_q, ref_cov) in enumerate(_reference_predict(model, queries[:n_queries])):
        assert np.abs(y[i][:, POS + HAND] - ref_e).max() < 1e-9
        assert geodesic_angle(y[i][:, QUAT], ref_q).max() < 1e-9
        assert np.abs(cov[i][:, out][:, :, out] - ref_cov).max() < 1e-9 * np.abs(ref_cov).max()
    # Unit quaternions, their sign continuous over time.
    assert np.abs(np.linalg.norm(y[..., QUAT], axis=-1) - 1.0).max() < 1e-12
    assert np.all(np.sum(y[:, 1:, QUAT] * y[:, :-1, QUAT], axis=-1) > 0)


def test_product_order_with_per_step_frame_weights_is_the_per_step_reference(three_frames):
    """Frame weights varying over time (what AlphaTPGMR supplies): at every step the components
    multiplied with that step's weights (scaled to sum to P), then that step's GMR, per cell."""
    model, queries = three_frames
    T = model.times_.shape[0]
    rng = np.random.default_rng(9)
    weights = rng.uniform(0.05, 1.0, size=(3, T))
    y, cov = model.predict(queries[:1], frame_weights=weights, return_cov=True)
    scaled = 3 * weights / weights.sum(axis=0)
    out = [0, 1, 2, 6, 3, 4, 5]  # [p, ω, h] -> [p, h, ω]
    for t in range(0, T, 7):
        moved = _reference_predict(model, queries[:1], step_weights=scaled[:, t], times=[t])
        ref_e, ref_q, ref_cov = moved[0]
        assert np.abs(y[0, t, POS + HAND] - ref_e[0]).max() < 1e-9
        assert geodesic_angle(y[0, t, QUAT], ref_q[0]) < 1e-9
        assert np.abs(cov[0, t][out][:, out] - ref_cov[0]).max() < 1e-9 * np.abs(ref_cov).max()
