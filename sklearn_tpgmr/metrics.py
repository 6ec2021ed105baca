"""Trajectory metrics over arrays of shape ``(n_trajectories, n_steps, n_features)``.

Arguments follow scikit-learn's order, ``(y_true, y_pred)``; each metric is the mean over
trajectories of that trajectory's figure.
"""

import numpy as np

__all__ = ["trajectory_rmse", "mean_euclidean_error"]


def _check_pair(y_true, y_pred):
    y_true = np.asarray(y_true, dtype=float)
    y_pred = np.asarray(y_pred, dtype=float)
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


def _step_errors(y_true, y_pred):
    """Euclidean error of every step, ``(n_trajectories, n_steps)``."""
    y_true, y_pred = _check_pair(y_true, y_pred)
    return np.linalg.norm(y_true - y_pred, axis=-1)


def trajectory_rmse(y_true, y_pred, *, per_trajectory=False):
    """Root mean squared Euclidean error over steps, averaged over trajectories.

    ``sqrt(mean_n ||y_true[m, n] - y_pred[m, n]||^2)`` for each trajectory ``m``.

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_trajectories, n_steps, n_features)
    per_trajectory : bool, default=False
        Return one figure per trajectory instead of their mean.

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
    err = np.sqrt(np.mean(_step_errors(y_true, y_pred) ** 2, axis=1))
    return err if per_trajectory else float(np.mean(err))


def mean_euclidean_error(y_true, y_pred, *, per_trajectory=False):
    """Mean over steps of the Euclidean error, averaged over trajectories.

    This is the figure the paper's Table I prints under the caption "RMSE" (see the user guide's
    page on departures from the paper).

    Parameters
    ----------
    y_true, y_pred : array-like of shape (n_trajectories, n_steps, n_features)
    per_trajectory : bool, default=False
        Return one figure per trajectory instead of their mean.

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
    err = np.mean(_step_errors(y_true, y_pred), axis=1)
    return err if per_trajectory else float(np.mean(err))
