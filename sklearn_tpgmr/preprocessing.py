"""Preparing raw demonstrations: bring recordings of different lengths to one number of steps.

The estimators take demonstrations of shape ``(n_demos, n_steps, n_features)``: every
demonstration must have the same number of steps. Recordings rarely do, so they are resampled on
a normalised time axis first (``t = 0`` at the first sample, ``t = 1`` at the last).
"""

import numpy as np

from ._validation import check_positive_int, check_times

__all__ = ["resample_demos"]


def interpolate_rows(u, values, grid):
    """Piecewise-linear interpolation of the rows of ``values`` along one axis, all columns at once.

    Parameters
    ----------
    u : ndarray of shape (n,)
        Strictly increasing sample positions.
    values : ndarray of shape (n, ...)
        Values at ``u``.
    grid : ndarray of shape (m,)
        Positions to interpolate at, within ``[u[0], u[-1]]`` (outside, the end segments are
        extended linearly).

    Returns
    -------
    resampled : ndarray of shape (m, ...)
        Equal to ``values[k]`` wherever ``grid`` hits a sample ``u[k]`` exactly, in particular at
        both ends when ``grid`` spans ``[u[0], u[-1]]``.
    """
    if u.shape[0] == 1:
        return np.repeat(values, grid.shape[0], axis=0)
    i = np.clip(np.searchsorted(u, grid, side="right") - 1, 0, u.shape[0] - 2)
    w = (grid - u[i]) / (u[i + 1] - u[i])
    w = w.reshape(w.shape + (1,) * (values.ndim - 1))
    return values[i] * (1.0 - w) + values[i + 1] * w


def resample_demos(demos, n_steps, *, times=None):
    """Resample demonstrations of different lengths to ``n_steps`` steps each.

    Each demonstration's time is normalised to ``[0, 1]`` (first to last sample) and its features
    are interpolated linearly at ``np.linspace(0, 1, n_steps)``. The first and last samples are
    kept exactly.

    Parameters
    ----------
    demos : sequence of array-like of shape (n_samples_i, n_features)
        Demonstrations; lengths may differ, the number of features may not. A 3-D array
        ``(n_demos, n_samples, n_features)`` is accepted too.
    n_steps : int
        Steps per resampled demonstration (at least 2).
    times : sequence of array-like of shape (n_samples_i,), default=None
        Time stamps of each demonstration's samples (strictly increasing, any origin and unit);
        ``None`` means equally spaced samples.

    Returns
    -------
    X : ndarray of shape (n_demos, n_steps, n_features)
        Ready for :meth:`sklearn_tpgmr.TPGMR.fit`.

    See Also
    --------
    sklearn_tpgmr.adapters.SawyerTrajectoryAdapter : does this for robot recordings, with
        orientations interpolated on the rotation group.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.preprocessing import resample_demos
    >>> demos = [np.array([[0.0], [1.0]]), np.array([[0.0], [3.0], [4.0]])]
    >>> resample_demos(demos, 3)[:, :, 0]
    array([[0. , 0.5, 1. ],
           [0. , 3. , 4. ]])
    """
    n_steps = check_positive_int(n_steps, "n_steps", minimum=2)
    if isinstance(demos, np.ndarray) and demos.dtype != object:
        demos = list(demos)
    if not hasattr(demos, "__len__") or isinstance(demos, str) or len(demos) == 0:
        raise ValueError(
            "demos must be a non-empty sequence of arrays of shape (n_samples_i, n_features); "
            f"found {type(demos).__name__}."
        )
    if times is not None and len(times) != len(demos):
        raise ValueError(f"times has {len(times)} entries, but there are {len(demos)} demos.")
    grid = np.linspace(0.0, 1.0, n_steps)
    out, n_features = [], None
    for m, demo in enumerate(demos):
        try:
            demo = np.asarray(demo, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"demos[{m}] must be an array of numbers ({exc}).") from None
        if demo.ndim != 2 or demo.shape[0] == 0:
            raise ValueError(
                f"demos[{m}] must have shape (n_samples, n_features) with n_samples >= 1; found "
                f"shape {demo.shape}."
            )
        if n_features is None:
            n_features = demo.shape[1]
        elif demo.shape[1] != n_features:
            raise ValueError(
                f"demos[{m}] has {demo.shape[1]} features, but demos[0] has {n_features}."
            )
        if not np.all(np.isfinite(demo)):
            row = int(np.argmax(~np.all(np.isfinite(demo), axis=1)))
            raise ValueError(f"demos[{m}] must be finite; found NaN or inf in row {row}.")
        n = demo.shape[0]
        if times is None:
            u = np.linspace(0.0, 1.0, n)
        else:
            t = check_times(times[m], n, name=f"times[{m}]", steps_of=f"demos[{m}]")
            u = (t - t[0]) / (t[-1] - t[0]) if n > 1 else np.zeros(1)
        out.append(interpolate_rows(u, demo, grid))
    return np.stack(out)
