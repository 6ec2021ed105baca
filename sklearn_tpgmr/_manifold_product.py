"""The weighted product of Gaussians on ``R^a × S^3``, entry by entry (private).

Both fusion orders of the pose model end in it (:mod:`sklearn_tpgmr._pose_fusion`): each factor
is a Gaussian over a Euclidean block and one orientation, its precision over the body-frame
tangent space at its mean (rotation coordinates last). The product is Gauss–Newton's fixed point
in the tangent space at the running estimate, each factor's precision parallel-transported there
(``benchmarks/reference_pose.pose_product`` runs it one cell at a time).

The Euclidean block enters that fixed point linearly (its transport is the identity), so it is
eliminated exactly, once, through the Cholesky factor ``L`` of the summed Euclidean precision
``F``: with ``y_p = L⁻¹ Λ^p_eo`` every term that couples the blocks is a product ``y_pᵀ y_q``
(:func:`eliminate_euclidean`), and the orientation iterates alone on a 3-vector residual.
"""

import functools
import math

import numpy as np

from . import _compiled
from . import _manifold_soa as S
from .manifold import FRECHET_TOL

_MAX_ITER = 20
# Steps (radians) above which the product's Newton matrix is rebuilt at the next iterate.
_REBUILD = 1e-2
_NOT_SPD = (
    "a product precision matrix is not symmetric positive definite; increase "
    "reg_covar, or check for duplicated or constant features."
)


def _soa(x, lead, tail=()):
    """``x`` broadcast to ``lead + tail`` as a contiguous ``tail + (P, N)`` array: the entries
    first, then the factors (``lead[-1]``), then the flattened batch (``_gaussian.py``'s layout)."""
    x = np.broadcast_to(x, lead + tail).reshape((-1, lead[-1]) + tail)
    return np.ascontiguousarray(np.moveaxis(x, (0, 1), (-1, -2)))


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
    L = _soa(prec, lead, (a + 3, a + 3))
    if weights is not None:
        L *= _soa(weights, lead)
    blocks = L[:a, :a], L[:a, a:], L[a:, a:]
    mu_e, mu_q, cov = product_soa(
        _soa(mean_e, lead, (a,)), _soa(mean_q, lead, (4,)), *blocks, return_cov=return_cov
    )
    batch = lead[:-1]
    mu_e = np.moveaxis(mu_e, 0, -1).reshape(batch + (a,))
    mu_q = np.moveaxis(mu_q, 0, -1).reshape(batch + (4,))
    if cov is not None:
        cov = np.moveaxis(cov, (0, 1), (-2, -1)).reshape(batch + (a + 3, a + 3))
    return mu_e, mu_q, cov


def product_soa(me, mq, L_ee, L_eo, L_oo, return_cov=True):
    """:func:`manifold_product` on entries-first arrays: means ``(a, P, ...)``, ``(4, P, ...)``
    and the blocks of the weighted precisions ``(a, a, P, ...)``, ``(a, 3, P, ...)``,
    ``(3, 3, P, ...)`` (batch axes ``...`` broadcast); returns ``(a, ...)``, ``(4, ...)`` and
    ``(D, D, ...)``.

    With the Euclidean block eliminated (:func:`eliminate_euclidean`) the orientation iterates
    on the residual :func:`orientation_residual`. The first step is Gauss-Newton's, on the Schur
    complement of the transported precision (:func:`schur`; its model holds far from the
    answer); later ones are Newton's, on the exact Jacobian of the residual
    (:func:`newton_jacobian`: quadratic convergence where Gauss-Newton's rate is ~1e-2), the
    matrix kept once the steps are small.

    Where the compiled kernels run (:mod:`sklearn_tpgmr._compiled.pose_product`), each cell
    iterates on its own under the same rule; this NumPy path is their twin.
    """
    kernels = _compiled.load("pose_product")
    if kernels is not None:
        return _product_compiled(kernels, me, mq, L_ee, L_eo, L_oo, return_cov)
    el = eliminate_euclidean(me, L_ee, L_eo, L_oo)
    # Start at the factor with the most precise orientation (weighted): the product is near it,
    # and from a factor far from the answer (up to half a turn) Gauss-Newton can stall elsewhere.
    start = np.broadcast_to(np.argmax(det3(L_oo), axis=0), mq.shape[2:])
    mu = np.take_along_axis(mq, start[None, None], axis=1)[:, 0]
    step_matrix, rebuild, previous = None, True, None
    for _ in range(_MAX_ITER):
        eta, parts = orientation_residual(mu, mq, el)
        if step_matrix is None:
            step_matrix = inverse3(schur(el, S.half_matrix(parts[0])))
        elif rebuild:
            step_matrix = -inverse3(newton_jacobian(el, *parts))
        step = np.einsum("ij...,j...->i...", step_matrix, eta)
        mu = _times_exp(mu, step)
        largest = np.abs(step).max(initial=0.0)
        if S.steps_converged(largest, previous):
            break
        rebuild, previous = largest > _REBUILD, largest
    r = _relative(mu, mq)
    u = S.rotation_vectors(r)[0]
    chol, mu0, y = el[:3]
    # μ_e = μ⁰ + F⁻¹ Σ_q Λ^q_eo u_q = μ⁰ + L⁻ᵀ Σ_q y_q u_q
    mu_e = mu0 + _back(chol, np.einsum("kjp...,jp...->k...", y, u))
    if not return_cov:
        return mu_e, mu, None
    # Block inverse of the transported precision through its Schur complement.
    a = me.shape[0]
    R = S.half_matrix(r)
    cov_oo = inverse3(schur(el, R))
    H = _back(chol, np.einsum("kjp...,ijp...->ki...", y, R))  # F⁻¹ Σ_p Λ^p_eo R_pᵀ
    cov_eo = -np.einsum("ij...,jk...->ik...", H, cov_oo)
    cov = np.empty((a + 3, a + 3) + mu.shape[1:])
    cov[:a, :a] = _inverse_from_chol(chol) - np.einsum("ij...,kj...->ik...", cov_eo, H)
    cov[:a, a:] = cov_eo
    cov[a:, :a] = np.swapaxes(cov_eo, 0, 1)
    cov[a:, a:] = cov_oo
    return mu_e, mu, 0.5 * (cov + np.swapaxes(cov, 0, 1))


def _product_compiled(kernels, me, mq, L_ee, L_eo, L_oo, return_cov):
    """:func:`product_soa` by the compiled kernel: each input flattened over its own batch axes
    (broadcast copies dropped) and indexed per cell, so that nothing broadcast is copied."""
    a = me.shape[0]
    inputs = [(me, 2), (mq, 2), (L_ee, 3), (L_eo, 3), (L_oo, 3)]  # (array, first batch axis)
    batch = np.broadcast_shapes(*(x.shape[k:] for x, k in inputs))
    flat, shapes = [], []
    for x, k in inputs:
        x = x[tuple(_broadcast_cut(x, k))]
        flat.append(np.ascontiguousarray(x, dtype=float).reshape(x.shape[:k] + (-1,)))
        shapes.append(x.shape[k:])
    shapes = tuple(shapes)
    small = math.prod(batch) <= _CACHED_CELLS  # the index of a predict's chunks: kept
    index = _cached_cell_index(batch, shapes) if small else _cell_index(batch, shapes)
    n_cells = index.shape[1]
    out_e, out_q = np.empty((a, n_cells)), np.empty((4, n_cells))
    cov = np.empty((a + 3, a + 3, n_cells if return_cov else 0))
    if not kernels.product_cells(*flat, index, FRECHET_TOL, _MAX_ITER, _REBUILD, out_e, out_q, cov):
        raise ValueError(_NOT_SPD)
    return (
        out_e.reshape((a,) + batch),
        out_q.reshape((4,) + batch),
        cov.reshape((a + 3, a + 3) + batch) if return_cov else None,
    )


def _cell_index(batch, shapes):
    """Where each cell of ``batch`` finds each input of batch shape ``shapes[i]`` (broadcast to
    it): ``(len(shapes), n_cells)``, never written (the kernel reads it)."""
    index = np.empty((len(shapes), math.prod(batch)), dtype=np.int64)
    for i, shape in enumerate(shapes):
        index[i].reshape(batch)[...] = np.arange(math.prod(shape)).reshape(shape)
    return index


# Every chunk of a predict has the same layout: up to this many cells (a chunk's 3,200 and
# more), the index is built once and kept (8 layouts of at most 2.6 MB each).
_CACHED_CELLS = 2**16
_cached_cell_index = functools.lru_cache(maxsize=8)(_cell_index)


def _broadcast_cut(x, first):
    """Slices of ``x`` keeping one entry of each broadcast (stride 0) axis from ``first`` on."""
    for axis, (n, stride) in enumerate(zip(x.shape, x.strides, strict=True)):
        yield slice(0, 1) if axis >= first and n > 1 and stride == 0 else slice(None)


def _cholesky(M):
    """Lower Cholesky factors ``L[i][j]`` (``j <= i``) of SPD matrices ``(d, d, ...)``."""
    d = M.shape[0]
    L = [[None] * (i + 1) for i in range(d)]
    inv = [None] * d
    for j in range(d):
        pivot = M[j, j] - sum(L[j][k] * L[j][k] for k in range(j))
        if not pivot.min() > 0:  # NaN fails too
            raise ValueError(_NOT_SPD)
        L[j][j] = np.sqrt(pivot)
        inv[j] = 1.0 / L[j][j]
        for i in range(j + 1, d):
            L[i][j] = (M[i, j] - sum(L[i][k] * L[j][k] for k in range(j))) * inv[j]
    return L, inv


def _forward(chol, rhs):
    """``L⁻¹ rhs`` for ``rhs`` ``(d, ...)`` broadcasting against the factors' entries."""
    L, inv = chol
    d = len(L)
    x = np.empty((d,) + np.broadcast_shapes(rhs.shape[1:], inv[0].shape))
    t = np.empty(x.shape[1:])
    for i in range(d):
        s = x[i]
        s[...] = rhs[i]
        for k in range(i):
            s -= np.multiply(L[i][k], x[k], out=t)
        s *= inv[i]
    return x


def _back(chol, rhs):
    """``L⁻ᵀ rhs``."""
    L, inv = chol
    d = len(L)
    x = np.empty((d,) + np.broadcast_shapes(rhs.shape[1:], inv[0].shape))
    t = np.empty(x.shape[1:])
    for i in reversed(range(d)):
        s = x[i]
        s[...] = rhs[i]
        for k in range(i + 1, d):
            s -= np.multiply(L[k][i], x[k], out=t)
        s *= inv[i]
    return x


def _inverse_from_chol(chol):
    """``F⁻¹ = L⁻ᵀ L⁻¹`` entry by entry, ``(d, d, ...)``."""
    L = chol[0]
    d = len(L)
    W = _forward(chol, np.eye(d).reshape((d, d) + (1,) * L[0][0].ndim))  # L⁻¹
    return np.einsum("ki...,kj...->ij...", W, W)


def eliminate_euclidean(me, L_ee, L_eo, L_oo):
    """The Euclidean block of the product, solved for any orientation estimate.

    Where Gauss-Newton stops, its Euclidean rows give ``μ_e = μ⁰ + F⁻¹ Σ_q Λ^q_eo u_q``
    (``F = Σ_p Λ^p_ee``, ``μ⁰`` the Euclidean product, ``u_q`` the tangent vector from the
    estimate to factor ``q``'s orientation); its orientation rows then read ``Σ_p R_p v_p = 0``
    with ``v_p = a_p + Σ_q C_pq u_q``, ``a_p = Λ^p_oe (m_p - μ⁰)`` and
    ``C_pq = δ_pq Λ^p_oo - y_pᵀ y_q``, ``y_q = L⁻¹ Λ^q_eo`` (``F = L Lᵀ``). Returns the
    factors of ``F``, ``μ⁰`` ``(a, ...)``, ``y`` ``(a, 3, P, ...)``, ``a`` ``(3, P, ...)`` and
    ``C`` ``(3, 3, P, P, ...)``.
    """
    P = me.shape[1]
    chol = _cholesky(L_ee.sum(axis=2))
    mu0 = _back(chol, _forward(chol, np.einsum("ijp...,jp...->i...", L_ee, me)))
    y = _forward(chol, L_eo)
    avec = np.einsum("kip...,kp...->ip...", L_eo, me - mu0[:, None])
    C = np.einsum("kip...,kjq...->ijpq...", y, -y)
    for p in range(P):
        C[:, :, p, p] += L_oo[:, :, p]
    return chol, mu0, y, avec, C


def orientation_residual(mu, mq, el):
    """``η = Σ_p R_p v_p`` at the orientation estimate ``mu`` ``(4, ...)`` (see
    :func:`eliminate_euclidean`), with the relative rotations ``r_p = μ⁻¹ ⊗ m_p`` (``w >= 0``),
    their rotation vectors ``u_p``, half-angles, sines and ``v`` (what :func:`newton_jacobian`
    needs)."""
    r = _relative(mu, mq)  # (4, P, ...)
    u, half, s = S.rotation_vectors(r)
    v = np.einsum("ijpq...,jq...->ip...", el[4], u)
    v += el[3]
    return S.rotate_half(r, v).sum(axis=1), (r, u, half, s, v)


def schur(el, R):
    """The orientation block's Schur complement ``Σ_pq R_p C_pq R_qᵀ`` of the precision
    transported by ``R`` ``(3, 3, P, ...)``."""
    RC = np.einsum("ijp...,jkpq...->ikq...", R, el[4])  # Σ_p R_p C_pq
    return np.einsum("ikq...,lkq...->il...", RC, R)


def newton_jacobian(el, r, u, half, s, v):
    """``dη/dδ`` of the product's orientation residual ``η = Σ_p R_p v_p`` for ``μ ⊗ exp(δ)``.

    ``u_q`` moves by ``-J_l⁻¹(u_q) δ`` (``J_l`` SO(3)'s left Jacobian) and ``R_p = exp(u_p / 2)``
    by ``R_p [J_r(u_p / 2) du_p / 2]x``, so that
    ``J = Σ_p R_p (½ [v_p]x M_p - Σ_q C_pq N_q)`` with ``N = J_l⁻¹(u) = I - ½ [u]x + β [u]x²``
    and ``M = J_r(u / 2) N``, both polynomials in ``[u]x`` (``[u]x³ = -θ² [u]x``). Entries
    first, as :func:`product_soa`'s.
    """
    theta2 = 4.0 * half * half
    alpha = np.where(s > 0, half * r[3] / np.maximum(s, 1e-300), 1.0)  # (θ/2) cot(θ/2)
    with np.errstate(divide="ignore", invalid="ignore"):
        small = half * half < 1e-4
        beta = np.where(small, 1 / 12 + theta2 / 720, (1.0 - alpha) / theta2)
        # J_r(w), w = u / 2, |w| = half: I - c1 [w]x + c2 [w]x², cos and sin of half from r.
        c1 = np.where(small, 0.5 - half**2 / 24, (1.0 - r[3]) / (half * half))
        c2 = np.where(small, 1 / 6 - half**2 / 120, (half - s) / half**3)
    b1, b2 = -0.5 * c1, 0.25 * c2
    m1 = -0.5 + b1 - theta2 * (-0.5 * b2 + beta * b1)
    m2 = beta + b2 - 0.5 * b1 - theta2 * beta * b2
    N, M = _poly_skew(u, theta2, -0.5, beta), _poly_skew(u, theta2, m1, m2)
    inner = np.einsum("ijpq...,jkq...->ikp...", el[4], -N)
    M *= 0.5
    t, c = np.empty(v.shape[1:]), np.empty(v.shape)
    for j in range(3):
        inner[:, j] += S.cross_into(v, M[:, j], c, t)
    return np.einsum("ijp...,jkp...->ik...", S.half_matrix(r), inner)


def _poly_skew(u, theta2, c1, c2):
    """Entries ``(3, 3, ...)`` of ``I + c1 [u]x + c2 [u]x²`` (``[u]x² = u uᵀ - θ² I``)."""
    out = np.empty((3,) + u.shape)
    d = 1.0 - c2 * theta2
    cu = c2 * u  # (3, ...)
    cs = c1 * u
    for i in range(3):
        np.multiply(cu[i], u[i], out=out[i, i])
        out[i, i] += d
    for i, j, k in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
        sign = 1.0 if (i, j, k) != (0, 2, 1) else -1.0
        np.multiply(cu[i], u[j], out=out[i, j])
        out[j, i] = out[i, j]
        if sign > 0:  # (x, y) and (y, z): -c1 u_k above the diagonal, +c1 u_k below
            out[i, j] -= cs[k]
            out[j, i] += cs[k]
        else:
            out[i, j] += cs[k]
            out[j, i] -= cs[k]
    return out


def _relative(mu, q):
    """``μ⁻¹ ⊗ q_p`` for ``mu`` ``(4, ...)`` and ``q`` ``(4, P, ...)``, on the hemisphere
    ``w >= 0`` (:func:`~sklearn_tpgmr._manifold_soa.relative_rotation` as one matrix product
    per cell: fewer, larger array operations)."""
    out = np.einsum("ij...,jp...->ip...", S.left_matrix(mu, inverse=True), q)
    np.negative(out, out=out, where=out[3] < 0)  # q and -q: the same relative rotation
    return out


def _times_exp(mu, step):
    """``μ ⊗ exp(step)`` for ``mu`` ``(4, ...)`` and rotation vectors ``step`` ``(3, ...)``."""
    theta = np.sqrt(np.einsum("i...,i...->...", step, step))
    half = 0.5 * theta
    e = np.empty((4,) + theta.shape)
    np.multiply(step, np.sin(half) / np.maximum(theta, 1e-300), out=e[:3])  # step = 0: any
    np.cos(half, out=e[3])
    return np.einsum("ij...,j...->i...", S.left_matrix(mu), e)


# The adjugate of a 3 x 3 matrix (flattened entries, row-major): adj = M[A] M[B] - M[C] M[D].
_ADJ = np.array(
    [
        [[4, 8, 5, 7], [2, 7, 1, 8], [1, 5, 2, 4]],
        [[5, 6, 3, 8], [0, 8, 2, 6], [2, 3, 0, 5]],
        [[3, 7, 4, 6], [1, 6, 0, 7], [0, 4, 1, 3]],
    ]
).reshape(9, 4)


def inverse3(M):
    """Inverses of 3 x 3 matrices stored entry by entry ``(3, 3, ...)``, by the adjugate."""
    flat = M.reshape((9,) + M.shape[2:])
    adj = flat[_ADJ[:, 0]] * flat[_ADJ[:, 1]]
    adj -= flat[_ADJ[:, 2]] * flat[_ADJ[:, 3]]
    det = np.einsum("j...,j...->...", flat[:3], adj[::3])  # row 0 of M, column 0 of adj
    adj /= det
    return adj.reshape(M.shape)


def det3(M):
    """Determinants of 3 x 3 matrices stored entry by entry ``(3, 3, ...)``."""
    return (
        M[0, 0] * (M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
        - M[0, 1] * (M[1, 0] * M[2, 2] - M[1, 2] * M[2, 0])
        + M[0, 2] * (M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0])
    )
