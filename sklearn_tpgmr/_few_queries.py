"""A few queries of ``fusion="product"`` with static frames and weights, in a few array calls.

One query's reproduction is bound by the number of NumPy calls, not by its arithmetic: a call on
a few numbers costs about a microsecond, and a query is a few dozen numbers per component. This
path computes what :class:`~sklearn_tpgmr._fusion.ProductFusion`'s ``move`` and ``fuse`` do,
with fewer, larger calls (``ReproductionMixin._reproduce`` takes it when the queries are few):

- moving and fusing over frames: an entry of the moved block ``H^T G R`` is bilinear in the
  frame's ``H`` and ``R``, so the weighted sum over frames of every component's moved block is
  one matrix product of the fitted blocks with the query's ``kron(H, R)``;
- conditioning on time: one batched Cholesky factorisation per component of the joint precision
  ``Λ`` over ``[x, t]``, extended by the information vector ``η`` and an identity block (below),
  gives the time marginal, the conditional means and the factor of the conditional covariance;
- the moments over the steps: ``_fusion._static_moments``, shared with the many-query path.

Where the compiled kernels run (``_compiled.few_queries``), :func:`reproduce_compiled` does it
all in one call, and also for frames or weights that change at every step (αTP-GMR's
relevance; the twin there of ``_fusion``'s per-step path) and for ``fusion="gmr"``.
"""

import functools

import numpy as np

from . import _gaussian as G
from ._fusion import _homogeneous, _log_coefficients, _static_moments

__all__ = ["reproduce", "reproduce_compiled"]

# The diagonal of the extension: above any entry of Λ's inverse and any μ^T Λ μ (so that the
# extended matrix is SPD whenever Λ is), its square root still far from overflow.
_EXTENSION = 1e150


def _moving_maps(B, c):
    """``kron(H, R)`` of frame inverses ``(Q, P, ...)``: ``(Q, P * D * (D+1), (D+1) * D)``.

    Row ``(p, a, b)``, column ``(j, i)``: ``H_ai R_bj``, so that a block ``G`` (entries
    ``(a, b)``) times it is the transpose ``[Λ'; η'^T]`` of the moved block ``H^T G R``.
    """
    R = _homogeneous(B, c)  # (Q, P, D+1, D+1)
    Q, P, D1 = R.shape[:3]
    H = R[..., : D1 - 1, : D1 - 1]
    C = H[..., :, None, None, :] * R[..., None, :, :, None]  # (Q, P, D, D+1, D+1, D)
    return C.reshape(Q, -1, D1 * (D1 - 1))


def _fused_blocks(blocks, maps, weights):
    """``[Λ; η^T]`` ``(Q, K, D+1, D)`` of every component summed over frames, weighted."""
    P, DK, D1 = blocks.shape
    D = D1 - 1
    K = DK // D
    # The fitted rows (p, i * K + k) as one row per component, entries (p, a, b), weighted.
    per_component = blocks.reshape(P, D, K, D1).transpose(2, 0, 1, 3)
    if weights is None:
        G = np.ascontiguousarray(per_component)
    else:
        G = np.multiply(per_component, weights[0][:, None, None])
    return (G.reshape(K, -1) @ maps).reshape(maps.shape[0], K, D1, D)


@functools.cache
def _extension(D):
    """The constant part of the extended matrix (:func:`_conditioning`), ``(2D, 2D)``."""
    d = D - 1
    M = np.zeros((2 * D, 2 * D))
    M[D, D] = _EXTENSION
    eye = np.arange(d)
    M[D + 1 + eye, eye] = M[eye, D + 1 + eye] = 1.0
    M[D + 1 + eye, D + 1 + eye] = _EXTENSION
    M.flags.writeable = False
    return M


def _conditioning(fused):
    """The Cholesky factors ``(Q, K, 2D, 2D)`` of the extended joint precisions, or None when
    the factorisation fails (the general path then gives the verdict).

    With ``E = [I_d; 0]``, the factor of ``[[Λ, η, E], [η^T, c, 0], [E^T, 0, c I]]`` is
    ``[[L, 0, 0], [(L^{-1} η)^T, ·, 0], [E^T L^{-T}, ·, ·]]``, ``L = [[L_xx, 0], [l_tx, √s]]``
    the factor of ``Λ``: its rows ``t`` and ``η`` hold ``l_tx``, ``√s`` and ``L^{-1} η`` (whose
    last entry is ``b / √s``), its last rows ``L_xx^{-T}``.
    """
    Q, K, D1, D = fused.shape
    M = np.empty((Q, K, 2 * D, 2 * D))
    M[...] = _extension(D)
    M[..., :D1, :D] = fused
    M[..., :D, D] = fused[..., D, :]
    return G.cholesky_or_none(M)


def _gmr_terms(L, log_weights):
    """From the factors of :func:`_conditioning`, laid out as ``_static_moments`` takes them:
    the log-responsibilities' coefficients ``(3, K, Q)``, ``[v, u]`` ``(d, 2, K, Q)`` (the
    conditional means are ``u - v tc``) and the conditional covariances ``Λ_xx^{-1}``
    ``(d, d, K, Q)``."""
    D = L.shape[-1] // 2
    d = D - 1
    y = L[..., d : D + 1, d]  # [√s, b / √s]
    coef = _log_coefficients((y[..., :1] * y).transpose(2, 1, 0), log_weights[:, None])
    # [v, u]^T = [l_tx; (L^{-1} η)_x] L_xx^{-1} and Λ_xx^{-1} = L_xx^{-T} L_xx^{-1}: one product.
    rows = L[..., d:, :d]  # [l_tx; (L^{-1} η)_x; L_xx^{-T}]
    products = np.matmul(rows, rows[..., 2:, :].transpose(0, 1, 3, 2))  # (Q, K, d + 2, d)
    return (
        coef,
        products[..., :2, :].transpose(3, 2, 1, 0),
        products[..., 2:, :].transpose(2, 3, 1, 0),
    )


def reproduce(state, B, c, weights, return_cov):
    """Means ``(Q, T, d)`` and covariances of queries with static frames of inverses ``B``,
    ``c`` ``(Q, P, ...)`` and static ``weights`` ``(1, P)`` or None; None when the joint
    precisions' factorisation fails."""
    fused = _fused_blocks(state["blocks"], _moving_maps(B, c), weights)
    L = _conditioning(fused)
    if L is None:
        return None
    coef, x, cov = _gmr_terms(L, state["log_weights"])
    return _static_moments(coef, x, cov, state["basis"], return_cov)


def reproduce_compiled(kernels, fusion, state, B, b, weights, return_cov):
    """:func:`reproduce` by the compiled kernels ``kernels`` (``_compiled.few_queries``), for
    ``fusion`` ("product" or "gmr"), frames of inverse matrices ``B`` and translations ``b``,
    ``(Q, P, ...)`` or per step ``(Q, S, P, ...)``, and weights ``(S_w, P)`` or None; None when
    a fused precision is not positive definite."""
    if b.ndim == 3:  # static frames: one step
        B, b = B[:, None], b[:, None]
    Q, S, P, d = b.shape
    # Writeable, C-contiguous arrays throughout: one compiled signature for every call.
    weights = np.ones((1, P)) if weights is None else np.ascontiguousarray(weights)
    B, b = np.ascontiguousarray(B), np.ascontiguousarray(b)
    T = state["table" if fusion == "gmr" else "basis"].shape[-1]
    mean = np.empty((Q, T, d))
    cov = np.empty((Q, T, d, d) if return_cov else (0, 0, 0, 0))
    # (A model loaded from a file may hold its fitted arrays in another layout.)
    if fusion == "gmr":
        table = np.ascontiguousarray(state["table"])
        done = kernels.gmr_product(table, B, b, weights, mean, cov)
    else:
        kernel = kernels.static_product if S == weights.shape[0] == 1 else kernels.per_step_product
        blocks, log_weights, basis = (
            np.ascontiguousarray(state[key]) for key in ("blocks", "log_weights", "basis")
        )
        done = kernel(blocks, B, b, weights, log_weights, basis, mean, cov)
    if not done:
        return None
    return mean, (cov if return_cov else None)
