"""Task frames: building, inverting, and moving demonstrations between frames."""

import numpy as np
import pytest
from conftest import random_frames
from numpy.testing import assert_allclose, assert_array_equal
from scipy.spatial.transform import Rotation

from sklearn_tpgmr.frames import (
    from_affine,
    from_pose,
    invert,
    planar_rotation,
    split,
    to_global,
    to_local,
)


@pytest.fixture
def rng():
    return np.random.default_rng(1)


def test_from_affine_layout_and_split_round_trip(rng):
    A = rng.standard_normal((4, 2, 3, 3))
    b = rng.standard_normal((4, 2, 3))
    F = from_affine(A, b)
    assert F.shape == (4, 2, 4, 4)
    assert_array_equal(F[..., 3, :], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (4, 2, 4)))
    A2, b2 = split(F)
    assert_array_equal(A2, A)
    assert_array_equal(b2, b)


def test_from_affine_broadcasts_a_shared_orientation():
    F = from_affine(np.eye(2), np.array([[1.0, 2.0], [3.0, 4.0]]))
    assert F.shape == (2, 3, 3)
    assert_array_equal(F[:, :2, 2], [[1.0, 2.0], [3.0, 4.0]])


@pytest.mark.parametrize(
    "A, b, match",
    [(np.eye(2), np.zeros(3), "b must have shape"), (np.ones((2, 3)), np.zeros(2), "A must")],
)
def test_from_affine_rejects_mismatched_shapes(A, b, match):
    with pytest.raises(ValueError, match=match):
        from_affine(A, b)


def test_planar_rotation_is_a_proper_rotation(rng):
    angle = rng.uniform(-np.pi, np.pi, 5)
    R = planar_rotation(angle)
    assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(2), R.shape), atol=1e-15)
    assert_allclose(np.linalg.det(R), 1.0, rtol=1e-14)
    # Rotating the x-axis by the angle gives (cos, sin).
    assert_allclose(R[:, :, 0], np.stack([np.cos(angle), np.sin(angle)], -1), rtol=1e-14)


def test_from_pose_planar_angle_equals_the_matrix(rng):
    angle, position = rng.uniform(-np.pi, np.pi, 3), rng.standard_normal((3, 2))
    assert_array_equal(from_pose(position, angle), from_pose(position, planar_rotation(angle)))
    assert_array_equal(from_pose(position, angle)[:, :2, :2], planar_rotation(angle))


def test_from_pose_with_scipy_rotation(rng):
    rotation = Rotation.random(4, random_state=0)
    position = rng.standard_normal((4, 3))
    F = from_pose(position, rotation)
    assert F.shape == (4, 4, 4)
    assert_array_equal(F[:, :3, :3], rotation.as_matrix())
    assert_array_equal(F[:, :3, 3], position)
    # The frame maps local points as the rotation does, then moves them.
    x = rng.standard_normal(3)
    assert_allclose(
        to_global(np.tile(x, (4, 1, 1, 1)), F[:, None])[:, 0, 0],
        rotation.apply(x) + position,
        rtol=1e-12,
    )


def test_from_pose_single_rotation_broadcasts_over_positions(rng):
    F = from_pose(rng.standard_normal((5, 3)), Rotation.from_euler("z", 30, degrees=True))
    assert F.shape == (5, 4, 4)
    assert_allclose(
        F[:, :3, :3],
        np.broadcast_to(Rotation.from_euler("z", 30, degrees=True).as_matrix(), (5, 3, 3)),
    )


def test_from_pose_extra_dimensions_are_left_unchanged(rng):
    rotation = Rotation.random(random_state=2)
    F = from_pose([0.5, 0.2, 0.1], rotation, n_extra_dims=4)
    assert F.shape == (8, 8)
    assert_array_equal(F[3:7, 3:7], np.eye(4))
    assert_array_equal(F[3:7, :3], 0.0)
    assert_array_equal(F[:3, 3:7], 0.0)
    assert_array_equal(F[3:7, 7], 0.0)
    x = np.concatenate([rng.standard_normal(3), [0.1, -0.2, 0.3, 1.0]])  # hand signal last
    y = to_global(x[None, None, None], F[None, None])[0, 0, 0]
    assert_array_equal(y[3:], x[3:])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"position": [0.0, 0.0], "rotation": Rotation.identity()}, "needs 3-D positions"),
        ({"position": [0.0, 0.0, 0.0], "rotation": np.eye(2)}, r"shape \(\.\.\., 3, 3\)"),
        ({"position": 1.0}, "position must have shape"),
        ({"position": [0.0, 0.0], "n_extra_dims": -1}, "n_extra_dims"),
    ],
)
def test_from_pose_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        from_pose(**kwargs)


@pytest.mark.parametrize("d", [2, 3, 5])
def test_invert_round_trips(rng, d):
    F = random_frames(rng, (3, 2), d)
    eye = np.broadcast_to(np.eye(d + 1), F.shape)
    assert_allclose(invert(F) @ F, eye, atol=1e-12)
    assert_allclose(F @ invert(F), eye, atol=1e-12)
    assert_allclose(invert(invert(F)), F, atol=1e-12)


@pytest.mark.parametrize("d", [2, 3])
def test_to_local_is_the_inverse_transform(rng, d):
    F = random_frames(rng, (4, 2), d)
    X = rng.standard_normal((4, 6, d))
    local = to_local(X, F)
    assert local.shape == (4, 6, 2, d)
    # Direct formula, one point at a time: A^-1 (x - b), and the homogeneous product.
    A, b = split(F)
    for m in range(4):
        for j in range(2):
            expected = (np.linalg.inv(A[m, j]) @ (X[m].T - b[m, j][:, None])).T
            assert_allclose(local[m, :, j], expected, rtol=1e-10, atol=1e-12)
            homogeneous = (invert(F[m, j]) @ np.vstack([X[m].T, np.ones(6)]))[:d].T
            assert_allclose(local[m, :, j], homogeneous, rtol=1e-10, atol=1e-12)


def test_to_global_of_to_local_gives_the_demonstrations_back(rng):
    F = random_frames(rng, (3, 2), 2)
    X = rng.standard_normal((3, 10, 2))
    back = to_global(to_local(X, F), F)
    assert_allclose(back, np.broadcast_to(X[:, :, None], back.shape), atol=1e-12)


def test_time_varying_frames_round_trip_and_act_per_step(rng):
    F = random_frames(rng, (2, 7, 3), 2)  # (n_demos, n_steps, n_frames, 3, 3)
    X = rng.standard_normal((2, 7, 2))
    local = to_local(X, F)
    assert local.shape == (2, 7, 3, 2)
    assert_allclose(to_global(local, F), np.broadcast_to(X[:, :, None], local.shape), atol=1e-12)
    # Step n uses the frames of step n only.
    assert_allclose(local[:, 4], to_local(X[:, 4:5], F[:, 4])[:, 0], rtol=1e-12)
    assert invert(F).shape == F.shape


def test_time_varying_frames_with_a_single_step_broadcast(rng):
    F = random_frames(rng, (2, 3), 2)
    X = rng.standard_normal((2, 5, 2))
    assert_array_equal(to_local(X, F[:, None]), to_local(X, F))


def test_time_varying_frames_must_match_the_steps(rng):
    F = random_frames(rng, (2, 4, 2), 2)
    with pytest.raises(ValueError, match="time-varying frames must have 5 steps"):
        to_local(rng.standard_normal((2, 5, 2)), F)
