"""How far a query's frames are from the demonstrated ones: an extrapolation score per query.

TP-GMR's reproductions move exactly with a rigid motion applied to all the frames of a
situation together, so what decides whether a query is an interpolation or an extrapolation is
how the frames sit *relative to each other*. :func:`extrapolation_score` measures that: the
pose of every frame in the coordinates of a reference frame, compared with the same relative
poses in the demonstrations through a Mahalanobis distance.
"""

import numpy as np
from sklearn.covariance import LedoitWolf

from ._validation import check_frames

__all__ = ["extrapolation_score", "relative_poses"]


def relative_poses(frames, reference=0):
    """The pose of every other frame in the reference frame's coordinates, as a vector.

    For each frame ``j`` other than ``reference`` (in order), the homogeneous transform
    ``F_ref^{-1} F_j`` gives its origin (``d`` numbers) and its orientation block (``d * d``,
    row by row); they are stacked into one vector per situation.

    Parameters
    ----------
    frames : array-like of shape (n, n_frames, d + 1, d + 1)
        The frames of ``n`` situations.
    reference : int, default=0
        The frame the others are seen from.

    Returns
    -------
    poses : ndarray of shape (n, (n_frames - 1) * (d + d * d))

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_pose
    >>> from sklearn_tpgmr.extrapolation import relative_poses
    >>> frames = np.stack([from_pose([1.0, 0.0], np.pi / 2), from_pose([1.0, 2.0])])[None]
    >>> relative_poses(frames).round(6)  # 2 m ahead along the first frame's x, turned -90°
    array([[ 2.,  0.,  0.,  1., -1.,  0.]])
    """
    frames = check_frames(frames)
    if frames.ndim != 4:
        raise ValueError(
            f"frames must be static, (n, n_frames, d+1, d+1); found shape {frames.shape}."
        )
    P = frames.shape[1]
    if P < 2:
        raise ValueError(f"relative poses need at least 2 frames; found {P}.")
    if not -P <= reference < P:
        raise ValueError(f"reference {reference!r} out of range for {P} frames.")
    reference %= P
    d = frames.shape[-1] - 1
    others = [j for j in range(P) if j != reference]
    relative = np.linalg.solve(frames[:, reference, None], frames[:, others])  # (n, P-1, ...)
    origin = relative[..., :d, d]
    orientation = relative[..., :d, :d].reshape(relative.shape[:2] + (d * d,))
    return np.concatenate([origin, orientation], axis=-1).reshape(frames.shape[0], -1)


def extrapolation_score(train_frames, frames, *, reference=0):
    """Mahalanobis distance of each query's relative frame poses from the demonstrated ones.

    Definition: every situation is described by :func:`relative_poses` (each frame's origin
    and orientation in the reference frame's coordinates). Each entry of that vector is
    standardised by its spread over the demonstrations (an entry that does not vary there
    keeps its units, with a floor of ``1e-6`` times its scale), and the score of a query is
    ``sqrt((z - m)^T S^{-1} (z - m))``, with ``m`` and ``S`` the mean and the Ledoit-Wolf
    shrunk covariance of the demonstrations' standardised vectors (a few demonstrations do not
    determine a full covariance). It is 0 at the demonstrations' mean, around ``sqrt(k)`` for
    ``k`` entries at a typical demonstration, and grows linearly with the distance outside.
    It is unchanged by a rigid motion or a change of units applied to all the frames
    together.

    Parameters
    ----------
    train_frames : array-like of shape (n_demos, n_frames, d + 1, d + 1)
        The demonstrations' frames (at least 2).
    frames : array-like of shape (n_queries, n_frames, d + 1, d + 1)
        The queries' frames.
    reference : int, default=0
        The frame the others are seen from.

    Returns
    -------
    score : ndarray of shape (n_queries,)
        Larger is further from what was demonstrated.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.extrapolation import extrapolation_score
    >>> data = make_reaching(random_state=0)
    >>> far = data.frames[:1].copy()
    >>> far[0, 0, :2, 2] += [5.0, 5.0]  # the start frame 7 m away
    >>> near, away = extrapolation_score(data.frames, np.concatenate([data.frames[:1], far]))
    >>> bool(away > 10 * near)
    True
    """
    train = relative_poses(train_frames, reference)
    query = relative_poses(frames, reference)
    if query.shape[1] != train.shape[1]:
        raise ValueError(
            f"frames hold {query.shape[1]} pose entries per situation, the training frames "
            f"{train.shape[1]}: they need the same number of frames and dimensions."
        )
    if train.shape[0] < 2:
        raise ValueError(f"train_frames needs at least 2 situations; found {train.shape[0]}.")
    centre = train.mean(axis=0)
    scale = train.std(axis=0)
    scale = np.maximum(scale, 1e-6 * np.maximum(np.abs(centre), 1.0))
    shrunk = LedoitWolf(assume_centered=True).fit((train - centre) / scale)
    return np.sqrt(shrunk.mahalanobis((query - centre) / scale))
