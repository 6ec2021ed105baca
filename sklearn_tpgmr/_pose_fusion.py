"""TP-GMR on poses: products of Gaussians on the manifold, the ``"gmr"`` order (private).

The Gaussians live on ``R^a × S^3`` (a Euclidean block, time included where it is, and one
orientation); their covariances are over the body-frame tangent space at their means, the
rotation coordinates last (see :mod:`sklearn_tpgmr._pose_em` for the layouts).

- Moving a Gaussian by a frame ``(A, b)`` with rotation ``q_A``: the Euclidean mean by ``A``,
  ``b``, the orientation by ``q_A ⊗ μ``; with body-frame tangents the rotation block of the
  covariance is unchanged, the Euclidean rows and columns are multiplied by ``A``.
- The product over frames (:mod:`sklearn_tpgmr._manifold_product`): Gauss–Newton in the tangent
  space at the running estimate, each frame's precision parallel-transported there and scaled by
  its weight.

The ``"gmr"`` order (:class:`PoseGMRFusion`) regresses in each frame at fit time
(:func:`~sklearn_tpgmr._manifold_gmr.manifold_gmr`), moves each step's Gaussian and multiplies
over frames; the ``"product"`` order is :mod:`sklearn_tpgmr._pose_product_fusion`'s.
"""

import functools

import numpy as np

from . import _gaussian as G
from . import _manifold_soa as S
from ._manifold_gmr import manifold_gmr
from ._manifold_product import (
    _soa,
    manifold_product,  # noqa: F401 (the "product" order's import)
    product_soa,
)
from .manifold import continuous_sign, quat_multiply


def _move_precision(prec, A, with_time, B=None):
    """``Mᵀ Λ M`` with ``M = diag([1,] A⁻¹, I3)``: a precision moved by a frame (``B = A⁻¹``
    when the caller has it)."""
    B = np.linalg.inv(A) if B is None else B
    D = prec.shape[-1]
    M = np.broadcast_to(np.eye(D), B.shape[:-2] + (D, D)).copy()
    o = 1 if with_time else 0
    M[..., o : o + B.shape[-1], o : o + B.shape[-1]] = B
    return np.swapaxes(M, -1, -2) @ prec @ M


class PoseGMRFusion:
    """``fusion="gmr"`` on poses: GMR in each frame, moved by the frames, product over frames."""

    def _table(self, layout, weights, means_e, means_q, covariances, reg_covar, times):
        # (P, 1, K, ...) so that manifold_gmr returns (P, T, ...).
        swap = (np.swapaxes(x, 0, 1)[:, None] for x in (means_e, means_q, covariances))
        m_e, m_q, cov = manifold_gmr(np.log(weights), *swap, times)
        cov = cov + reg_covar[:, None, 1:, None] * np.eye(cov.shape[-1])
        return m_e, m_q, G.symmetrize(G.inv_spd(cov, "frame GMR covariance"))

    def prepare(self, layout, weights, means_e, means_q, covariances, reg_covar, times):
        """The frames' GMR outputs at ``times`` (with ``reg_covar``'s spatial part added), also
        laid out for the matrix products of :meth:`move`: entries first, steps last."""
        m_e, m_q, prec = self._table(
            layout, weights, means_e, means_q, covariances, reg_covar, times
        )
        P, T, a = m_e.shape
        lower = _lower(a)[0]
        return {
            "means_e": m_e,
            "means_q": m_q,
            "precisions": prec,
            "me": np.ascontiguousarray(np.swapaxes(m_e, 1, 2)),  # (P, a, T)
            "mq": np.ascontiguousarray(np.swapaxes(m_q, 1, 2)),  # (P, 4, T)
            "ee": np.ascontiguousarray(prec[..., lower[0], lower[1]].swapaxes(1, 2)),  # (P, ., T)
            "eo": np.ascontiguousarray(np.moveaxis(prec[..., :a, a:], 1, -1).swapaxes(1, 2)),
            "oo": np.ascontiguousarray(np.moveaxis(prec[..., a:, a:], (0, 1), (-2, -1)))[
                :, :, :, None
            ],  # (3, 3, P, 1, T)
        }

    def at_times(self, state, layout, weights, means_e, means_q, covariances, reg_covar, times):
        """``state`` for other time stamps (the frames' GMR outputs there)."""
        return self.prepare(layout, weights, means_e, means_q, covariances, reg_covar, times)

    def move(self, state, A, b, qA, B=None):
        """Each frame's per-step output moved by frames ``(Q, S, P, ...)`` (``B = A⁻¹`` when
        known): entries-first means
        ``(a, P, Q, T)``, ``(4, P, Q, T)`` and precision blocks (see :func:`product_soa`).

        Static frames (``S = 1``) move every step with the same matrices: the moved precisions
        ``Bᵀ Λ B`` (``B = A⁻¹``) are ``(B ⊗ B)ᵀ vec Λ``, one matrix product per query and frame
        over all steps, and so are the means.
        """
        Q, S, P, a = A.shape[:4]
        T = state["me"].shape[-1]
        if S > 1:  # moving frames: per step
            m_e = np.swapaxes(state["means_e"], 0, 1)  # (T, P, e)
            lead = (Q, T, P)
            prec = _move_precision(np.swapaxes(state["precisions"], 0, 1), A, False, B)
            L = _soa(prec, lead, (a + 3, a + 3)).reshape((a + 3, a + 3, P, Q, T))
            me = _soa(np.einsum("...ij,...j->...i", A, m_e) + b, lead, (a,))
            mq = _soa(quat_multiply(qA, np.swapaxes(state["means_q"], 0, 1)), lead, (4,))
            return (me.reshape(a, P, Q, T), mq.reshape(4, P, Q, T), L[:a, :a], L[:a, a:], L[a:, a:])
        A, b, qA = A[:, 0], b[:, 0], qA[:, 0]  # (Q, P, ...)
        B = np.linalg.inv(A) if B is None else B[:, 0]
        # Λ'_ij = Σ_kl B_ki Λ_kl B_lj over the lower triangles (k >= l, i >= j) of both.
        kron = B[..., :, None, :, None] * B[..., None, :, None, :]  # [k, l, i, j] = B_ki B_lj
        kron = kron + np.swapaxes(kron, 2, 3)
        lower, diagonal, full = _lower(a)
        kron = kron[..., lower[0], lower[1], :, :][..., lower[0], lower[1]]
        kron[..., diagonal, :] *= 0.5  # Λ_kk counted once
        # Each product written where product_soa reads it, entries first (a, ., P, Q, T): the
        # output views' rows are contiguous over the steps, as the matrix products want them.
        me, mq = np.empty((a, P, Q, T)), np.empty((4, P, Q, T))
        ee, eo = np.empty((a, a, P, Q, T)), np.empty((a, 3, P, Q, T))
        # Every entry of Λ' (both triangles) from the lower one of Λ.
        full_rows = np.swapaxes(kron, -1, -2)[..., full, :]
        np.matmul(full_rows, state["ee"], out=ee.reshape(a * a, P, Q, T).transpose(2, 1, 0, 3))
        # Λ'_eo = Bᵀ Λ_eo, for each rotation coordinate j: (Q, P, 3, a, T).
        np.matmul(np.swapaxes(B, -1, -2)[:, :, None], state["eo"], out=eo.transpose(3, 2, 1, 0, 4))
        np.matmul(A, state["me"], out=me.transpose(2, 1, 0, 3))  # (Q, P, a, T)
        me += b.transpose(2, 1, 0)[..., None]
        np.matmul(_left_matrix(qA), state["mq"], out=mq.transpose(2, 1, 0, 3))
        return me, mq, ee, eo, state["oo"]

    def fuse(self, state, moved, weights, return_cov):
        """Canonical means ``(Q, T, e)``, ``(Q, T, 4)`` and covariances of the product."""
        me, mq, L_ee, L_eo, L_oo = moved
        if weights is not None:
            w = np.swapaxes(weights, 0, 1)[:, None]  # (P, 1, T or 1)
            L_ee, L_eo, L_oo = L_ee * w, L_eo * w, L_oo * w
        mu_e, mu_q, cov = product_soa(me, mq, L_ee, L_eo, L_oo, return_cov)
        return (
            np.moveaxis(mu_e, 0, -1),
            np.moveaxis(mu_q, 0, -1),
            None if cov is None else np.moveaxis(cov, (0, 1), (-2, -1)),
        )


@functools.cache
def _lower(a):
    """The lower triangle's indices of ``a x a`` matrices, which of them are on the diagonal,
    and the position in that list of every entry ``(a a,)`` of a symmetric matrix (row by row);
    read-only, built once per size (``np.tril_indices`` costs as much as a matrix product)."""
    lower = np.tril_indices(a)
    index = np.zeros((a, a), dtype=int)
    index[lower] = np.arange(a * (a + 1) // 2)
    out = (lower[0], lower[1]), lower[0] == lower[1], np.maximum(index, index.T).ravel()
    for x in (*out[0], *out[1:]):
        x.flags.writeable = False
    return out


def _left_matrix(p):
    """Matrices ``(..., 4, 4)`` of the left products ``q -> p ⊗ q`` (``(x, y, z, w)`` order):
    :func:`~sklearn_tpgmr._manifold_soa.left_matrix`'s entries, quaternions last."""
    return p[..., S._INDEX] * _LEFT_SIGN


_LEFT_SIGN = S._LEFT_SIGN.astype(float)
_LEFT_SIGN.flags.writeable = False


def to_user(layout, mean_e, mean_q, cov):
    """Reproductions in the user's column order, quaternions with a sign continuous over time.

    ``mean_e`` ``(Q, T, e)``, ``mean_q`` ``(Q, T, 4)``, ``cov`` ``(Q, T, e + 3, e + 3)`` or None
    (canonical) -> states ``(Q, T, n_features)`` and tangent covariances in the user's order.
    """
    y = layout.join_state(mean_e, continuous_sign(mean_q, axis=-2))
    return y, None if cov is None else layout.tangent_to_user(cov, with_time=False)


#: The pose reproduction kernel of each fusion order.
