"""Rotation vectors and quaternions of orientation sequences, continuous along them."""

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["continuous_rotvec", "quaternions_from_rotvec"]

_TWO_PI = 2.0 * np.pi


def continuous_rotvec(quaternions, reference=None):
    """Rotation vectors of quaternion sequences, continuous along the sequence axis.

    A rotation has many rotation vectors, ``r + 2πk r/|r|``; scipy returns the one with angle in
    ``[0, π]``, which jumps when the angle passes π and ignores the quaternion's sign. Here the
    axis is kept on one side from step to step and the signed angle is unwrapped, so each step
    gets the equivalent rotation vector nearest the previous one (up to the change of axis
    between steps), and the first step gets the one nearest ``reference``.

    Parameters
    ----------
    quaternions : array-like of shape (..., n_steps, 4)
        Quaternions ``(x, y, z, w)`` in any sign; need not be normalised.
    reference : array-like of shape (3,), default=None
        Rotation vector the first step of each sequence should be near; ``None`` keeps scipy's
        (angle ``<= π``).

    Returns
    -------
    rotvec : ndarray of shape (..., n_steps, 3)

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from sklearn_tpgmr.adapters.rotations import continuous_rotvec
    >>> angles = np.linspace(0.9, 1.1, 5) * np.pi            # through π about z
    >>> q = Rotation.from_rotvec(angles[:, None] * [0, 0, 1]).as_quat()
    >>> (continuous_rotvec(q)[:, 2] / np.pi).round(2)
    array([0.9 , 0.95, 1.  , 1.05, 1.1 ])
    """
    q = np.asarray(quaternions, dtype=float)
    if q.ndim < 2 or q.shape[-1] != 4:
        raise ValueError(f"quaternions must have shape (..., n_steps, 4); found {q.shape}.")
    lead = q.shape[:-1]
    r = Rotation.from_quat(q.reshape(-1, 4)).as_rotvec().reshape(lead + (3,))
    theta = np.linalg.norm(r, axis=-1)
    axis = r / np.where(theta > 0, theta, 1.0)[..., None]
    axis[theta == 0] = (1.0, 0.0, 0.0)  # identity: any axis, the angle is 0
    dots = np.sum(axis[..., 1:, :] * axis[..., :-1, :], axis=-1)
    sign = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=-1)
    sign = np.concatenate([np.ones(lead[:-1] + (1,)), sign], axis=-1)
    axis = sign[..., None] * axis
    phi = np.unwrap(sign * theta, period=_TWO_PI, axis=-1)
    if reference is not None:
        ref = np.asarray(reference, dtype=float).reshape(3)
        along = axis[..., 0, :] @ ref
        k = np.round((along - phi[..., 0]) / _TWO_PI)
        phi = phi + _TWO_PI * k[..., None]
    return phi[..., None] * axis


def quaternions_from_rotvec(rotvec):
    """Quaternions ``(x, y, z, w)`` of rotation-vector sequences, sign-continuous along them.

    The first quaternion of each sequence has ``w >= 0``; each next one is on the same side as
    the previous (positive dot product), as a robot controller expects.

    Parameters
    ----------
    rotvec : array-like of shape (..., n_steps, 3)

    Returns
    -------
    quaternions : ndarray of shape (..., n_steps, 4)

    Examples
    --------
    Two nearby orientations about z, 0.9 and 1.1 half turns, the second written with an angle
    below π the way :meth:`scipy.spatial.transform.Rotation.as_rotvec` gives it: scipy's
    quaternions (columns ``qz, qw``) jump to the other side, these do not.

    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from sklearn_tpgmr.adapters.rotations import quaternions_from_rotvec
    >>> rotvec = np.outer([0.9, -0.9], [0.0, 0.0, np.pi])
    >>> Rotation.from_rotvec(rotvec).as_quat().round(3)[:, 2:]
    array([[ 0.988,  0.156],
           [-0.988,  0.156]])
    >>> quaternions_from_rotvec(rotvec).round(3)[:, 2:]
    array([[ 0.988,  0.156],
           [ 0.988, -0.156]])
    """
    r = np.asarray(rotvec, dtype=float)
    lead = r.shape[:-1]
    q = Rotation.from_rotvec(r.reshape(-1, 3)).as_quat().reshape(lead + (4,))
    dots = np.sum(q[..., 1:, :] * q[..., :-1, :], axis=-1)
    first = np.where(q[..., :1, 3] < 0, -1.0, 1.0)
    sign = np.concatenate([first, first * np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=-1)], -1)
    return q * sign[..., None]
