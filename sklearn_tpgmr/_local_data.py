"""The data EM sees: every point's time stamp and local coordinates in every frame.

Also the per-dimension scale of the regulariser those data imply, and the estimators' ``times``
parameter resolved into stamps; shared by TP-GMM, its regressors and the pose model.
"""

import functools

import numpy as np

from ._validation import check_times
from .frames import to_local

__all__ = ["local_data", "regularization_scale", "resolve_times"]


def local_data(X, frames, times):
    """Stack ``[t, A_j^{-1}(x - b_j)]`` for every point and frame.

    Parameters
    ----------
    X : ndarray of shape (n_demos, n_steps, d)
    frames : ndarray of shape (n_demos, P, d+1, d+1) or (n_demos, n_steps, P, d+1, d+1)
    times : ndarray of shape (n_steps,)

    Returns
    -------
    data : ndarray of shape (n_demos * n_steps, P, d + 1)
        Time in column 0, local coordinates after it (paper eq. 2 with the time block of A = 1).

    Examples
    --------
    One demonstration of two steps along x, seen from a frame at the origin and from one at
    ``(2, 0)``:

    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_pose
    >>> from sklearn_tpgmr.mixture import local_data
    >>> X = np.array([[[1.0, 0.0], [2.0, 0.0]]])
    >>> frames = np.stack([from_pose([0.0, 0.0]), from_pose([2.0, 0.0])])[None]
    >>> local_data(X, frames, np.array([0.0, 1.0]))
    array([[[ 0.,  1.,  0.],
            [ 0., -1.,  0.]],
    <BLANKLINE>
           [[ 1.,  2.,  0.],
            [ 1.,  0.,  0.]]])
    """
    n, T, d = X.shape
    P = frames.shape[-3]
    out = np.empty((n, T, P, d + 1))
    out[..., 0] = times[:, None]
    if frames.ndim == 4:
        # One inverse per demonstration and frame, applied to all its steps (to_local solves a
        # system per point), with the steps innermost: the broadcast subtraction then runs
        # along them rather than along the d coordinates of each point.
        A, b = frames[..., :-1, :-1], frames[..., :-1, -1]
        B = np.linalg.inv(A)  # (n, P, d, d)
        diff = np.ascontiguousarray(X.transpose(0, 2, 1))[:, None] - b[..., None]  # (n, P, d, T)
        out[..., 1:] = np.matmul(B, diff).transpose(0, 3, 1, 2)
    else:
        out[..., 1:] = to_local(X, frames)
    return out.reshape(n * T, P, d + 1)


def regularization_scale(data, reg_covar_scale="absolute"):
    """Per-frame, per-dimension factors of ``reg_covar``: ``(P, D)`` from local data ``(N, P, D)``.

    ``"absolute"``: ones (``reg_covar`` is in the units of the data, as PbDlib). ``"relative"``:
    the variance of the time stamps for the time dimension and, in every frame, the mean
    variance of the local coordinates for its spatial dimensions, so that ``reg_covar`` is a
    fraction of the data's spread and the model does not depend on the units (it is the same
    model for positions in metres or in millimetres, or times in seconds or in steps). Shared by
    every estimator built on a TP-GMM (EM, the ``"gmr"`` fusion and the frame relevance).
    """
    P, D = data.shape[1:]
    if reg_covar_scale == "absolute":
        return np.ones((P, D))
    variance = data.var(axis=0)  # (P, D)
    spatial = variance[:, 1:].mean(axis=1)
    # Varying by more than round-off: a range of a few units in the last place is none.
    varies = np.ptp(data, axis=0) > 8 * np.finfo(float).eps * np.abs(data).max(axis=0)
    if not (varies[0, 0] and np.all(varies[:, 1:].any(axis=1))):
        what = f"the local coordinates in frame {int(np.argmin(varies[:, 1:].any(axis=1)))}"
        if not varies[0, 0]:
            what = "the time stamps"
        raise ValueError(
            f"reg_covar_scale='relative' scales reg_covar by the data's variance, but {what} do "
            "not vary; use reg_covar_scale='absolute'."
        )
    return np.column_stack([np.full(P, variance[0, 0]), np.repeat(spatial[:, None], D - 1, 1)])


@functools.lru_cache(maxsize=32)
def _default_times(n_steps):
    """``np.linspace(0, 1, n_steps)``, once per number of steps (read-only)."""
    times = np.linspace(0.0, 1.0, n_steps)
    times.flags.writeable = False
    return times


def resolve_times(times, n_steps):
    """The estimator's ``times`` parameter as validated stamps (``None``: ``linspace(0, 1)``)."""
    if times is None:
        return _default_times(n_steps).copy()  # a copy: every fitted times_ its own
    # A copy, so that the fitted times_ never aliases the user's parameter.
    return check_times(times, n_steps).copy()
