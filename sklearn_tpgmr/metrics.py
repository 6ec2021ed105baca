"""Trajectory metrics over arrays of shape ``(n_trajectories, n_steps, n_features)``.

Arguments follow scikit-learn's order, ``(y_true, y_pred)``; each metric is the mean over
trajectories of that trajectory's figure, or with ``per_trajectory=True`` the figures themselves.

- Reproduction errors against a reference trajectory: :func:`trajectory_rmse`,
  :func:`mean_euclidean_error` (the paper's Table I figure).
- Figures of a generated trajectory alone, for situations without a reference (the paper's
  extrapolation grid, Table II): :func:`end_point_error`, :func:`path_length`, and the constraint
  error of :func:`constraint_error` with boxes from :func:`constraint_boxes`.
- The task's own events in a pick-and-place trajectory: :func:`critical_points` (start, grab,
  place, with the position and orientation there; the horticulture experiment's figure) and
  :func:`critical_point_errors` (distances and geodesic angles between two sets of them).
- Poses (positions and unit quaternions, see ``orientation`` of the estimators): the geodesic
  :func:`orientation_error` (radians or degrees) and the :func:`position_rmse` of the position
  columns alone, so that metres are never added to radians. The figures above take the same
  ``orientation`` parameter as the estimators: their distances then leave the quaternion columns
  out, and the constraint boxes bound the local orientations by a geodesic angle.
"""

import numbers
from dataclasses import dataclass

import numpy as np

from ._critical_points import critical_point_errors, critical_points
from ._validation import _as_float_array, check_frames
from .frames import to_local

__all__ = [
    "trajectory_rmse",
    "mean_euclidean_error",
    "end_point_error",
    "path_length",
    "ConstraintBoxes",
    "constraint_boxes",
    "constraint_error",
    "critical_points",
    "critical_point_errors",
    "orientation_error",
    "position_rmse",
]


def _check_pair(y_true, y_pred):
    y_true = _as_float_array(y_true, "y_true")
    y_pred = _as_float_array(y_pred, "y_pred")
    if y_true.ndim != 3:
        raise ValueError(
            "y_true must have shape (n_trajectories, n_steps, n_features); found shape "
            f"{y_true.shape}."
        )
    if y_true.shape != y_pred.shape:
        raise ValueError(
            f"y_true and y_pred must have the same shape; found {y_true.shape} and {y_pred.shape}."
        )
    for name, y in (("y_true", y_true), ("y_pred", y_pred)):
        if not np.all(np.isfinite(y)):
            raise ValueError(f"{name} must be finite; found NaN or inf.")
    return y_true, y_pred


def _pose_split(y, orientation, name):
    """The Euclidean columns of trajectories and their unit quaternions (None without
    ``orientation``), the layout and the quaternions checked, errors naming the argument."""
    if orientation is None:
        return y, None
    from ._pose_em import check_pose_layout, check_unit_quaternions  # _pose_em imports metrics

    layout = check_pose_layout(orientation, y.shape[-1])
    return y[..., layout.eucl], check_unit_quaternions(y[..., layout.quat], name)


def _step_errors(y_true, y_pred, orientation=None):
    """Euclidean error of every step, ``(n_trajectories, n_steps)``."""
    y_true, y_pred = _check_pair(y_true, y_pred)
    y_true = _pose_split(y_true, orientation, "y_true")[0]
    y_pred = _pose_split(y_pred, orientation, "y_pred")[0]
    return np.linalg.norm(y_true - y_pred, axis=-1)


def trajectory_rmse(y_true, y_pred, *, per_trajectory=False, orientation=None):
    """Root mean squared Euclidean error over steps, averaged over trajectories.

    ``sqrt(mean_n ||y_true[m, n] - y_pred[m, n]||^2)`` for each trajectory ``m``.

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_trajectories, n_steps, n_features)
    per_trajectory : bool, default=False
        Return one figure per trajectory instead of their mean.
    orientation : int, sequence of 4 int or None, default=None
        The quaternion columns of pose trajectories, as the estimators' ``orientation``: left
        out of the distances; :func:`orientation_error` measures the orientations.

    Returns
    -------
    rmse : float or ndarray of shape (n_trajectories,)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.metrics import trajectory_rmse
    >>> y = np.zeros((1, 2, 2))
    >>> trajectory_rmse(y, y + [[[3.0, 4.0], [0.0, 0.0]]])
    3.5355...
    """
    err = np.sqrt(np.mean(_step_errors(y_true, y_pred, orientation) ** 2, axis=1))
    return err if per_trajectory else float(np.mean(err))


def mean_euclidean_error(y_true, y_pred, *, per_trajectory=False, orientation=None):
    """Mean over steps of the Euclidean error, averaged over trajectories.

    This is the figure the paper's Table I prints under the caption "RMSE" (see the user guide's
    page on departures from the paper).

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_trajectories, n_steps, n_features)
    per_trajectory : bool, default=False
        Return one figure per trajectory instead of their mean.
    orientation : int, sequence of 4 int or None, default=None
        The quaternion columns of pose trajectories, as the estimators' ``orientation``: left
        out of the distances; :func:`orientation_error` measures the orientations.

    Returns
    -------
    error : float or ndarray of shape (n_trajectories,)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.metrics import mean_euclidean_error
    >>> y = np.zeros((1, 2, 2))
    >>> mean_euclidean_error(y, y + [[[3.0, 4.0], [0.0, 0.0]]])
    2.5
    """
    err = np.mean(_step_errors(y_true, y_pred, orientation), axis=1)
    return err if per_trajectory else float(np.mean(err))


# Relative slack of the box faces (round-off of to_local), far below any physical tolerance.
_BOX_SLACK = 1e-9


def _check_trajectories(y, name, *, min_steps=1):
    y = _as_float_array(y, name)
    if y.ndim != 3 or y.shape[1] < min_steps:
        raise ValueError(
            f"{name} must have shape (n_trajectories, n_steps, n_features) with n_steps >= "
            f"{min_steps}; found shape {y.shape}."
        )
    if not np.all(np.isfinite(y)):
        raise ValueError(f"{name} must be finite; found NaN or inf.")
    return y


def end_point_error(y_true, y_pred, *, per_trajectory=False, orientation=None):
    """Euclidean distance of a trajectory's first and last points from where they should be.

    The paper's "task error" (Table II): how far a generated trajectory starts from its intended
    start and ends from its intended goal.

    Parameters
    ----------
    y_true : array-like of shape (n_trajectories, n_steps_true, n_features)
        References whose first and last points are the targets: the demonstrations themselves,
        or ``(n_trajectories, 2, n_features)`` stacks of ``[start, end]`` targets, e.g. the
        origins of the start and goal frames, ``split(frames)[1][:, [0, -1]]``.
    y_pred : array-like of shape (n_trajectories, n_steps, n_features)
        Generated trajectories.
    per_trajectory : bool, default=False
        Return the start and end errors of every trajectory instead of their overall mean.
    orientation : int, sequence of 4 int or None, default=None
        The quaternion columns of pose trajectories, as the estimators' ``orientation``: left
        out of the distances; :func:`orientation_error` measures the orientations.

    Returns
    -------
    error : float or ndarray of shape (n_trajectories, 2)
        The mean over trajectories of ``(start error + end error) / 2``; with
        ``per_trajectory=True``, column 0 the start errors and column 1 the end errors.

    See Also
    --------
    path_length, constraint_error : the other figures of the paper's Table II.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.metrics import end_point_error
    >>> y = np.array([[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]])
    >>> targets = np.array([[[0.0, 0.0], [2.0, 1.0]]])      # [start, end]
    >>> end_point_error(targets, y, per_trajectory=True)
    array([[0., 1.]])
    >>> end_point_error(targets, y)
    0.5
    """
    y_true = _check_trajectories(y_true, "y_true")
    y_pred = _check_trajectories(y_pred, "y_pred")
    if y_true.shape[0] != y_pred.shape[0] or y_true.shape[2] != y_pred.shape[2]:
        raise ValueError(
            "y_true and y_pred must have the same numbers of trajectories and features; found "
            f"shapes {y_true.shape} and {y_pred.shape}."
        )
    ends = [0, -1]
    y_true = _pose_split(y_true[:, ends], orientation, "y_true")[0]
    y_pred = _pose_split(y_pred[:, ends], orientation, "y_pred")[0]
    err = np.linalg.norm(y_pred - y_true, axis=-1)
    return err if per_trajectory else float(err.mean())


def path_length(y, *, per_trajectory=False, orientation=None):
    """Length of the polyline through a trajectory's points.

    Parameters
    ----------
    y : array-like of shape (n_trajectories, n_steps, n_features)
        Trajectories.
    per_trajectory : bool, default=False
        Return every trajectory's length instead of their mean.
    orientation : int, sequence of 4 int or None, default=None
        The quaternion columns of pose trajectories, as the estimators' ``orientation``: left
        out of the distances; :func:`orientation_error` measures the orientations.

    Returns
    -------
    length : float or ndarray of shape (n_trajectories,)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.metrics import path_length
    >>> path_length([[[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]]])
    6.0
    """
    y = _pose_split(_check_trajectories(y, "y"), orientation, "y")[0]
    length = np.linalg.norm(np.diff(y, axis=1), axis=-1).sum(axis=1)
    return length if per_trajectory else float(length.mean())


@dataclass(frozen=True)
class ConstraintBoxes:
    """Boxes around a task's start and end, each in the local coordinates of one frame.

    Made by :func:`constraint_boxes`; used by :func:`constraint_error`. A frozen dataclass: the
    parameters are also its attributes.

    Parameters
    ----------
    lower, upper : ndarray of shape (2, n_features) or (2, n_features - 4)
        Corners of the start box (row 0) and the end box (row 1), in local coordinates of the
        frames ``frame_indices``; of pose trajectories, over the columns other than the
        quaternion's.
    frame_indices : tuple of int
        The frames the start and end boxes live in.
    n_points : int
        How many points each box should hold: the number of first / last demonstration points it
        was made from.
    orientation : tuple of 4 int or None, default=None
        The quaternion columns of pose trajectories (``None``: every column is Euclidean).
    orientation_center : ndarray of shape (2, 4) or None, default=None
        With ``orientation``: the Fréchet mean of the local orientations each box was made from.
    max_angle : ndarray of shape (2,) or None, default=None
        With ``orientation``: how far (geodesic angle, radians) a local orientation may be from
        ``orientation_center`` to count as inside the box.

    Examples
    --------
    Unit squares at the origins of a start frame and of a goal frame 3 m along x, each meant to
    hold one point; a path of seven points puts two in each:

    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_pose
    >>> from sklearn_tpgmr.metrics import ConstraintBoxes, constraint_error
    >>> boxes = ConstraintBoxes(
    ...     lower=np.zeros((2, 2)), upper=np.ones((2, 2)), frame_indices=(0, 1), n_points=1
    ... )
    >>> frames = np.stack([from_pose([0.0, 0.0]), from_pose([3.0, 0.0])])[None]
    >>> path = np.linspace([0.5, 0.5], [3.5, 0.5], 7)[None]
    >>> constraint_error(boxes, path, frames, per_box=True, per_trajectory=True)
    array([[1, 1]])
    """

    lower: np.ndarray
    upper: np.ndarray
    frame_indices: tuple
    n_points: int
    orientation: tuple = None
    orientation_center: np.ndarray = None
    max_angle: np.ndarray = None


def _check_frame_indices(frame_indices, n_frames):
    try:
        i, j = (int(k) for k in frame_indices)
    except (TypeError, ValueError):
        raise ValueError(
            f"frame_indices must be a pair of ints (start frame, goal frame); found "
            f"{frame_indices!r}."
        ) from None
    for k in (i, j):
        if not -n_frames <= k < n_frames:
            raise ValueError(f"frame_indices {frame_indices!r} out of range for {n_frames} frames.")
    return i % n_frames, j % n_frames


def _check_trajectory_frames(y, frames, y_name):
    frames = _as_float_array(frames, "frames")
    d = y.shape[2]
    if frames.ndim not in (4, 5) or frames.shape[-2:] != (d + 1, d + 1):
        raise ValueError(
            f"frames must have shape (n_trajectories, n_frames, {d + 1}, {d + 1}) or "
            f"(n_trajectories, n_steps, n_frames, {d + 1}, {d + 1}) to match {y_name}; found "
            f"shape {frames.shape}."
        )
    if frames.shape[0] != y.shape[0] or (frames.ndim == 5 and frames.shape[1] != y.shape[1]):
        raise ValueError(
            f"frames of shape {frames.shape} do not match the {y.shape[0]} trajectories of "
            f"{y.shape[1]} steps in {y_name}."
        )
    return check_frames(frames, n_features=d)


def _local(y, frames, orientation, name):
    """Local Euclidean coordinates ``(n, T, P, e)`` of trajectories in validated full frames, and
    (with ``orientation``) their local orientations ``q_j⁻¹ ⊗ q`` ``(n, T, P, 4)``, else None."""
    if orientation is None:
        return to_local(y, frames), None
    from ._pose_em import check_pose_layout, pose_frames
    from .manifold import quat_inverse, quat_multiply

    layout = check_pose_layout(orientation, y.shape[-1])
    e, q = _pose_split(y, orientation, name)
    frames_e, q_frames = pose_frames(frames, layout)
    if q_frames.ndim == 3:  # static frames (n, P, 4)
        q_frames = q_frames[:, None]
    return to_local(e, frames_e), quat_multiply(quat_inverse(q_frames), q[:, :, None])


def constraint_boxes(
    X, frames, *, n_points=10, frame_indices=(0, -1), margin=0.0, orientation=None, angle_margin=0.0
):
    """Boxes that hold the first and last points of every demonstration, in local coordinates.

    The paper's constraint test (section V-B): the start box is the smallest axis-aligned box,
    in the start frame's coordinates, that holds the first ``n_points`` points of every
    demonstration; the end box the same for the last points, in the goal frame's coordinates.
    A generated trajectory that leaves and enters the way the demonstrations do puts
    ``n_points`` points in each.

    Of pose trajectories (``orientation``), the boxes are over the local positions (and extra
    features), and bound the local orientations (``q_j⁻¹ ⊗ q``, turned by the frame's rotation)
    by a geodesic angle: the largest angle of those points' local orientations from their
    Fréchet mean. Metres and radians are never mixed, and ``q`` and ``-q`` count alike.

    Parameters
    ----------
    X : array-like of shape (n_demos, n_steps, n_features)
        Demonstrations.
    frames : array-like of shape (n_demos, n_frames, n_features + 1, n_features + 1)
        Their homogeneous task frames (or time-varying, with an ``n_steps`` axis after the first).
    n_points : int, default=10
        Points taken from each end of every demonstration (the paper uses 10).
    frame_indices : pair of int, default=(0, -1)
        The start frame and the goal frame.
    margin : float, default=0.0
        Grows each box by this much on every side, in local units (the paper's boxes are tight).
    orientation : int, sequence of 4 int or None, default=None
        The quaternion columns of pose trajectories, as the estimators' ``orientation``; the
        frames are then ``(n_features + 1)``-square with the identity's rows and columns for
        the quaternion (:func:`~sklearn_tpgmr.frames.from_pose` with ``n_extra_dims``).
    angle_margin : float, default=0.0
        With ``orientation``: grows each box's largest angle by this much (radians).

    Returns
    -------
    boxes : ConstraintBoxes

    Examples
    --------
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.metrics import constraint_boxes, constraint_error
    >>> data = make_reaching(random_state=0)
    >>> boxes = constraint_boxes(data.X, data.frames)
    >>> boxes.lower.shape, boxes.n_points
    ((2, 2), 10)
    >>> constraint_error(boxes, data.X, data.frames, per_trajectory=True)  # slow starters linger
    array([4, 4, 0, 0])
    """
    X = _check_trajectories(X, "X")
    frames = _check_trajectory_frames(X, frames, "X")
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)):
        raise ValueError(f"n_points must be an int >= 1; found {n_points!r}.")
    if not 1 <= n_points <= X.shape[1]:
        raise ValueError(
            f"n_points must be between 1 and the {X.shape[1]} steps of X; found {n_points}."
        )
    for name, value in (("margin", margin), ("angle_margin", angle_margin)):
        if (
            isinstance(value, bool)
            or not isinstance(value, numbers.Real)
            or not 0 <= value < np.inf
        ):
            raise ValueError(f"{name} must be a finite float >= 0; found {value!r}.")
    start, goal = _check_frame_indices(frame_indices, frames.shape[-3])
    local, local_q = _local(X, frames, orientation, "X")  # (n_demos, n_steps, n_frames, e)
    heads = local[:, :n_points, start].reshape(-1, local.shape[-1])
    tails = local[:, -n_points:, goal].reshape(-1, local.shape[-1])
    lower = np.stack([heads.min(axis=0), tails.min(axis=0)]) - margin
    upper = np.stack([heads.max(axis=0), tails.max(axis=0)]) + margin
    if local_q is None:
        return ConstraintBoxes(lower, upper, (start, goal), int(n_points))
    from ._pose_em import check_pose_layout
    from .manifold import canonical_sign, frechet_mean, geodesic_angle

    ends = np.stack(
        [local_q[:, :n_points, start].reshape(-1, 4), local_q[:, -n_points:, goal].reshape(-1, 4)]
    )  # (2, n_demos * n_points, 4)
    center = canonical_sign(frechet_mean(ends, axis=1))
    max_angle = geodesic_angle(center[:, None], ends).max(axis=1) + angle_margin
    quat = tuple(int(c) for c in check_pose_layout(orientation, X.shape[-1]).quat)
    return ConstraintBoxes(lower, upper, (start, goal), int(n_points), quat, center, max_angle)


def constraint_error(boxes, y_pred, frames, *, per_box=False, per_trajectory=False):
    """How far the number of points in each constraint box is from what it should be.

    Every point of a generated trajectory is seen in the start frame and the goal frame given by
    ``frames``; the error of a box is ``|count - boxes.n_points|``, the count being the points
    inside the box (faces included, up to round-off). Too many points (lingering) are penalised
    as well as too few (missing the box). The paper's Table II sums the two boxes. Boxes of pose
    trajectories (``constraint_boxes(..., orientation=...)``) also need the local orientation
    within the box's angle.

    Parameters
    ----------
    boxes : ConstraintBoxes
        From :func:`constraint_boxes` on the demonstrations.
    y_pred : array-like of shape (n_trajectories, n_steps, n_features)
        Generated trajectories.
    frames : array-like of shape (n_trajectories, n_frames, n_features + 1, n_features + 1)
        The frames each trajectory was generated for (or time-varying ones).
    per_box : bool, default=False
        Keep the start and end boxes apart (last axis of length 2) instead of summing them.
    per_trajectory : bool, default=False
        Return every trajectory's error instead of the mean over trajectories.

    Returns
    -------
    error : float or ndarray
        Mean over trajectories of the summed error (float); shape (2,) with ``per_box``;
        integer arrays of shape (n_trajectories,) or (n_trajectories, 2) with ``per_trajectory``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_pose
    >>> from sklearn_tpgmr.metrics import constraint_boxes, constraint_error
    >>> demo = np.linspace([0.0, 0.0], [3.0, 0.0], 4)[None]           # 4 points along x
    >>> frames = np.stack([from_pose([0.0, 0.0]), from_pose([3.0, 0.0])])[None]
    >>> boxes = constraint_boxes(demo, frames, n_points=2)
    >>> boxes.lower, boxes.upper
    (array([[ 0.,  0.],
           [-1.,  0.]]), array([[1., 0.],
           [0., 0.]]))
    >>> lingering = np.array([[[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [3.0, 0.0]]])
    >>> constraint_error(boxes, lingering, frames, per_box=True, per_trajectory=True)
    array([[1, 1]])
    """
    if not isinstance(boxes, ConstraintBoxes):
        raise TypeError(
            f"boxes must be a ConstraintBoxes from constraint_boxes(); found "
            f"{type(boxes).__name__}."
        )
    y_pred = _check_trajectories(y_pred, "y_pred")
    n_features = boxes.lower.shape[1] + (0 if boxes.orientation is None else 4)
    if y_pred.shape[2] != n_features:
        quat = "" if boxes.orientation is None else f" (with the quaternion {boxes.orientation})"
        raise ValueError(
            f"y_pred has {y_pred.shape[2]} features but the boxes have {n_features}{quat}."
        )
    frames = _check_trajectory_frames(y_pred, frames, "y_pred")
    if max(boxes.frame_indices) >= frames.shape[-3]:
        raise ValueError(
            f"the boxes live in frames {boxes.frame_indices} but frames has only "
            f"{frames.shape[-3]} frames."
        )
    which = list(boxes.frame_indices)
    local, local_q = _local(y_pred, frames, boxes.orientation, "y_pred")
    local = local[:, :, which]  # (n, T, 2, e)
    # The demonstration points that define a tight box lie on its faces: a round-off slack keeps
    # them inside after the frames' rigid motion.
    slack = _BOX_SLACK * (1.0 + np.maximum(np.abs(boxes.lower), np.abs(boxes.upper)))
    inside = np.all((local >= boxes.lower - slack) & (local <= boxes.upper + slack), axis=-1)
    if local_q is not None:
        from .manifold import geodesic_angle

        angle = geodesic_angle(boxes.orientation_center, local_q[:, :, which])  # (n, T, 2)
        inside &= angle <= boxes.max_angle + _BOX_SLACK * (1.0 + boxes.max_angle)
    err = np.abs(inside.sum(axis=1) - boxes.n_points)  # (n, 2)
    if not per_box:
        err = err.sum(axis=-1)
    return err if per_trajectory else err.mean(axis=0) if per_box else float(err.mean())


# -- poses -----------------------------------------------------------------------------------
def _pose_columns(columns, n_features, name, size):
    cols = np.atleast_1d(np.asarray(columns))
    if (
        not np.issubdtype(cols.dtype, np.integer)
        or cols.shape != (size,)
        or np.any(cols < 0)
        or np.any(cols >= n_features)
    ):
        raise ValueError(
            f"{name} must be {size} column indices within the {n_features} features; found "
            f"{columns!r}."
        )
    return cols


def orientation_error(
    y_true, y_pred, *, columns=(3, 4, 5, 6), degrees=False, per_step=False, per_trajectory=False
):
    """Mean geodesic angle between the orientations of two sets of pose trajectories.

    The angle of the rotation from one orientation to the other, ``|Log_{q_true}(q_pred)|`` in
    ``[0, π]``: the same for ``q`` and ``-q``, with no wrap at 180°.

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_trajectories, n_steps, n_features)
    columns : sequence of 4 int, default=(3, 4, 5, 6)
        The quaternion columns ``(x, y, z, w)`` (the layout positions, quaternion, extras).
    degrees : bool, default=False
        Degrees instead of radians.
    per_step : bool, default=False
        Return the angle of every step, ``(n_trajectories, n_steps)``.
    per_trajectory : bool, default=False
        Return the mean over steps of each trajectory instead of their mean.

    Returns
    -------
    error : float or ndarray

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.metrics import orientation_error
    >>> y = np.zeros((1, 1, 7)); y[..., 6] = 1.0                       # identity
    >>> z = y.copy(); z[..., 5:] = [np.sin(np.pi / 8), -np.cos(np.pi / 8)]  # 45 deg, other sign
    >>> round(orientation_error(y, z, degrees=True), 6)
    45.0
    """
    from .manifold import geodesic_angle

    y_true, y_pred = _check_pair(y_true, y_pred)
    cols = _pose_columns(columns, y_true.shape[-1], "columns", 4)
    angle = geodesic_angle(y_true[..., cols], y_pred[..., cols])
    if degrees:
        angle = np.degrees(angle)
    if per_step:
        return angle
    err = angle.mean(axis=1)
    return err if per_trajectory else float(np.mean(err))


def position_rmse(y_true, y_pred, *, columns=(0, 1, 2), per_trajectory=False):
    """:func:`trajectory_rmse` of the position columns alone (no quaternion, no hand).

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_trajectories, n_steps, n_features)
    columns : sequence of 3 int, default=(0, 1, 2)
        The position columns.
    per_trajectory : bool, default=False
        Return one figure per trajectory instead of their mean.

    Returns
    -------
    rmse : float or ndarray of shape (n_trajectories,)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.metrics import position_rmse
    >>> y = np.zeros((1, 2, 8)); y[..., 6] = 1.0
    >>> z = y.copy(); z[:, 0, :3] = [0.3, 0.0, 0.4]; z[..., 3:7] = [0.0, 0.0, 1.0, 0.0]
    >>> round(position_rmse(y, z), 6)                      # 0.5 m at one step of two
    0.353553
    """
    y_true, y_pred = _check_pair(y_true, y_pred)
    cols = _pose_columns(columns, y_true.shape[-1], "columns", 3)
    return trajectory_rmse(y_true[..., cols], y_pred[..., cols], per_trajectory=per_trajectory)
