"""TP-GMR on poses: products of Gaussians on the manifold, the ``"gmr"`` order (private).

The Gaussians live on ``R^a × S^3`` (a Euclidean block, time included where it is, and one
orientation); their covariances are over the body-frame tangent space at their means, the
rotation coordinates last (see :mod:`sklearn_tpgmr._pose_em` for the layouts).

- Moving a Gaussian by a frame ``(A, b)`` with rotation ``q_A``: the Euclidean mean by ``A``,
  ``b``, the orientation by ``q_A ⊗ μ``; with body-frame tangents the rotation block of the
  covariance is unchanged, the Euclidean rows and columns are multiplied by ``A``.
- The product over frames (:func:`manifold_product`): Gauss–Newton in the tangent space at the
  running estimate, each frame's precision parallel-transported there and scaled by its weight.

The ``"gmr"`` order (:class:`PoseGMRFusion`) regresses in each frame at fit time
(:func:`~sklearn_tpgmr._manifold_gmr.manifold_gmr`), moves each step's Gaussian and multiplies
over frames; the ``"product"`` order is :mod:`sklearn_tpgmr._pose_product_fusion`'s.
"""

import numpy as np

from . import _gaussian as G
from . import _manifold_soa as S
from ._manifold_gmr import manifold_gmr
from .manifold import continuous_sign, quat_multiply

_MAX_ITER = 20
# Steps (radians) above which the product's Newton matrix is rebuilt at the next iterate.
_REBUILD = 1e-2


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

    The Euclidean block enters the fixed point of Gauss-Newton linearly (its transport is the
    identity), so it is eliminated exactly (:func:`_eliminate_euclidean`) and the orientation
    iterates alone on the residual :func:`_orientation_residual`. The first step is
    Gauss-Newton's, on the Schur complement ``S = Σ_pq R_p B_pq R_qᵀ`` of the transported
    precision (its model holds far from the answer); later ones are Newton's, on the exact
    Jacobian of the residual (:func:`_newton_jacobian`: quadratic convergence where
    Gauss-Newton's rate is ~1e-2), the matrix kept once the steps are small.
    """
    a = me.shape[0]
    F, mu0, Gq, avec, B = _eliminate_euclidean(me, L_ee, L_eo, L_oo)
    # Start at the factor with the most precise orientation (weighted): the product is near it,
    # and from a factor far from the answer (up to half a turn) Gauss-Newton can stall elsewhere.
    start = np.broadcast_to(np.argmax(_det3_soa(L_oo), axis=0), mq.shape[2:])
    mu = np.take_along_axis(mq, start[None, None], axis=1)[:, 0]
    step_matrix, rebuild, previous = None, True, None
    for _ in range(_MAX_ITER):
        eta, r, u, half, s, v = _orientation_residual(mu, mq, avec, B)
        if step_matrix is None:
            step_matrix = _inverse3_soa(_schur(B, S.half_matrix(r)))
        elif rebuild:
            step_matrix = -_inverse3_soa(_newton_jacobian(B, r, u, half, s, v))
        step = (step_matrix * eta[None]).sum(axis=1)
        mu = S.quat_multiply(mu, S.exp_quat(step))
        largest = np.abs(step).max(initial=0.0)
        if S.steps_converged(largest, previous):
            break
        rebuild, previous = largest > _REBUILD, largest
    r = S.relative_rotation(mu[:, None], mq)
    u = S.rotation_vectors(r)[0]
    mu_e = mu0 + (Gq * u[None]).sum(axis=(1, 2))
    if not return_cov:
        return mu_e, mu, None
    # Block inverse of the transported precision through its Schur complement.
    R = S.half_matrix(r)
    cov_oo = G.ldl_inv_soa(G.ldl_soa(_schur(B, R), "product precision"))
    H = (Gq[:, None] * R[None]).sum(axis=(2, 3))  # Λ_ee⁻¹ Λ_eo, (a, 3, N)
    cov_eo = -(H[:, :, None] * cov_oo[None]).sum(axis=1)
    cov = np.empty((a + 3, a + 3) + mu.shape[1:])
    cov[:a, :a] = G.ldl_inv_soa(F) - (cov_eo[:, None] * H[None]).sum(axis=2)
    cov[:a, a:] = cov_eo
    cov[a:, :a] = np.swapaxes(cov_eo, 0, 1)
    cov[a:, a:] = cov_oo
    return mu_e, mu, 0.5 * (cov + np.swapaxes(cov, 0, 1))


def _eliminate_euclidean(me, L_ee, L_eo, L_oo):
    """The Euclidean block of the product solved for any orientation estimate.

    Where Gauss-Newton stops, its Euclidean rows give ``μ_e = μ⁰ + Σ_q G_q u_q`` (``μ⁰`` the
    Euclidean product, ``G_q = Λ_ee⁻¹ Λ^q_eo``, ``u_q`` the tangent vector from the estimate to
    factor ``q``'s orientation); its orientation rows then read ``Σ_p R_p v_p = 0`` with
    ``v_p = a_p + Σ_q B_pq u_q``, ``a_p = Λ^p_oe (m_p - μ⁰)``,
    ``B_pq = δ_pq Λ^p_oo - Λ^p_oe G_q``. Returns the LDLᵀ factors of ``Λ_ee``, ``μ⁰``, ``G``
    ``(a, 3, P, ...)``, ``a`` ``(3, P, ...)`` and ``B`` ``(3, 3, P, P, ...)``.
    """
    a, P = me.shape[0], me.shape[1]
    L_oe = np.swapaxes(L_eo, 0, 1)
    F = G.ldl_soa(L_ee.sum(axis=2), "product precision")
    mu0 = G.ldl_solve_soa(F, (L_ee * me[None]).sum(axis=(1, 2)))  # the Euclidean product
    Gq = G.ldl_solve_soa(F, L_eo)
    avec = (L_oe * (me - mu0[:, None])[None]).sum(axis=1)
    B = np.empty((3, 3, P) + Gq.shape[2:])  # -Σ_k (Λ^p_oe)_ik (G_q)_kj, then + Λ^p_oo
    np.multiply(L_oe[:, 0, None, :, None], Gq[0, None, :, None], out=B)
    for k in range(1, a):
        B += L_oe[:, k, None, :, None] * Gq[k, None, :, None]
    np.negative(B, out=B)
    for p in range(P):
        B[:, :, p, p] += L_oo[:, :, p]
    return F, mu0, Gq, avec, B


def _orientation_residual(mu, mq, avec, B):
    """``η = Σ_p R_p v_p`` at the orientation estimate ``mu`` ``(4, ...)``, with the relative
    rotations ``r_p = μ⁻¹ ⊗ m_p`` (``w >= 0``), their rotation vectors ``u_p``, half-angles,
    sines and ``v`` (what :func:`_newton_jacobian` needs)."""
    r = S.relative_rotation(mu[:, None], mq)  # (4, P, ...)
    u, half, s = S.rotation_vectors(r)
    v = avec.copy()
    for q in range(mq.shape[1]):  # v_p = a_p + Σ_q B_pq u_q
        for j in range(3):
            v += B[:, j, :, q] * u[j, q]
    return S.rotate_half(r, v).sum(axis=1), r, u, half, s, v


def _newton_jacobian(B, r, u, half, s, v):
    """``dη/dδ`` of the product's orientation residual ``η = Σ_p R_p v_p`` for ``μ ⊗ exp(δ)``.

    ``u_q`` moves by ``-J_l⁻¹(u_q) δ`` (``J_l`` SO(3)'s left Jacobian) and ``R_p = exp(u_p / 2)``
    by ``R_p [J_r(u_p / 2) du_p / 2]x``, so that ``J = Σ_p R_p (½ [v_p]x M_p - Σ_q B_pq N_q)``
    with ``N = J_l⁻¹(u) = I - ½ [u]x + β [u]x²`` and ``M = J_r(u / 2) N``, both polynomials in
    ``[u]x`` (``[u]x³ = -θ² [u]x``). Entries first, as :func:`product_soa`'s arrays.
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
    BN = (B[:, :, None] * N[None, :, :, None]).sum(axis=(1, 4))  # Σ_q B_pq N_q: (3, 3, P, ...)
    inner = 0.5 * np.stack([S.cross(v, M[:, j]) for j in range(3)], axis=1) - BN
    return (S.half_matrix(r)[:, :, None] * inner[None]).sum(axis=(1, 3))


def _poly_skew(u, theta2, c1, c2):
    """Entries ``(3, 3, ...)`` of ``I + c1 [u]x + c2 [u]x²`` (``[u]x² = u uᵀ - θ² I``)."""
    x, y, z = u
    d = 1.0 - c2 * theta2
    return np.stack(
        [
            np.stack([d + c2 * x * x, c2 * x * y - c1 * z, c2 * x * z + c1 * y]),
            np.stack([c2 * x * y + c1 * z, d + c2 * y * y, c2 * y * z - c1 * x]),
            np.stack([c2 * x * z - c1 * y, c2 * y * z + c1 * x, d + c2 * z * z]),
        ]
    )


def _inverse3_soa(M):
    """Inverses of 3 x 3 matrices stored entry by entry ``(3, 3, ...)``, by the adjugate."""
    adj = np.stack(
        [
            np.stack([_minor(M, 1, 2, 1, 2), -_minor(M, 0, 2, 1, 2), _minor(M, 0, 1, 1, 2)]),
            np.stack([-_minor(M, 1, 2, 0, 2), _minor(M, 0, 2, 0, 2), -_minor(M, 0, 1, 0, 2)]),
            np.stack([_minor(M, 1, 2, 0, 1), -_minor(M, 0, 2, 0, 1), _minor(M, 0, 1, 0, 1)]),
        ]
    )
    det = M[0, 0] * adj[0, 0] + M[0, 1] * adj[1, 0] + M[0, 2] * adj[2, 0]
    return adj / det


def _minor(M, i, k, j, l):
    """``M[i, j] M[k, l] - M[i, l] M[k, j]``."""
    return M[i, j] * M[k, l] - M[i, l] * M[k, j]


def _schur(B, R):
    """``Σ_pq R_p B_pq R_qᵀ`` for ``B`` ``(3, 3, P, P, ...)`` and ``R`` ``(3, 3, P, ...)``."""
    C = (R[:, :, None, :, None] * B[None]).sum(axis=(1, 3))  # Σ_p R_p B_pq: (3, 3, P, ...)
    return (C[:, None] * R[None]).sum(axis=(2, 3))


def _det3_soa(M):
    """Determinants of 3 x 3 matrices stored entry by entry ``(3, 3, ...)``."""
    return (
        M[0, 0] * (M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
        - M[0, 1] * (M[1, 0] * M[2, 2] - M[1, 2] * M[2, 0])
        + M[0, 2] * (M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0])
    )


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
        lower = np.tril_indices(a)
        return {
            "means_e": m_e,
            "means_q": m_q,
            "precisions": prec,
            "me": np.ascontiguousarray(np.swapaxes(m_e, 1, 2)),  # (P, a, T)
            "mq": np.ascontiguousarray(np.swapaxes(m_q, 1, 2)),  # (P, 4, T)
            "ee": np.ascontiguousarray(prec[..., lower[0], lower[1]].swapaxes(1, 2)),  # (P, ., T)
            "eo": np.ascontiguousarray(np.moveaxis(prec[..., :a, a:], 1, -1)).reshape(P, a, 3 * T),
            "oo": np.moveaxis(prec[..., a:, a:], (0, 1), (-2, -1))[:, :, :, None],  # (3,3,P,1,T)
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
        lower = np.tril_indices(a)
        kron = kron[..., lower[0], lower[1], :, :][..., lower[0], lower[1]]
        kron[..., lower[0] == lower[1], :] *= 0.5  # Λ_kk counted once
        ee = np.swapaxes(kron, -1, -2) @ state["ee"]  # (Q, P, a (a + 1) / 2, T)
        eo = np.swapaxes(B, -1, -2) @ state["eo"]  # (Q, P, a, 3 T)
        me = A @ state["me"] + b[..., None]  # (Q, P, a, T)
        mq = _left_matrix(qA) @ state["mq"]  # (Q, P, 4, T)
        first = np.ascontiguousarray
        return (
            first(np.moveaxis(me, (0, 2), (2, 0))),
            first(np.moveaxis(mq, (0, 2), (2, 0))),
            np.moveaxis(ee, (0, 2), (2, 0))[_full_from_lower(a)],  # (a, a, P, Q, T)
            first(np.moveaxis(eo.reshape(Q, P, a, 3, T), (0, 1), (3, 2))),
            state["oo"],
        )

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


def _full_from_lower(a):
    """Indices ``(a, a)`` of each entry of a symmetric matrix in its lower triangle's list."""
    index = np.zeros((a, a), dtype=int)
    index[np.tril_indices(a)] = np.arange(a * (a + 1) // 2)
    return np.maximum(index, index.T)


def _left_matrix(p):
    """Matrices ``(..., 4, 4)`` of the left products ``q -> p ⊗ q`` (``(x, y, z, w)`` order)."""
    x, y, z, w = np.moveaxis(p, -1, 0)
    return np.stack(
        [
            np.stack([w, -z, y, x], -1),
            np.stack([z, w, -x, y], -1),
            np.stack([-y, x, w, z], -1),
            np.stack([-x, -y, -z, w], -1),
        ],
        -2,
    )


def to_user(layout, mean_e, mean_q, cov):
    """Reproductions in the user's column order, quaternions with a sign continuous over time.

    ``mean_e`` ``(Q, T, e)``, ``mean_q`` ``(Q, T, 4)``, ``cov`` ``(Q, T, e + 3, e + 3)`` or None
    (canonical) -> states ``(Q, T, n_features)`` and tangent covariances in the user's order.
    """
    y = layout.join_state(mean_e, continuous_sign(mean_q, axis=-2))
    return y, None if cov is None else layout.tangent_to_user(cov, with_time=False)


#: The pose reproduction kernel of each fusion order.
