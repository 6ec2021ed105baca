"""A generated reaching task with the structure of PbDlib's ``Data02.mat`` (paper section V-A).

Each demonstration leaves a start "pocket" along the start frame's x-axis, travels freely, and
enters a goal pocket from above, along the goal frame's -y direction. The start frame's position
and orientation change from demonstration to demonstration while the goal stays put, so the
beginning of every demonstration is consistent in the start frame and the end in the goal frame:
the local structure that αTP-GMR exploits and plain TP-GMR blurs.
"""

import numbers

import numpy as np
from scipy.ndimage import gaussian_filter1d
from sklearn.utils import Bunch, check_random_state

from .._validation import check_positive_int
from ..frames import from_pose, planar_rotation

__all__ = ["make_reaching"]

# Geometry (metres, radians), chosen to resemble Data02 seen in the paper's direction of time.
_GOAL = np.array([-0.8, -0.8])
_DISTANCE = (1.3, 1.7)  # start-to-goal distance range
_BEARING = np.radians((15.0, 75.0))  # where the starts lie, seen from the goal
_HEADING_OFFSET = np.radians(50.0)  # exit direction: towards the goal +/- this
_STRAIGHT = 0.3  # length of the straight exit and entry segments
_SPEED_SWING = 0.5  # speed varies as 1 - 0.5 cos(2 pi t): slow at the ends, fast mid-way
_NOISE_SMOOTHING = 0.04  # width of the noise's smoothing kernel, as a fraction of the duration


def _cubic_bezier(p0, p1, p2, p3, u):
    """Points of cubic Bézier curves ``(n, 2)`` at parameters ``u`` -> ``(n, len(u), 2)``."""
    u = u[None, :, None]
    return (
        (1 - u) ** 3 * p0[:, None]
        + 3 * (1 - u) ** 2 * u * p1[:, None]
        + 3 * (1 - u) * u**2 * p2[:, None]
        + u**3 * p3[:, None]
    )


def _paths(start, heading, n_samples):
    """Finely sampled paths ``(n, n_samples, 2)``: straight exit, Bézier bridge, straight entry."""
    exit_dir = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    entry_dir = np.array([0.0, -1.0])  # down into the goal pocket
    p_exit = start + _STRAIGHT * exit_dir
    p_entry = _GOAL - _STRAIGHT * entry_dir
    reach = np.linalg.norm(p_entry - p_exit, axis=-1, keepdims=True)
    # Control points along the two directions keep the path tangent-continuous at the joins.
    bridge = _cubic_bezier(
        p_exit,
        p_exit + 0.4 * reach * exit_dir,
        p_entry - 0.4 * reach * entry_dir,
        np.broadcast_to(p_entry, p_exit.shape),
        np.linspace(0.0, 1.0, n_samples),
    )
    u = np.linspace(0.0, 1.0, n_samples // 8)[None, :, None]
    leave = start[:, None] + u * (p_exit - start)[:, None]
    enter = np.broadcast_to(p_entry + u * (_GOAL - p_entry), leave.shape)
    return np.concatenate([leave[:, :-1], bridge, enter[:, 1:]], axis=1)


def _resample_by_time(paths, n_steps):
    """Place ``n_steps`` points along each path with speed ``∝ 1 - 0.5 cos(2πt)``."""
    seg = np.linalg.norm(np.diff(paths, axis=1), axis=-1)
    arc = np.concatenate([np.zeros((paths.shape[0], 1)), np.cumsum(seg, axis=1)], axis=1)
    t = np.linspace(0.0, 1.0, n_steps)
    progress = t - _SPEED_SWING * np.sin(2 * np.pi * t) / (2 * np.pi)  # ∫ speed, from 0 to 1
    out = np.empty((paths.shape[0], n_steps, 2))
    for m in range(paths.shape[0]):  # one interpolation per demonstration (n_demos is small)
        target = progress * arc[m, -1]
        out[m, :, 0] = np.interp(target, arc[m], paths[m, :, 0])
        out[m, :, 1] = np.interp(target, arc[m], paths[m, :, 1])
    return out


def make_reaching(n_demos=4, n_steps=200, *, noise=0.005, random_state=None):
    """Generate a planar reaching task: leave a start pocket, enter a goal pocket from above.

    The data mirror the structure of PbDlib's ``Data02.mat`` as the paper describes it (Sena et
    al. 2019, section V-A), with the time direction of the paper: frame 0 is the start frame,
    centred where the demonstration starts, its x-axis along the initial direction of travel;
    frame 1 is the goal frame at (-0.8, -0.8) with identity orientation, entered from its top
    (moving along -y). Start positions lie 1.3 to 1.7 m from the goal, up and to the right of it,
    and the start headings point towards the goal give or take up to 50 degrees, so each end of a
    demonstration is consistent in one frame only. A demonstration runs straight for 0.3 m out of
    the start pocket, bends smoothly (a cubic Bézier tangent to both straight parts), and runs
    straight for the last 0.3 m into the goal; speed is lowest at the ends.

    Parameters
    ----------
    n_demos : int, default=4
        Number of demonstrations (the paper's data set has 4).
    n_steps : int, default=200
        Steps per demonstration, at least 20.
    noise : float, default=0.005
        Standard deviation (m) of a smooth random deviation added to every point: white noise
        smoothed over 4 % of the duration and rescaled to this standard deviation. ``0`` gives
        exact paths.
    random_state : int, RandomState instance or None, default=None
        Seeds the start frames and the noise; an int gives the same data every call.

    Returns
    -------
    data : sklearn.utils.Bunch
        ``X`` of shape (n_demos, n_steps, 2), the demonstrations; ``frames`` of shape
        (n_demos, 2, 3, 3), homogeneous start and goal frames (static over time); ``times`` of
        shape (n_steps,), ``np.linspace(0, 1, n_steps)``; ``DESCR``, this description in short.

    See Also
    --------
    load_pbdlib : the reaching data the paper uses (PbDlib's ``Data02.mat``).

    Notes
    -----
    PbDlib's ``Data02.mat`` stores the same kind of task with time running the other way (every
    demonstration starts at the fixed frame); the experiments reverse it to match the paper.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.frames import to_local
    >>> data = make_reaching(random_state=0)
    >>> data.X.shape, data.frames.shape, data.times.shape
    ((4, 200, 2), (4, 2, 3, 3), (200,))
    >>> local = to_local(data.X, data.frames)         # (n_demos, n_steps, n_frames, 2)
    >>> bool(np.all(local[:, 10, 0, 0] > 0))          # leaving along the start frame's x-axis
    True
    >>> bool(np.all(local[:, -10, 1, 1] > 0))         # entering the goal from above
    True
    """
    n_demos = check_positive_int(n_demos, "n_demos")
    n_steps = check_positive_int(n_steps, "n_steps", minimum=20)
    if (
        isinstance(noise, bool)
        or not isinstance(noise, numbers.Real)
        or not np.isfinite(noise)
        or noise < 0
    ):
        raise ValueError(f"noise must be a finite float >= 0; found {noise!r}.")
    rng = check_random_state(random_state)

    # Bearings spread evenly over the range (jittered), so even 2 demos cover it.
    slots = (rng.permutation(n_demos) + rng.uniform(0.2, 0.8, n_demos)) / n_demos
    bearing = _BEARING[0] + slots * (_BEARING[1] - _BEARING[0])
    distance = rng.uniform(*_DISTANCE, n_demos)
    start = _GOAL + distance[:, None] * np.stack([np.cos(bearing), np.sin(bearing)], axis=-1)
    heading = bearing + np.pi + rng.uniform(-_HEADING_OFFSET, _HEADING_OFFSET, n_demos)

    X = _resample_by_time(_paths(start, heading, 40 * n_steps), n_steps)
    if noise > 0:
        width = _NOISE_SMOOTHING * n_steps
        wiggle = gaussian_filter1d(rng.standard_normal(X.shape), width, axis=1, mode="nearest")
        X = X + noise * wiggle / wiggle.std(axis=1, keepdims=True)

    frames = np.stack(
        [
            from_pose(start, planar_rotation(heading)),
            np.broadcast_to(from_pose(_GOAL), (n_demos, 3, 3)),
        ],
        axis=1,
    )
    return Bunch(
        X=X,
        frames=frames,
        times=np.linspace(0.0, 1.0, n_steps),
        DESCR=(
            f"Generated reaching task (sklearn_tpgmr.datasets.make_reaching): {n_demos} demos, "
            f"{n_steps} steps, 2 features, 2 frames (0: start, x-axis along the exit direction; "
            f"1: goal at (-0.8, -0.8), entered from above); noise {noise:g} m."
        ),
    )
