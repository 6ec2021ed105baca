"""TP-GMR on poses, the ``"product"`` order: the components moved by the query frames,
multiplied over frames on the manifold, then GMR on time (private)."""

import numpy as np

from . import _gaussian as G
from ._manifold_gmr import manifold_gmr
from ._pose_fusion import _move_precision, manifold_product
from .manifold import quat_multiply

# Elements per entry array of the GMR on the manifold (cache-sized; see PoseProductFusion.fuse).
GMR_ELEMENTS = 2**15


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

    def move(self, state, A, b, qA, B=None):
        """Components moved by frames ``A, b, q_A`` ``(Q, S, P, ...)`` (``B = A⁻¹`` when known):
        ``(Q, S, K, P, ...)``."""
        A, b, qA = (x[:, :, None] for x in (A, b, qA))  # (Q, S, 1, P, ...)
        B = None if B is None else B[:, :, None]
        mean_e = state["means_e"]  # (K, P, 1 + e)
        spatial = np.einsum("...ij,...j->...i", A, mean_e[..., 1:]) + b  # (Q, S, K, P, e)
        t = np.broadcast_to(mean_e[..., :1], spatial.shape[:-1] + (1,))
        moved_e = np.concatenate([t, spatial], axis=-1)
        moved_q = quat_multiply(qA, state["means_q"])
        return moved_e, moved_q, _move_precision(state["precisions"], A, True, B)

    def fuse(self, state, moved, weights, return_cov):
        """Canonical means ``(Q, T, e)``, ``(Q, T, 4)`` and covariances of the reproduction."""
        moved_e, moved_q, prec = moved
        w = None if weights is None else weights[None, :, None, :]  # (1, S_w, 1, P)
        mu_e, mu_q, cov = manifold_product(moved_e, moved_q, prec, w)  # (Q, S, K, ...)
        # The products are few (K per query and frame step): one call for the whole chunk. GMR
        # then runs on sub-chunks of queries whose (K, queries x steps) arrays stay cache-sized.
        times, log_weights = state["times"], state["log_weights"]
        Q, T = mu_e.shape[0], times.shape[0]
        step = max(1, GMR_ELEMENTS // (mu_e.shape[-2] * T))
        if Q <= step:
            return manifold_gmr(log_weights, mu_e, mu_q, cov, times, return_cov)
        out_e, out_q = np.empty((Q, T, mu_e.shape[-1] - 1)), np.empty((Q, T, 4))
        out_cov = np.empty((Q, T) + (cov.shape[-1] - 1,) * 2) if return_cov else None
        for i in range(0, Q, step):
            part = slice(i, i + step)
            e, q, c = manifold_gmr(
                log_weights, mu_e[part], mu_q[part], cov[part], times, return_cov
            )
            out_e[part], out_q[part] = e, q
            if return_cov:
                out_cov[part] = c
        return out_e, out_q, out_cov
