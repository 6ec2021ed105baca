"""GMR with time in and a pose out: each component's conditional in its own tangent space,
combined by a weighted Fréchet mean (private).

The ``"product"`` fusion order runs it on every query's products of the moved components
(:mod:`sklearn_tpgmr._pose_product_fusion`); the ``"gmr"`` order runs it once per frame at fit
time (:mod:`sklearn_tpgmr._pose_fusion`). Conventions are :mod:`sklearn_tpgmr._pose_em`'s:
covariances over ``[t, e, ω]``, body-frame rotation vectors last.
"""

import math

import numpy as np

from . import _compiled
from . import _gaussian as G
from . import _manifold_soa as S
from .manifold import _MAX_ITER, FRECHET_TOL, log_map, transport_matrix

__all__ = ["manifold_gmr"]

_LOG_2PI = np.log(2.0 * np.pi)


def _rotate_block(M, R):
    """``Γ M Γᵀ`` with ``Γ = diag(I, R)``: the last three rows and columns of ``M`` rotated."""
    shape = np.broadcast_shapes(M.shape[:-2], R.shape[:-2]) + M.shape[-2:]
    out = np.array(np.broadcast_to(M, shape))
    out[..., :-3, -3:] = M[..., :-3, -3:] @ np.swapaxes(R, -1, -2)
    out[..., -3:, :-3] = R @ M[..., -3:, :-3]
    out[..., -3:, -3:] = R @ M[..., -3:, -3:] @ np.swapaxes(R, -1, -2)
    return out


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
    first = np.moveaxis
    return gmr_soa(
        log_weights,
        first(mean_e, (-1, -2), (0, 1)),
        first(mean_q, (-1, -2), (0, 1)),
        first(cov, (-2, -1, -3), (0, 1, 2)),
        times,
        return_cov,
    )


def gmr_soa(log_weights, me, mq, cov, times, return_cov=True):
    """:func:`manifold_gmr` on entries-first arrays: means ``(1 + e, K, ..., S)``,
    ``(4, K, ..., S)`` and covariances ``(D, D, K, ..., S)``; the same outputs.

    Components first, time last: ``(K, ..., T)`` for what varies with time, ``(K, ..., S)`` for
    what does not (``S`` is 1 or ``T``); the sums over components are sums over the leading
    axis. The mean needs only the covariances' time column. Where the compiled kernels run,
    :mod:`sklearn_tpgmr._compiled.manifold_gmr` does the same arithmetic step by step.
    """
    kernels = _compiled.load("manifold_gmr")
    if kernels is not None:
        return _compiled_gmr(kernels, log_weights, me, mq, cov, times, return_cov)
    e = me.shape[0] - 1
    s_tt = cov[0, 0]  # (K, ..., S)
    g = cov[1:, 0] / s_tt  # gains (D - 1, K, ..., S)
    h, dt = _responsibilities(log_weights, me[0], s_tt, times)
    out_e = _weighted_lines(h, dt, me[1:], g[:e])  # (..., T, e)
    points = _great_circles(mq, g[e:], dt)
    first = np.moveaxis
    out_q = first(S.frechet_mean(points, h), 0, -1)
    if not return_cov:
        return out_e, out_q, None
    cov = first(cov, (0, 1, 2), (-2, -1, -3))  # (..., S, K, D, D)
    gain = first(g, (0, 1), (-1, -2))  # (..., S, K, D - 1)
    h, point_q = first(h, 0, -1), first(points, (0, 1), (-1, -2))  # (..., T, K), (..., T, K, 4)
    point_e = first(me[1:], (0, 1), (-1, -2)) + gain[..., :e] * first(dt, 0, -1)[..., None]
    within = cov[..., 1:, 1:] - gain[..., :, None] * cov[..., 0, 1:][..., None, :]
    within = _rotate_block(within, transport_matrix(point_q, out_q[..., None, :]))
    dev = np.concatenate([point_e - out_e[..., None, :], log_map(out_q[..., None, :], point_q)], -1)
    total = within + dev[..., :, None] * dev[..., None, :]
    return out_e, out_q, G.symmetrize(np.einsum("...k,...kij->...ij", h, total))


def _compiled_gmr(kernels, log_weights, me, mq, cov, times, return_cov):
    """:func:`gmr_soa` by the compiled kernel, on the batch flattened: ``(., K, N, S)``."""
    a, K, D = me.shape[0], me.shape[1], cov.shape[0]
    batch = me.shape[2:-1]
    if not (mq.shape[2:-1] == cov.shape[3:-1] == batch):
        batch = np.broadcast_shapes(batch, mq.shape[2:-1], cov.shape[3:-1])
    S = max(me.shape[-1], mq.shape[-1], cov.shape[-1])
    N, T = math.prod(batch), times.shape[0]

    def flat(x, head):
        if x.shape != head + batch + (S,):
            x = np.broadcast_to(x, head + batch + (S,))
        return np.ascontiguousarray(x).reshape(head + (N, S))

    out_e, out_q = np.empty((N, T, a - 1)), np.empty((N, T, 4))
    out_cov = np.empty((N, T, D - 1, D - 1) if return_cov else (0, 0, 0, 0))
    kernels.gmr(
        np.ascontiguousarray(log_weights, dtype=float),
        flat(me, (a, K)),
        flat(mq, (4, K)),
        flat(cov, (D, D, K)),
        np.ascontiguousarray(times, dtype=float),
        FRECHET_TOL,
        _MAX_ITER,
        out_e,
        out_q,
        out_cov,
    )
    shape = batch + (T,)
    return (
        out_e.reshape(shape + (a - 1,)),
        out_q.reshape(shape + (4,)),
        out_cov.reshape(shape + (D - 1, D - 1)) if return_cov else None,
    )


def _responsibilities(log_weights, m_t, s_tt, times):
    """The components' responsibilities ``h`` ``(K, ..., T)`` at ``times`` from their time
    means and variances ``(K, ..., S)`` (log space, normalised over the leading axis), and the
    offsets ``dt = t - m_t``."""
    dt = times - m_t
    const = np.reshape(log_weights, (-1,) + (1,) * (m_t.ndim - 1)) - 0.5 * (_LOG_2PI + np.log(s_tt))
    log_h = dt * dt
    log_h *= -0.5 / s_tt
    log_h += const
    log_h -= log_h.max(axis=0)
    h = np.exp(log_h, out=log_h)
    h /= h.sum(axis=0)
    return h, dt


def _weighted_lines(h, dt, m, g):
    """``Σ_k h_k (m_k + g_k dt_k)``: the Euclidean output ``(..., T, e)`` from the entries of the
    components' means and gains ``(e, K, ..., S)``, as two contractions over ``k``."""
    if m.shape[-1] == 1:  # static: one Gaussian per component
        m, g = m[..., 0], g[..., 0]
        return np.einsum("k...t,jk...->...tj", h, m) + np.einsum("k...t,jk...->...tj", h * dt, g)
    return np.einsum("k...t,jk...t->...tj", h, m) + np.einsum("k...t,jk...t->...tj", h * dt, g)


def _great_circles(mu, g, dt):
    """The components' conditional orientations ``μ_k ⊗ exp(g_k dt)`` ``(4, K, ..., T)``.

    Along a great circle of S^3: ``cos(φ) μ_k + sin(φ) ν_k``, ``φ = |g_k| dt / 2``,
    ``ν_k = μ_k ⊗ (g_k / |g_k|, 0)``; cos and sin from ``τ = tan(φ / 2)`` (one call where cos and
    sin take ten times a product each).
    """
    norm = np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])  # (K, ..., S)
    axis = np.concatenate([g / np.maximum(norm, 1e-300), np.zeros((1,) + norm.shape)])
    nu = S.quat_multiply(mu, axis)
    tau = np.multiply(0.25 * norm, dt)
    np.tan(tau, out=tau)
    cos = np.multiply(tau, tau)  # 2 / (1 + τ²) - 1 and 2 τ / (1 + τ²), in place
    cos += 1.0
    np.divide(2.0, cos, out=cos)
    sin = np.multiply(tau, cos, out=tau)
    cos -= 1.0
    points = mu * cos
    points += nu * sin
    return points
