"""The quaternion maths of sklearn_tpgmr.manifold against scipy and written-out formulas."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import sklearn_tpgmr._manifold_soa as S
from sklearn_tpgmr.manifold import (
    canonical_sign,
    continuous_sign,
    exp_map,
    frechet_mean,
    geodesic_angle,
    log_map,
    polar_rotation,
    quat_inverse,
    quat_multiply,
    transport_matrix,
)


@pytest.fixture
def quats():
    return Rotation.random(50, random_state=0).as_quat()


def test_multiply_and_inverse_are_scipys(quats):
    p, q = quats[:25], quats[25:]
    expected = (Rotation.from_quat(p) * Rotation.from_quat(q)).as_quat()
    assert np.allclose(canonical_sign(quat_multiply(p, q)), canonical_sign(expected), atol=1e-14)
    assert np.allclose(quat_multiply(quat_inverse(p), p), [0, 0, 0, 1], atol=1e-14)


def test_log_map_is_the_body_frame_rotation_vector(quats):
    base, q = quats[:25], quats[25:]
    expected = (Rotation.from_quat(base).inv() * Rotation.from_quat(q)).as_rotvec()
    assert np.allclose(log_map(base, q), expected, atol=1e-13)
    # Either sign of either argument.
    assert np.allclose(log_map(-base, q), expected, atol=1e-13)
    assert np.allclose(log_map(base, -q), expected, atol=1e-13)


def test_exp_map_inverts_log_map_including_near_pi_and_zero(quats):
    base = quats[:5]
    u = np.array([[0, 0, 0], [1e-9, 0, 0], [0.3, -0.2, 1.0], [0, 0, np.pi - 1e-7], [2.0, 1.0, 0.5]])
    q = exp_map(base, u)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-15)
    expected = (Rotation.from_quat(base) * Rotation.from_rotvec(u)).as_quat()
    assert np.allclose(canonical_sign(q), canonical_sign(expected), atol=1e-13)
    assert np.allclose(log_map(base, q), u, atol=1e-8)


def test_transport_matches_the_s3_embedding_formula(quats):
    """The body-frame rotation exp(-w/2) against the sphere's transport in R^4 (PbDlib)."""
    x, y = quats[:20], quats[20:40]
    y = np.where((np.sum(x * y, -1) < 0)[:, None], -y, y)  # the short geodesic on S^3
    u = np.random.default_rng(0).normal(size=(20, 3))
    # Tangent vector of S^3 at x for the body rotation vector u: d/ds (x ⊗ exp(s u)) = x ⊗ (u/2, 0).
    v = quat_multiply(x, np.column_stack([u / 2, np.zeros(20)]))
    dot = np.sum(x * y, -1, keepdims=True)
    v_y = v - np.sum(y * v, -1, keepdims=True) / (1 + dot) * (x + y)  # transport x -> y on S^3
    u_y = 2 * quat_multiply(quat_inverse(y), v_y)[:, :3]
    assert np.allclose(np.einsum("nij,nj->ni", transport_matrix(x, y), u), u_y, atol=1e-13)
    G = transport_matrix(x, y)
    assert np.allclose(G @ np.swapaxes(G, 1, 2), np.eye(3), atol=1e-14)
    assert np.allclose(transport_matrix(x, x), np.eye(3), atol=1e-14)
    assert np.allclose(transport_matrix(x, -y), G, atol=1e-14)


def test_frechet_mean_of_two_points_is_the_slerp(quats):
    a, b = quats[0], quats[1]
    key = Slerp([0.0, 1.0], Rotation.from_quat([a, b]))
    for w in (0.1, 0.5, 0.8):
        mean = frechet_mean(np.stack([a, -b]), [1 - w, w])
        assert geodesic_angle(mean, key([w]).as_quat()[0]) < 1e-10


def test_frechet_mean_is_batched_and_stationary(quats):
    q = quats.reshape(5, 10, 4)
    # Flat (50, 4) Rotations: SciPy < 1.15 holds no N-D stacks of rotations.
    centres = Rotation.from_quat(np.repeat(q[:, :1], 10, axis=1).reshape(-1, 4))
    near = (centres * Rotation.from_rotvec(0.3 * q[..., :3].reshape(-1, 3))).as_quat()
    q = near.reshape(5, 10, 4) * np.where(np.arange(10) % 2, -1.0, 1.0)[:, None]
    w = np.random.default_rng(1).uniform(size=(5, 10))
    mean = frechet_mean(q, w, axis=1)
    assert mean.shape == (5, 4)
    # The weighted mean of the logs at the mean vanishes (the first-order condition).
    assert np.abs(np.einsum("bn,bni->bi", w, log_map(mean[:, None], q))).max() < 1e-11
    for b in range(5):
        assert geodesic_angle(frechet_mean(q[b], w[b]), mean[b]) < 1e-12


def test_signs():
    q = Rotation.from_rotvec(np.linspace(2.8, 3.5, 30)[:, None] * [0.0, 0.6, 0.8]).as_quat()
    flips = np.where(np.random.default_rng(2).uniform(size=30) < 0.5, -1.0, 1.0)[:, None]
    c = continuous_sign(q * flips)
    assert np.all(np.sum(c[1:] * c[:-1], -1) > 0)
    assert c[0, 3] >= 0
    assert np.array_equal(c, continuous_sign(q))
    assert np.all(canonical_sign(q * flips)[:, 3] >= 0)


def test_geodesic_angle_and_polar_rotation(quats):
    p, q = quats[:25], quats[25:]
    expected = (Rotation.from_quat(p).inv() * Rotation.from_quat(q)).magnitude()
    assert np.allclose(geodesic_angle(p, -q), expected, atol=1e-13)
    R = Rotation.from_quat(p)
    S = np.random.default_rng(3).normal(size=(25, 3, 3))
    A = R.as_matrix() @ (np.eye(3) + 0.2 * S @ np.swapaxes(S, 1, 2))  # rotation times SPD
    assert np.allclose(polar_rotation(A), canonical_sign(R.as_quat()), atol=1e-12)
    with pytest.raises(ValueError, match="positive determinant"):
        polar_rotation(-np.eye(3))


def test_polar_rotation_near_half_turns_and_the_identity():
    """Every quaternion component largest somewhere, half turns about each axis and
    within 1e-9 of one, the identity and 1e-12 rad from it; batched over two axes."""
    rng = np.random.default_rng(9)
    base, q, _, _ = _near_half_turns(60, rng)
    special = Rotation.from_rotvec(np.r_[np.pi * np.eye(3), [[0, 0, 0], [1e-12, 0, 0]]])
    R = Rotation.from_quat(np.r_[q.as_quat(), base.as_quat(), special.as_quat()])
    A = R.as_matrix().reshape(5, 25, 3, 3)
    assert np.allclose(polar_rotation(A), canonical_sign(R.as_quat()).reshape(5, 25, 4), atol=1e-14)


def _near_half_turns(n, rng):
    """Pairs (base, q) whose relative rotations are spread, tiny, or within 1e-9..1e-3 of π."""
    base = Rotation.random(n, random_state=rng.integers(1 << 30))
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.concatenate(
        [
            np.pi - np.logspace(-9, -3, n // 3),
            rng.uniform(0, np.pi, n // 3),
            np.r_[0.0, np.logspace(-14, -6, n - 2 * (n // 3) - 1)],
        ]
    )
    q = base * Rotation.from_rotvec(angle[:, None] * axis)
    signs = rng.choice([-1.0, 1.0], size=(2, n, 1))
    return base, q, signs[0] * base.as_quat(), signs[1] * q.as_quat()


def test_components_first_maps_are_scipys_including_near_half_turns():
    rng = np.random.default_rng(7)
    base, q, qb, qq = _near_half_turns(60, rng)
    relative = base.inv() * q
    r = S.relative_rotation(qb.T, qq.T)
    assert np.all(r[3] >= 0)
    assert np.allclose(r.T, canonical_sign(relative.as_quat()), rtol=0, atol=1e-15)
    u, half, s = S.rotation_vectors(r)
    assert np.allclose(u.T, relative.as_rotvec(), rtol=0, atol=1e-12)
    assert np.allclose(2 * half, relative.magnitude(), rtol=0, atol=1e-12)
    # The transport at half the relative rotation, as a matrix and applied to vectors.
    x = rng.normal(size=(3, 60))
    half_turn = Rotation.from_rotvec(0.5 * relative.as_rotvec()).as_matrix()
    assert np.allclose(np.moveaxis(S.half_matrix(r), (0, 1), (-2, -1)), half_turn, atol=1e-12)
    assert np.allclose(S.rotate_half(r, x).T, np.einsum("nij,jn->ni", half_turn, x), atol=1e-12)
    # Products, exp (angles up to 2π and zero).
    expected = (Rotation.from_quat(qb) * Rotation.from_quat(qq)).as_quat()
    assert np.allclose(
        canonical_sign(S.quat_multiply(qb.T, qq.T).T), canonical_sign(expected), atol=1e-15
    )
    v = rng.normal(size=(60, 3)) * np.r_[0.0, 1e-12, np.linspace(0.1, 2 * np.pi, 58)][:, None]
    assert np.allclose(S.exp_quat(v.T).T, Rotation.from_rotvec(v).as_quat(), rtol=0, atol=1e-15)
    # The same products as 4 x 4 matrices (q -> p ⊗ q and q -> p⁻¹ ⊗ q), on scipy's.
    left = np.einsum("ijn,jn->ni", S.left_matrix(qb.T), qq.T)
    assert np.allclose(canonical_sign(left), canonical_sign(expected), rtol=0, atol=1e-15)
    inverse = np.einsum("ijn,jn->ni", S.left_matrix(qb.T, inverse=True), qq.T)
    assert np.allclose(canonical_sign(inverse), canonical_sign(relative.as_quat()), atol=1e-15)


def test_components_first_frechet_mean_is_the_written_out_gauss_newton():
    """Weighted means of 5 points in 40 batches (spread, and around half a turn) against the
    per-batch Gauss-Newton of benchmarks/reference_pose.py on scipy rotations."""
    from benchmarks.reference_pose import frechet

    rng = np.random.default_rng(8)
    centre = Rotation.from_rotvec(np.r_[[[0.0, 0.0, np.pi - 1e-4]] * 20, rng.normal(size=(20, 3))])
    points = [centre * Rotation.from_rotvec(0.4 * rng.normal(size=(40, 3))) for _ in range(5)]
    q = np.stack([p.as_quat() for p in points]) * rng.choice([-1.0, 1.0], size=(5, 40, 1))
    w = rng.uniform(0.01, 1.0, size=(5, 40))
    w /= w.sum(axis=0)
    mean = S.frechet_mean(np.moveaxis(q, -1, 0), w).T
    for b in range(40):
        rots = Rotation.from_quat(q[:, b])
        ref = frechet(rots, w[:, b], rots[int(np.argmax(w[:, b]))]).as_quat()
        assert geodesic_angle(mean[b], ref) < 1e-12


def _scipy_polar_quaternions(A):
    """The polar factors' quaternions by an SVD and scipy, ``w >= 0`` (scipy's canonical)."""
    U, _, Vt = np.linalg.svd(A)
    q = Rotation.from_matrix((U @ Vt).reshape(-1, 3, 3)).as_quat()
    order = q[:, [3, 0, 1, 2]]
    first = order[np.arange(len(q)), np.argmax(order != 0, axis=1)]
    return (q * np.where(first < 0, -1.0, 1.0)[:, None]).reshape(A.shape[:-2] + (4,))


def test_polar_rotation_of_rotations_and_nearly_orthonormal_matrices_is_the_svds():
    """Rotations (random, near and at half turns, w exactly 0), the same perturbed by up to 1e-9
    (one Newton-Schulz step, no SVD), and a batch with one scaled matrix (the SVD for all):
    the quaternions of the SVD's polar factors by scipy, to 1e-14."""
    rng = np.random.default_rng(21)
    half = np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])
    near = Rotation.from_rotvec((np.pi - 1e-7) * np.eye(3)).as_matrix()
    R = np.concatenate([Rotation.random(40, random_state=rng).as_matrix(), half, near])
    for A in (R, R + 1e-9 * rng.normal(size=R.shape)):
        q = polar_rotation(A)
        assert np.abs(q - _scipy_polar_quaternions(A)).max() < 1e-14
    assert np.array_equal(polar_rotation(np.stack(half)), np.eye(4)[:3])  # x, y or z = 1
    scaled = R.copy()
    scaled[3] *= [1.0, 2.0, 0.5]
    assert np.abs(polar_rotation(scaled) - _scipy_polar_quaternions(scaled)).max() < 1e-14
    with pytest.raises(ValueError, match="positive determinant"):
        polar_rotation(np.diag([1.0, 1.0, -1.0]))  # orthonormal, but a reflection


def test_continuous_sign_is_the_written_out_sequence():
    """Along any axis: the first element with w >= 0 (w == 0: the first non-zero of x, y, z
    positive), each later one on its predecessor's side; a written-out loop."""
    rng = np.random.default_rng(22)
    q = rng.normal(size=(3, 7, 2, 4))
    q[0, 0, 0, 3] = 0.0  # w == 0 starts a sequence along axes 1 and 0
    q[1, 0, 1] = [0.0, -0.6, 0.0, 0.0]
    for axis in (0, 1, -2):
        seq = np.moveaxis(q, axis, 0)
        expected = seq.copy()
        for index in np.ndindex(seq.shape[1:-1]):
            prev = None
            for t in range(seq.shape[0]):
                x = seq[(t,) + index]
                if prev is None:
                    lead = x[3] if x[3] != 0 else next((v for v in x[:3] if v != 0), 0.0)
                    sign = -1.0 if lead < 0 else 1.0
                else:
                    sign = -1.0 if np.dot(x, prev) < 0 else 1.0
                expected[(t,) + index] = prev = sign * x
        assert np.array_equal(continuous_sign(q, axis=axis), np.moveaxis(expected, 0, axis))
    assert continuous_sign(np.empty((0, 4)), axis=0).shape == (0, 4)
