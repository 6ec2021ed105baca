"""The weighted product of pose Gaussians over frames, block of cells by block (compiled, private).

The twin of :func:`sklearn_tpgmr._manifold_product.product_soa`, which holds the derivation and
stays the reference: per cell, the Euclidean block eliminated through the Cholesky factor of the
summed Euclidean precision, then the orientation residual iterated in the tangent space at the
running estimate from the factor with the most precise weighted orientation (one Gauss-Newton
step on the Schur complement, then Newton steps on the exact Jacobian, rebuilt while the steps
are large), and the covariance through the Schur complement, symmetrised. As in the twin, every
cell steps until the largest step of the batch is small (``steps_converged``'s rule) and the
Newton matrices are rebuilt while it is large: a cell left to stop on its own steps can stop at
a rate too slow for its Euclidean block (3e-12 from the fixed point on the pick task, where the
batch's iteration leaves 1e-15).

Inputs are entries first as the twin's, the batch flattened to one axis per input and indexed per
cell (a broadcast input is not copied): means ``(a, P, M)``, ``(4, P, M)`` and precision blocks
``(a, a, P, M)``, ``(a, 3, P, M)``, ``(3, 3, P, M)``.

Why blocks: the entries (``a`` Euclidean, ``P`` frames, 3 rotation coordinates) are few and known
only at run time, so loops over them are short and do not vectorise; a cell's arithmetic is the
same in every cell. So the cells go in blocks of :data:`BLOCK`, every array of the state and the
scratch has the block's cells last, and every helper's innermost loop runs over them, branch-free
(selects, not ``if``), which the compiler turns into SIMD instructions. A part-filled last block
repeats its last cell, so that every loop runs :data:`BLOCK` cells, a count known when compiling
(no remainder loops: a quarter less compile time). ``arctan2``, ``sin`` and ``cos`` have no vector
form here (no SVML); :mod:`~sklearn_tpgmr._compiled.branch_free` has them as branch-free
arithmetic, within an ulp or two. Otherwise the operations are those of the per-cell kernel this
one replaced, in the same order: the results differ from its by those ulps (measured: 3e-16 on
the pick task). The helpers are compiled without reference counting
(:func:`~sklearn_tpgmr._compiled.helper`).
"""

import numpy as np

from . import helper, jit
from .branch_free import SIN_COS_RANGE, half_angle, sin_cos

BLOCK = 64  # cells per block: long enough loops for SIMD, a block's scratch in the L1/L2 cache


@jit
def product_cells(me, mq, lee, leo, loo, index, tol, max_iter, rebuild_above, out_e, out_q, cov):
    """Every cell ``n`` of the product (input ``i`` at ``index[i, n]``) into ``out_e[:, n]``,
    ``out_q[:, n]`` and, when ``cov`` has cells, ``cov[:, :, n]``; ``False`` (before any
    iteration) where a summed Euclidean precision is not positive definite (the caller raises).
    """
    a, P, n_cells, B = me.shape[0], me.shape[1], index.shape[1], BLOCK
    n_blocks = (n_cells + B - 1) // B
    # Kept per block: the Euclidean block eliminated, the orientations, estimate and step matrix
    # (the helpers get one block's views: fewer indices, a quarter less compile time), carved
    # from one buffer: freed, one buffer stays in the allocator's heap for the next call, where
    # separate arrays went back to the system each time (page faults: a third of the time).
    per_cell = a * a + 2 * a + 3 * P * a + 3 * P + 9 * P * P + 4 * P + 4 + 9
    state, o = np.empty(n_blocks * B * per_cell), 0
    L = state[o : o + n_blocks * a * a * B].reshape((n_blocks, a, a, B))
    o += L.size
    inv = state[o : o + n_blocks * a * B].reshape((n_blocks, a, B))
    o += inv.size
    mu0 = state[o : o + n_blocks * a * B].reshape((n_blocks, a, B))
    o += mu0.size
    yT = state[o : o + n_blocks * P * 3 * a * B].reshape((n_blocks, P, 3, a, B))
    o += yT.size
    avec = state[o : o + n_blocks * P * 3 * B].reshape((n_blocks, P, 3, B))
    o += avec.size
    C = state[o : o + n_blocks * P * P * 9 * B].reshape((n_blocks, P, P, 3, 3, B))
    o += C.size
    q = state[o : o + n_blocks * P * 4 * B].reshape((n_blocks, P, 4, B))
    o += q.size
    mu = state[o : o + n_blocks * 4 * B].reshape((n_blocks, 4, B))
    o += mu.size
    G = state[o : o + n_blocks * 9 * B].reshape((n_blocks, 3, 3, B))
    # One block's inputs, residual, its parts and matrices.
    idx = np.empty((5, B), dtype=np.int64)
    c_me, c_ee, c_eo, c_oo = (
        np.empty((P, a, B)),
        np.empty((P, a, a, B)),
        np.empty((P, a, 3, B)),
        np.empty((P, 3, 3, B)),
    )
    F, x, W, H, X = (
        np.empty((a, a, B)),
        np.empty((a, B)),
        np.empty((a, a, B)),
        np.empty((a, 3, B)),
        np.empty((a, 3, B)),
    )
    r, u, v, half, s = (
        np.empty((P, 4, B)),
        np.empty((P, 3, B)),
        np.empty((P, 3, B)),
        np.empty((P, B)),
        np.empty((P, B)),
    )
    R, N, M = np.empty((P, 3, 3, B)), np.empty((P, 3, 3, B)), np.empty((P, 3, 3, B))
    T, S, eta, step = np.empty((3, 3, B)), np.empty((3, 3, B)), np.empty((3, B)), np.empty((3, B))
    w1, w2, w3 = np.empty(B), np.empty(B), np.empty(B)
    for k in range(n_blocks):
        c0 = k * B
        nb = min(B, n_cells - c0)
        _load_block(me, mq, lee, leo, loo, index, c0, nb, idx, c_me, c_ee, c_eo, c_oo, q[k])
        if not _eliminate(
            c_me, c_ee, c_eo, c_oo, L[k], inv[k], mu0[k], yT[k], avec[k], C[k], F, x, w1
        ):
            return False
        _start(c_oo, q[k], mu[k])
    # Every cell steps until the largest step of all is small (the NumPy twin's iteration).
    previous, rebuild = -1.0, True  # no previous step yet
    for it in range(max_iter):
        largest = 0.0
        for k in range(n_blocks):
            _residual(mu[k], q[k], C[k], avec[k], r, u, half, s, v, eta)
            if it == 0:  # Gauss-Newton's step, on the Schur complement
                _transports(r, R)
                _schur(R, C[k], T, S)
                _inverse3(S, G[k], 1.0)
            elif rebuild:  # Newton's
                _jacobian(r, u, half, s, v, C[k], R, N, M, T, S)
                _inverse3(S, G[k], -1.0)
            largest = _step(G[k], eta, step, largest)
            _times_exp(mu[k], step, w1, w2, w3)
        if _converged(largest, previous, tol):
            break
        rebuild, previous = largest > rebuild_above, largest
    for k in range(n_blocks):
        c0 = k * B
        nb = min(B, n_cells - c0)
        _relative(mu[k], q[k], r, u, half, s)
        _euclidean_mean(L[k], inv[k], mu0[k], yT[k], u, x)
        for b in range(nb):
            for i in range(a):
                out_e[i, c0 + b] = x[i, b]
            for i in range(4):
                out_q[i, c0 + b] = mu[k, i, b]
        if cov.shape[2] > 0:
            _covariance(nb, c0, L[k], inv[k], yT[k], r, C[k], R, T, S, G[k], x, H, X, W, w1, cov)
    return True


@helper
def _load_block(me, mq, lee, leo, loo, index, c0, nb, idx, c_me, c_ee, c_eo, c_oo, q):
    """A block's means and precision blocks (cells ``c0`` to ``c0 + nb``, the last repeated to
    fill the block), factors first and cells last; its orientations into ``q``."""
    a, P = me.shape[0], me.shape[1]
    for i in range(5):  # a part-filled block repeats its last cell
        for b in range(BLOCK):
            idx[i, b] = index[i, c0 + min(b, nb - 1)]
    for p in range(P):
        for i in range(a):
            for b in range(BLOCK):
                c_me[p, i, b] = me[i, p, idx[0, b]]
            for j in range(a):
                for b in range(BLOCK):
                    c_ee[p, i, j, b] = lee[i, j, p, idx[2, b]]
            for j in range(3):
                for b in range(BLOCK):
                    c_eo[p, i, j, b] = leo[i, j, p, idx[3, b]]
        for i in range(4):
            for b in range(BLOCK):
                q[p, i, b] = mq[i, p, idx[1, b]]
        for i in range(3):
            for j in range(3):
                for b in range(BLOCK):
                    c_oo[p, i, j, b] = loo[i, j, p, idx[4, b]]


@helper
def _eliminate(me, ee, eo, oo, L, inv, mu0, yT, avec, C, F, x, t):
    """``_manifold_product.eliminate_euclidean`` for a block: the Cholesky factor ``L`` of
    ``F = Σ_p Λ^p_ee`` (and its inverse diagonal), ``μ⁰``, ``y_pᵀ = (L⁻¹ Λ^p_eo)ᵀ``, ``a`` and
    ``C``; ``False`` where an ``F`` is not positive definite (``x``, ``t`` scratch)."""
    P, a = me.shape[0], me.shape[1]
    for i in range(a):
        for b in range(BLOCK):
            x[i, b] = 0.0
        for j in range(a):
            for b in range(BLOCK):
                F[i, j, b] = 0.0
    for p in range(P):
        for i in range(a):
            for j in range(a):
                for b in range(BLOCK):
                    F[i, j, b] += ee[p, i, j, b]
                    x[i, b] += ee[p, i, j, b] * me[p, j, b]
    if not _cholesky(F, L, inv, t):
        return False
    _forward(L, inv, x)
    _back(L, inv, x)
    for m in range(a):
        for b in range(BLOCK):
            mu0[m, b] = x[m, b]
    for p in range(P):
        for j in range(3):
            for m in range(a):
                for b in range(BLOCK):
                    x[m, b] = eo[p, m, j, b]
            _forward(L, inv, x)
            for b in range(BLOCK):
                t[b] = 0.0
            for m in range(a):
                for b in range(BLOCK):
                    yT[p, j, m, b] = x[m, b]
                    t[b] += eo[p, m, j, b] * (me[p, m, b] - mu0[m, b])
            for b in range(BLOCK):
                avec[p, j, b] = t[b]
    _couplings(oo, yT, C)
    return True


@helper
def _cholesky(F, L, inv, t):
    """The lower Cholesky factors ``L`` of a block's ``F`` and their inverse diagonals; ``False``
    where an ``F`` is not positive definite (``t`` scratch)."""
    a = F.shape[0]
    for j in range(a):
        for b in range(BLOCK):
            t[b] = F[j, j, b]
        for m in range(j):
            for b in range(BLOCK):
                t[b] -= L[j, m, b] * L[j, m, b]
        for b in range(BLOCK):
            if not t[b] > 0:  # NaN fails too
                return False
        for b in range(BLOCK):
            L[j, j, b] = np.sqrt(t[b])
            inv[j, b] = 1.0 / L[j, j, b]
        for i in range(j + 1, a):
            for b in range(BLOCK):
                t[b] = F[i, j, b]
            for m in range(j):
                for b in range(BLOCK):
                    t[b] -= L[i, m, b] * L[j, m, b]
            for b in range(BLOCK):
                L[i, j, b] = t[b] * inv[j, b]
    return True


@helper
def _couplings(oo, yT, C):
    """``C_pq = δ_pq Λ^p_oo - y_pᵀ y_q``, the orientation blocks left by the elimination."""
    P, a = yT.shape[0], yT.shape[2]
    for p in range(P):
        for q in range(P):
            for i in range(3):
                for j in range(3):
                    for b in range(BLOCK):
                        C[p, q, i, j, b] = oo[p, i, j, b] if p == q else 0.0
                    for m in range(a):
                        for b in range(BLOCK):
                            C[p, q, i, j, b] -= yT[p, i, m, b] * yT[q, j, m, b]


@helper
def _forward(L, inv, x):
    """``x ← L⁻¹ x`` for each cell of a block, ``L`` lower triangular with inverse diagonal
    ``inv``."""
    for i in range(x.shape[0]):
        for m in range(i):
            for b in range(BLOCK):
                x[i, b] -= L[i, m, b] * x[m, b]
        for b in range(BLOCK):
            x[i, b] *= inv[i, b]


@helper
def _back(L, inv, x):
    """``x ← L⁻ᵀ x`` for each cell of a block."""
    d = x.shape[0]
    for i in range(d - 1, -1, -1):
        for m in range(i + 1, d):
            for b in range(BLOCK):
                x[i, b] -= L[m, i, b] * x[m, b]
        for b in range(BLOCK):
            x[i, b] *= inv[i, b]


@helper
def _start(oo, q, mu):
    """A block's ``μ`` at the factor with the most precise weighted orientation,
    ``argmax_p det Λ^p_oo`` (the first NaN, as NumPy's argmax)."""
    for b in range(BLOCK):
        start, best = 0, 0.0
        for p in range(oo.shape[0]):
            d = _det3(oo, p, b)
            if np.isnan(d):
                start = p
                break
            if p == 0 or d > best:
                start, best = p, d
        for i in range(4):
            mu[i, b] = q[start, i, b]


@helper
def _relative(mu, q, r, u, half, s):
    """``r_p = μ⁻¹ ⊗ q_p`` (``w >= 0``), their rotation vectors ``u_p``, half-angles and sines
    (``_manifold_soa.rotation_vectors``) for the cells of a block."""
    for p in range(q.shape[0]):
        for b in range(BLOCK):
            mx, my, mz, mw = mu[0, b], mu[1, b], mu[2, b], mu[3, b]
            qx, qy, qz, qw = q[p, 0, b], q[p, 1, b], q[p, 2, b], q[p, 3, b]
            x = mw * qx + mz * qy - my * qz - mx * qw
            y = -mz * qx + mw * qy + mx * qz - my * qw
            z = my * qx - mx * qy + mw * qz - mz * qw
            w = mx * qx + my * qy + mz * qz + mw * qw
            sign = -1.0 if w < 0 else 1.0  # q and -q: the same relative rotation
            x, y, z, w = sign * x, sign * y, sign * z, sign * w
            r[p, 0, b], r[p, 1, b], r[p, 2, b], r[p, 3, b] = x, y, z, w
            s[p, b] = np.sqrt(x * x + y * y + z * z)
            half[p, b] = half_angle(s[p, b], w)
            f = 2.0 * half[p, b] / max(s[p, b], 1e-300)
            u[p, 0, b], u[p, 1, b], u[p, 2, b] = r[p, 0, b] * f, r[p, 1, b] * f, r[p, 2, b] * f


@helper
def _residual(mu, q, C, avec, r, u, half, s, v, eta):
    """``_manifold_product.orientation_residual`` at ``μ``: ``η = Σ_p R_p v_p`` with
    ``v_p = a_p + Σ_q C_pq u_q``, and :func:`_relative`'s parts."""
    _relative(mu, q, r, u, half, s)
    P = q.shape[0]
    for i in range(3):
        for b in range(BLOCK):
            eta[i, b] = 0.0
    for p in range(P):
        for i in range(3):
            for b in range(BLOCK):
                v[p, i, b] = avec[p, i, b]
            for m in range(P):
                for b in range(BLOCK):
                    t = v[p, i, b] + (C[p, m, i, 0, b] * u[m, 0, b] + C[p, m, i, 1, b] * u[m, 1, b])
                    v[p, i, b] = t + C[p, m, i, 2, b] * u[m, 2, b]
        for b in range(BLOCK):
            # R_p v_p = v + c + r × c / (1 + w), c = r × v (_manifold_soa.rotate_half)
            x, y, z, w = r[p, 0, b], r[p, 1, b], r[p, 2, b], r[p, 3, b]
            v0, v1, v2 = v[p, 0, b], v[p, 1, b], v[p, 2, b]
            c0 = y * v2 - z * v1
            c1 = z * v0 - x * v2
            c2 = x * v1 - y * v0
            eta[0, b] += (y * c2 - z * c1) / (1.0 + w) + c0 + v0
            eta[1, b] += (z * c0 - x * c2) / (1.0 + w) + c1 + v1
            eta[2, b] += (x * c1 - y * c0) / (1.0 + w) + c2 + v2


@helper
def _transports(r, R):
    """``R_p = exp(u_p / 2) = I + [v]x + [v]x² / (1 + w)`` for ``r_p = (v, w)``, ``w >= 0``
    (``_manifold_soa.half_matrix``)."""
    for p in range(r.shape[0]):
        for b in range(BLOCK):
            x, y, z = r[p, 0, b], r[p, 1, b], r[p, 2, b]
            c = 1.0 / (1.0 + r[p, 3, b])
            xc, yc, zc = x * c, y * c, z * c
            R[p, 0, 0, b] = 1.0 - y * yc - z * zc
            R[p, 1, 1, b] = 1.0 - x * xc - z * zc
            R[p, 2, 2, b] = 1.0 - x * xc - y * yc
            R[p, 0, 1, b], R[p, 1, 0, b] = x * yc - z, x * yc + z
            R[p, 0, 2, b], R[p, 2, 0, b] = x * zc + y, x * zc - y
            R[p, 1, 2, b], R[p, 2, 1, b] = y * zc - x, y * zc + x


@helper
def _schur(R, C, T, S):
    """``S = Σ_pq R_p C_pq R_qᵀ``, the orientation block's Schur complement of the precision
    transported by ``R`` (``T`` scratch)."""
    P = R.shape[0]
    for i in range(3):
        for j in range(3):
            for b in range(BLOCK):
                S[i, j, b] = 0.0
    for m in range(P):
        for i in range(3):
            for j in range(3):
                for b in range(BLOCK):
                    T[i, j, b] = 0.0
        for p in range(P):  # T = Σ_p R_p C_pm
            for i in range(3):
                for j in range(3):
                    for b in range(BLOCK):
                        T[i, j, b] += (
                            R[p, i, 0, b] * C[p, m, 0, j, b]
                            + R[p, i, 1, b] * C[p, m, 1, j, b]
                            + R[p, i, 2, b] * C[p, m, 2, j, b]
                        )
        for i in range(3):
            for j in range(3):
                for b in range(BLOCK):
                    S[i, j, b] += (
                        T[i, 0, b] * R[m, j, 0, b]
                        + T[i, 1, b] * R[m, j, 1, b]
                        + T[i, 2, b] * R[m, j, 2, b]
                    )


@helper
def _jacobian(r, u, half, s, v, C, R, N, M, T, J):
    """``_manifold_product.newton_jacobian``: ``J = Σ_p R_p (½ [v_p]x M_p - Σ_q C_pq N_q)``
    (``T`` scratch); ``R`` receives the transports."""
    P = r.shape[0]
    for p in range(P):
        for b in range(BLOCK):
            h, w, sp = half[p, b], r[p, 3, b], s[p, b]
            theta2 = 4.0 * h * h
            alpha = h * w / max(sp, 1e-300) if sp > 0 else 1.0  # (θ/2) cot(θ/2)
            small = h * h < 1e-4  # series near θ = 0; both sides computed, one kept (SIMD)
            beta = 1 / 12 + theta2 / 720 if small else (1.0 - alpha) / theta2
            c1 = 0.5 - h**2 / 24 if small else (1.0 - w) / (h * h)
            c2 = 1 / 6 - h**2 / 120 if small else (h - sp) / h**3
            b1, b2 = -0.5 * c1, 0.25 * c2
            m1 = -0.5 + b1 - theta2 * (-0.5 * b2 + beta * b1)
            m2 = beta + b2 - 0.5 * b1 - theta2 * beta * b2
            _poly_skew(u, p, b, theta2, 1.0, -0.5, beta, N)
            _poly_skew(u, p, b, theta2, 0.5, 0.5 * m1, 0.5 * m2, M)  # ½ M
    _transports(r, R)
    for i in range(3):
        for j in range(3):
            for b in range(BLOCK):
                J[i, j, b] = 0.0
    for p in range(P):
        for j in range(3):  # T = [v_p]x (½ M_p) - Σ_q C_pq N_q
            for b in range(BLOCK):
                v0, v1, v2 = v[p, 0, b], v[p, 1, b], v[p, 2, b]
                T[0, j, b] = v1 * M[p, 2, j, b] - v2 * M[p, 1, j, b]
                T[1, j, b] = v2 * M[p, 0, j, b] - v0 * M[p, 2, j, b]
                T[2, j, b] = v0 * M[p, 1, j, b] - v1 * M[p, 0, j, b]
            for m in range(P):
                for i in range(3):
                    for b in range(BLOCK):
                        T[i, j, b] -= (
                            C[p, m, i, 0, b] * N[m, 0, j, b]
                            + C[p, m, i, 1, b] * N[m, 1, j, b]
                            + C[p, m, i, 2, b] * N[m, 2, j, b]
                        )
        for i in range(3):
            for j in range(3):
                for b in range(BLOCK):
                    J[i, j, b] += (
                        R[p, i, 0, b] * T[0, j, b]
                        + R[p, i, 1, b] * T[1, j, b]
                        + R[p, i, 2, b] * T[2, j, b]
                    )


@helper
def _poly_skew(u, p, b, theta2, c0, c1, c2, out):
    """``out[p, :, :, b] = c0 I + c1 [u]x + c2 [u]x²`` for ``u = u[p, :, b]``
    (``[u]x² = u uᵀ - θ² I``)."""
    d = c0 - c2 * theta2
    u0, u1, u2 = u[p, 0, b], u[p, 1, b], u[p, 2, b]
    out[p, 0, 0, b] = c2 * u0 * u0 + d
    out[p, 1, 1, b] = c2 * u1 * u1 + d
    out[p, 2, 2, b] = c2 * u2 * u2 + d
    out[p, 0, 1, b] = c2 * u0 * u1 - c1 * u2
    out[p, 1, 0, b] = c2 * u1 * u0 + c1 * u2
    out[p, 0, 2, b] = c2 * u0 * u2 + c1 * u1
    out[p, 2, 0, b] = c2 * u2 * u0 - c1 * u1
    out[p, 1, 2, b] = c2 * u1 * u2 - c1 * u0
    out[p, 2, 1, b] = c2 * u2 * u1 + c1 * u0


@helper
def _step(G, eta, step, largest):
    """``step = G η`` for the cells of a block; the largest of ``largest`` and their
    entries' magnitudes (a NaN stays, as in NumPy's max)."""
    for b in range(BLOCK):
        e0, e1, e2 = eta[0, b], eta[1, b], eta[2, b]
        for i in range(3):
            step[i, b] = G[i, 0, b] * e0 + G[i, 1, b] * e1 + G[i, 2, b] * e2
    for b in range(BLOCK):
        for i in range(3):
            size = abs(step[i, b])
            if size > largest or np.isnan(size):
                largest = size
    return largest


@helper
def _times_exp(mu, step, theta, sin, cos):
    """``μ ← μ ⊗ exp(step)`` for the cells of a block (``theta``, ``sin``, ``cos``
    scratch)."""
    for b in range(BLOCK):
        theta[b] = np.sqrt(
            step[0, b] * step[0, b] + step[1, b] * step[1, b] + step[2, b] * step[2, b]
        )
    for b in range(BLOCK):
        sin[b], cos[b] = sin_cos(0.5 * theta[b])
    for b in range(BLOCK):  # far out or not finite: the C library's (a loop of its own)
        if not 0.5 * theta[b] <= SIN_COS_RANGE:
            sin[b], cos[b] = np.sin(0.5 * theta[b]), np.cos(0.5 * theta[b])
    for b in range(BLOCK):
        f = sin[b] / max(theta[b], 1e-300)  # step = 0: any factor
        ex, ey, ez, ew = step[0, b] * f, step[1, b] * f, step[2, b] * f, cos[b]
        x, y, z, w = mu[0, b], mu[1, b], mu[2, b], mu[3, b]
        mu[0, b] = w * ex - z * ey + y * ez + x * ew
        mu[1, b] = z * ex + w * ey - x * ez + y * ew
        mu[2, b] = -y * ex + x * ey + w * ez + z * ew
        mu[3, b] = -x * ex - y * ey - z * ez + w * ew


@helper
def _euclidean_mean(L, inv, mu0, yT, u, x):
    """``μ_e = μ⁰ + L⁻ᵀ Σ_p y_p u_p`` for the cells of a block into ``x``."""
    P, a = yT.shape[0], yT.shape[2]
    for m in range(a):
        for b in range(BLOCK):
            x[m, b] = 0.0
        for p in range(P):
            for b in range(BLOCK):
                x[m, b] += (
                    yT[p, 0, m, b] * u[p, 0, b]
                    + yT[p, 1, m, b] * u[p, 1, b]
                    + yT[p, 2, m, b] * u[p, 2, b]
                )
    _back(L, inv, x)
    for m in range(a):
        for b in range(BLOCK):
            x[m, b] += mu0[m, b]


@helper
def _covariance(nb, c0, L, inv, yT, r, C, R, T, S, G, x, H, X, W, t, cov):
    """A block's covariances, the inverse of the transported precision at the result through
    its Schur complement, symmetrised, into ``cov[:, :, c0:c0 + nb]`` (``r`` the relative
    rotations at the result; ``G`` receives the orientation block; ``T``, ``S``, ``x``,
    ``H``, ``X``, ``W``, ``t`` scratch)."""
    P, a = yT.shape[0], yT.shape[2]
    _transports(r, R)
    _schur(R, C, T, S)
    _inverse3(S, G, 1.0)  # the orientation block
    for i in range(3):  # column i of H = F⁻¹ Σ_p Λ^p_eo R_pᵀ = L⁻ᵀ Σ_p y_p R_pᵀ
        for m in range(a):
            for b in range(BLOCK):
                x[m, b] = 0.0
            for p in range(P):
                for b in range(BLOCK):
                    acc = x[m, b] + (
                        yT[p, 0, m, b] * R[p, i, 0, b] + yT[p, 1, m, b] * R[p, i, 1, b]
                    )
                    x[m, b] = acc + yT[p, 2, m, b] * R[p, i, 2, b]
        _back(L, inv, x)
        for m in range(a):
            for b in range(BLOCK):
                H[m, i, b] = x[m, b]
    for j in range(a):  # column j of L⁻¹
        for m in range(a):
            for b in range(BLOCK):
                x[m, b] = 1.0 if m == j else 0.0
        _forward(L, inv, x)
        for m in range(a):
            for b in range(BLOCK):
                W[m, j, b] = x[m, b]
    for m in range(a):  # the cross block -H Σ_oo
        for i in range(3):
            for b in range(nb):
                X[m, i, b] = -(
                    H[m, 0, b] * G[0, i, b] + H[m, 1, b] * G[1, i, b] + H[m, 2, b] * G[2, i, b]
                )
                cov[m, a + i, c0 + b] = X[m, i, b]
                cov[a + i, m, c0 + b] = X[m, i, b]
    for i in range(a):  # the Euclidean block F⁻¹ + H Σ_oo Hᵀ
        for m in range(i + 1):
            for b in range(BLOCK):
                t[b] = 0.0
            for j in range(a):
                for b in range(BLOCK):
                    t[b] += W[j, i, b] * W[j, m, b]
            for b in range(nb):
                t_im = t[b] - (X[i, 0, b] * H[m, 0, b] + X[i, 1, b] * H[m, 1, b])
                t_im -= X[i, 2, b] * H[m, 2, b]
                t_mi = t[b] - (X[m, 0, b] * H[i, 0, b] + X[m, 1, b] * H[i, 1, b])
                t_mi -= X[m, 2, b] * H[i, 2, b]
                cov[i, m, c0 + b] = 0.5 * (t_im + t_mi)
                cov[m, i, c0 + b] = cov[i, m, c0 + b]
    for i in range(3):
        for j in range(3):
            for b in range(nb):
                cov[a + i, a + j, c0 + b] = 0.5 * (G[i, j, b] + G[j, i, b])


@helper
def _converged(largest, previous, tol):
    """``_manifold_soa.steps_converged`` (``previous < 0``: no previous step)."""
    if not largest > tol:
        return True
    if previous < 0:
        return False
    rho = largest / previous
    return rho <= 0.5 and largest * rho / (1.0 - rho) <= tol


@helper
def _det3(M, p, b):
    """The determinant of the 3 x 3 matrix ``M[p, :, :, b]``."""
    return (
        M[p, 0, 0, b] * (M[p, 1, 1, b] * M[p, 2, 2, b] - M[p, 1, 2, b] * M[p, 2, 1, b])
        - M[p, 0, 1, b] * (M[p, 1, 0, b] * M[p, 2, 2, b] - M[p, 1, 2, b] * M[p, 2, 0, b])
        + M[p, 0, 2, b] * (M[p, 1, 0, b] * M[p, 2, 1, b] - M[p, 1, 1, b] * M[p, 2, 0, b])
    )


@helper
def _inverse3(M, out, sign):
    """``out = sign · M⁻¹`` for each 3 x 3 matrix ``M[:, :, b]``, by the adjugate."""
    for b in range(BLOCK):
        a00 = M[1, 1, b] * M[2, 2, b] - M[1, 2, b] * M[2, 1, b]
        a01 = M[0, 2, b] * M[2, 1, b] - M[0, 1, b] * M[2, 2, b]
        a02 = M[0, 1, b] * M[1, 2, b] - M[0, 2, b] * M[1, 1, b]
        a10 = M[1, 2, b] * M[2, 0, b] - M[1, 0, b] * M[2, 2, b]
        a11 = M[0, 0, b] * M[2, 2, b] - M[0, 2, b] * M[2, 0, b]
        a12 = M[0, 2, b] * M[1, 0, b] - M[0, 0, b] * M[1, 2, b]
        a20 = M[1, 0, b] * M[2, 1, b] - M[1, 1, b] * M[2, 0, b]
        a21 = M[0, 1, b] * M[2, 0, b] - M[0, 0, b] * M[2, 1, b]
        a22 = M[0, 0, b] * M[1, 1, b] - M[0, 1, b] * M[1, 0, b]
        f = sign / (M[0, 0, b] * a00 + M[0, 1, b] * a10 + M[0, 2, b] * a20)
        out[0, 0, b], out[0, 1, b], out[0, 2, b] = a00 * f, a01 * f, a02 * f
        out[1, 0, b], out[1, 1, b], out[1, 2, b] = a10 * f, a11 * f, a12 * f
        out[2, 0, b], out[2, 1, b], out[2, 2, b] = a20 * f, a21 * f, a22 * f
