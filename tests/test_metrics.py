"""Trajectory metrics: reproduction errors and the paper's Table II figures."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from sklearn_tpgmr.datasets import make_pick, make_reaching
from sklearn_tpgmr.frames import from_pose, to_local
from sklearn_tpgmr.manifold import geodesic_angle
from sklearn_tpgmr.metrics import (
    ConstraintBoxes,
    constraint_boxes,
    constraint_error,
    critical_point_errors,
    critical_points,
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


# -- critical points of pose trajectories ---------------------------------------------------------
def _reference_points(Y, pos_cols, quat_of, threshold=0.5):
    """Grab and place written out per trajectory and per step: the first upward crossing of the
    hand, the first downward one after it; positions linear, orientations by scipy's Slerp."""
    out = []
    for y in Y:
        h = y[:, -1]
        points = [(y[0, pos_cols], quat_of(y[:1])[0])]
        start = 0
        for up in (True, False):
            j = next(
                (
                    k
                    for k in range(start, len(h) - 1)
                    if ((h[k] <= threshold < h[k + 1]) if up else (h[k] > threshold >= h[k + 1]))
                ),
                None,
            )
            if j is None:
                points.append((np.full(3, np.nan), np.full(4, np.nan)))
                break
            f = (threshold - h[j]) / (h[j + 1] - h[j])
            p = y[j, pos_cols] + f * (y[j + 1, pos_cols] - y[j, pos_cols])
            q = Slerp([0.0, 1.0], Rotation.from_quat(quat_of(y[j : j + 2])))(f).as_quat()
            points.append((p, q))
            start = j + 1
        points += [(np.full(3, np.nan), np.full(4, np.nan))] * (3 - len(points))
        out.append(points)
    return out


def _pick_states():
    pick = make_pick(n_demos=5, n_steps=60, place=True, random_state=3)
    return pick, pick.X


def test_critical_points_of_quaternion_states_match_a_per_step_reference():
    pick, X = _pick_states()
    points = critical_points(X)
    assert points.orientation.shape == (5, 3, 4) and np.all(points.found)
    reference = _reference_points(X, slice(0, 3), lambda y: y[:, 3:7])
    for m, ref in enumerate(reference):
        for k, (p, q) in enumerate(ref):
            np.testing.assert_allclose(points.position[m, k], p, atol=1e-12)
            angle = Rotation.from_quat(q).inv() * Rotation.from_quat(points.orientation[m, k])
            assert angle.magnitude() < 1e-9
    assert np.all(points.orientation[..., 3] >= 0)  # one representative per orientation
    # At the grab the gripper holds the object from the demonstrated offset (noise aside).
    grab = Rotation.from_quat(points.orientation[:, 1])
    offset = (grab.inv() * Rotation.from_quat(pick.grasp_quat)).magnitude()
    assert np.degrees(offset).max() < 2.0


def test_critical_points_are_the_same_for_q_and_minus_q_states_and_poses():
    _, X = _pick_states()
    points = critical_points(X)
    flipped = X.copy()
    signs = np.where(rng.random(X.shape[:2]) < 0.5, -1.0, 1.0)
    flipped[..., 3:7] *= signs[..., None]
    same = critical_points(flipped)
    np.testing.assert_allclose(same.position, points.position, atol=1e-12)
    np.testing.assert_allclose(same.orientation, points.orientation, atol=1e-12)
    # The same trajectories as rotation-vector states and as poses (a time column first).
    rotvec = Rotation.from_quat(X[..., 3:7].reshape(-1, 4)).as_rotvec().reshape(X.shape[:2] + (3,))
    states = np.concatenate([X[..., :3], rotvec, X[..., 7:]], axis=-1)
    time = np.broadcast_to(np.linspace(0.0, 2.0, X.shape[1])[None, :, None], X.shape[:2] + (1,))
    for other in (critical_points(states), critical_points(np.concatenate([time, X], -1))):
        np.testing.assert_allclose(other.position, points.position, atol=1e-12)
        np.testing.assert_allclose(other.index, points.index)
        np.testing.assert_allclose(
            geodesic_angle(other.orientation, points.orientation), 0.0, atol=1e-7
        )


def test_critical_points_across_180_degrees_have_no_wrap():
    # 179° then 181° about z (scipy's rotation vector wraps to -179°): half-way is 180°, not 0°.
    rot = Rotation.from_euler("z", [[179.0], [181.0]], degrees=True)
    states = np.zeros((2, 8))
    states[:, 3:7] = rot.as_quat()
    states[:, 7] = [0.0, 1.0]
    rotvec = np.concatenate([states[:, :3], rot.as_rotvec(), states[:, 7:]], axis=-1)
    assert rotvec[0, 5] * rotvec[1, 5] < 0  # the wrap is in the rotation vectors
    for got in (critical_points(states), critical_points(rotvec, state="rotvec")):
        grab = Rotation.from_quat(got.orientation[1])
        target = Rotation.from_euler("z", 180.0, degrees=True)
        assert (grab.inv() * target).magnitude() < 1e-12


def test_critical_point_errors_against_scipy_and_written_out_distances():
    _, X = _pick_states()
    turn = Rotation.from_rotvec(
        rng.normal(scale=0.3, size=(5, 1, 3)).repeat(X.shape[1], 1).reshape(-1, 3)
    )
    moved = X.copy()
    moved[..., :3] += rng.normal(scale=0.02, size=(5, 1, 3))
    moved[..., 3:7] = (
        -(Rotation.from_quat(X[..., 3:7].reshape(-1, 4)) * turn).as_quat().reshape(5, -1, 4)
    )  # the other sign as well
    err = critical_point_errors(X, moved)
    deg = critical_point_errors(X, moved, degrees=True)
    a, b = critical_points(X), critical_points(moved)
    for m in range(5):
        for k in range(3):
            d = np.sqrt(sum((b.position[m, k, i] - a.position[m, k, i]) ** 2 for i in range(3)))
            assert err.position[m, k] == pytest.approx(d, rel=1e-12)
            ra, rb = (
                Rotation.from_quat(a.orientation[m, k]),
                Rotation.from_quat(b.orientation[m, k]),
            )
            assert err.orientation[m, k] == pytest.approx((ra.inv() * rb).magnitude(), abs=1e-9)
    np.testing.assert_allclose(deg.orientation, np.degrees(err.orientation))
    assert err.orientation.max() > 0.1  # turned, so the test can fail
    # One reference against many: broadcast; a point missing from either is NaN.
    open_hand = moved.copy()
    open_hand[1, :, -1] = 0.0
    some = critical_point_errors(X[:1], open_hand)
    assert some.position.shape == (5, 3) and some.found[1].tolist() == [True, False, False]
    assert np.isnan(some.orientation[1, 1:]).all() and not np.isnan(some.orientation[0]).any()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda X: critical_points(X[..., :7]), r"trajectories of 7 columns are ambiguous"),
        (lambda X: critical_points(X[..., :7], state="quaternion"), r"state='quaternion'"),
        (lambda X: critical_points(X, state="rotvec"), r"\(state='rotvec'\)"),
        (lambda X: critical_points(X, state="euler"), r"state must be None"),
        (lambda X: critical_points(X[..., :6]), r"trajectories must be"),
        (lambda X: critical_points(2 * X), r"columns 3-6 are not unit quaternions"),
        (
            # a pose without its hand column: 8 columns, but not a quaternion state
            lambda X: critical_points(
                np.concatenate([np.ones(X.shape[:2] + (1,)), X[..., :7]], -1)
            ),
            r"read as quaternion states.*Pass state=",
        ),
        (lambda X: critical_points(np.where(X > 0.9, np.nan, X)), "trajectories must be finite"),
        (lambda X: critical_point_errors(X, X[..., :6]), "y_pred must be"),
        (lambda X: critical_point_errors(X[:2], X[:3]), "leading shapes broadcast"),
    ],
)
def test_critical_points_refuse_a_wrong_or_ambiguous_layout(call, match):
    _, X = _pick_states()
    with pytest.raises(ValueError, match=match):
        call(X)
    # [x, y, z, qx, qy, qz, qw]: read as a rotation-vector state only when declared so
    assert critical_points(X[..., :7], state="rotvec").position.shape == (5, 3, 3)


# -- the Euclidean figures and the constraint boxes of pose trajectories -------------------------
def _flip_signs(X, columns=slice(3, 7)):
    flipped = X.copy()
    flipped[..., columns] *= np.where(rng.random(X.shape[:-1]) < 0.5, -1.0, 1.0)[..., None]
    return flipped


def test_euclidean_figures_of_poses_leave_the_quaternion_out():
    pick = make_pick(n_demos=4, n_steps=40, random_state=1)
    X = pick.X
    Y = _flip_signs(make_pick(n_demos=4, n_steps=40, random_state=2).X)
    keep = [0, 1, 2, 7]  # positions and hand, written out
    step = np.sqrt(((X[..., keep] - Y[..., keep]) ** 2).sum(-1))
    np.testing.assert_allclose(
        trajectory_rmse(X, Y, orientation=3, per_trajectory=True), np.sqrt((step**2).mean(1))
    )
    np.testing.assert_allclose(
        mean_euclidean_error(X, Y, orientation=[3, 4, 5, 6], per_trajectory=True), step.mean(1)
    )
    np.testing.assert_allclose(
        end_point_error(X, Y, orientation=3, per_trajectory=True), step[:, [0, -1]]
    )
    np.testing.assert_allclose(
        path_length(Y, orientation=3, per_trajectory=True),
        np.sqrt((np.diff(Y[..., keep], axis=1) ** 2).sum(-1)).sum(1),
    )
    # Without orientation the quaternion's components (and their signs) enter the distance.
    assert trajectory_rmse(X, _flip_signs(X)) > 0.1
    assert trajectory_rmse(X, _flip_signs(X), orientation=3) == 0.0


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda X: trajectory_rmse(X, X, orientation=5), "orientation must name four consecutive"),
        (lambda X: path_length(X, orientation=1.5), "orientation must be None, an int"),
        (lambda X: mean_euclidean_error(2 * X, X, orientation=3), "columns of y_true must hold"),
        (lambda X: end_point_error(X, X[..., [0, 1, 2, 7, 3, 4, 5, 6]], orientation=3), "y_pred"),
        (lambda X: constraint_boxes(X, np.eye(9) + 0 * X[:, :2, :1, None], orientation=0), "X"),
    ],
)
def test_pose_figures_refuse_a_wrong_orientation_layout(call, match):
    X = make_pick(n_demos=3, n_steps=30, random_state=0).X
    with pytest.raises((ValueError, TypeError), match=match):
        call(X)


def test_pose_constraint_boxes_bound_local_orientations_by_angle():
    pick = make_pick(n_demos=6, n_steps=60, random_state=4)
    X, F = pick.X, pick.frames
    boxes = constraint_boxes(X, F, n_points=5, orientation=3)
    assert boxes.lower.shape == (2, 4) and boxes.orientation == (3, 4, 5, 6)

    # The local orientations written out with scipy: the frame's rotation inverted, applied.
    def local(m, j, steps):
        return Rotation.from_matrix(F[m, j, :3, :3]).inv() * Rotation.from_quat(X[m, steps, 3:7])

    heads = Rotation.concatenate([local(m, 0, slice(0, 5)) for m in range(6)])
    tails = Rotation.concatenate([local(m, 1, slice(-5, None)) for m in range(6)])
    for k, ends in enumerate((heads, tails)):
        center = Rotation.from_quat(boxes.orientation_center[k])
        assert (center.inv() * ends).magnitude().max() == pytest.approx(
            boxes.max_angle[k], abs=1e-9
        )
        np.testing.assert_allclose((center.inv() * ends).as_rotvec().mean(0), 0.0, atol=1e-9)
    # The grasp is fixed relative to the object: the end box's angle is the noise's, small.
    assert np.degrees(boxes.max_angle[1]) < 3.0
    err = constraint_error(boxes, X, F, per_box=True, per_trajectory=True)
    # Signs and a rigid motion of the whole world (demos and frames) change no count.
    move = from_pose(
        [0.3, -0.2, 0.1], Rotation.from_rotvec([0.4, -1.0, 2.5]).as_matrix(), n_extra_dims=5
    )
    turn = Rotation.from_matrix(move[:3, :3])
    moved = X.copy()
    moved[..., :3] = X[..., :3] @ move[:3, :3].T + move[:3, 8]
    moved[..., 3:7] = (
        (turn * Rotation.from_quat(X[..., 3:7].reshape(-1, 4))).as_quat().reshape(6, -1, 4)
    )
    for y, frames in ((_flip_signs(X), F), (moved, move @ F)):
        np.testing.assert_array_equal(
            constraint_error(boxes, y, frames, per_box=True, per_trajectory=True), err
        )
    # The right positions with the gripper turned 10° about its axis at the end: out of the box.
    twisted = X.copy()
    twist = Rotation.from_rotvec([0.0, 0.0, np.radians(10.0)])
    turned = Rotation.from_quat(X[:, -8:, 3:7].reshape(-1, 4)) * twist
    twisted[:, -8:, 3:7] = turned.as_quat().reshape(6, 8, 4)
    got = constraint_error(boxes, twisted, F, per_box=True, per_trajectory=True)
    np.testing.assert_array_equal(got[:, 0], err[:, 0])
    # Written out: a Euclidean box over the other columns, and scipy's angles in the goal frame.
    cols = [0, 1, 2, 7]
    flat = constraint_boxes(X[..., cols], F[..., cols + [8], :][..., cols + [8]], n_points=5)
    np.testing.assert_allclose(flat.lower, boxes.lower)
    np.testing.assert_allclose(flat.upper, boxes.upper)
    local = to_local(twisted[..., cols], F[..., cols + [8], :][..., cols + [8]])[:, :, 1]
    in_box = np.all((local >= flat.lower[1] - 1e-9) & (local <= flat.upper[1] + 1e-9), axis=-1)
    center = Rotation.from_quat(boxes.orientation_center[1])
    for m in range(6):
        q = Rotation.from_matrix(F[m, 1, :3, :3]).inv() * Rotation.from_quat(twisted[m, :, 3:7])
        near = (center.inv() * q).magnitude() <= boxes.max_angle[1] + 1e-9
        assert got[m, 1] == abs(np.count_nonzero(in_box[m] & near) - 5)
        assert in_box[m, -5:].all() and not near[-5:].any()  # in its volume, turned out of it
    wider = constraint_boxes(X, F, n_points=5, orientation=3, angle_margin=np.radians(15.0))
    np.testing.assert_allclose(wider.max_angle, boxes.max_angle + np.radians(15.0))
    np.testing.assert_array_equal(  # 10° inside the 15° margin: counted again
        constraint_error(wider, twisted, F, per_box=True, per_trajectory=True),
        constraint_error(wider, X, F, per_box=True, per_trajectory=True),
    )
    with pytest.raises(ValueError, match="boxes have 8"):
        constraint_error(boxes, X[..., :7], F[..., :8, :8])
