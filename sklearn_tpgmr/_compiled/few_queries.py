"""A few queries, compiled: for ``fusion="product"`` the twins of ``_few_queries`` (static
frames and weights) and of ``_fusion``'s per-step path (αTP-GMR's relevance, per-step frame
weights, moving frames); for ``fusion="gmr"`` the twin of ``_fusion._fuse_gmr``.

One query costs a few dozen NumPy calls on arrays of a few numbers; here it is one call. The
arithmetic follows the NumPy twins (moved blocks ``H^T G R``, ``L D L^T`` factors of the fused
precisions as ``_gaussian.ldl_soa``, the time marginal ``[s, b]``, log-responsibilities shifted
by their maximum), so that both agree to rounding. As there, the small matrices are stored
entry by entry over a last axis of "lanes" (the components of a static query, the steps of a
per-step one), so that the inner loops run over the lanes, independent of each other.
A kernel returns False where the NumPy twin raises (a precision that is not positive definite);
the caller then runs the twin, which gives the verdict.

Arrays: ``blocks`` ``(P, D * K, D + 1)`` (``_fusion._product_parameters``), the frames'
inverse matrices ``B = A^{-1}`` ``(Q, S, P, d, d)`` and translations ``b`` ``(Q, S, P, d)``
(S = 1 for static frames), ``weights``
``(S_w, P)``, ``log_weights`` ``(K,)``, ``basis`` ``(4, T)`` (``_fusion._time_basis``); the
outputs ``mean`` ``(Q, T, d)`` and ``cov`` ``(Q, T, d, d)``, or ``(0, 0, 0, 0)`` for none.
"""

import numpy as np

from . import jit

__all__ = ["gmr_product", "per_step_product", "static_product"]


@jit
def _moved(blocks, p, k, B, c, weight, GR, out, lane):
    """``out[:, :, lane] += weight * H^T G R``: component ``k``'s block ``G = [Λ | η]`` in
    frame ``p`` moved by the frame inverse ``B``, ``c`` (``H = diag(B, 1)``,
    ``R = [[H, (c, 0)], [0, 1]]``); ``GR`` is scratch ``(D, D + 1)``."""
    D = blocks.shape[2] - 1
    d = D - 1
    K = blocks.shape[1] // D
    for a in range(D):
        G = blocks[p, a * K + k]
        for j in range(d):
            s = 0.0
            for b in range(d):
                s += G[b] * B[b, j]
            GR[a, j] = s
        GR[a, d] = G[d]
        s = G[D]
        for b in range(d):
            s += G[b] * c[b]
        GR[a, D] = s
    for i in range(D):
        for j in range(D + 1):
            if i < d:
                s = 0.0
                for a in range(d):
                    s += B[a, i] * GR[a, j]
            else:
                s = GR[d, j]
            out[i, j, lane] += weight * s


@jit
def _centred(B, b, origin, c):
    """The frames' ``c = B (b - o)`` ``(S, P, d)`` about their mean origin ``o`` ``(S, d)``
    over frames, from their inverses ``B`` ``(S, P, d, d)`` and translations ``b``: queries
    far from the origin keep their digits (their components' means are small numbers)."""
    S, P, d = b.shape
    for step in range(S):
        for i in range(d):
            s = 0.0
            for p in range(P):
                s += b[step, p, i]
            origin[step, i] = s / P
        for p in range(P):
            for i in range(d):
                s = 0.0
                for j in range(d):
                    s += B[step, p, i, j] * (b[step, p, j] - origin[step, j])
                c[step, p, i] = s


@jit
def _ldl(M, L, LD, inv_pivots):
    """``M = L D L^T`` of the leading ``d x d`` blocks of ``M`` ``(≥ d, ≥ d, n)`` (lower
    triangles read) in every lane, as ``_gaussian.ldl_soa``: the unit lower factors ``L``,
    ``LD = L D`` and ``1 / diag(D)`` ``(d, n)``; False when a pivot is not positive (or NaN)."""
    d, n = inv_pivots.shape
    for j in range(d):
        pivot = inv_pivots[j]
        for lane in range(n):
            pivot[lane] = M[j, j, lane]
        for k in range(j):
            for lane in range(n):
                pivot[lane] = pivot[lane] - L[j, k, lane] * LD[j, k, lane]
        positive = True
        for lane in range(n):
            positive &= pivot[lane] > 0.0
        if not positive:
            return False
        for lane in range(n):
            pivot[lane] = 1.0 / pivot[lane]
        for i in range(j + 1, d):  # the lanes innermost (and in step)
            s = LD[i, j]
            for lane in range(n):
                s[lane] = M[i, j, lane]
            for k in range(j):
                for lane in range(n):
                    s[lane] = s[lane] - L[i, k, lane] * LD[j, k, lane]
            for lane in range(n):
                L[i, j, lane] = s[lane] * pivot[lane]
    return True


@jit
def _ldl_solve(L, inv_pivots, rhs, x):
    """``x`` ``(d, n)``: the solutions of ``L D L^T x = rhs`` ``(≥ d, n)`` in every lane
    (``_gaussian.ldl_solve_soa``)."""
    d, n = x.shape
    for i in range(d):
        for lane in range(n):
            x[i, lane] = rhs[i, lane]
        for k in range(i):
            for lane in range(n):
                x[i, lane] = x[i, lane] - L[i, k, lane] * x[k, lane]
    for i in range(d - 1, -1, -1):
        for lane in range(n):
            x[i, lane] *= inv_pivots[i, lane]
        for k in range(i + 1, d):
            for lane in range(n):
                x[i, lane] -= L[k, i, lane] * x[k, lane]


@jit
def _ldl_inverse(L, inv_pivots, W, out):
    """``out`` ``(d, d, n)``: ``(L D L^T)^{-1} = L^{-T} D^{-1} L^{-1}`` in every lane
    (``_gaussian.ldl_inv_soa``); ``W`` ``(d, d, n)`` is scratch for ``L^{-1}``."""
    d, n = inv_pivots.shape
    for j in range(d):
        for i in range(j + 1, d):
            for lane in range(n):
                W[i, j, lane] = -L[i, j, lane]
            for k in range(j + 1, i):
                for lane in range(n):
                    W[i, j, lane] = W[i, j, lane] - L[i, k, lane] * W[k, j, lane]
    for i in range(d):
        for j in range(i + 1):
            s = out[i, j]
            for lane in range(n):
                s[lane] = inv_pivots[i, lane] if i == j else W[i, j, lane] * inv_pivots[i, lane]
            for k in range(i + 1, d):
                for lane in range(n):
                    s[lane] = s[lane] + W[k, i, lane] * inv_pivots[k, lane] * W[k, j, lane]
            for lane in range(n):
                out[j, i, lane] = s[lane]


@jit
def _exp_shifted(log_r, e, total):
    """``e = exp(log_r - max_k log_r)`` ``(K, T)`` (unnormalised responsibilities) and their
    sums over components, ``total`` ``(T,)`` (here the maximum first)."""
    K, T = log_r.shape
    for t in range(T):
        total[t] = log_r[0, t]
    for k in range(1, K):
        for t in range(T):
            total[t] = max(total[t], log_r[k, t])
    for k in range(K):
        for t in range(T):
            e[k, t] = np.exp(log_r[k, t] - total[t])
    for t in range(T):
        total[t] = e[0, t]
    for k in range(1, K):
        for t in range(T):
            total[t] += e[k, t]


@jit
def _conditioning(F, L, LD, inv_pivots, x, bs):
    """Condition the fused ``F = [Λ | η]`` ``(D, D + 1, n)`` over ``[x, t]`` on time in every
    lane: ``x = [v, u]`` (the conditional means are ``u - v tc``) and the time marginals
    ``bs = [s, b]``; False when a ``Λ`` is not positive definite."""
    d = x.shape[1]
    if not _ldl(F, L, LD, inv_pivots):
        return False
    _ldl_solve(L, inv_pivots, F[:d, d], x[0])
    _ldl_solve(L, inv_pivots, F[:d, d + 1], x[1])
    # [s, b] = [Λ_tt, η_t] - Λ_tx [v, u]
    for row in range(2):
        for lane in range(bs.shape[1]):
            s = 0.0
            for i in range(d):
                s += F[i, d, lane] * x[row, i, lane]
            bs[row, lane] = F[d, d + row, lane] - s
    for s in bs[0]:
        if not s > 0.0:
            return False
    return True


@jit
def static_product(blocks, B, b, weights, log_weights, basis, mean, cov):
    """Static frames and weights (``_few_queries.reproduce``): per query one conditioning of
    the components (the lanes), then the moments at every step; False when a fused precision
    is not SPD."""
    Q, _, P, d = b.shape
    D = d + 1
    K = log_weights.shape[0]
    T = basis.shape[1]
    with_cov = cov.shape[0] > 0
    GR = np.empty((D, D + 1))
    F = np.empty((D, D + 1, K))
    L, LD, W = np.empty((d, d, K)), np.empty((d, d, K)), np.empty((d, d, K))
    inv_pivots, x, bs = np.empty((d, K)), np.empty((2, d, K)), np.empty((2, K))
    cov_k = np.empty((d, d, K))
    log_r, r, total, acc = np.empty((K, T)), np.empty((K, T)), np.empty(T), np.empty(T)
    origin, c = np.empty((1, d)), np.empty((1, P, d))
    tc2, tc = basis[1], basis[2]
    for q in range(Q):
        _centred(B[q], b[q], origin, c)
        F[:] = 0.0
        for p in range(P):
            for k in range(K):
                _moved(blocks, p, k, B[q, 0, p], c[0, p], weights[0, p], GR, F, k)
        if not _conditioning(F, L, LD, inv_pivots, x, bs):
            return False
        if with_cov:
            _ldl_inverse(L, inv_pivots, W, cov_k)
        for k in range(K):
            # log r_k(t) = log π_k + (log s - b^2 / s) / 2 - s tc^2 / 2 + b tc
            s, beta = bs[0, k], bs[1, k]
            c0, c1 = log_weights[k] + 0.5 * (np.log(s) - beta * beta / s), -0.5 * s
            for t in range(T):
                log_r[k, t] = c0 + c1 * tc2[t] + beta * tc[t]
        _exp_shifted(log_r, r, total)
        for k in range(K):
            for t in range(T):
                r[k, t] /= total[t]
        for i in range(d):  # sum_k r_k (u_k - v_k tc)
            acc[:] = 0.0
            for k in range(K):
                u, v = x[1, i, k], x[0, i, k]
                for t in range(T):
                    acc[t] += r[k, t] * (u - v * tc[t])
            for t in range(T):
                mean[q, t, i] = acc[t] + origin[0, i]
        if not with_cov:
            continue
        # sum_k r_k Σ_k plus, over the pairs k < l, r_k r_l (m_k - m_l)(m_k - m_l)^T: no
        # cancellation against the mixture's mean.
        for i in range(d):
            for j in range(i + 1):
                acc[:] = 0.0
                for k in range(K):
                    for t in range(T):
                        acc[t] += r[k, t] * cov_k[i, j, k]
                for k in range(K):
                    for m in range(k + 1, K):
                        dui, dvi = x[1, i, k] - x[1, i, m], x[0, i, k] - x[0, i, m]
                        duj, dvj = x[1, j, k] - x[1, j, m], x[0, j, k] - x[0, j, m]
                        for t in range(T):
                            rr = r[k, t] * r[m, t]
                            acc[t] += rr * (dui - tc[t] * dvi) * (duj - tc[t] * dvj)
                for t in range(T):
                    cov[q, t, i, j] = cov[q, t, j, i] = acc[t]
    return True


@jit
def per_step_product(blocks, B, b, weights, log_weights, basis, mean, cov):
    """Frames (S = T) or weights (S_w = T) per step (``_fusion._fuse_product``'s per-step
    path): the components moved once per frame and step, then per component the product
    over frames and the conditioning at every step (the lanes); False when a fused precision
    is not SPD."""
    Q, S, P, d = b.shape
    D = d + 1
    K = log_weights.shape[0]
    T = basis.shape[1]
    with_cov = cov.shape[0] > 0
    moved = np.empty((P, K, D, D + 1, S))
    GR, F = np.empty((D, D + 1)), np.empty((D, D + 1, T))
    L, LD, W = np.empty((d, d, T)), np.empty((d, d, T)), np.empty((d, d, T))
    inv_pivots, x, bs = np.empty((d, T)), np.empty((2, d, T)), np.empty((2, T))
    m_k, cov_k = np.empty((K, d, T)), np.empty((K, d, d, T))
    log_r, e, total, m_mix = np.empty((K, T)), np.empty((K, T)), np.empty(T), np.empty((d, T))
    w = np.empty((P, T))  # the weights at every step, contiguous over steps
    for p in range(P):
        for t in range(T):
            w[p, t] = weights[t if weights.shape[0] > 1 else 0, p]
    origin, c = np.empty((S, d)), np.empty((S, P, d))
    tc = basis[2]
    for q in range(Q):
        _centred(B[q], b[q], origin, c)
        moved[:] = 0.0
        for p in range(P):
            for k in range(K):
                for step in range(S):
                    _moved(blocks, p, k, B[q, step, p], c[step, p], 1.0, GR, moved[p, k], step)
        for k in range(K):
            F[:] = 0.0
            for p in range(P):
                block = moved[p, k]
                for i in range(D):
                    for j in range(D + 1):
                        if S == 1:  # frames static, weights per step
                            g = block[i, j, 0]
                            for t in range(T):
                                F[i, j, t] += g * w[p, t]
                        else:
                            for t in range(T):
                                F[i, j, t] += block[i, j, t] * w[p, t]
            if not _conditioning(F, L, LD, inv_pivots, x, bs):
                return False
            for t in range(T):
                s = bs[0, t]
                z = tc[t] - bs[1, t] / s
                log_r[k, t] = (np.log(s) - z * z * s) * 0.5 + log_weights[k]
                for i in range(d):
                    m_k[k, i, t] = x[1, i, t] - x[0, i, t] * tc[t]
            if with_cov:
                _ldl_inverse(L, inv_pivots, W, cov_k[k])
        _exp_shifted(log_r, e, total)
        for i in range(d):  # sum_k e_k m_k / sum_k e_k
            acc = m_mix[i]
            acc[:] = 0.0
            for k in range(K):
                for t in range(T):
                    acc[t] += m_k[k, i, t] * e[k, t]
            for t in range(T):
                acc[t] /= total[t]
                mean[q, t, i] = acc[t] + origin[t if S > 1 else 0, i]
        if not with_cov:
            continue
        for k in range(K):
            for t in range(T):
                e[k, t] /= total[t]
        # sum_k r_k (Σ_k + (m_k - m)(m_k - m)^T), m the mixture's mean
        for i in range(d):
            for j in range(i + 1):
                acc = total  # free now
                acc[:] = 0.0
                for k in range(K):
                    for t in range(T):
                        dev_i = m_k[k, i, t] - m_mix[i, t]
                        dev_j = m_k[k, j, t] - m_mix[j, t]
                        acc[t] += e[k, t] * (cov_k[k, i, j, t] + dev_i * dev_j)
                for t in range(T):
                    cov[q, t, i, j] = cov[q, t, j, i] = acc[t]
    return True


@jit
def gmr_product(table, B, b, weights, mean, cov):
    """``fusion="gmr"`` (``_fusion._fuse_gmr``): at every step (the lanes) the weighted product
    over frames of the frames' GMR outputs ``table`` ``(P, d * d + d, T)`` (``[vec(Π), Π m]``,
    ``_fusion._frame_gmr``) moved by the frames (``[B^T Π B, B^T (Π m + Π c)]``); False when a
    product precision is not SPD."""
    Q, S, P, d = b.shape
    T = table.shape[2]
    with_cov = cov.shape[0] > 0
    F = np.empty((d, d + 1, T))  # [Π' | n'] of the product
    L, LD, W = np.empty((d, d, T)), np.empty((d, d, T)), np.empty((d, d, T))
    inv_pivots, x, cov_t = np.empty((d, T)), np.empty((d, T)), np.empty((d, d, T))
    origin, c, info = np.empty((S, d)), np.empty((S, P, d)), np.empty(d)
    for q in range(Q):
        _centred(B[q], b[q], origin, c)
        F[:] = 0.0
        for p in range(P):
            for t in range(T):
                step = t if S > 1 else 0
                w = weights[t if weights.shape[0] > 1 else 0, p]
                Bp, cp = B[q, step, p], c[step, p]
                for a in range(d):  # Π m + Π c
                    s = table[p, d * d + a, t]
                    for e in range(d):
                        s += table[p, a * d + e, t] * cp[e]
                    info[a] = s
                for i in range(d):
                    for j in range(i + 1):  # the lower triangle of B^T Π B
                        s = 0.0
                        for a in range(d):
                            for e in range(d):
                                s += Bp[a, i] * table[p, a * d + e, t] * Bp[e, j]
                        F[i, j, t] += w * s
                    s = 0.0
                    for a in range(d):
                        s += Bp[a, i] * info[a]
                    F[i, d, t] += w * s
        if not _ldl(F, L, LD, inv_pivots):
            return False
        _ldl_solve(L, inv_pivots, F[:, d], x)
        for t in range(T):
            for i in range(d):
                mean[q, t, i] = x[i, t] + origin[t if S > 1 else 0, i]
        if with_cov:
            _ldl_inverse(L, inv_pivots, W, cov_t)
            for t in range(T):
                for i in range(d):
                    for j in range(d):
                        cov[q, t, i, j] = cov_t[i, j, t]
    return True
