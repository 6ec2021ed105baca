"""What the estimators do differently with ``orientation`` set: the pose model's hooks (private).

:class:`~sklearn_tpgmr.TPGMM`, :class:`~sklearn_tpgmr.TPGMR` and
:class:`~sklearn_tpgmr.AlphaTPGMR` call these when their ``orientation`` parameter names
quaternion columns: the mixture fit on local poses, the reproduction kernel of each fusion order
(the same interface as :mod:`sklearn_tpgmr._fusion`'s, fitted arrays in the user's layout), the
log-likelihood, the frame relevance in tangent space, the tangent-space error of the γ cost and
the position-only score.
"""

import functools

import numpy as np

from ._pose_em import (
    check_pose_layout,
    check_unit_quaternions,
    fit_pose_em,
    local_poses,
    log_prob,
    pose_regularization,
)
from ._pose_fusion import PoseGMRFusion, to_user
from ._pose_product_fusion import PoseProductFusion
from ._validation import check_demos, check_frames
from .manifold import (
    canonical_sign,
    continuous_sign,
    exp_map,
    frechet_mean,
    log_map,
    polar_rotation,
)
from .metrics import position_rmse
from .mixture import regularization_scale
from .relevance import relevance_covariances

__all__ = []

#: The pose reproduction kernel of each fusion order.
POSE_FUSIONS = {"product": PoseProductFusion(), "gmr": PoseGMRFusion()}


def layout_of(estimator, n_features=None):
    """The estimator's :class:`~sklearn_tpgmr._pose_em.PoseLayout`, or None (Euclidean)."""
    n = estimator.n_features_in_ if n_features is None else n_features
    return check_pose_layout(getattr(estimator, "orientation", None), n)


def _canonical_model(layout, means, covariances, reg_covar):
    means_e, means_q = layout.means_from_user(means)
    perm = np.r_[0, 1 + layout.tangent_perm]
    return means_e, means_q, layout.tangent_from_user(covariances), reg_covar[:, np.argsort(perm)]


def fit_pose_mixture(estimator, X, frames, times, blas_threads):
    """EM on local poses with the estimator's parameters; sets the fitted attributes.

    Returns the validated frames and the local data ``(data, local_q)``.
    """
    layout = layout_of(estimator, X.shape[2])
    n, T, d = X.shape
    frames = check_frames(frames, n_demos=n, n_steps=T, n_features=d)
    check_unit_quaternions(X[..., layout.quat])
    data, local_q = local_poses(X, frames, times, layout)
    reg = pose_regularization(data, estimator.reg_covar, estimator.reg_covar_scale)
    reg_init = getattr(estimator, "reg_covar_init", None)
    if reg_init is not None:
        reg_init = pose_regularization(data, reg_init, estimator.reg_covar_scale)
    with blas_threads(data.size * estimator.n_components):
        params, diagnostics = fit_pose_em(
            data,
            local_q,
            n_components=estimator.n_components,
            init=estimator.init_params,
            reg=reg,
            tol=estimator.tol,
            max_iter=estimator.max_iter,
            random_state=estimator.random_state,
            verbose=estimator.verbose,
            init_reg=reg_init,
        )
    weights, means_e, means_q, cov = params
    estimator.weights_ = weights
    # One representative per orientation (w >= 0), whatever the signs of the data.
    estimator.means_ = layout.means_to_user(means_e, canonical_sign(means_q))
    estimator.covariances_ = layout.tangent_to_user(cov)
    estimator.reg_covar_ = reg[:, np.r_[0, 1 + layout.tangent_perm]]
    for key, value in diagnostics.items():
        setattr(estimator, key + "_", value)
    estimator.n_features_in_ = d
    estimator.n_frames_in_ = frames.shape[-3]
    return frames, (data, local_q)


def pose_score_samples(estimator, X, frames, times):
    """Log-likelihood (tangent-space densities) of every step, ``(n_demos, n_steps)``."""
    layout = layout_of(estimator)
    data, local_q = local_poses(X, frames, times, layout)
    means_e, means_q, cov, _ = _canonical_model(
        layout, estimator.means_, estimator.covariances_, estimator.reg_covar_
    )
    lp = log_prob(data, local_q, (estimator.weights_, means_e, means_q, cov))
    top = lp.max(axis=0)
    return (top + np.log(np.exp(lp - top).sum(axis=0))).reshape(X.shape[:2])


class PoseKernel:
    """A pose reproduction kernel with the interface of :mod:`sklearn_tpgmr._fusion`'s.

    ``prepare`` / ``at_times`` take the fitted arrays in the user's layout; ``frame_terms`` the
    inverse frames ``B = A⁻¹`` and ``c = B b`` ``(Q, S, P, ...)``, ``move`` its output; ``fuse``
    returns states ``(Q, T, n_features)`` (quaternions sign-continuous over time) and tangent
    covariances ``(Q, T, n_features - 1, n_features - 1)``.
    """

    def __init__(self, fusion, layout):
        self.base = POSE_FUSIONS[fusion]
        self.layout = layout
        # The quaternion rows and columns of A (four consecutive), which must be the identity's.
        self._quat = slice(layout.start, layout.start + 4)
        self._quat_rows = np.eye(layout.n_features)[self._quat]

    def prepare(self, weights, means, covariances, reg_covar, times):
        """The base kernel's state from the user-layout model."""
        model = _canonical_model(self.layout, means, covariances, reg_covar)
        return self.base.prepare(self.layout, weights, *model, times)

    def at_times(self, state, weights, means, covariances, reg_covar, times):
        """``state`` for other time stamps."""
        model = _canonical_model(self.layout, means, covariances, reg_covar)
        return self.base.at_times(state, self.layout, weights, *model, times)

    def frame_terms(self, B, c):
        """What :meth:`move` takes of the frames given by their inverses ``(Q, S, P, ...)``:
        the Euclidean blocks ``A``, ``b``, their rotations ``q_A`` and ``B = A⁻¹``, queries
        first; checked and computed once per ``predict``, sliced per chunk of queries."""
        layout = self.layout
        q, e = layout.quat, layout.eucl
        off = max(
            np.abs(B[..., self._quat, :] - self._quat_rows).max(initial=0.0),
            np.abs(B[..., :, self._quat] - self._quat_rows.T).max(initial=0.0),
            np.abs(c[..., self._quat]).max(initial=0.0),
        )
        if off > 1e-9:
            raise ValueError(
                "frames of a pose model act on the Euclidean columns: the rows and columns of A "
                f"for the quaternion columns {q.tolist()} must be those of the identity and their "
                f"offsets zero; found a deviation of {off:.3g}. Build them with "
                "frames.from_pose(position, rotation, n_extra_dims=n_features - 3)."
            )
        B = B[..., e[:, None], e]
        A = np.linalg.inv(B)
        b = np.einsum("...ij,...j->...i", A, c[..., e])
        return A, b, polar_rotation(A[..., :3, :3]), B

    def move(self, state, A, b, qA, B):
        """The model moved by the frames' :meth:`frame_terms`."""
        return self.base.move(state, A, b, qA, B)

    def fuse(self, state, moved, weights, return_cov):
        """States and tangent covariances of the reproduction, in the user's layout."""
        return to_user(self.layout, *self.base.fuse(state, moved, weights, return_cov))

    def doubles_per_query(self, K, P, D, T, per_step, moving):
        """What one query counts against ``predict``'s chunk budget (2**17).

        The entry-by-entry algebra of the pose kernels runs fastest on entry
        arrays of about 32k elements: ``"gmr"``'s products are per step (chunks of about 16
        queries of 200 steps, measured); ``"product"``'s are per component (K per query, in
        chunks of 256 queries, or per step with moving frames or per-step weights), its GMR
        sub-chunked inside the kernel.
        """
        if self.base is POSE_FUSIONS["product"]:
            return 4 * T * K if per_step else 512
        return 20 * T * P


def pose_kernel(fusion, estimator):
    """The pose kernel of ``fusion`` for a fitted estimator with ``orientation`` set."""
    orientation = estimator.orientation
    if np.ndim(orientation) == 1:
        orientation = tuple(np.asarray(orientation).tolist())
    return _pose_kernel(fusion, orientation, estimator.n_features_in_)


@functools.lru_cache(maxsize=64, typed=True)
def _pose_kernel(fusion, orientation, n_features):
    # Kernels hold no data: one per layout, built (and its layout validated) once, not on every
    # predict call (a tenth of a one-query prediction).
    return PoseKernel(fusion, check_pose_layout(orientation, n_features))


def pose_relevance_covariances(estimator, X, data, relevance_reg):
    """Per-step, per-frame covariances of the demos' local poses in the tangent space at that
    step's mean local pose: ``(P, T, n_features - 1, n_features - 1)``, the user's order.

    ``relevance_reg`` is added as is to the rotation dimensions (radians²) and, under
    ``reg_covar_scale="relative"``, scaled by the frame's spatial variance on the others.
    """
    layout = layout_of(estimator)
    data_e, local_q = data
    n, T = X.shape[:2]
    P = data_e.shape[1]
    e = data_e.reshape(n, T, P, -1)[..., 1:]
    q = local_q.reshape(n, T, P, 4)
    mean_q = frechet_mean(q, axis=0)  # (T, P, 4)
    local = np.concatenate([e, log_map(mean_q[None], q)], axis=-1)
    scale = regularization_scale(data_e, estimator.reg_covar_scale)[:, 1]  # (P,)
    reg = np.ones((P, 1, 1, local.shape[-1])) * relevance_reg
    reg[..., : e.shape[-1]] *= scale[:, None, None, None]
    cov = relevance_covariances(local, reg)
    return layout.tangent_to_user(cov, with_time=False)


def pose_error(estimator, X, mean):
    """Tangent-space errors ``[e - ê, Log_q̂(q)]`` of demonstrations against reproductions."""
    layout = layout_of(estimator)
    e_true, q_true = layout.split_state(X)
    e_pred, q_pred = layout.split_state(mean)
    err = np.concatenate([e_true - e_pred, log_map(q_pred, q_true)], axis=-1)
    return err[..., layout.tangent_perm]


def pose_score(estimator, X, frames):
    """Minus the position-only trajectory RMSE (:func:`~sklearn_tpgmr.metrics.position_rmse`)."""
    layout = layout_of(estimator)
    X = check_demos(X, n_features=estimator.n_features_in_)
    return -position_rmse(X, estimator.predict(frames), columns=layout.eucl[:3])


def pose_log_likelihood(estimator, X, frames):
    """Log-likelihood of validated demonstrations under the product over their frames of the
    moved components (what :mod:`~sklearn_tpgmr._criteria` takes for BIC / AIC): the tangent-space
    density at each product's mean. Returns ``(total, n_points)``."""
    from ._gaussian import log_pdf
    from ._pose_em import pose_frames
    from .frames import split

    layout = layout_of(estimator)
    kernel = POSE_FUSIONS["product"]
    model = _canonical_model(layout, estimator.means_, estimator.covariances_, estimator.reg_covar_)
    state = kernel.prepare(layout, estimator.weights_, *model, estimator.times_)
    frames = frames[:, None] if frames.ndim == 4 else frames
    frames_e, q_frames = pose_frames(frames, layout)
    A, b = split(frames_e)
    mu_e, mu_q, cov = kernel.products(kernel.move(state, A, b, q_frames), None)
    mu_e, mu_q = (np.moveaxis(x, (0, 1), (-1, -2)) for x in (mu_e, mu_q))  # (n, S, K, .)
    cov = np.moveaxis(cov, (0, 1, 2), (-2, -1, -3))
    e, q = layout.split_state(X)
    n, T = X.shape[:2]
    t = np.broadcast_to(estimator.times_[None, :, None], (n, T, 1))
    xi = np.concatenate([t, e], axis=-1)[:, :, None]
    u = np.concatenate([xi - mu_e, log_map(mu_q, check_unit_quaternions(q)[:, :, None])], -1)
    log_prob = np.log(estimator.weights_) + log_pdf(u, np.zeros(u.shape[-1]), cov)
    top = log_prob.max(axis=-1, keepdims=True)
    total = (top[..., 0] + np.log(np.exp(log_prob - top).sum(axis=-1))).sum()
    return float(total), n * T


def pose_sample(estimator, mean, cov, factor, rng, n_samples):
    """Samples of a pose model: tangent-space Gaussians at the predicted poses, mapped by Exp.

    ``mean`` ``(Q, T, n_features)`` and ``cov`` ``(Q, T, n_features - 1, ...)`` from
    ``predict``; ``factor`` the temporal correlation factor ``(T, T)``. Returns
    ``(Q, n_samples, T, n_features)``, quaternions sign-continuous over time.
    """
    from ._gaussian import cholesky

    layout = layout_of(estimator)
    Q, T, d = mean.shape
    z = np.einsum("st,qntd->qnsd", factor, rng.standard_normal((Q, n_samples, T, d - 1)))
    delta = np.einsum("qtij,qntj->qnti", cholesky(cov, "reproduction covariance"), z)
    delta = delta[..., np.argsort(layout.tangent_perm)]  # canonical [e, ω]
    e, q = layout.split_state(mean[:, None])
    q = continuous_sign(exp_map(q, delta[..., layout.n_eucl :]), axis=-2)
    return layout.join_state(e + delta[..., : layout.n_eucl], q)
