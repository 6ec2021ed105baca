"""Validation of the tracker's inputs: reproductions, start states, via-points, pose layouts."""

import numbers
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from .. import _gaussian as G
from .._validation import _as_float_array, _check_finite, check_times


class Layout(NamedTuple):
    """What the plan's dimensions are: ``reference`` and ``cov`` over them, and their meaning.

    ``columns``: the reproduction's columns of the plan's Euclidean dimensions ``dims``;
    ``rotation``: the first of the plan's three tangent-space orientation dimensions (None when
    the orientation is not tracked); ``omega0``: the start's orientation in that tangent space.
    """

    reference: np.ndarray
    cov: np.ndarray
    columns: np.ndarray
    dims: np.ndarray
    rotation: int | None = None
    omega0: np.ndarray | None = None


def _quaternion_columns(orientation, n):
    quat = np.atleast_1d(np.asarray(orientation))
    if quat.shape == (1,) and np.issubdtype(quat.dtype, np.integer):
        quat = quat[0] + np.arange(4)
    if (
        quat.shape != (4,)
        or not np.issubdtype(quat.dtype, np.integer)
        or np.any(np.diff(quat) != 1)
        or quat[0] < 0
        or quat[-1] >= n
    ):
        raise ValueError(
            "orientation must name four consecutive quaternion columns of mean, as the first "
            f"index (an int) or the four indices, within its {n} columns; found {orientation!r}."
        )
    return quat


def tracked_layout(mean, cov, orientation, q0):
    """The dimensions to plan: all columns; a pose's Euclidean ones; or those and its tangent."""
    mean = _as_float_array(mean, "mean")
    columns = np.arange(mean.shape[-1] if mean.ndim else 0)
    if orientation is None:
        if q0 is not None:
            raise ValueError(
                "q0 is an orientation: it needs orientation= (the quaternion columns)."
            )
        return Layout(mean, cov, columns, columns)
    n = columns.shape[0]
    quat = _quaternion_columns(orientation, n)
    cov = _as_float_array(cov, "cov")
    if cov.shape[-2:] != (n - 1, n - 1):
        raise ValueError(
            f"cov of a pose reproduction must be ({n - 1}, {n - 1}) per step (the tangent "
            f"space, as predict(..., return_cov=True) gives); found {cov.shape}."
        )
    keep = np.setdiff1d(columns, quat)
    k = int(quat[0])
    tangent = np.r_[np.arange(k), np.arange(k + 3, n - 1)]  # the Euclidean rows of cov
    if q0 is None:
        return Layout(mean[..., keep], cov[..., tangent[:, None], tangent], keep, np.arange(n - 4))
    _check_mean(mean)
    omega0 = tangent_of(mean[:, 0, quat], q0)
    reference = np.zeros(mean.shape[:-1] + (n - 1,))
    reference[..., tangent] = mean[..., keep]  # the orientation's reference is 0 in its tangent
    return Layout(reference, cov, keep, tangent, k, omega0)


def tangent_of(reference, q0):
    """Body-frame rotation vectors ``log(q_ref^-1 q0)`` of the start orientations, (Q, 3)."""
    q = _as_float_array(q0, "q0")
    n_queries = reference.shape[0]
    if q.shape not in ((4,), (n_queries, 4)):
        raise ValueError(
            f"q0 must have shape (4,) or ({n_queries}, 4) (unit quaternions x, y, z, w); found "
            f"{q.shape}."
        )
    _check_finite(q, "q0")
    norm = np.linalg.norm(q, axis=-1)
    if np.any(norm < 1e-6):
        raise ValueError("q0 must hold unit quaternions (x, y, z, w); found one of norm 0.")
    q = np.array(np.broadcast_to(q / norm[..., None], reference.shape))  # scipy needs writable
    return (Rotation.from_quat(reference).inv() * Rotation.from_quat(q)).as_rotvec()


def _check_mean(mean):
    mean = _as_float_array(mean, "mean")
    if mean.ndim != 3:
        hint = " One reproduction of shape (n_steps, n_dims) needs a leading axis: mean[None]."
        raise ValueError(
            "mean must be a 3-D array of shape (n_queries, n_steps, n_dims); found "
            f"{mean.ndim}-D array of shape {mean.shape}.{hint if mean.ndim == 2 else ''}"
        )
    if 0 in mean.shape or mean.shape[1] < 2:
        raise ValueError(f"mean needs at least 2 steps and 1 dimension; found shape {mean.shape}.")
    _check_finite(mean, "mean")
    return mean


def _check_reference(mean, cov, times):
    mean = _check_mean(mean)
    cov = _as_float_array(cov, "cov")
    expected = mean.shape + (mean.shape[-1],)
    if cov.shape != expected:
        raise ValueError(
            f"cov must have shape {expected} (one covariance per query and step, as "
            f"predict(..., return_cov=True) gives); found {cov.shape}."
        )
    _check_finite(cov, "cov")
    return mean, cov, check_times(times, mean.shape[1])


def _check_x0(x0, mean, order):
    n_queries, _, n_dims = mean.shape
    state = np.zeros((n_queries, order, n_dims))
    if x0 is None:
        state[:, 0] = mean[:, 0]
        return state.reshape(n_queries, -1)
    x = _as_float_array(x0, "x0")
    if x.ndim == 1:
        x = np.broadcast_to(x, (n_queries, x.shape[0]))
    if x.ndim == 2:
        x = x[:, None, :]
    if x.ndim != 3 or x.shape[0] != n_queries or x.shape[2] != n_dims or x.shape[1] > order:
        raise ValueError(
            f"x0 must have shape ({n_dims},), ({n_queries}, {n_dims}) or ({n_queries}, m, "
            f"{n_dims}) with m <= order = {order} (position, then derivatives); found "
            f"{np.shape(x0)}."
        )
    _check_finite(x, "x0")
    state[:, : x.shape[1]] = x
    return state.reshape(n_queries, -1)


def _via_precision(value, n_dims, i):
    lam = _as_float_array(value, f"via_points[{i}] precision")
    _check_finite(lam, f"via_points[{i}] precision")
    if lam.ndim == 0:
        lam = lam * np.eye(n_dims)
    elif lam.shape == (n_dims,):
        lam = np.diag(lam)
    elif lam.shape != (n_dims, n_dims):
        raise ValueError(
            f"via_points[{i}] precision must be a float, shape ({n_dims},) or ({n_dims}, "
            f"{n_dims}); found shape {lam.shape}."
        )
    lam = G.symmetrize(lam)
    if np.linalg.eigvalsh(lam)[0] <= 0:
        raise ValueError(
            f"via_points[{i}] precision must be positive definite; found eigenvalues "
            f"{np.linalg.eigvalsh(lam).round(6).tolist()}."
        )
    return lam


def _add_via_points(via_points, precision, info, times, dims):
    """Fold each via-point into its step's Gaussian: precisions add, so do informations.

    Via-points are over the plan's dimensions ``dims`` (its Euclidean ones).
    """
    if via_points is None:
        return precision, info
    if not isinstance(via_points, list | tuple):
        raise TypeError(
            "via_points must be a list of (time, position, precision) tuples; found "
            f"{type(via_points).__name__}."
        )
    n_dims, n_queries = len(dims), info.shape[2]
    precision, info = precision.copy(), info.copy()
    block = np.ix_(dims, dims)
    for i, item in enumerate(via_points):
        if not isinstance(item, list | tuple) or len(item) != 3:
            raise ValueError(
                f"via_points[{i}] must be a (time, position, precision) tuple; found {item!r}."
            )
        time, position, lam = item
        if not isinstance(time, numbers.Real) or not times[0] < time <= times[-1]:
            raise ValueError(
                f"via_points[{i}] time must be a number in ({times[0]:g}, {times[-1]:g}] (the "
                f"plan starts at x0 at {times[0]:g}); found {time!r}."
            )
        step = int(np.argmin(np.abs(times - time)))
        step = max(step, 1)
        p = _as_float_array(position, f"via_points[{i}] position")
        if p.shape not in ((n_dims,), (n_queries, n_dims)):
            raise ValueError(
                f"via_points[{i}] position must have shape ({n_dims},) or ({n_queries}, "
                f"{n_dims}); found {p.shape}."
            )
        _check_finite(p, f"via_points[{i}] position")
        lam = _via_precision(lam, n_dims, i)
        precision[block + (step,)] += lam[..., None]
        info[dims, step] += lam @ np.broadcast_to(p, (n_queries, n_dims)).T
    return precision, info
