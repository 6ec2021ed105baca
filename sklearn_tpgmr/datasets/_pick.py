"""A generated 3-D pick task with orientation: the grasp is fixed relative to the object.

Each demonstration starts at a start pose (frame 0, which varies) and ends grasping an object
(frame 1) from above: the gripper's final pose is the object's pose composed with a fixed offset,
its orientation the object's rotated half a turn about x (so the world orientations pass near
180°, where rotation vectors wrap). The hand closes over the last part of the movement. Objects
stand at yaws of 10–40° with random tilts; :func:`make_pick` can also place them anywhere.
"""

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation, Slerp
from sklearn.utils import Bunch, check_random_state

from .._validation import check_positive_int
from ..frames import from_pose

__all__ = ["make_pick"]

# The grasp relative to the object: 5 cm above its origin, turned half a turn about x (the
# gripper's z-axis points down) and a little about z.
GRASP_POSITION = np.array([0.0, 0.0, 0.05])
GRASP_ROTATION = Rotation.from_euler("xz", [180.0, 15.0], degrees=True)
# The gripper starts pointing down too, in the start frame.
START_ROTATION = Rotation.from_euler("x", 180.0, degrees=True)
_APPROACH = 0.15  # the path comes down onto the grasp from this height above it (metres)
_CLOSE = 0.8  # the hand closes after this fraction of the movement


def _smoothstep(u):
    return u * u * (3.0 - 2.0 * u)


def _segment(p0, via, p1, r0, r1, u):
    """Positions on quadratic Béziers ``p0 -> via -> p1`` and Slerp orientations ``r0 -> r1``
    at the parameters ``u`` (T,): ``(n, T, 3)``, ``(n, T, 4)``."""
    w = u[None, :, None]
    pos = (1 - w) ** 2 * p0[:, None] + 2 * (1 - w) * w * via[:, None] + w**2 * p1[:, None]
    quat = np.empty(pos.shape[:2] + (4,))
    for m in range(pos.shape[0]):  # a generator, not a hot path: scipy's Slerp per demonstration
        quat[m] = Slerp([0.0, 1.0], Rotation.concatenate([r0[m], r1[m]]))(u).as_quat()
    return pos, quat


def _object_rotations(yaws, max_tilt, rng):
    n = yaws.shape[0]
    tilt_axis = rng.uniform(0.0, 2.0 * np.pi, size=n)
    tilt = np.radians(rng.uniform(0.0, max_tilt, size=n))
    tilt_vec = tilt[:, None] * np.stack([np.cos(tilt_axis), np.sin(tilt_axis), 0 * tilt], -1)
    return Rotation.from_euler("z", yaws[:, None], degrees=True) * Rotation.from_rotvec(tilt_vec)


def make_pick(
    n_demos=8,
    n_steps=100,
    *,
    yaws=None,
    yaw_range=(10.0, 40.0),
    max_tilt=15.0,
    place=False,
    place_yaws=None,
    noise=0.002,
    random_state=None,
):
    """Demonstrations of a pick (and place) with orientation: positions, quaternions, hand.

    Parameters
    ----------
    n_demos : int, default=8
        Number of demonstrations (ignored when ``yaws`` is given).
    n_steps : int, default=100
        Steps per demonstration.
    yaws : array-like of shape (n_demos,), default=None
        The objects' yaws in degrees; ``None`` draws them uniformly from ``yaw_range``.
    yaw_range : tuple of float, default=(10.0, 40.0)
        Range of the drawn yaws, degrees.
    max_tilt : float, default=15.0
        Largest tilt of the objects about a random horizontal axis, degrees.
    place : bool, default=False
        Also carry the object to a place pose (a third frame, a tray at a yaw of -30 to 30°)
        and release it there: the pick takes the first 40% of the movement, the hand closes
        until 50%, the carry ends at 90% and the hand opens.
    place_yaws : array-like of shape (n_demos,), default=None
        The trays' yaws in degrees (``place=True``); ``None`` draws them.
    noise : float, default=0.002
        Scale of the smooth noise on positions (metres) and orientations (radians / 10).
    random_state : int, RandomState instance or None, default=None
        Seeds the start poses, the objects and the noise.

    Returns
    -------
    data : sklearn.utils.Bunch
        ``X`` ``(n_demos, n_steps, 8)``: position (3), quaternion ``(x, y, z, w)`` (4), hand
        (0 open, 1 closed); ``frames`` ``(n_demos, 2 or 3, 9, 9)``: the start pose, the
        object's pose and (``place=True``) the tray's (rotation on the positions, identity on
        the quaternion and the hand); ``times``; ``orientation``: 3, the first quaternion
        column; ``object_quat`` ``(n_demos, 4)``; ``grasp_quat`` ``(n_demos, 4)``: the
        noise-free grasp orientation, object ⊗ offset; ``grasp_index``: the step of the grasp;
        ``yaws`` (degrees); with ``place=True`` also ``place_quat`` (the gripper's noise-free
        orientation at the release, tray ⊗ offset) and ``place_yaws``.

    Examples
    --------
    >>> from sklearn_tpgmr.datasets import make_pick
    >>> data = make_pick(n_demos=4, n_steps=50, random_state=0)
    >>> data.X.shape, data.frames.shape
    ((4, 50, 8), (4, 2, 9, 9))
    >>> make_pick(n_demos=4, n_steps=50, place=True, random_state=0).frames.shape
    (4, 3, 9, 9)
    """
    n_steps = check_positive_int(n_steps, "n_steps", minimum=10)
    rng = check_random_state(random_state)
    if yaws is None:
        n_demos = check_positive_int(n_demos, "n_demos")
        yaws = rng.uniform(*yaw_range, size=n_demos)
    yaws = np.atleast_1d(np.asarray(yaws, dtype=float))
    n = yaws.shape[0]
    obj_rot = _object_rotations(yaws, max_tilt, rng)
    obj_pos = np.column_stack([rng.uniform(0.4, 0.6, n), rng.uniform(-0.1, 0.1, n), 0 * yaws])
    start_rot = Rotation.from_euler(
        "zy", np.column_stack([rng.uniform(-30, 30, n), rng.uniform(-20, 20, n)]), degrees=True
    )
    start_pos = np.column_stack(
        [rng.uniform(-0.1, 0.1, n), rng.uniform(0.3, 0.5, n), rng.uniform(0.3, 0.4, n)]
    )
    grasp_rot = obj_rot * GRASP_ROTATION
    grasp_pos = obj_pos + obj_rot.apply(GRASP_POSITION)
    above = grasp_pos + _APPROACH * obj_rot.apply([0.0, 0.0, 1.0])
    times = np.linspace(0.0, 1.0, n_steps)
    end = 0.4 if place else _CLOSE  # the grasp
    u = _smoothstep(np.clip(times / end, 0.0, 1.0))
    pos, quat = _segment(start_pos, above, grasp_pos, start_rot * START_ROTATION, grasp_rot, u)
    hand = _smoothstep(np.clip((times - end) / 0.1 if place else (times - end) / (1 - end), 0, 1))
    frames = [
        from_pose(start_pos, start_rot, n_extra_dims=5),
        from_pose(obj_pos, obj_rot, n_extra_dims=5),
    ]
    extra = {}
    if place:
        if place_yaws is None:
            place_yaws = rng.uniform(-30.0, 30.0, size=n)
        place_yaws = np.broadcast_to(np.asarray(place_yaws, dtype=float), (n,))
        tray_rot = Rotation.from_euler("z", place_yaws[:, None], degrees=True)
        tray_pos = np.column_stack([rng.uniform(0.0, 0.2, n), rng.uniform(-0.5, -0.3, n), 0 * yaws])
        drop_rot = tray_rot * GRASP_ROTATION
        drop_pos = tray_pos + tray_rot.apply(GRASP_POSITION)
        lift = 0.5 * (grasp_pos + drop_pos) + [0.0, 0.0, 2 * _APPROACH]
        v = _smoothstep(np.clip((times - 0.5) / 0.4, 0.0, 1.0))
        carry_pos, carry_quat = _segment(grasp_pos, lift, drop_pos, grasp_rot, drop_rot, v)
        later = times >= 0.5
        pos[:, later], quat[:, later] = carry_pos[:, later], carry_quat[:, later]
        hand = hand - _smoothstep(np.clip((times - 0.9) / 0.1, 0.0, 1.0))
        frames.append(from_pose(tray_pos, tray_rot, n_extra_dims=5))
        extra = {"place_quat": drop_rot.as_quat(), "place_yaws": place_yaws}
    smooth = max(1.0, 0.05 * n_steps)
    pos += gaussian_filter1d(rng.normal(scale=noise, size=pos.shape), smooth, axis=1) * 3
    wobble = gaussian_filter1d(rng.normal(scale=noise / 10, size=(n, n_steps, 3)), smooth, axis=1)
    quat = (
        (Rotation.from_quat(quat.reshape(-1, 4)) * Rotation.from_rotvec(30 * wobble.reshape(-1, 3)))
        .as_quat()
        .reshape(n, n_steps, 4)
    )
    X = np.concatenate([pos, quat, np.broadcast_to(hand, (n, n_steps))[..., None]], axis=-1)
    return Bunch(
        X=X,
        frames=np.stack(frames, axis=1),
        times=times,
        orientation=3,
        object_quat=obj_rot.as_quat(),
        grasp_quat=grasp_rot.as_quat(),
        grasp_index=int(np.searchsorted(times, end)),
        yaws=yaws,
        **extra,
    )
