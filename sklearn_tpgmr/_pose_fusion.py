"""TP-GMR on poses: move the local Gaussians with new frames, fuse them on the manifold (private).

The Gaussians live on ``R^a × S^3`` (a Euclidean block, time included where it is, and one
orientation); their covariances are over the body-frame tangent space at their means, the
rotation coordinates last (see :mod:`sklearn_tpgmr._pose_em` for the layouts).

- Moving a Gaussian by a frame ``(A, b)`` with rotation ``q_A``: the Euclidean mean by ``A``,
  ``b``, the orientation by ``q_A ⊗ μ``; with body-frame tangents the rotation block of the
  covariance is unchanged, the Euclidean rows and columns are multiplied by ``A``.
- The product over frames (:func:`manifold_product`): Gauss–Newton in the tangent space at the
  running estimate, each frame's precision parallel-transported there and scaled by its weight.
- GMR with time in and a pose out (:func:`manifold_gmr`): each component's conditional in its own
  tangent space, mapped to the manifold, then the responsibility-weighted Fréchet mean, with the
  covariance (within + between) at that mean.

Both fusion orders of :mod:`sklearn_tpgmr.regression` are built from these: ``"product"`` moves
the components, multiplies them over frames and regresses on time; ``"gmr"`` regresses in each
frame at fit time, moves each step's Gaussian and multiplies over frames.
"""

import numpy as np

from . import _gaussian as G
from .manifold import (
    FRECHET_TOL,
    _rotation_matrix,
    continuous_sign,
    exp_map,
    frechet_mean,
    log_map,
    quat_multiply,
    transport_matrix,
)

_LOG_2PI = np.log(2.0 * np.pi)
_MAX_ITER = 20


def _rotate_block(M, R):
    """``Γ M Γᵀ`` with ``Γ = diag(I, R)``: the last three rows and columns of ``M`` rotated."""
    shape = np.broadcast_shapes(M.shape[:-2], R.shape[:-2]) + M.shape[-2:]
    out = np.array(np.broadcast_to(M, shape))
    out[..., :-3, -3:] = M[..., :-3, -3:] @ np.swapaxes(R, -1, -2)
    out[..., -3:, :-3] = R @ M[..., -3:, :-3]
    out[..., -3:, -3:] = R @ M[..., -3:, -3:] @ np.swapaxes(R, -1, -2)
    return out


def manifold_product(mean_e, mean_q, prec, weights=None, *, return_cov=True):
    """Weighted product of Gaussians on ``R^a × S^3``, over the axis ``-2`` of the means.

    Parameters
    ----------
    mean_e : ndarray of shape (..., P, a)
    mean_q : ndarray of shape (..., P, 4)
    prec : ndarray of shape (..., P, a + 3, a + 3)
        Precisions in the tangent space at each factor's mean.
    weights : ndarray broadcastable to (..., P), default=None
        Non-negative precision scales; ``None`` is the plain product.
    return_cov : bool, default=True

    Returns
    -------
    mean_e : ndarray of shape (..., a)
    mean_q : ndarray of shape (..., 4)
    cov : ndarray of shape (..., a + 3, a + 3) or None
        In the tangent space at the result.
    """
    a = mean_e.shape[-1]
    lead = np.broadcast_shapes(mean_e.shape[:-1], mean_q.shape[:-1], prec.shape[:-2])
    if weights is not None:
        lead = np.broadcast_shapes(lead, np.shape(weights))
    w = np.ones(lead) if weights is None else np.broadcast_to(weights, lead)
    # Start at the factor with the most precise orientation (weighted): the product is near it,
    # and from a factor far from the answer (up to half a turn) Gauss-Newton can stall elsewhere.
    with np.errstate(divide="ignore"):
        sharp = 3.0 * np.log(w) + np.linalg.slogdet(prec[..., -3:, -3:])[1]
    start = np.argmax(sharp, axis=-1)[..., None, None]
    mean_e = np.broadcast_to(mean_e, lead + (a,))
    mean_q = np.broadcast_to(mean_q, lead + (4,))
    mu_e = np.take_along_axis(mean_e, start, axis=-2)[..., 0, :]
    mu_q = np.take_along_axis(mean_q, start, axis=-2)[..., 0, :]
    wP = prec * w[..., None, None]  # weighted precisions (..., P, D, D)
    lam = np.empty(lead[:-1] + (a + 3, a + 3))
    lam[..., :a, :a] = wP[..., :a, :a].sum(axis=-3)  # the Euclidean block moves with no one
    P_eo, P_oo = wP[..., :a, a:], wP[..., a:, a:]
    scale = max(1.0, float(np.abs(mean_e).max(initial=0.0)))
    for _ in range(_MAX_ITER):
        u = np.concatenate([mean_e - mu_e[..., None, :], log_map(mu_q[..., None, :], mean_q)], -1)
        # Transport from each factor's mean to the estimate: Γ = diag(I, R), R = exp(u_ω / 2)
        # (manifold.py), which leaves u_ω itself unchanged, so Γ Λ Γᵀ u = Γ (Λ u).
        R = _rotation_matrix(0.5 * u[..., a:])
        v = np.einsum("...pij,...pj->...pi", wP, u)
        eta = np.concatenate(
            [v[..., :a].sum(axis=-2), np.einsum("...pij,...pj->...i", R, v[..., a:])], -1
        )
        lam[..., :a, a:] = np.einsum("...pik,...pjk->...ij", P_eo, R)
        lam[..., a:, :a] = np.swapaxes(lam[..., :a, a:], -1, -2)
        lam[..., a:, a:] = np.einsum("...pik,...pjk->...ij", R @ P_oo, R)
        # Unrolled LDLᵀ on the entries (_gaussian.py): no per-matrix LAPACK call.
        factors = G.ldl_soa(np.moveaxis(lam, (-2, -1), (0, 1)), "product precision")
        step = np.moveaxis(G.ldl_solve_soa(factors, np.moveaxis(eta, -1, 0)), 0, -1)
        mu_e = mu_e + step[..., :a]
        mu_q = exp_map(mu_q, step[..., a:])
        if not (
            np.abs(step[..., a:]).max(initial=0.0) > FRECHET_TOL
            or np.abs(step[..., :a]).max(initial=0.0) > FRECHET_TOL * scale
        ):
            break
    lam = G.symmetrize(lam)
    cov = G.inv_spd(lam, "product precision") if return_cov else None
    return mu_e, mu_q, cov


def manifold_gmr(log_weights, mean_e, mean_q, cov, times, return_cov=True):
    """GMR of ``[e, q]`` on time (column 0 of ``mean_e``), components on axis ``-2``.

    Parameters
    ----------
    log_weights : ndarray of shape (K,)
    mean_e : ndarray of shape (..., S, K, 1 + e)
        Time first; ``S`` is 1 (one Gaussian per component) or the number of steps.
    mean_q : ndarray of shape (..., S, K, 4)
    cov : ndarray of shape (..., S, K, D, D)
        Over ``[t, e, ω]``.
    times : ndarray of shape (T,)
    return_cov : bool, default=True

    Returns
    -------
    mean_e : ndarray of shape (..., T, e)
    mean_q : ndarray of shape (..., T, 4)
    cov : ndarray of shape (..., T, D - 1, D - 1) or None
    """
    e = mean_e.shape[-1] - 1
    s_tt = cov[..., 0, 0]  # (..., S, K)
    gain = cov[..., 1:, 0] / s_tt[..., None]  # (..., S, K, D - 1)
    dt = times[:, None] - mean_e[..., 0]  # (..., T, K)
    log_h = log_weights - 0.5 * (_LOG_2PI + np.log(s_tt) + dt * dt / s_tt)
    log_h -= log_h.max(axis=-1, keepdims=True)
    h = np.exp(log_h)
    h /= h.sum(axis=-1, keepdims=True)
    delta = gain * dt[..., None]  # (..., T, K, D - 1) in each component's tangent space
    point_e = mean_e[..., 1:] + delta[..., :e]
    point_q = exp_map(mean_q, delta[..., e:])
    out_e = np.einsum("...k,...ki->...i", h, point_e)
    out_q = frechet_mean(point_q, h, axis=-1)
    if not return_cov:
        return out_e, out_q, None
    within = cov[..., 1:, 1:] - gain[..., :, None] * cov[..., 0, 1:][..., None, :]
    within = _rotate_block(within, transport_matrix(point_q, out_q[..., None, :]))
    dev = np.concatenate([point_e - out_e[..., None, :], log_map(out_q[..., None, :], point_q)], -1)
    total = within + dev[..., :, None] * dev[..., None, :]
    return out_e, out_q, G.symmetrize(np.einsum("...k,...kij->...ij", h, total))


def _move_precision(prec, A, with_time):
    """``Mᵀ Λ M`` with ``M = diag([1,] A⁻¹, I3)``: a precision moved by a frame."""
    B = np.linalg.inv(A)
    D = prec.shape[-1]
    M = np.broadcast_to(np.eye(D), B.shape[:-2] + (D, D)).copy()
    o = 1 if with_time else 0
    M[..., o : o + B.shape[-1], o : o + B.shape[-1]] = B
    return np.swapaxes(M, -1, -2) @ prec @ M


class PoseProductFusion:
    """``fusion="product"`` on poses: components moved, multiplied over frames, GMR on time."""

    def prepare(self, layout, weights, means_e, means_q, covariances, reg_covar, times):
        """Precisions of the components (``(K, P, ...)``, canonical order) and the stamps."""
        return {
            "log_weights": np.log(weights),
            "means_e": means_e,
            "means_q": means_q,
            "precisions": G.symmetrize(G.inv_spd(covariances)),
            "times": times,
        }

    def at_times(self, state, layout, weights, means_e, means_q, covariances, reg_covar, times):
        """``state`` for other time stamps."""
        return {**state, "times": times}

    def move(self, state, A, b, qA):
        """Components moved by frames ``A, b, q_A`` ``(Q, S, P, ...)``: ``(Q, S, K, P, ...)``."""
        A, b, qA = (x[:, :, None] for x in (A, b, qA))  # (Q, S, 1, P, ...)
        mean_e = state["means_e"]  # (K, P, 1 + e)
        spatial = np.einsum("...ij,...j->...i", A, mean_e[..., 1:]) + b  # (Q, S, K, P, e)
        t = np.broadcast_to(mean_e[..., :1], spatial.shape[:-1] + (1,))
        moved_e = np.concatenate([t, spatial], axis=-1)
        moved_q = quat_multiply(qA, state["means_q"])
        return moved_e, moved_q, _move_precision(state["precisions"], A, with_time=True)

    def fuse(self, state, moved, weights, return_cov):
        """Canonical means ``(Q, T, e)``, ``(Q, T, 4)`` and covariances of the reproduction."""
        moved_e, moved_q, prec = moved
        w = None if weights is None else weights[None, :, None, :]  # (1, S_w, 1, P)
        mu_e, mu_q, cov = manifold_product(moved_e, moved_q, prec, w)
        return manifold_gmr(state["log_weights"], mu_e, mu_q, cov, state["times"], return_cov)


class PoseGMRFusion:
    """``fusion="gmr"`` on poses: GMR in each frame, moved by the frames, product over frames."""

    def _table(self, layout, weights, means_e, means_q, covariances, reg_covar, times):
        # (P, 1, K, ...) so that manifold_gmr returns (P, T, ...).
        swap = (np.swapaxes(x, 0, 1)[:, None] for x in (means_e, means_q, covariances))
        m_e, m_q, cov = manifold_gmr(np.log(weights), *swap, times)
        cov = cov + reg_covar[:, None, 1:, None] * np.eye(cov.shape[-1])
        return m_e, m_q, G.symmetrize(G.inv_spd(cov, "frame GMR covariance"))

    def prepare(self, layout, weights, means_e, means_q, covariances, reg_covar, times):
        """The frames' GMR outputs at ``times`` (with ``reg_covar``'s spatial part added)."""
        m_e, m_q, prec = self._table(
            layout, weights, means_e, means_q, covariances, reg_covar, times
        )
        return {"means_e": m_e, "means_q": m_q, "precisions": prec}

    def at_times(self, state, layout, weights, means_e, means_q, covariances, reg_covar, times):
        """``state`` for other time stamps (the frames' GMR outputs there)."""
        return self.prepare(layout, weights, means_e, means_q, covariances, reg_covar, times)

    def move(self, state, A, b, qA):
        """Each frame's per-step output moved by frames ``(Q, S, P, ...)``: ``(Q, T, P, ...)``."""
        m_e = np.swapaxes(state["means_e"], 0, 1)  # (T, P, e)
        moved_e = np.einsum("...ij,...j->...i", A, m_e) + b
        moved_q = quat_multiply(qA, np.swapaxes(state["means_q"], 0, 1))
        prec = _move_precision(np.swapaxes(state["precisions"], 0, 1), A, with_time=False)
        return moved_e, moved_q, prec

    def fuse(self, state, moved, weights, return_cov):
        """Canonical means ``(Q, T, e)``, ``(Q, T, 4)`` and covariances of the product."""
        w = None if weights is None else weights[None]  # (1, T or 1, P)
        return manifold_product(*moved, w, return_cov=return_cov)


def to_user(layout, mean_e, mean_q, cov):
    """Reproductions in the user's column order, quaternions with a sign continuous over time.

    ``mean_e`` ``(Q, T, e)``, ``mean_q`` ``(Q, T, 4)``, ``cov`` ``(Q, T, e + 3, e + 3)`` or None
    (canonical) -> states ``(Q, T, n_features)`` and tangent covariances in the user's order.
    """
    y = layout.join_state(mean_e, continuous_sign(mean_q, axis=-2))
    return y, None if cov is None else layout.tangent_to_user(cov, with_time=False)


#: The pose reproduction kernel of each fusion order.
POSE_FUSIONS = {"product": PoseProductFusion(), "gmr": PoseGMRFusion()}
