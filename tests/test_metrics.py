"""Trajectory metrics: reproduction errors and the paper's Table II figures."""

import numpy as np
import pytest

from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.frames import from_pose, to_local
from sklearn_tpgmr.metrics import (
    ConstraintBoxes,
    constraint_boxes,
    constraint_error,
    end_point_error,
    mean_euclidean_error,
    path_length,
    trajectory_rmse,
)

rng = np.random.default_rng(0)


def test_rmse_and_mean_euclidean_error_differ_as_defined():
    y = rng.normal(size=(3, 50, 2))
    e = rng.normal(size=(3, 50, 2))
    step = np.linalg.norm(e, axis=-1)
    np.testing.assert_allclose(
        trajectory_rmse(y, y + e, per_trajectory=True), np.sqrt((step**2).mean(1))
    )
    np.testing.assert_allclose(mean_euclidean_error(y, y + e, per_trajectory=True), step.mean(1))
    assert trajectory_rmse(y, y + e) > mean_euclidean_error(y, y + e)  # Jensen


def test_end_point_error_from_demos_and_from_targets():
    y = rng.normal(size=(4, 30, 2))
    shift = np.array([0.3, 0.4])
    per = end_point_error(y, y + shift, per_trajectory=True)
    np.testing.assert_allclose(per, 0.5)
    targets = y[:, [0, -1]]
    np.testing.assert_allclose(end_point_error(targets, y + shift, per_trajectory=True), per)
    moved = y.copy()
    moved[:, -1] += [0.0, 2.0]
    np.testing.assert_allclose(end_point_error(y, moved, per_trajectory=True)[:, 1], 2.0)
    assert end_point_error(y, moved) == pytest.approx(1.0)


def test_path_length_of_known_shapes():
    t = np.linspace(0, 2 * np.pi, 2001)
    circle = np.stack([np.cos(t), np.sin(t)], -1)[None]
    assert path_length(circle) == pytest.approx(2 * np.pi, rel=1e-6)
    line = np.linspace([0.0, 0.0, 0.0], [1.0, 2.0, 2.0], 7)[None]
    np.testing.assert_allclose(
        path_length(np.concatenate([line, 2 * line]), per_trajectory=True), [3, 6]
    )


def test_constraint_boxes_hold_the_demo_ends_in_local_coordinates():
    data = make_reaching(n_demos=5, random_state=0)
    boxes = constraint_boxes(data.X, data.frames, n_points=10)
    assert boxes.frame_indices == (0, 1)
    # Rigid motion of a whole situation (demo and frames together) leaves its count unchanged.
    move = from_pose([3.0, -2.0], 1.1)
    X_moved = data.X @ move[:2, :2].T + move[:2, 2]
    err = constraint_error(boxes, data.X, data.frames, per_box=True, per_trajectory=True)
    err_moved = constraint_error(
        boxes, X_moved, move @ data.frames, per_box=True, per_trajectory=True
    )
    np.testing.assert_array_equal(err, err_moved)
    # The boxes are the tight bounds of the demonstrations' first / last 10 local points.
    local = to_local(data.X, data.frames)
    heads, tails = local[:, :10, 0].reshape(-1, 2), local[:, -10:, 1].reshape(-1, 2)
    np.testing.assert_allclose(boxes.lower, [heads.min(0), tails.min(0)])
    np.testing.assert_allclose(boxes.upper, [heads.max(0), tails.max(0)])


def test_constraint_error_penalises_missing_and_lingering():
    demo = np.linspace([0.0, 0.0], [9.0, 0.0], 10)[None]
    frames = np.stack([from_pose([0.0, 0.0]), from_pose([9.0, 0.0])])[None]
    boxes = constraint_boxes(demo, frames, n_points=3)
    np.testing.assert_allclose(boxes.upper[0], [2.0, 0.0])
    assert constraint_error(boxes, demo, frames) == 0
    # Shifted sideways: no point in either box.
    assert constraint_error(boxes, demo + [0.0, 0.1], frames) == 6
    # Stuck at the start for all 10 steps: 10 points in the start box, 0 in the goal box.
    stuck = np.zeros_like(demo)
    np.testing.assert_array_equal(
        constraint_error(boxes, stuck, frames, per_box=True, per_trajectory=True), [[7, 3]]
    )
    np.testing.assert_allclose(constraint_error(boxes, stuck, frames, per_box=True), [7, 3])


def test_constraint_boxes_margin_and_frame_indices():
    data = make_reaching(random_state=1)
    tight = constraint_boxes(data.X, data.frames)
    loose = constraint_boxes(data.X, data.frames, margin=0.05)
    np.testing.assert_allclose(loose.lower, tight.lower - 0.05)
    np.testing.assert_allclose(loose.upper, tight.upper + 0.05)
    swapped = constraint_boxes(data.X, data.frames[:, ::-1], frame_indices=(1, 0))
    np.testing.assert_allclose(swapped.lower, tight.lower)


def test_constraint_error_works_on_a_batched_grid():
    data = make_reaching(random_state=2)
    boxes = constraint_boxes(data.X, data.frames)
    frames = np.repeat(data.frames[:1], 6, axis=0)
    y = np.repeat(data.X[:1], 6, axis=0) + np.linspace(0, 1, 6)[:, None, None]
    err = constraint_error(boxes, y, frames, per_trajectory=True)
    assert err.shape == (6,) and err.dtype.kind == "i"
    assert err[-1] == 20  # shifted by (1, 1): nothing in either box
    np.testing.assert_array_equal(
        err[0], constraint_error(boxes, data.X[:1], data.frames[:1], per_trajectory=True)[0]
    )


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: end_point_error(np.zeros((2, 5, 2)), np.zeros((3, 5, 2))), "same numbers"),
        (lambda: end_point_error(np.zeros((2, 5)), np.zeros((2, 5, 2))), "y_true"),
        (lambda: path_length(np.full((1, 3, 2), np.nan)), "finite"),
        (
            lambda: constraint_boxes(np.zeros((2, 5, 2)), np.broadcast_to(np.eye(3), (2, 2, 3, 3))),
            "n_points",
        ),
        (lambda: constraint_boxes(np.zeros((2, 20, 2)), np.zeros((2, 2, 3, 3))), "last row"),
        (
            lambda: constraint_boxes(
                np.zeros((2, 20, 2)), np.broadcast_to(np.eye(3), (2, 2, 3, 3)), frame_indices=(0, 2)
            ),
            "out of range",
        ),
        (
            lambda: constraint_boxes(np.zeros((2, 20, 2)), np.zeros((2, 2, 4, 4))),
            "frames must have shape",
        ),
        (lambda: constraint_error("boxes", np.zeros((1, 5, 2)), np.zeros((1, 2, 3, 3))), "boxes"),
        (
            lambda: constraint_boxes(
                np.zeros((2, 20, 2)), np.broadcast_to(np.eye(3), (2, 2, 3, 3)), margin=np.inf
            ),
            "margin",
        ),
    ],
)
def test_bad_input_is_rejected_by_name(call, match):
    with pytest.raises((ValueError, TypeError), match=match):
        call()


def test_constraint_error_checks_features_and_frames():
    boxes = ConstraintBoxes(np.zeros((2, 2)), np.ones((2, 2)), (0, 1), 10)
    with pytest.raises(ValueError, match="features"):
        constraint_error(boxes, np.zeros((1, 20, 3)), np.zeros((1, 2, 4, 4)))
    with pytest.raises(ValueError, match="do not match"):
        constraint_error(boxes, np.zeros((1, 20, 2)), np.broadcast_to(np.eye(3), (2, 2, 3, 3)))
