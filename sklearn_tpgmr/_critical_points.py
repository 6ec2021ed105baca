"""The task's events in pick-and-place trajectories: start, grab and place (private).

:func:`critical_points` finds them in states or poses, with the position and the orientation
there; :func:`critical_point_errors` compares two sets of trajectories at them, positions in
their unit and orientations by geodesic angle, never one added to the other. Both are
re-exported by :mod:`sklearn_tpgmr.metrics`.
"""

import numpy as np
from scipy.spatial.transform import Rotation
from sklearn.utils import Bunch

from .manifold import canonical_sign, exp_map, geodesic_angle, log_map

__all__ = ["critical_points", "critical_point_errors"]

# Norms within this of 1 pass as unit quaternions (rounded logs), as for the estimators' X.
_UNIT_TOL = 1e-3
_NAMES = ("start", "grab", "place")
# The layouts: columns of the position and of the orientation, and how the orientation is held.
_LAYOUTS = {
    "rotvec": (slice(0, 3), slice(3, 6), "rotvec"),  # [x, y, z, rx, ry, rz, hand]
    "quaternion": (slice(0, 3), slice(3, 7), "quat"),  # [x, y, z, qx, qy, qz, qw, hand]
    "pose": (slice(1, 4), slice(4, 8), "quat"),  # [time, x, y, z, qx, qy, qz, qw, hand]
}
_WIDTHS = {7: "rotvec", 8: "quaternion", 9: "pose"}


def _describe(kind):
    return {
        "rotvec": "rotation-vector states [x, y, z, rx, ry, rz, hand] (7 columns)",
        "quaternion": "quaternion states [x, y, z, qx, qy, qz, qw, hand] (8 columns)",
        "pose": "poses [time, x, y, z, qx, qy, qz, qw, hand] (9 columns)",
    }[kind]


def _unit(q):
    return np.abs(np.linalg.norm(q, axis=-1) - 1.0) <= _UNIT_TOL


def _check_unit(Y, orientation, kind, name):
    """An error naming ``name`` unless the quaternion columns hold unit quaternions."""
    bad = ~_unit(Y[..., orientation])
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name} of {Y.shape[-1]} columns are read as {_describe(kind)}, but its columns "
            f"{orientation.start}-{orientation.stop - 1} are not unit quaternions: norm "
            f"{np.linalg.norm(Y[where + (orientation,)]):.6g} at index {where}. Pass state= to "
            "say which layout it has (trajectories without a hand column have no grab or place)."
        )


def _check_layout(Y, state, name):
    """The layout of ``Y`` (..., n_steps, width) given the declared ``state``; errors name it."""
    if state not in (None, "rotvec", "quaternion"):
        raise ValueError(
            f"state must be None (from the number of columns), 'rotvec' or 'quaternion' (the "
            f"adapter's state parameter); found {state!r}."
        )
    width = Y.shape[-1] if Y.ndim >= 2 else None
    kind = _WIDTHS.get(width)
    allowed = ("rotvec", "quaternion", "pose") if state is None else (state, "pose")
    if kind not in allowed:
        raise ValueError(
            f"{name} must be {' or '.join(_describe(k) for k in allowed)}, with the hand column "
            f"that grab and place are found from; found shape {Y.shape}"
            + (f" (state={state!r})." if state is not None else ".")
        )
    if not np.all(np.isfinite(Y)):
        raise ValueError(f"{name} must be finite; found NaN or inf.")
    position, orientation, held = _LAYOUTS[kind]
    if held == "quat":
        _check_unit(Y, orientation, kind, name)
    elif state is None and np.all(_unit(Y[..., 3:7])):
        # Seven columns whose last four are unit quaternions everywhere: most likely a
        # quaternion state without its hand column, which has no grab or place to find.
        raise ValueError(
            f"{name} of 7 columns are ambiguous: columns 3-6 hold unit quaternions at every step, "
            "as in a quaternion state without a hand column [x, y, z, qx, qy, qz, qw], which has "
            "no grab or place; pass state='rotvec' if they are rotation-vector states "
            "[x, y, z, rx, ry, rz, hand]."
        )
    return position, orientation, held


def _quaternions(Y, orientation, held):
    q = Y[..., orientation]
    if held == "rotvec":
        return Rotation.from_rotvec(q.reshape(-1, 3)).as_quat().reshape(q.shape[:-1] + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def critical_points(trajectories, *, threshold=0.5, state=None):
    """Start, grab (the hand closes) and place (the hand opens) points of trajectories.

    The hand (the last column) counts as closed where its signal is above ``threshold``. The
    grab is the first crossing from open to closed, the place the first crossing back to open
    after it; their positions are interpolated linearly at the crossing between the two steps
    around it, their orientations spherically (the shorter arc, whatever the quaternions' signs).

    Parameters
    ----------
    trajectories : array-like of shape (..., n_steps, 7), (..., n_steps, 8) or (..., n_steps, 9)
        Rotation-vector states ``[x, y, z, rx, ry, rz, hand]`` (the Sawyer adapter's default
        ``transform`` and the estimators' ``predict`` of them), quaternion states ``[x, y, z,
        qx, qy, qz, qw, hand]`` (``state="quaternion"``, the pose models'), or poses ``[time,
        x, y, z, qx, qy, qz, qw, hand]`` (what ``inverse_transform`` gives); positions come out
        in the input's units. Quaternions (scipy's ``x, y, z, w``) of either sign, unit norm
        within 1e-3.
    threshold : float, default=0.5
        Hand signal above which the hand is closed.
    state : {None, "rotvec", "quaternion"}, default=None
        The states' layout, as the adapter's ``state`` parameter: then ``trajectories`` are
        such states or poses (9 columns). ``None`` reads it from the number of columns, and
        refuses 7 columns whose last four are unit quaternions at every step (a quaternion state
        without its hand column) as ambiguous.

    Returns
    -------
    points : sklearn.utils.Bunch
        ``position`` of shape (..., 3, 3): start, grab and place positions (NaN where not
        found); ``orientation`` of shape (..., 3, 4): the orientations there as unit quaternions
        ``(x, y, z, w)`` with ``w >= 0`` (NaN where not found); ``index`` of shape (..., 3): the
        step at (start) or just after (grab, place) each point, -1 where not found; ``found`` of
        shape (..., 3), bool; ``names`` = ``("start", "grab", "place")``.

    See Also
    --------
    critical_point_errors : distances and angles between two sets of trajectories' points.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.metrics import critical_points
    >>> traj = np.zeros((5, 7))
    >>> traj[:, 0] = np.arange(5.0)                   # x moves 0, 1, 2, 3, 4
    >>> traj[:, 6] = [0, 0, 1, 1, 0]                  # close between 1 and 2, open between 3 and 4
    >>> points = critical_points(traj)
    >>> points.position[:, 0], points.index
    (array([0. , 1.5, 3.5]), array([0, 2, 4]))

    Quaternion states: the orientation at the grab is half-way between the steps around it.

    >>> pose = np.zeros((3, 8)); pose[:, 7] = [0, 0, 1]               # closes between 1 and 2
    >>> pose[:, 3:7] = [[0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 1, 0]]     # 180° about z at step 2
    >>> critical_points(pose).orientation[1].round(4)                 # 90° about z
    array([0.    , 0.    , 0.7071, 0.7071])
    """
    return _find(trajectories, threshold, state, "trajectories")


def _find(trajectories, threshold, state, name):
    """:func:`critical_points`, its errors naming the argument ``name``."""
    Y = np.asarray(trajectories, dtype=float)
    position_cols, orientation_cols, held = _check_layout(Y, state, name)
    lead = Y.shape[:-2]
    T = Y.shape[-2]
    if T < 2:
        raise ValueError(f"{name} need at least 2 steps; found {T}.")
    Y = Y.reshape((-1, T, Y.shape[-1]))
    pos = Y[..., position_cols]
    quat = _quaternions(Y, orientation_cols, held)
    h = Y[..., -1]
    closed = h > threshold
    closes = ~closed[:, :-1] & closed[:, 1:]  # crossing between step j and j + 1
    opens = closed[:, :-1] & ~closed[:, 1:]
    grab_found = closes.any(axis=1)
    grab = np.argmax(closes, axis=1)
    after = np.arange(T - 1)[None, :] > grab[:, None]
    opens_after = opens & after & grab_found[:, None]
    place_found = opens_after.any(axis=1)
    place = np.argmax(opens_after, axis=1)
    rows = np.arange(Y.shape[0])

    def at_crossing(j):
        h0, h1 = h[rows, j], h[rows, j + 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.clip(np.nan_to_num((threshold - h0) / (h1 - h0)), 0.0, 1.0)[:, None]
        q0, q1 = quat[rows, j], quat[rows, j + 1]
        p = pos[rows, j] + f * (pos[rows, j + 1] - pos[rows, j])
        return p, exp_map(q0, f * log_map(q0, q1))  # Slerp on the shorter arc

    (grab_p, grab_q), (place_p, place_q) = at_crossing(grab), at_crossing(place)
    found = np.stack([np.ones_like(grab_found), grab_found, place_found], axis=1)
    index = np.stack([np.zeros_like(grab), grab + 1, place + 1], axis=1)
    position = np.stack([pos[:, 0], grab_p, place_p], axis=1)
    orientation = canonical_sign(np.stack([quat[:, 0], grab_q, place_q], axis=1))
    index = np.where(found, index, -1)
    position = np.where(found[..., None], position, np.nan)
    orientation = np.where(found[..., None], orientation, np.nan)
    return Bunch(
        position=position.reshape(lead + (3, 3)),
        orientation=orientation.reshape(lead + (3, 4)),
        index=index.reshape(lead + (3,)),
        found=found.reshape(lead + (3,)),
        names=_NAMES,
    )


def critical_point_errors(y_true, y_pred, *, threshold=0.5, state=None, degrees=False):
    """Position distances and orientation angles between two sets of trajectories' critical
    points (start, grab, place).

    Both sets are read by :func:`critical_points` (each may be states or poses of the same
    ``state``); positions must be in the same unit (states are in the adapter's
    ``position_scale`` unit, poses in the recordings'). The position error is the Euclidean
    distance, in that unit; the orientation error the geodesic angle ``|Log_{q_true}(q_pred)|``,
    the same for ``q`` and ``-q``: metres are never added to radians.

    Parameters
    ----------
    y_true, y_pred : array-like of shape (..., n_steps, n_columns)
        Reference trajectories (e.g. the demonstrations) and generated ones; their leading
        shapes broadcast against each other.
    threshold : float, default=0.5
        Hand signal above which the hand is closed.
    state : {None, "rotvec", "quaternion"}, default=None
        The states' layout, as for :func:`critical_points`.
    degrees : bool, default=False
        Angles in degrees instead of radians.

    Returns
    -------
    errors : sklearn.utils.Bunch
        ``position`` of shape (..., 3): distances at the start, grab and place; ``orientation``
        of shape (..., 3): angles there; both NaN where either trajectory lacks the point;
        ``found`` of shape (..., 3), bool: both have it; ``names`` = ``("start", "grab",
        "place")``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.metrics import critical_point_errors
    >>> demo = np.zeros((4, 8)); demo[:, 6] = 1.0; demo[2:, 7] = 1.0  # grab between 1 and 2
    >>> turned = demo.copy(); turned[:, 0] = 0.03                      # 3 cm along x ...
    >>> turned[:, 5:7] = [-np.sin(np.pi / 36), -np.cos(np.pi / 36)]    # 10° about z, other sign
    >>> err = critical_point_errors(demo, turned, degrees=True)
    >>> err.position.round(6), err.orientation.round(6)
    (array([0.03, 0.03,  nan]), array([10., 10., nan]))
    """
    true = _find(y_true, threshold, state, "y_true")
    pred = _find(y_pred, threshold, state, "y_pred")
    try:
        np.broadcast_shapes(true.found.shape, pred.found.shape)
    except ValueError:
        raise ValueError(
            "y_true and y_pred must hold trajectories whose leading shapes broadcast; found "
            f"shapes {np.shape(y_true)} and {np.shape(y_pred)}."
        ) from None
    found = true.found & pred.found
    with np.errstate(invalid="ignore"):
        distance = np.linalg.norm(pred.position - true.position, axis=-1)
        angle = geodesic_angle(true.orientation, pred.orientation)
    angle = np.degrees(angle) if degrees else angle
    return Bunch(
        position=np.where(found, distance, np.nan),
        orientation=np.where(found, angle, np.nan),
        found=found,
        names=_NAMES,
    )
