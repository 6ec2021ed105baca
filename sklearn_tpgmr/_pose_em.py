"""TP-GMM on poses: the state layout, local poses and the EM steps on ``R × R^e × S^3`` (private).

A pose state holds Euclidean features (three positions first, then any extras such as a hand
signal) and one orientation as a unit quaternion ``(x, y, z, w)`` in four consecutive columns.
Each frame's Gaussian lives on ``R × R^e × S^3`` (time, Euclidean features, orientation): its
mean is a point there, its covariance is over the tangent space at the mean, ``[t, e, ω]``
(``1 + e + 3`` dimensions, ω a body-frame rotation vector; see :mod:`sklearn_tpgmr.manifold`).

Internally the arrays are in the *canonical* order: time, the Euclidean features in column
order, then the orientation. The estimators' fitted attributes use the *user* order, the columns
of ``X`` (the quaternion in place in ``means_``; in ``covariances_`` its three rotation-vector
coordinates where the four quaternion columns are).
"""

import numbers
import warnings

import numpy as np
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning
from sklearn.utils import check_random_state

from . import _gaussian as G
from ._em_init import time_bins
from ._validation import check_n_components
from .frames import from_affine, split
from .manifold import frechet_mean, log_map, polar_rotation, quat_inverse, quat_multiply
from .mixture import _degenerate, local_data, regularization_scale

_LOG_2PI = np.log(2.0 * np.pi)
# Input quaternions whose norms differ from 1 by more than this are an error (rounded logs pass).
_UNIT_TOL = 1e-3


class PoseLayout:
    """Where the quaternion and the Euclidean features are in a state of ``n_features`` columns.

    ``orientation``: the first of four consecutive quaternion columns (an int), or their four
    indices. The other columns are Euclidean; the first three of them are the position, which the
    frames' rotations act on.
    """

    def __init__(self, orientation, n_features):
        cols = np.atleast_1d(np.asarray(orientation))
        if cols.size == 1 and np.issubdtype(cols.dtype, np.integer):
            cols = cols[0] + np.arange(4)
        if (
            not np.issubdtype(cols.dtype, np.integer)
            or cols.shape != (4,)
            or np.any(np.diff(cols) != 1)
            or cols[0] < 0
            or cols[-1] >= n_features
        ):
            raise ValueError(
                "orientation must name four consecutive quaternion columns (x, y, z, w) of X, as "
                f"the first index (an int) or the four indices, within the {n_features} features; "
                f"found {orientation!r}."
            )
        if n_features - 4 < 3:
            raise ValueError(
                "a pose state needs three position columns besides the quaternion; X has "
                f"{n_features} features, {n_features - 4} of them Euclidean."
            )
        self.n_features = n_features
        self.start = int(cols[0])
        self.quat = cols.astype(int)
        self.eucl = np.setdiff1d(np.arange(n_features), cols)
        self.n_eucl = n_features - 4
        # Tangent coordinates: canonical [e..., ω] -> user order (ω where the quaternion was).
        k, e = self.start, self.n_eucl
        self.tangent_perm = np.r_[np.arange(k), e + np.arange(3), np.arange(k, e)]

    # -- user <-> canonical ----------------------------------------------------------------
    def split_state(self, X):
        """Euclidean features and quaternions of states ``(..., n_features)``."""
        return X[..., self.eucl], X[..., self.quat]

    def join_state(self, e, q):
        """States ``(..., n_features)`` from Euclidean features and quaternions."""
        X = np.empty(e.shape[:-1] + (self.n_features,))
        k = self.start  # the Euclidean columns: those before the quaternion and after it
        X[..., :k] = e[..., :k]
        X[..., k : k + 4] = q
        X[..., k + 4 :] = e[..., k:]
        return X

    def means_to_user(self, means_e, means_q):
        """``[t, x]`` means ``(..., 1 + n_features)`` from canonical ``[t, e]`` and ``q``."""
        return np.concatenate([means_e[..., :1], self.join_state(means_e[..., 1:], means_q)], -1)

    def means_from_user(self, means):
        """Canonical ``[t, e]`` and ``q`` from ``[t, x]`` means."""
        e, q = self.split_state(means[..., 1:])
        return np.concatenate([means[..., :1], e], axis=-1), q

    def tangent_to_user(self, cov, with_time=True):
        """Tangent covariances from the canonical order to the user's (time first if present)."""
        perm = np.r_[0, 1 + self.tangent_perm] if with_time else self.tangent_perm
        return cov[..., perm[:, None], perm]

    def tangent_from_user(self, cov, with_time=True):
        """Tangent covariances from the user's order to the canonical one."""
        perm = np.r_[0, 1 + self.tangent_perm] if with_time else self.tangent_perm
        inv = np.argsort(perm)
        return cov[..., inv[:, None], inv]


def check_pose_layout(orientation, n_features):
    """The estimator's ``orientation`` parameter as a :class:`PoseLayout` (``None``: Euclidean)."""
    if orientation is None:
        return None
    if isinstance(orientation, (bool, np.bool_)) or not (
        isinstance(orientation, numbers.Integral) or np.ndim(orientation) == 1
    ):
        raise TypeError(
            "orientation must be None, an int (the first of four quaternion columns) or four "
            f"column indices; found {type(orientation).__name__} {orientation!r}."
        )
    return PoseLayout(orientation, n_features)


def check_unit_quaternions(q, name="X"):
    """Unit quaternions, normalised; an error naming ``name`` when a norm is far from 1."""
    norm = np.linalg.norm(q, axis=-1)
    bad = np.abs(norm - 1.0) > _UNIT_TOL
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"the orientation columns of {name} must hold unit quaternions (x, y, z, w); found "
            f"norm {norm[where]:.6g} at index {where} ({np.count_nonzero(bad)} such rows)."
        )
    return q / norm[..., None]


def pose_frames(frames, layout, name="frames"):
    """Euclidean frames ``(..., e+1, e+1)`` and their rotations ``(..., 4)`` from full frames.

    The frames act on the Euclidean columns; the quaternion rows and columns of ``A`` must be the
    identity's and their offsets zero. The rotation is the polar factor of the position block.
    """
    A, b = split(frames)
    qcols, ecols = layout.quat, layout.eucl
    eye = np.zeros((layout.n_features, 4))
    eye[qcols, np.arange(4)] = 1.0
    off = max(
        np.abs(A[..., :, qcols] - eye).max(initial=0.0),
        np.abs(A[..., qcols, :] - eye.T).max(initial=0.0),
        np.abs(b[..., qcols]).max(initial=0.0),
    )
    if off > 1e-12:
        raise ValueError(
            f"{name} of a pose model act on the Euclidean columns: the rows and columns of A for "
            f"the quaternion columns {qcols.tolist()} must be those of the identity and their "
            f"offsets zero (the rotation of the position block turns orientations); found a "
            f"deviation of {off:.3g}. Build them with frames.from_pose(position, rotation, "
            "n_extra_dims=n_features - 3)."
        )
    A_e = A[..., ecols[:, None], ecols]
    return from_affine(A_e, b[..., ecols]), polar_rotation(A_e[..., :3, :3])


def local_poses(X, frames, times, layout):
    """Local data ``[t, A⁻¹(e - b)]`` ``(N, P, 1+e)`` and orientations ``q_j⁻¹ ⊗ q`` ``(N, P, 4)``.

    ``frames`` are validated full frames, static ``(n, P, ...)`` or moving ``(n, T, P, ...)``.
    """
    e, q = layout.split_state(X)
    q = check_unit_quaternions(q)
    frames_e, q_frames = pose_frames(frames, layout)
    data = local_data(e, frames_e, times)
    n, T = X.shape[:2]
    P = frames.shape[-3]
    if q_frames.ndim == 3:  # static: (n, P, 4) -> (n, 1, P, 4)
        q_frames = q_frames[:, None]
    local_q = quat_multiply(quat_inverse(q_frames), q[:, :, None, :])  # (n, T, P, 4)
    return data, local_q.reshape(n * T, P, 4)


def pose_regularization(data, reg_covar, reg_covar_scale):
    """``reg_covar`` per frame and tangent dimension, ``(P, 1 + e + 3)``.

    Time and Euclidean dimensions as the Euclidean path scales them; the rotation dimensions are
    in radians², which a change of units of positions or times does not touch, so
    ``reg_covar`` is added to them as is under either ``reg_covar_scale``.
    """
    scale = regularization_scale(data, reg_covar_scale)
    return reg_covar * np.concatenate([scale, np.ones((scale.shape[0], 3))], axis=1)


# -- EM steps --------------------------------------------------------------------------------
def tangent_vectors(data, local_q, means_e, means_q):
    """``[t - μ_t, e - μ_e, Log_μq(q)]`` of every point at every component: ``(K, N, P, D)``."""
    return np.concatenate(
        [data[None] - means_e[:, None], log_map(means_q[:, None], local_q[None])], axis=-1
    )


def log_prob(data, local_q, params):
    """``log π_k + Σ_j log N(Log_μ(x^(j)) | 0, Σ_k^(j))`` of shape ``(K, N)``."""
    weights, means_e, means_q, cov = params
    K, P, D = cov.shape[:3]
    L = G.cholesky(cov)
    W = np.linalg.inv(L)
    log_det = 2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(axis=(-1, -2))  # (K,)
    z = np.einsum("kpij,knpj->knpi", W, tangent_vectors(data, local_q, means_e, means_q))
    maha = np.einsum("knpi,knpi->kn", z, z)
    return (np.log(weights) - 0.5 * (P * D * _LOG_2PI + log_det))[:, None] - 0.5 * maha


def _scatter(u, resp):
    """``Σ_n r_kn u_kn u_knᵀ`` per component and frame, ``(K, P, D, D)``."""
    return np.einsum("knpi,knpj->kpij", u * resp[:, :, None, None], u)


def m_step(data, local_q, resp, reg, init_q=None):
    """Priors, means (Gauss–Newton on the orientations) and tangent covariances.

    ``resp`` is ``(K, N)``; ``reg`` the diagonal regulariser ``(P, D)``; ``init_q`` the previous
    orientation means (``None``: start at each component's heaviest point).
    """
    N, P = data.shape[:2]
    nk = resp.sum(axis=1) + 10 * np.finfo(float).eps
    means_e = (resp @ data.reshape(N, -1)).reshape(-1, P, data.shape[2]) / nk[:, None, None]
    weights = np.broadcast_to(resp[:, :, None], resp.shape + (P,))
    q = np.broadcast_to(local_q[None], weights.shape + (4,))
    means_q = frechet_mean(q, weights, axis=1, init=init_q)
    u = tangent_vectors(data, local_q, means_e, means_q)
    cov = G.symmetrize(_scatter(u, resp) / nk[:, None, None, None]) + _diag(reg)
    return nk / N, means_e, means_q, cov


def _diag(reg):
    return reg[..., None] * np.eye(reg.shape[-1])


def init_time(data, local_q, n_components, reg):
    """PbDlib's time-based initialisation on poses: K equal time bins, unbiased covariances."""
    resp, counts = time_bins(data[:, 0, 0], n_components)
    weights, means_e, means_q, _ = m_step(data, local_q, resp, reg)
    u = tangent_vectors(data, local_q, means_e, means_q)
    cov = G.symmetrize(_scatter(u, resp) / (counts[:, None, None, None] - 1)) + _diag(reg)
    return counts / counts.sum(), means_e, means_q, cov


def init_params(data, local_q, n_components, method, reg, random_state):
    """Initial parameters: ``"time"``, ``"kmeans"`` (on ``[t, e, rotvec(q)]``) or ``"random"``."""
    if method == "time":
        return init_time(data, local_q, n_components, reg)
    N = data.shape[0]
    rng = check_random_state(random_state)
    if method == "kmeans":
        rotvec = log_map(np.array([0.0, 0.0, 0.0, 1.0]), local_q)
        features = np.concatenate([data, rotvec], axis=-1).reshape(N, -1)
        labels = KMeans(n_clusters=n_components, n_init=1, random_state=rng).fit(features).labels_
        resp = (labels == np.arange(n_components)[:, None]).astype(float)
    else:
        resp = rng.uniform(size=(N, n_components)).T
        resp /= resp.sum(axis=0, keepdims=True)
    return m_step(data, local_q, resp, reg)


def reseed(data, local_q, params, bad):
    """Move degenerate components onto the points the healthy ones explain worst."""
    weights, means_e, means_q, cov = (np.array(a) for a in params)
    good = ~bad
    if not good.any():
        raise ValueError(
            "every component of the mixture collapsed (its covariance is singular in some frame): "
            "the local data are degenerate. Set reg_covar > 0 or use fewer components."
        )
    healthy = (weights[good], means_e[good], means_q[good], cov[good])
    lp = log_prob(data, local_q, healthy)
    top = lp.max(axis=0)
    log_norm = top + np.log(np.exp(lp - top).sum(axis=0))
    worst = np.argsort(log_norm, kind="stable")[: np.count_nonzero(bad)]
    means_e[bad], means_q[bad] = data[worst], local_q[worst]
    cov[bad] = np.average(cov[good], axis=0, weights=weights[good])
    weights[bad] = 1.0 / weights.shape[0]
    return weights / weights.sum(), means_e, means_q, cov


def degenerate(params, n_points):
    """Components that are empty or singular in some frame, and the singular ones."""
    return _degenerate(params[0], params[3], n_points)[:2]


def fit_pose_em(
    data, local_q, *, n_components, init, reg, tol, max_iter, random_state, verbose, init_reg=None
):
    """EM for a pose TP-GMM; returns canonical ``(weights, means_e, means_q, cov)`` and the
    diagnostics of the driver. ``init_reg``: the regulariser of the initial covariances
    (``None``: ``reg``)."""
    from ._em import run_em

    N = data.shape[0]
    check_n_components(n_components, N)
    init_reg = reg if init_reg is None else init_reg
    params = init_params(data, local_q, n_components, init, init_reg, random_state)
    spent = np.zeros(n_components, dtype=bool)

    def repair(params, n_iter):
        bad, singular = degenerate(params, N)
        fresh = bad & ~spent
        if (bad & spent & singular).any():
            raise ValueError(
                "a component of the mixture collapsed again after being re-seeded (a singular "
                "covariance): the data support fewer components. Use fewer components or "
                "reg_covar > 0."
            )
        if not fresh.any():
            return params, False
        spent[:] |= fresh
        return reseed(data, local_q, params, fresh), True

    params, _ = repair(params, 0)

    def e_step(params):
        lp = log_prob(data, local_q, params)
        top = lp.max(axis=0)
        resp = np.exp(lp - top)
        total = resp.sum(axis=0)
        resp /= total
        return np.log(total) + top, (resp, params[2])

    def m(resp_and_q):
        resp, init_q = resp_and_q
        return m_step(data, local_q, resp, reg, init_q)

    fitted = run_em(
        params,
        e_step,
        m,
        tol=tol,
        max_iter=max_iter,
        repair=repair,
        verbose=verbose,
        name="EM",
        stacklevel=6,  # fit_pose_em <- fit_pose_mixture <- _fit_mixture <- fit <- _fit_context
    )
    if spent.any():
        warnings.warn(
            f"EM re-seeded {int(spent.sum())} component(s) that emptied or collapsed: the data "
            "may support fewer components. Use fewer components or a larger reg_covar.",
            ConvergenceWarning,
            stacklevel=6,
        )
    return fitted
