"""The pose model (``orientation=``): TP-GMM / TP-GMR / αTP-GMR on R × R^e × S^3 per frame."""

import pickle

import numpy as np
import pytest
from _pose_models import pose_models
from scipy.spatial.transform import Rotation

from benchmarks.reference_pose import fit_pose_gmm, pose_gmr
from sklearn_tpgmr import MPGMM, TPGMM, TPGMR, AlphaTPGMR, TransformedTrajectoryRegressor
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
from sklearn_tpgmr.datasets import make_pick
from sklearn_tpgmr.frames import from_affine, from_pose
from sklearn_tpgmr.manifold import geodesic_angle, log_map, quat_multiply
from sklearn_tpgmr.metrics import orientation_error, position_rmse

POS, QUAT, HAND = [0, 1, 2], [3, 4, 5, 6], [7]


@pytest.fixture(scope="module")
def pick():
    return make_pick(n_demos=6, n_steps=40, random_state=0)


def _embed(frames_e):
    """Frames over [p, h] (5 x 5) as frames over [p, q, h] (9 x 9), identity on q."""
    F = np.zeros(frames_e.shape[:-2] + (9, 9))
    idx = np.array([0, 1, 2, 7, 8])
    F[..., idx[:, None], idx] = frames_e
    F[..., 3:7, 3:7] = np.eye(4)
    return F


def _spd_frames(shape, rng):
    """Frames over [p, h] whose A is symmetric positive definite (polar factor: the identity)."""
    S = rng.normal(scale=0.3, size=shape + (4, 4))
    A = np.eye(4) + S @ np.swapaxes(S, -1, -2)
    return from_affine(A, rng.normal(scale=0.3, size=shape + (4,)))


@pytest.mark.parametrize("fusion", ["product", "gmr"])
def test_identity_orientations_give_the_euclidean_model(pick, fusion):
    rng = np.random.default_rng(0)
    n, T = pick.X.shape[:2]
    Xe = pick.X[..., POS + HAND]
    X = np.insert(Xe, [3], [0.0, 0.0, 0.0, 1.0], axis=-1)  # identity orientation everywhere
    Fe, Fq = _spd_frames((n, 2), rng), _spd_frames((3, 2), rng)
    euclid = TPGMR(n_components=3, fusion=fusion).fit(Xe, Fe)
    pose = TPGMR(n_components=3, fusion=fusion, orientation=3).fit(X, _embed(Fe))
    assert pose.n_iter_ == euclid.n_iter_
    y_e, cov_e = euclid.predict(Fq, return_cov=True)
    y, cov = pose.predict(_embed(Fq), return_cov=True)
    assert np.abs(y[..., POS + HAND] - y_e).max() < 1e-10
    assert np.abs(y[..., QUAT] - [0, 0, 0, 1]).max() < 1e-12
    tangent = [0, 1, 2, 6]  # [p, ω, h] -> p and h
    assert np.abs(cov[..., tangent, :][..., tangent] - cov_e).max() < 1e-10


def _rigid_motion(rng):
    R = Rotation.random(random_state=rng.integers(1 << 30))
    return R, rng.normal(size=3)


def _move_world(X, frames, R, t):
    X = X.copy()
    X[..., POS] = R.apply(X[..., POS].reshape(-1, 3)).reshape(X[..., POS].shape) + t
    q = quat_multiply(R.as_quat(), X[..., QUAT])
    X[..., QUAT] = q
    frames = frames.copy()
    frames[..., :3, :] = np.einsum("ij,...jk->...ik", R.as_matrix(), frames[..., :3, :])
    frames[..., :3, 8] += t
    return X, frames


@pytest.mark.parametrize("model", pose_models())
def test_a_rigid_motion_of_the_world_moves_every_prediction(pick, model):
    rng = np.random.default_rng(1)
    R, t = _rigid_motion(rng)
    query = make_pick(yaws=[30.0, 90.0], random_state=3).frames
    X2, F2 = _move_world(pick.X, pick.frames, R, t)
    _, Q2 = _move_world(pick.X[:2], query, R, t)
    y, cov = model.fit(pick.X, pick.frames).predict(query, return_cov=True)
    moved = pickle.loads(pickle.dumps(model)).fit(X2, F2)
    y2, cov2 = moved.predict(Q2, return_cov=True)
    expected, _ = _move_world(y, query, R, t)
    assert np.abs(y2[..., POS + HAND] - expected[..., POS + HAND]).max() < 1e-9
    assert geodesic_angle(y2[..., QUAT], expected[..., QUAT]).max() < 1e-9
    # The tangent convention (body frame): position rows and columns turn with the world, the
    # rotation block does not.
    M = np.eye(7)
    M[:3, :3] = R.as_matrix()
    assert np.abs(cov2 - M @ cov @ M.T).max() < 1e-9 * np.abs(cov).max()


@pytest.mark.parametrize("fusion", ["product", "gmr"])
def test_flipping_quaternion_signs_changes_no_output(pick, fusion):
    rng = np.random.default_rng(2)
    X = pick.X.copy()
    flip = rng.uniform(size=X.shape[:2]) < 0.5
    X[flip, 3:7] *= -1.0
    query = make_pick(yaws=[30.0, 170.0], random_state=4).frames
    a = TPGMR(n_components=3, fusion=fusion, orientation=3).fit(pick.X, pick.frames)
    b = TPGMR(n_components=3, fusion=fusion, orientation=3).fit(X, pick.frames)
    for name in ("weights_", "means_", "covariances_"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12), name
    (ya, ca), (yb, cb) = a.predict(query, return_cov=True), b.predict(query, return_cov=True)
    assert np.allclose(ya, yb, rtol=0, atol=1e-12) and np.allclose(ca, cb, rtol=0, atol=1e-12)
    assert np.all(np.sum(ya[:, 1:, 3:7] * ya[:, :-1, 3:7], -1) > 0)  # sign-continuous
    assert np.all(ya[:, 0, 6] >= 0)


@pytest.mark.parametrize("fusion", ["product", "gmr"])
@pytest.mark.parametrize("model", [TPGMR, AlphaTPGMR])
def test_pick_task_grasp_orientation_inside_and_outside_the_demonstrated_yaws(model, fusion):
    demos = make_pick(n_demos=8, n_steps=100, random_state=0)  # yaws 10-40°, tilts <= 15°
    new = make_pick(yaws=[30.0, 90.0], random_state=1)
    params = {"gamma": -2.0} if model is AlphaTPGMR else {}  # γ fixed: the search is slow here
    fitted = model(n_components=5, orientation=3, fusion=fusion, max_iter=200, **params)
    y = fitted.fit(demos.X, demos.frames).predict(new.frames)
    error = np.degrees(geodesic_angle(y[:, -1, 3:7], new.grasp_quat))
    assert error.max() < 2.0, error
    # The gripper points down all along: rotations of 160-180°, where rotation vectors wrap and
    # w changes sign. No wrap artefact inside the demonstrated range: steps as small as the
    # demonstrations' (at most 3.4°; a wrap is a jump of up to 180°). (At 90° the frames'
    # hand-over mid-path makes steps of up to 18° in orientation and 0.26 m in position with
    # "product" and α: the fusion's, not the representation's.) Quaternions sign-continuous.
    angle = np.degrees(Rotation.from_quat(y[..., 3:7].reshape(-1, 4)).magnitude())
    assert angle.min() > 160.0 and np.any(np.diff(np.sign(y[..., 6]), axis=1) != 0)
    steps = np.degrees(geodesic_angle(y[:, 1:, 3:7], y[:, :-1, 3:7]))
    assert steps[0].max() < 3.5
    assert np.all(np.sum(y[:, 1:, 3:7] * y[:, :-1, 3:7], -1) > 0)


@pytest.mark.parametrize("fusion", ["product", "gmr"])
def test_single_identity_frame_equals_the_per_step_riemannian_gmm_gmr(pick, fusion):
    n = pick.X.shape[0]
    frames = np.broadcast_to(from_pose(np.zeros(3), n_extra_dims=5), (n, 1, 9, 9))
    model = TPGMR(n_components=3, fusion=fusion, orientation=3).fit(pick.X, frames)
    data = np.column_stack([np.tile(model.times_, n), pick.X[..., POS + HAND].reshape(-1, 4)])
    ref = fit_pose_gmm(data, pick.X[..., QUAT].reshape(-1, 4), n_components=3)
    assert model.n_iter_ == ref["n_iter"]
    assert np.abs(model.weights_ - ref["weights"]).max() < 1e-8
    assert np.abs(model.means_[:, 0, [0, 1, 2, 3, 8]] - ref["means"]).max() < 1e-8
    assert geodesic_angle(model.means_[:, 0, 4:8], ref["quats"]).max() < 1e-8
    perm = [0, 1, 2, 3, 7, 4, 5, 6]  # [t, p, ω, h] -> the reference's [t, p, h, ω]
    cov = model.covariances_[:, 0][:, perm][:, :, perm]
    assert np.abs(cov - ref["covariances"]).max() < 1e-8
    reg = model.reg_covar_[0, 1:][[0, 1, 2, 6, 3, 4, 5]] if fusion == "gmr" else None
    mean_e, mean_q, ref_cov = pose_gmr(ref, model.times_, reg)
    y, cov = model.predict(frames[:1], return_cov=True)
    assert np.abs(y[0][:, POS + HAND] - mean_e).max() < 1e-8
    assert geodesic_angle(y[0][:, QUAT], mean_q).max() < 1e-8
    out = [0, 1, 2, 6, 3, 4, 5]  # [p, ω, h] -> [p, h, ω]
    assert np.abs(cov[0][:, out][:, :, out] - ref_cov).max() < 1e-8


@pytest.mark.parametrize("fusion", ["product", "gmr"])
def test_moving_frames_held_still_give_the_static_prediction(pick, fusion):
    model = TPGMR(n_components=3, orientation=3, fusion=fusion).fit(pick.X, pick.frames)
    query = pick.frames[:2]
    moving = np.repeat(query[:, None], pick.X.shape[1], axis=1)
    assert np.allclose(model.predict(moving), model.predict(query), rtol=0, atol=1e-10)


def test_tpgmm_pose_likelihood_differs_from_the_euclidean_by_the_rotation_constant(pick):
    """With identity orientations the rotation block is N(0 | 0, reg I3) in every frame."""
    rng = np.random.default_rng(5)
    n = pick.X.shape[0]
    Xe = pick.X[..., POS + HAND]
    X = np.insert(Xe, [3], [0.0, 0.0, 0.0, 1.0], axis=-1)
    Fe = _spd_frames((n, 2), rng)
    euclid = TPGMM(n_components=3).fit(Xe, Fe)
    pose = TPGMM(n_components=3, orientation=3).fit(X, _embed(Fe))
    constant = 2 * -1.5 * (np.log(2 * np.pi) + np.log(1e-4))
    diff = pose.score_samples(X, _embed(Fe)) - euclid.score_samples(Xe, Fe)
    assert np.abs(diff - constant).max() < 1e-8


def test_score_is_minus_the_position_only_rmse(pick):
    model = TPGMR(n_components=3, orientation=3).fit(pick.X, pick.frames)
    y = model.predict(pick.frames)
    assert model.score(pick.X, pick.frames) == pytest.approx(-position_rmse(pick.X, y), rel=1e-12)
    expected = np.degrees(geodesic_angle(pick.X[..., QUAT], y[..., QUAT])).mean()
    assert orientation_error(pick.X, y, degrees=True) == pytest.approx(expected, rel=1e-12)


def test_bad_pose_input_is_refused_with_the_argument_named(pick):
    with pytest.raises(ValueError, match="orientation must name four consecutive"):
        TPGMR(orientation=6).fit(pick.X, pick.frames)
    with pytest.raises(ValueError, match="orientation must name four consecutive"):
        TPGMR(orientation=[3, 4, 6, 7]).fit(pick.X, pick.frames)
    X = pick.X.copy()
    X[0, 0, 3:7] *= 2.0
    with pytest.raises(ValueError, match="unit quaternions"):
        TPGMR(orientation=3).fit(X, pick.frames)
    frames = pick.frames.copy()
    frames[..., 3, 3] = 2.0
    with pytest.raises(ValueError, match="quaternion columns"):
        TPGMR(orientation=3).fit(pick.X, frames)
    model = TPGMR(n_components=3, orientation=3).fit(pick.X, pick.frames)
    with pytest.raises(ValueError, match="quaternion columns"):
        model.predict(frames)
    for entry in [(0, 4), (5, 1), (6, 8)]:  # a position row, a quaternion row, an offset
        coupled = pick.frames.copy()
        coupled[(..., *entry)] = 0.25
        with pytest.raises(ValueError, match=r"quaternion columns \[3, 4, 5, 6\]"):
            model.predict(coupled)
    mirrored = pick.frames.copy()
    mirrored[..., 0, :3] *= -1.0
    with pytest.raises(ValueError, match="positive determinant"):
        model.predict(mirrored)


@pytest.mark.parametrize("fusion", ["product", "gmr"])
@pytest.mark.parametrize("n_jobs", [None, 2])
def test_a_bad_frame_in_the_last_chunk_is_refused_before_any_chunk_runs(
    pick, fusion, n_jobs, monkeypatch
):
    """The frames' rotations and checks are computed once for every query, before the chunks
    (batch_size=3 on 8 queries: the bad one alone in the last chunk), so no chunk is moved."""
    from sklearn_tpgmr._pose_model import POSE_FUSIONS

    model = TPGMR(n_components=3, orientation=3, fusion=fusion, batch_size=3, n_jobs=n_jobs)
    model.fit(pick.X, pick.frames)
    queries = make_pick(n_demos=8, n_steps=10, random_state=7).frames
    moved = []
    base = POSE_FUSIONS[fusion]
    monkeypatch.setattr(base, "move", lambda *args: moved.append(1) or type(base).move(base, *args))
    assert model.predict(queries).shape == (8, pick.X.shape[1], 8) and len(moved) == 3
    moved.clear()
    bad = queries.copy()
    bad[-1, 1, 5, 0] = 0.25  # a quaternion row coupled to a position
    with pytest.raises(ValueError, match=r"quaternion columns \[3, 4, 5, 6\]"):
        model.predict(bad)
    mirrored = queries.copy()
    mirrored[-1, 0, 0, :3] *= -1.0
    with pytest.raises(ValueError, match="positive determinant"):
        model.predict(mirrored)
    assert moved == []


def test_sawyer_adapter_emits_and_writes_back_quaternions(tmp_path, pick):
    n, T = pick.X.shape[:2]
    t = np.linspace(0.0, 2.0, T)
    recordings = [np.column_stack([t, x]) for x in pick.X]  # time, x, y, z, q, hand
    for r in recordings[::2]:
        r[:, 4:8] *= -1.0  # either sign in the logs
    adapter = SawyerTrajectoryAdapter(n_steps=T, state="quaternion", position_scale=100.0)
    states = adapter.fit_transform(recordings)
    assert adapter.get_feature_names_out().tolist()[3:7] == ["qx", "qy", "qz", "qw"]
    assert geodesic_angle(states[..., QUAT], pick.X[..., QUAT]).max() < 1e-12
    assert np.allclose(states[..., POS], 100.0 * pick.X[..., POS])
    poses = adapter.inverse_transform(states, path=tmp_path)
    assert np.allclose(poses[..., 1:4], pick.X[..., POS])
    assert geodesic_angle(poses[..., 4:8], pick.X[..., QUAT]).max() < 1e-12
    assert len(list(tmp_path.glob("*.csv"))) == n
    # Frames from object poses, in the states' unit, the quaternion's sign irrelevant.
    positions, quats = pick.frames[:2, 1, :3, 8], pick.object_quat[:2]
    F = adapter.frames_from_pose(positions, quats)
    assert F.shape == (2, 9, 9) and np.allclose(F[:, :3, 8], 100 * positions)
    assert np.allclose(F[:, :3, :3], pick.frames[:2, 1, :3, :3])
    assert np.allclose(F, adapter.frames_from_pose(positions, -quats))
    assert np.allclose(F[:, 3:8, 3:8], np.eye(5)) and np.allclose(F[:, 3:8, :3], 0.0)


def test_mpgmm_stays_euclidean(pick):
    adapter = SawyerTrajectoryAdapter(n_steps=40, state="quaternion")
    pipe = TransformedTrajectoryRegressor(regressor=MPGMM(), transformer=adapter)
    with pytest.raises(ValueError, match="MPGMM is Euclidean"):
        pipe.fit([np.zeros((5, 9))], pick.frames[:1])
    with pytest.raises(ValueError, match="Invalid parameter 'orientation'"):
        MPGMM().set_params(orientation=3)


def test_bic_of_identity_orientations_adds_the_rotation_block(pick):
    """With identity orientations the product's rotation block is N(0 | 0, reg / P I3)."""
    rng = np.random.default_rng(6)
    n, T = pick.X.shape[:2]
    Xe = pick.X[..., POS + HAND]
    X = np.insert(Xe, [3], [0.0, 0.0, 0.0, 1.0], axis=-1)
    Fe = _spd_frames((n, 2), rng)
    euclid = TPGMM(n_components=3).fit(Xe, Fe)
    pose = TPGMM(n_components=3, orientation=3).fit(X, _embed(Fe))
    ll_e, _ = euclid._log_likelihood(Xe, Fe)
    ll_p, _ = pose._log_likelihood(X, _embed(Fe))
    assert ll_p - ll_e == pytest.approx(-1.5 * n * T * np.log(2 * np.pi * 1e-4 / 2), rel=1e-9)
    K, P = 3, 2
    assert pose._n_parameters() - euclid._n_parameters() == K * P * (3 + (8 * 9 - 5 * 6) // 2)


def test_samples_are_tangent_gaussians_at_the_predicted_poses(pick):
    model = TPGMR(n_components=3, orientation=3).fit(pick.X, pick.frames)
    y, cov = model.predict(pick.frames[:1], return_cov=True)
    s = model.sample(pick.frames[:1], n_samples=4000, random_state=0)
    assert s.shape == (1, 4000, 40, 8)
    assert np.allclose(np.linalg.norm(s[..., 3:7], axis=-1), 1.0)
    assert np.all(np.sum(s[..., 1:, 3:7] * s[..., :-1, 3:7], -1) > 0)
    dev = log_map(y[0, None, 20, 3:7], s[0, :, 20, 3:7])  # (4000, 3), at the mean's tangent
    emp = np.cov(dev.T)
    assert np.abs(emp - cov[0, 20, 3:6, 3:6]).max() < 0.1 * np.abs(cov[0, 20, 3:6, 3:6]).max()
    assert np.abs(s[0, :, 20, :3].mean(0) - y[0, 20, :3]).max() < 4 * np.sqrt(
        cov[0, 20, :3, :3].diagonal().max() / 4000
    )


@pytest.mark.parametrize("n_frames", [1, 2, 3])
def test_manifold_product_is_the_per_cell_gauss_newton(n_frames):
    """The entry-by-entry product (Euclidean block eliminated, Schur complement kept once steps
    are small) against benchmarks/reference_pose.py's Gauss-Newton, one cell at a time, on
    orientations around half a turn and elsewhere, either sign, position-orientation coupling."""
    from _pose_factors import assert_matches_the_reference, pose_factors

    from sklearn_tpgmr._pose_fusion import manifold_product

    rng = np.random.default_rng(11)
    factors = pose_factors(rng, 24, n_frames, 4, zero_weights=False)
    assert_matches_the_reference(manifold_product, factors)


@pytest.mark.parametrize("fusion", ["product", "gmr"])
def test_chunked_predictions_equal_one_query_at_a_time(pick, fusion, monkeypatch):
    """Chunks of 7 queries (batch_size) and, for "product", GMR sub-chunks of 4: the same
    trajectories and covariances as each query alone (to the iterations' 1e-12 tolerance)."""
    from sklearn_tpgmr import _pose_product_fusion

    T = pick.X.shape[1]
    monkeypatch.setattr(_pose_product_fusion, "GMR_ELEMENTS", 3 * T * 4)
    model = TPGMR(n_components=3, orientation=3, fusion=fusion, batch_size=7)
    model.fit(pick.X, pick.frames)
    queries = make_pick(n_demos=17, random_state=5).frames
    y, cov = model.predict(queries, return_cov=True)
    assert y.shape == (17, T, 8) and cov.shape == (17, T, 7, 7)
    assert np.abs(np.linalg.norm(y[..., 3:7], axis=-1) - 1.0).max() < 1e-12  # unit quaternions
    for i in range(17):
        y1, cov1 = model.predict(queries[i : i + 1], return_cov=True)
        assert np.abs(y[i] - y1[0]).max() < 1e-10
        assert np.abs(cov[i] - cov1[0]).max() < 1e-10 * np.abs(cov1).max()


def test_newton_jacobian_of_the_product_is_the_finite_difference_one():
    """The product's Newton matrix (SO(3)'s left / right Jacobians written out) against central
    differences of the orientation residual along μ ⊗ exp(h e_i), for estimates up to 0.8 rad
    from factors around half a turn, three frames, random coupling."""
    from sklearn_tpgmr import _manifold_product as PF
    from sklearn_tpgmr import _manifold_soa as S

    rng = np.random.default_rng(12)
    N, P, a = 20, 3, 4
    centre = Rotation.from_rotvec(np.r_[[[0.0, 0.0, np.pi - 1e-3]] * 10, rng.normal(size=(10, 3))])
    mq = np.stack(
        [(centre * Rotation.from_rotvec(0.4 * rng.normal(size=(N, 3)))).as_quat() for _ in range(P)]
    )  # (P, N, 4)
    X = rng.normal(scale=0.4, size=(N, P, a + 3, a + 3))
    prec = np.linalg.inv(X @ np.swapaxes(X, -1, -2) + 0.05 * np.eye(a + 3))
    L = np.moveaxis(prec, (0, 1), (-1, -2))  # (D, D, P, N)
    me = rng.normal(size=(a, P, N))
    mq = np.moveaxis(mq, -1, 0)  # (4, P, N)
    el = PF.eliminate_euclidean(me, L[:a, :a], L[:a, a:], L[a:, a:])
    mu = np.moveaxis(
        (centre * Rotation.from_rotvec(0.3 * rng.normal(size=(N, 3)))).as_quat(), -1, 0
    )
    eta, parts = PF.orientation_residual(mu, mq, el)
    J = PF.newton_jacobian(el, *parts)  # (3, 3, N)
    h = 1e-6
    for i in range(3):
        delta = np.zeros((3, N))
        delta[i] = h
        plus = PF.orientation_residual(S.quat_multiply(mu, S.exp_quat(delta)), mq, el)[0]
        minus = PF.orientation_residual(S.quat_multiply(mu, S.exp_quat(-delta)), mq, el)[0]
        numeric = (plus - minus) / (2 * h)
        assert np.abs(J[:, i] - numeric).max() < 1e-8 * np.abs(J).max()  # measured: 2e-10
