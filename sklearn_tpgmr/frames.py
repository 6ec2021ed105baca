"""Homogeneous task frames: build them, invert them, and move demonstrations between frames.

A task frame ``j`` is an affine transform ``x_global = A_j x_local + b_j`` stored as the
homogeneous matrix ``[[A_j, b_j], [0, 1]]`` of shape ``(d + 1, d + 1)``, ``d`` being the number of
state features (time excluded). Frames for a set of demonstrations have shape
``(n_demos, n_frames, d + 1, d + 1)``, or ``(n_demos, n_steps, n_frames, d + 1, d + 1)`` when they
move during a demonstration.
"""

import numpy as np

__all__ = [
    "from_affine",
    "from_pose",
    "planar_rotation",
    "split",
    "invert",
    "to_local",
    "to_global",
]


def from_affine(A, b):
    """Stack orientation matrices and origins into homogeneous frames.

    Parameters
    ----------
    A : array-like of shape (..., d, d)
        Orientation (and scale) of each frame.
    b : array-like of shape (..., d)
        Origin of each frame in global coordinates.

    Returns
    -------
    frames : ndarray of shape (..., d + 1, d + 1)
        ``[[A, b], [0, 1]]`` for every leading index.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_affine
    >>> from_affine(np.eye(2), [1.0, 2.0])
    array([[1., 0., 1.],
           [0., 1., 2.],
           [0., 0., 1.]])
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2]:
        raise ValueError(f"A must have shape (..., d, d); found shape {A.shape}.")
    d = A.shape[-1]
    if b.shape[-1:] != (d,):
        raise ValueError(f"b must have shape (..., {d}) to match A; found shape {b.shape}.")
    lead = np.broadcast_shapes(A.shape[:-2], b.shape[:-1])
    frames = np.zeros(lead + (d + 1, d + 1))
    frames[..., :d, :d] = A
    frames[..., :d, d] = b
    frames[..., d, d] = 1.0
    return frames


def planar_rotation(angle):
    """Rotation matrices of planar angles (radians).

    Parameters
    ----------
    angle : array-like of shape (...)

    Returns
    -------
    R : ndarray of shape (..., 2, 2)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import planar_rotation
    >>> planar_rotation(np.pi / 2).round(12)
    array([[ 0., -1.],
           [ 1.,  0.]])
    """
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def from_pose(position, rotation=None, *, n_extra_dims=0):
    """Frames from positions and orientations, with identity on extra state dimensions.

    Parameters
    ----------
    position : array-like of shape (..., k)
        Frame origins (``k`` = 2 for planar tasks, 3 for Cartesian ones).
    rotation : None, array-like or scipy.spatial.transform.Rotation, default=None
        ``None`` for identity orientation; for ``k = 2`` planar angles of shape ``(...)`` (radians)
        or matrices ``(..., 2, 2)``; for ``k = 3`` a :class:`scipy.spatial.transform.Rotation`
        (stacked as the leading shape) or matrices ``(..., 3, 3)``.
    n_extra_dims : int, default=0
        State dimensions after the position that the frame leaves unchanged (identity orientation
        and zero offset), e.g. an orientation vector and a hand signal.

    Returns
    -------
    frames : ndarray of shape (..., k + n_extra_dims + 1, k + n_extra_dims + 1)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_pose
    >>> from_pose([1.0, 0.0], np.pi).round(12)
    array([[-1., -0.,  1.],
           [ 0., -1.,  0.],
           [ 0.,  0.,  1.]])
    >>> from_pose([0.5, 0.2, 0.1], n_extra_dims=4).shape
    (8, 8)
    """
    position = np.asarray(position, dtype=float)
    if position.ndim < 1:
        raise ValueError(f"position must have shape (..., k); found a scalar {position!r}.")
    k = position.shape[-1]
    if rotation is None:
        R = np.broadcast_to(np.eye(k), position.shape[:-1] + (k, k))
    elif hasattr(rotation, "as_matrix"):
        if k != 3:
            raise ValueError(f"a scipy Rotation needs 3-D positions; found position dimension {k}.")
        R = rotation.as_matrix()
    else:
        R = np.asarray(rotation, dtype=float)
        if k == 2 and R.shape[-2:] != (2, 2):
            R = planar_rotation(R)
        if R.shape[-2:] != (k, k):
            raise ValueError(
                f"rotation must be matrices of shape (..., {k}, {k}) (or planar angles for 2-D "
                f"positions); found shape {R.shape}."
            )
    if not isinstance(n_extra_dims, (int, np.integer)) or n_extra_dims < 0:
        raise ValueError(f"n_extra_dims must be a non-negative int; found {n_extra_dims!r}.")
    lead = np.broadcast_shapes(R.shape[:-2], position.shape[:-1])
    d = k + n_extra_dims
    A = np.broadcast_to(np.eye(d), lead + (d, d)).copy()
    A[..., :k, :k] = R
    b = np.zeros(lead + (d,))
    b[..., :k] = position
    return from_affine(A, b)


def split(frames):
    """Orientation blocks ``A`` and origins ``b`` of homogeneous frames.

    Parameters
    ----------
    frames : ndarray of shape (..., d + 1, d + 1)

    Returns
    -------
    A : ndarray of shape (..., d, d)
    b : ndarray of shape (..., d)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_affine, split
    >>> A, b = split(from_affine(2 * np.eye(2), [1.0, 0.0]))
    >>> A, b
    (array([[2., 0.],
           [0., 2.]]), array([1., 0.]))
    """
    frames = np.asarray(frames, dtype=float)
    d = frames.shape[-1] - 1
    return frames[..., :d, :d], frames[..., :d, d]


def invert(frames):
    """Inverse transforms ``[[A^-1, -A^-1 b], [0, 1]]``.

    Parameters
    ----------
    frames : ndarray of shape (..., d + 1, d + 1)

    Returns
    -------
    inverse : ndarray of shape (..., d + 1, d + 1)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_pose, invert
    >>> F = from_pose([1.0, 2.0], 0.3)
    >>> np.allclose(invert(F) @ F, np.eye(3))
    True
    """
    A, b = split(frames)
    A_inv = np.linalg.inv(A)
    return from_affine(A_inv, -np.einsum("...ij,...j->...i", A_inv, b))


def _broadcast_steps(frames, n_steps):
    """Frames as ``(n, n_steps or 1, P, d+1, d+1)`` whether static or time-varying."""
    frames = np.asarray(frames, dtype=float)
    if frames.ndim == 4:
        return frames[:, None]
    if frames.shape[1] not in (1, n_steps):
        raise ValueError(
            f"time-varying frames must have {n_steps} steps to match X; found {frames.shape[1]}."
        )
    return frames


def to_local(X, frames):
    """Project demonstrations into every task frame: :math:`A_j^{-1} (x - b_j)` (paper eq. 2).

    Parameters
    ----------
    X : ndarray of shape (n_demos, n_steps, d)
    frames : ndarray of shape (n_demos, n_frames, d + 1, d + 1) or \
            (n_demos, n_steps, n_frames, d + 1, d + 1)

    Returns
    -------
    X_local : ndarray of shape (n_demos, n_steps, n_frames, d)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_pose, to_local
    >>> F = from_pose([[[1.0, 0.0], [0.0, 1.0]]])          # 1 demo, 2 frames
    >>> to_local(np.zeros((1, 3, 2)), F)[0, 0]
    array([[-1.,  0.],
           [ 0., -1.]])
    """
    X = np.asarray(X, dtype=float)
    F = _broadcast_steps(frames, X.shape[1])
    A, b = split(F)
    diff = X[:, :, None, :] - b
    return np.linalg.solve(A, diff[..., None])[..., 0]


def to_global(X_local, frames):
    """Map local coordinates back to the global frame: ``A_j x + b_j``.

    Parameters
    ----------
    X_local : ndarray of shape (n_demos, n_steps, n_frames, d)
    frames : ndarray of shape (n_demos, n_frames, d + 1, d + 1) or \
            (n_demos, n_steps, n_frames, d + 1, d + 1)

    Returns
    -------
    X : ndarray of shape (n_demos, n_steps, n_frames, d)
        The global coordinates seen from each frame (identical across frames when ``X_local``
        came from :func:`to_local`).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_pose, to_local, to_global
    >>> F = from_pose([[[1.0, 0.0], [0.0, 1.0]]], [[0.3, -1.2]])
    >>> X = np.arange(6.0).reshape(1, 3, 2)
    >>> np.allclose(to_global(to_local(X, F), F), X[:, :, None, :])
    True
    """
    X_local = np.asarray(X_local, dtype=float)
    F = _broadcast_steps(frames, X_local.shape[1])
    A, b = split(F)
    return np.einsum("...ij,...j->...i", A, X_local) + b
