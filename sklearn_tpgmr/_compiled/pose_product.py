"""The weighted product of pose Gaussians over frames, cell by cell (compiled, private).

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
``(a, a, P, M)``, ``(a, 3, P, M)``, ``(3, 3, P, M)``. The state kept per cell is cells first, the
factors next. Arrays are indexed, never sliced, on every path a cell takes: a view costs a
reference count, more than the arithmetic it would serve; for the same reason the helpers are
compiled without counting (:func:`~sklearn_tpgmr._compiled.helper`).
"""

import numpy as np

from . import helper, jit


@jit
def product_cells(me, mq, lee, leo, loo, index, tol, max_iter, rebuild_above, out_e, out_q, cov):
    """Every cell ``n`` of the product (input ``i`` at ``index[i, n]``) into ``out_e[:, n]``,
    ``out_q[:, n]`` and, when ``cov`` has cells, ``cov[:, :, n]``; ``False`` (before any
    iteration) where a summed Euclidean precision is not positive definite (the caller raises).
    """
    a, P, n_cells = me.shape[0], me.shape[1], index.shape[1]
    c_me, c_ee, c_eo = np.empty((P, a)), np.empty((P, a, a)), np.empty((P, a, 3))
    c_oo, F, x = np.empty((P, 3, 3)), np.empty((a, a)), np.empty(a)
    # Kept per cell: the Euclidean block eliminated, the orientations, estimate and step matrix.
    L, inv, mu0 = np.empty((n_cells, a, a)), np.empty((n_cells, a)), np.empty((n_cells, a))
    yT, avec = np.empty((n_cells, P, 3, a)), np.empty((n_cells, P, 3))
    C, q = np.empty((n_cells, P, P, 3, 3)), np.empty((n_cells, P, 4))
    mu, G = np.empty((n_cells, 4)), np.empty((n_cells, 3, 3))
    # One cell's residual, its parts and matrices.
    r, u, v = np.empty((P, 4)), np.empty((P, 3)), np.empty((P, 3))
    half, s = np.empty(P), np.empty(P)
    R, N, M = np.empty((P, 3, 3)), np.empty((P, 3, 3)), np.empty((P, 3, 3))
    T, S, eta, H = np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty((a, 3))
    for n in range(n_cells):
        _load_cell(me, mq, lee, leo, loo, index, n, c_me, c_ee, c_eo, c_oo, q)
        if not _eliminate(n, c_me, c_ee, c_eo, c_oo, L, inv, mu0, yT, avec, C, F, x):
            return False
        start = _start(c_oo)
        for i in range(4):
            mu[n, i] = q[n, start, i]
    # Every cell steps until the largest step of all is small (the NumPy twin's iteration).
    previous, rebuild = -1.0, True  # no previous step yet
    for it in range(max_iter):
        largest = 0.0
        for n in range(n_cells):
            _residual(n, mu, q, C, avec, r, u, half, s, v, eta)
            if it == 0:  # Gauss-Newton's step, on the Schur complement
                _transports(r, R)
                _schur(n, R, C, T, S)
                _inverse3(S, G, n, 1.0)
            elif rebuild:  # Newton's
                _jacobian(n, r, u, half, s, v, C, R, N, M, T, S)
                _inverse3(S, G, n, -1.0)
            step = (
                G[n, 0, 0] * eta[0] + G[n, 0, 1] * eta[1] + G[n, 0, 2] * eta[2],
                G[n, 1, 0] * eta[0] + G[n, 1, 1] * eta[1] + G[n, 1, 2] * eta[2],
                G[n, 2, 0] * eta[0] + G[n, 2, 1] * eta[1] + G[n, 2, 2] * eta[2],
            )
            for size in (abs(step[0]), abs(step[1]), abs(step[2])):
                if size > largest or np.isnan(size):  # a NaN stays, as in NumPy's max
                    largest = size
            _times_exp(mu, n, step)
        if _converged(largest, previous, tol):
            break
        rebuild, previous = largest > rebuild_above, largest
    for n in range(n_cells):
        _relative(n, mu, q, r, u, half, s)
        _euclidean_mean(n, L, inv, mu0, yT, u, x)
        for i in range(a):
            out_e[i, n] = x[i]
        for i in range(4):
            out_q[i, n] = mu[n, i]
        if cov.shape[2] > 0:
            _covariance(n, L, inv, yT, r, C, R, T, S, G, x, H, F, cov)
    return True


@helper
def _load_cell(me, mq, lee, leo, loo, index, n, c_me, c_ee, c_eo, c_oo, q):
    """Cell ``n``'s means and precision blocks, factors first; its orientations into ``q[n]``."""
    a, P = me.shape[0], me.shape[1]
    i_me, i_mq, i_ee, i_eo, i_oo = index[0, n], index[1, n], index[2, n], index[3, n], index[4, n]
    for p in range(P):
        for i in range(a):
            c_me[p, i] = me[i, p, i_me]
            for j in range(a):
                c_ee[p, i, j] = lee[i, j, p, i_ee]
            for j in range(3):
                c_eo[p, i, j] = leo[i, j, p, i_eo]
        for i in range(4):
            q[n, p, i] = mq[i, p, i_mq]
        for i in range(3):
            for j in range(3):
                c_oo[p, i, j] = loo[i, j, p, i_oo]


@helper
def _eliminate(n, me, ee, eo, oo, L, inv, mu0, yT, avec, C, F, x):
    """``_manifold_product.eliminate_euclidean`` for cell ``n``: the Cholesky factor ``L`` of
    ``F = Σ_p Λ^p_ee`` (and its inverse diagonal), ``μ⁰``, ``y_pᵀ = (L⁻¹ Λ^p_eo)ᵀ``, ``a`` and
    ``C``; ``False`` where ``F`` is not positive definite (``x`` scratch)."""
    P, a = me.shape
    F.fill(0.0)
    x.fill(0.0)
    for p in range(P):
        for i in range(a):
            for j in range(a):
                F[i, j] += ee[p, i, j]
                x[i] += ee[p, i, j] * me[p, j]
    for j in range(a):  # Cholesky
        pivot = F[j, j]
        for k in range(j):
            pivot -= L[n, j, k] * L[n, j, k]
        if not pivot > 0:  # NaN fails too
            return False
        L[n, j, j] = np.sqrt(pivot)
        inv[n, j] = 1.0 / L[n, j, j]
        for i in range(j + 1, a):
            t = F[i, j]
            for k in range(j):
                t -= L[n, i, k] * L[n, j, k]
            L[n, i, j] = t * inv[n, j]
    _forward(n, L, inv, x)
    _back(n, L, inv, x)
    for k in range(a):
        mu0[n, k] = x[k]
    for p in range(P):
        for j in range(3):
            for k in range(a):
                x[k] = eo[p, k, j]
            _forward(n, L, inv, x)
            t = 0.0
            for k in range(a):
                yT[n, p, j, k] = x[k]
                t += eo[p, k, j] * (me[p, k] - mu0[n, k])
            avec[n, p, j] = t
    for p in range(P):
        for k in range(P):
            for i in range(3):
                for j in range(3):
                    t = oo[p, i, j] if p == k else 0.0
                    for m in range(a):
                        t -= yT[n, p, i, m] * yT[n, k, j, m]
                    C[n, p, k, i, j] = t
    return True


@helper
def _forward(n, L, inv, x):
    """``x ← L_n⁻¹ x``, ``L_n`` lower triangular with inverse diagonal ``inv[n]``."""
    for i in range(x.shape[0]):
        t = x[i]
        for k in range(i):
            t -= L[n, i, k] * x[k]
        x[i] = t * inv[n, i]


@helper
def _back(n, L, inv, x):
    """``x ← L_n⁻ᵀ x``."""
    d = x.shape[0]
    for i in range(d - 1, -1, -1):
        t = x[i]
        for k in range(i + 1, d):
            t -= L[n, k, i] * x[k]
        x[i] = t * inv[n, i]


@helper
def _start(oo):
    """The factor with the most precise weighted orientation, ``argmax_p det Λ^p_oo`` (the first
    NaN, as NumPy's argmax)."""
    start, best = 0, 0.0
    for p in range(oo.shape[0]):
        d = _det3(oo, p)
        if np.isnan(d):
            return p
        if p == 0 or d > best:
            start, best = p, d
    return start


@helper
def _relative(n, mu, q, r, u, half, s):
    """``r_p = μ_n⁻¹ ⊗ q_np`` (``w >= 0``), their rotation vectors ``u_p``, half-angles and
    sines (``_manifold_soa.rotation_vectors``)."""
    mx, my, mz, mw = mu[n, 0], mu[n, 1], mu[n, 2], mu[n, 3]
    for p in range(q.shape[1]):
        qx, qy, qz, qw = q[n, p, 0], q[n, p, 1], q[n, p, 2], q[n, p, 3]
        x = mw * qx + mz * qy - my * qz - mx * qw
        y = -mz * qx + mw * qy + mx * qz - my * qw
        z = my * qx - mx * qy + mw * qz - mz * qw
        w = mx * qx + my * qy + mz * qz + mw * qw
        if w < 0:  # q and -q: the same relative rotation
            x, y, z, w = -x, -y, -z, -w
        r[p, 0], r[p, 1], r[p, 2], r[p, 3] = x, y, z, w
        s[p] = np.sqrt(x * x + y * y + z * z)
        half[p] = np.arctan2(s[p], w)
        f = 2.0 * half[p] / max(s[p], 1e-300)
        u[p, 0], u[p, 1], u[p, 2] = x * f, y * f, z * f


@helper
def _residual(n, mu, q, C, avec, r, u, half, s, v, eta):
    """``_manifold_product.orientation_residual`` at ``μ_n``: ``η = Σ_p R_p v_p`` with
    ``v_p = a_p + Σ_k C_pk u_k``, and :func:`_relative`'s parts."""
    _relative(n, mu, q, r, u, half, s)
    P = q.shape[1]
    eta.fill(0.0)
    for p in range(P):
        for i in range(3):
            t = avec[n, p, i]
            for k in range(P):
                t += C[n, p, k, i, 0] * u[k, 0] + C[n, p, k, i, 1] * u[k, 1]
                t += C[n, p, k, i, 2] * u[k, 2]
            v[p, i] = t
        # R_p v_p = v + c + r × c / (1 + w), c = r × v (_manifold_soa.rotate_half)
        x, y, z, w = r[p, 0], r[p, 1], r[p, 2], r[p, 3]
        c0 = y * v[p, 2] - z * v[p, 1]
        c1 = z * v[p, 0] - x * v[p, 2]
        c2 = x * v[p, 1] - y * v[p, 0]
        eta[0] += (y * c2 - z * c1) / (1.0 + w) + c0 + v[p, 0]
        eta[1] += (z * c0 - x * c2) / (1.0 + w) + c1 + v[p, 1]
        eta[2] += (x * c1 - y * c0) / (1.0 + w) + c2 + v[p, 2]


@helper
def _transports(r, R):
    """``R_p = exp(u_p / 2) = I + [v]x + [v]x² / (1 + w)`` for ``r_p = (v, w)``, ``w >= 0``
    (``_manifold_soa.half_matrix``)."""
    for p in range(r.shape[0]):
        x, y, z = r[p, 0], r[p, 1], r[p, 2]
        c = 1.0 / (1.0 + r[p, 3])
        xc, yc, zc = x * c, y * c, z * c
        R[p, 0, 0] = 1.0 - y * yc - z * zc
        R[p, 1, 1] = 1.0 - x * xc - z * zc
        R[p, 2, 2] = 1.0 - x * xc - y * yc
        R[p, 0, 1], R[p, 1, 0] = x * yc - z, x * yc + z
        R[p, 0, 2], R[p, 2, 0] = x * zc + y, x * zc - y
        R[p, 1, 2], R[p, 2, 1] = y * zc - x, y * zc + x


@helper
def _schur(n, R, C, T, S):
    """``S = Σ_pk R_p C_npk R_kᵀ``, the orientation block's Schur complement of the precision
    transported by ``R`` (``T`` scratch)."""
    P = R.shape[0]
    S.fill(0.0)
    for k in range(P):
        T.fill(0.0)  # Σ_p R_p C_pk
        for p in range(P):
            for i in range(3):
                for j in range(3):
                    T[i, j] += (
                        R[p, i, 0] * C[n, p, k, 0, j]
                        + R[p, i, 1] * C[n, p, k, 1, j]
                        + R[p, i, 2] * C[n, p, k, 2, j]
                    )
        for i in range(3):
            for j in range(3):
                S[i, j] += T[i, 0] * R[k, j, 0] + T[i, 1] * R[k, j, 1] + T[i, 2] * R[k, j, 2]


@helper
def _jacobian(n, r, u, half, s, v, C, R, N, M, T, J):
    """``_manifold_product.newton_jacobian``: ``J = Σ_p R_p (½ [v_p]x M_p - Σ_k C_pk N_k)``
    (``T`` scratch); ``R`` receives the transports."""
    P = r.shape[0]
    for p in range(P):
        h, w = half[p], r[p, 3]
        theta2 = 4.0 * h * h
        alpha = h * w / max(s[p], 1e-300) if s[p] > 0 else 1.0  # (θ/2) cot(θ/2)
        if h * h < 1e-4:
            beta = 1 / 12 + theta2 / 720
            c1, c2 = 0.5 - h**2 / 24, 1 / 6 - h**2 / 120
        else:
            beta = (1.0 - alpha) / theta2
            c1, c2 = (1.0 - w) / (h * h), (h - s[p]) / h**3
        b1, b2 = -0.5 * c1, 0.25 * c2
        m1 = -0.5 + b1 - theta2 * (-0.5 * b2 + beta * b1)
        m2 = beta + b2 - 0.5 * b1 - theta2 * beta * b2
        _poly_skew(u, p, theta2, 1.0, -0.5, beta, N)
        _poly_skew(u, p, theta2, 0.5, 0.5 * m1, 0.5 * m2, M)  # ½ M
    _transports(r, R)
    J.fill(0.0)
    for p in range(P):
        for j in range(3):  # T = [v_p]x (½ M_p) - Σ_k C_pk N_k
            T[0, j] = v[p, 1] * M[p, 2, j] - v[p, 2] * M[p, 1, j]
            T[1, j] = v[p, 2] * M[p, 0, j] - v[p, 0] * M[p, 2, j]
            T[2, j] = v[p, 0] * M[p, 1, j] - v[p, 1] * M[p, 0, j]
            for k in range(P):
                for i in range(3):
                    T[i, j] -= (
                        C[n, p, k, i, 0] * N[k, 0, j]
                        + C[n, p, k, i, 1] * N[k, 1, j]
                        + C[n, p, k, i, 2] * N[k, 2, j]
                    )
        for i in range(3):
            for j in range(3):
                J[i, j] += R[p, i, 0] * T[0, j] + R[p, i, 1] * T[1, j] + R[p, i, 2] * T[2, j]


@helper
def _poly_skew(u, p, theta2, c0, c1, c2, out):
    """``out[p] = c0 I + c1 [u_p]x + c2 [u_p]x²`` (``[u]x² = u uᵀ - θ² I``)."""
    d = c0 - c2 * theta2
    for i in range(3):
        for j in range(3):
            out[p, i, j] = c2 * u[p, i] * u[p, j]
        out[p, i, i] += d
    out[p, 0, 1] -= c1 * u[p, 2]
    out[p, 1, 0] += c1 * u[p, 2]
    out[p, 0, 2] += c1 * u[p, 1]
    out[p, 2, 0] -= c1 * u[p, 1]
    out[p, 1, 2] -= c1 * u[p, 0]
    out[p, 2, 1] += c1 * u[p, 0]


@helper
def _euclidean_mean(n, L, inv, mu0, yT, u, x):
    """``μ_e = μ⁰ + L⁻ᵀ Σ_p y_p u_p`` for cell ``n`` into ``x``."""
    P, a = yT.shape[1], yT.shape[3]
    for k in range(a):
        t = 0.0
        for p in range(P):
            t += yT[n, p, 0, k] * u[p, 0] + yT[n, p, 1, k] * u[p, 1] + yT[n, p, 2, k] * u[p, 2]
        x[k] = t
    _back(n, L, inv, x)
    for k in range(a):
        x[k] += mu0[n, k]


@helper
def _covariance(n, L, inv, yT, r, C, R, T, S, G, x, H, W, cov):
    """Cell ``n``'s covariance, the inverse of the transported precision at the result through
    its Schur complement, symmetrised, into ``cov[:, :, n]`` (``r`` the relative rotations at
    the result; ``G[n]`` receives the orientation block; ``T``, ``S``, ``x``, ``H``, ``W``
    scratch)."""
    P, a = yT.shape[1], yT.shape[3]
    _transports(r, R)
    _schur(n, R, C, T, S)
    _inverse3(S, G, n, 1.0)  # the orientation block
    for i in range(3):  # column i of H = F⁻¹ Σ_p Λ^p_eo R_pᵀ = L⁻ᵀ Σ_p y_p R_pᵀ
        for k in range(a):
            t = 0.0
            for p in range(P):
                t += yT[n, p, 0, k] * R[p, i, 0] + yT[n, p, 1, k] * R[p, i, 1]
                t += yT[n, p, 2, k] * R[p, i, 2]
            x[k] = t
        _back(n, L, inv, x)
        for k in range(a):
            H[k, i] = x[k]
    for j in range(a):  # column j of L⁻¹
        x.fill(0.0)
        x[j] = 1.0
        _forward(n, L, inv, x)
        for k in range(a):
            W[k, j] = x[k]
    for k in range(a):  # the cross block -H Σ_oo
        for i in range(3):
            t = -(H[k, 0] * G[n, 0, i] + H[k, 1] * G[n, 1, i] + H[k, 2] * G[n, 2, i])
            cov[k, a + i, n] = t
            cov[a + i, k, n] = t
    for i in range(a):  # the Euclidean block F⁻¹ + H Σ_oo Hᵀ
        for k in range(i + 1):
            t = 0.0
            for j in range(a):
                t += W[j, i] * W[j, k]
            t_ik = t - (cov[i, a, n] * H[k, 0] + cov[i, a + 1, n] * H[k, 1])
            t_ik -= cov[i, a + 2, n] * H[k, 2]
            t_ki = t - (cov[k, a, n] * H[i, 0] + cov[k, a + 1, n] * H[i, 1])
            t_ki -= cov[k, a + 2, n] * H[i, 2]
            cov[i, k, n] = 0.5 * (t_ik + t_ki)
            cov[k, i, n] = cov[i, k, n]
    for i in range(3):
        for j in range(3):
            cov[a + i, a + j, n] = 0.5 * (G[n, i, j] + G[n, j, i])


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
def _times_exp(mu, n, step):
    """``μ_n ← μ_n ⊗ exp(step)`` for a rotation vector ``step`` (a 3-tuple)."""
    theta = np.sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2])
    f = np.sin(0.5 * theta) / max(theta, 1e-300)  # step = 0: any factor
    ex, ey, ez, ew = step[0] * f, step[1] * f, step[2] * f, np.cos(0.5 * theta)
    x, y, z, w = mu[n, 0], mu[n, 1], mu[n, 2], mu[n, 3]
    mu[n, 0] = w * ex - z * ey + y * ez + x * ew
    mu[n, 1] = z * ex + w * ey - x * ez + y * ew
    mu[n, 2] = -y * ex + x * ey + w * ez + z * ew
    mu[n, 3] = -x * ex - y * ey - z * ez + w * ew


@helper
def _det3(M, p):
    """The determinant of the 3 x 3 matrix ``M[p]``."""
    return (
        M[p, 0, 0] * (M[p, 1, 1] * M[p, 2, 2] - M[p, 1, 2] * M[p, 2, 1])
        - M[p, 0, 1] * (M[p, 1, 0] * M[p, 2, 2] - M[p, 1, 2] * M[p, 2, 0])
        + M[p, 0, 2] * (M[p, 1, 0] * M[p, 2, 1] - M[p, 1, 1] * M[p, 2, 0])
    )


@helper
def _inverse3(M, out, n, sign):
    """``out[n] = sign · M⁻¹`` for a 3 x 3 matrix ``M``, by the adjugate."""
    a00 = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
    a01 = M[0, 2] * M[2, 1] - M[0, 1] * M[2, 2]
    a02 = M[0, 1] * M[1, 2] - M[0, 2] * M[1, 1]
    a10 = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
    a11 = M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]
    a12 = M[0, 2] * M[1, 0] - M[0, 0] * M[1, 2]
    a20 = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
    a21 = M[0, 1] * M[2, 0] - M[0, 0] * M[2, 1]
    a22 = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    f = sign / (M[0, 0] * a00 + M[0, 1] * a10 + M[0, 2] * a20)
    out[n, 0, 0], out[n, 0, 1], out[n, 0, 2] = a00 * f, a01 * f, a02 * f
    out[n, 1, 0], out[n, 1, 1], out[n, 1, 2] = a10 * f, a11 * f, a12 * f
    out[n, 2, 0], out[n, 2, 1], out[n, 2, 2] = a20 * f, a21 * f, a22 * f
