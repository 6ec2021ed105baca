"""TP-GMR on poses, the ``"product"`` order: the components moved by the query frames,
multiplied over frames on the manifold, then GMR on time (private)."""

import numpy as np

from . import _gaussian as G
from ._manifold_gmr import gmr_soa
from ._pose_fusion import _left_matrix, product_soa

# Elements per entry array of the GMR on the manifold (cache-sized; see PoseProductFusion.fuse).
GMR_ELEMENTS = 2**15


class PoseProductFusion:
    """``fusion="product"`` on poses: components moved, multiplied over frames, GMR on time."""

    def prepare(self, layout, weights, means_e, means_q, covariances, reg_covar, times):
        """Precisions of the components (``(K, P, ...)``, canonical order) and the stamps."""
        prec = G.symmetrize(G.inv_spd(covariances))
        a = means_e.shape[-1]
        return {
            "log_weights": np.log(weights),
            "means_e": means_e,
            "means_q": means_q,
            "precisions": prec,
            "times": times,
            # What move takes as it is: [t, e] rows of the precisions (P, K, a, D), the time
            # means (P, K, 1, 1) and the rotation blocks (3, 3, P, K, 1, 1), entries first.
            "prec_rows": np.ascontiguousarray(np.swapaxes(prec[..., :a, :], 0, 1)),
            "time_means": np.swapaxes(means_e[..., 0], 0, 1)[..., None, None].copy(),
            "prec_oo": np.ascontiguousarray(prec[..., a:, a:].transpose(2, 3, 1, 0))[
                ..., None, None
            ],
        }

    def at_times(self, state, layout, weights, means_e, means_q, covariances, reg_covar, times):
        """``state`` for other time stamps."""
        return {**state, "times": times}

    def move(self, state, A, b, qA, B=None):
        """Components moved by frames ``A, b, q_A`` ``(Q, S, P, ...)`` (``B = A⁻¹`` when known),
        entries first for :func:`~sklearn_tpgmr._manifold_product.product_soa`: means
        ``(a, P, K, Q, S)``, ``(4, P, K, Q, S)`` and precision blocks ``(a, a, P, K, Q, S)``,
        ``(a, 3, P, K, Q, S)``, ``(3, 3, P, K, 1, 1)`` (``a = 1 + e``).

        With ``M = diag(1, B)`` on ``[t, e]``, the precision ``diag(M, I3)ᵀ Λ diag(M, I3)``
        (body-frame tangents: the rotation block is unchanged): two matrix products over every
        query, component and frame at once; contractions for the means ``[t, A m + b]`` and
        ``q_A ⊗ μ``.
        """
        means_e, means_q = state["means_e"], state["means_q"]
        a = means_e.shape[-1]
        Q, S, P = A.shape[:3]
        K = means_e.shape[0]
        B = np.linalg.inv(A) if B is None else B
        M = np.zeros((Q, S, P, 1, a, a))  # one per component
        M[..., 0, 0] = 1.0
        M[..., 1:, 1:] = B[:, :, :, None]
        # Matrix products per query, frame and component, (Q, S, P, K, a, .); then entries first
        # (a, ., P, K, Q, S), contiguous as the compiled product takes them.
        X = np.swapaxes(M, -1, -2) @ state["prec_rows"]  # Mᵀ Λ_e·
        first = (4, 5, 2, 3, 0, 1)
        L_ee = np.ascontiguousarray((X[..., :a] @ M).transpose(first))
        L_eo = np.ascontiguousarray(X[..., a:].transpose(first))
        me = np.empty((a, P, K, Q, S))
        me[0] = state["time_means"]
        me[1:] = np.einsum("qspij,kpj->ipkqs", A, means_e[..., 1:])
        me[1:] += b.transpose(3, 2, 0, 1)[:, :, None]
        mq = np.einsum("qspij,kpj->ipkqs", _left_matrix(qA), means_q)
        return me, mq, L_ee, L_eo, state["prec_oo"]

    def products(self, moved, weights):
        """The weighted products over frames of the moved components, entries first: means
        ``(a, K, Q, S')``, ``(4, K, Q, S')`` and covariances ``(D, D, K, Q, S')`` (``S'`` the
        frames' or the weights' steps)."""
        me, mq, L_ee, L_eo, L_oo = moved
        if weights is not None:
            w = np.moveaxis(weights, 0, 1)[:, None, None]  # (P, 1, 1, S_w)
            L_ee, L_eo, L_oo = L_ee * w, L_eo * w, L_oo * w
            batch = np.broadcast_shapes(me.shape[2:], L_ee.shape[3:])
            me = np.broadcast_to(me, me.shape[:2] + batch)
            mq = np.broadcast_to(mq, mq.shape[:2] + batch)
        return product_soa(me, mq, L_ee, L_eo, L_oo)

    def fuse(self, state, moved, weights, return_cov):
        """Canonical means ``(Q, T, e)``, ``(Q, T, 4)`` and covariances of the reproduction."""
        mu_e, mu_q, cov = self.products(moved, weights)  # (., K, Q, S)
        # The products are few (K per query and frame step): one call for the whole chunk. GMR
        # then runs on sub-chunks of queries whose (K, queries x steps) arrays stay cache-sized.
        times, log_weights = state["times"], state["log_weights"]
        K, Q, T = mu_e.shape[1], mu_e.shape[2], times.shape[0]
        step = max(1, GMR_ELEMENTS // (K * T))
        out_e, out_q = np.empty((Q, T, mu_e.shape[0] - 1)), np.empty((Q, T, 4))
        out_cov = np.empty((Q, T) + (cov.shape[0] - 1,) * 2) if return_cov else None
        for i in range(0, Q, step):
            part = slice(i, i + step)
            e, q, c = gmr_soa(
                log_weights,
                mu_e[:, :, part],
                mu_q[:, :, part],
                cov[:, :, :, part],
                times,
                return_cov,
            )
            out_e[part], out_q[part] = e, q
            if return_cov:
                out_cov[part] = c
        return out_e, out_q, out_cov
