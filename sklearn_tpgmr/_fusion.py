"""The reproduction kernels of TP-GMR: move the local models with new frames, fuse over frames.

One kernel per fusion order, chosen once from the estimator's ``fusion``:

- :data:`FUSIONS` ``["product"]`` (paper eq. 3, Calinon's tutorial): for each component, the
  product over frames of the components moved by the new frames, in the joint ``(t, x)`` space;
  then GMR on time.
- :data:`FUSIONS` ``["gmr"]`` (PbDlib's ``demo_TPGMR01.m``, the authors' code): GMR on time inside
  each frame, each step's Gaussian moved by its frame, then the product over frames.

A kernel is stateless. ``prepare`` computes, once per fit, everything that depends only on the
model and the time stamps (a dict of arrays the estimator stores, so that the fitted state stays
plain arrays); ``move`` applies the query frames (the part that does not depend on frame
weights, so that the γ search of αTP-GMR moves the training frames once); ``fuse`` takes the
weighted product over frames (precisions scaled by the weights, paper eq. 5) and returns the
means and covariances of the generated points; ``repeat`` lays ``n`` copies of the time axis end
to end, so that ``n`` per-step weightings (a batch of γ) are fused in one call.
"""

import functools

import numpy as np

from . import _gaussian as G
from .frames import split

__all__ = ["FUSIONS", "frame_maps", "checked_inverse"]


@functools.cache
def homogeneous_row(d):
    """The last row ``[0, ..., 0, 1]`` of a homogeneous frame of ``d`` features."""
    row = np.zeros(d + 1)
    row[d] = 1.0
    row.flags.writeable = False
    return row


def inverse_frames(frames):
    """``B = A^{-1}`` and ``c = A^{-1} b`` of validated homogeneous frames ``(..., d+1, d+1)``."""
    if frames.shape[-1] == 3:
        # The same arithmetic as the checked inverse, whichever route the frames took.
        return _planar_inverse(_planar_quadratic_forms(frames), frames.shape[:-2])
    A, b = split(frames)
    B = np.linalg.inv(A)
    return B, (B @ b[..., None])[..., 0]


@functools.cache
def _planar_forms():
    """The products ``f_i f_j`` of a homogeneous 3 x 3 frame's entries (its last row exactly
    ``[0, 0, 1]``) that make ``[adj(A) (4 entries), adj(A) b, det A, ||A||_F^2]``: the indices
    ``i``, ``j`` and the ``(14, 8)`` matrix of their signs.

    Every entry of a 2 x 2 inverse frame is a quadratic form of the frame over its determinant
    (``f_8 = 1`` makes the linear ones quadratic): one product of pairs, one matrix product.
    """
    # f = [a00, a01, b0, a10, a11, b1, 0, 0, 1]
    terms = [
        [(4, 8, 1)],  # adj(A) = [[a11, -a01], [-a10, a00]]
        [(1, 8, -1)],
        [(3, 8, -1)],
        [(0, 8, 1)],
        [(4, 2, 1), (1, 5, -1)],  # adj(A) b
        [(3, 2, -1), (0, 5, 1)],
        [(0, 4, 1), (1, 3, -1)],  # det A
        [(0, 0, 1), (1, 1, 1), (3, 3, 1), (4, 4, 1)],  # ||A||_F^2
    ]
    flat = [(i, j, column, sign) for column, ts in enumerate(terms) for i, j, sign in ts]
    first, second = (np.array([t[k] for t in flat]) for k in (0, 1))
    W = np.zeros((len(flat), len(terms)))
    W[np.arange(len(flat)), [t[2] for t in flat]] = [t[3] for t in flat]
    for a in (first, second, W):
        a.flags.writeable = False
    return first, second, W


def _planar_quadratic_forms(frames):
    """``[adj(A) (4 entries), adj(A) b, det A, ||A||_F^2]`` of 3 x 3 frames, ``(N, 8)``
    (:func:`_planar_forms`)."""
    f = frames.reshape(-1, 9)
    first, second, W = _planar_forms()
    return (f[:, first] * f[:, second]) @ W


def _planar_inverse(forms, batch):
    """``B`` ``batch + (2, 2)`` and ``c`` ``batch + (2,)`` from :func:`_planar_quadratic_forms`."""
    inverse = forms[:, :6] / forms[:, 6:7]
    return inverse[:, :4].reshape(batch + (2, 2)), inverse[:, 4:].reshape(batch + (2,))


def _planar_checked_inverse(frames, limit):
    """:func:`checked_inverse` of 3 x 3 frames, from their quadratic forms
    (:func:`_planar_forms`)."""
    forms = _planar_quadratic_forms(frames)
    det, norm2 = forms[:, 6], forms[:, 7]
    # For 2 x 2 matrices ||A^{-1}||_F = ||A||_F / |det A| (a zero or NaN det fails).
    if not (norm2 < limit * np.abs(det)).all():
        return None
    return _planar_inverse(forms, frames.shape[:-2])


def checked_inverse(frames, limit):
    """:func:`inverse_frames` if ``||A||_F ||A^{-1}||_F < limit`` (a bound on cond_2) for every
    frame, else None. The frames are finite, with exact homogeneous last rows."""
    if frames.shape[-1] == 3:
        return _planar_checked_inverse(frames, limit)
    A = frames[..., :-1, :-1]
    norm2 = np.einsum("...ij,...ij->...", A, A)
    if not (norm2 > 1e-200).all():
        return None
    with np.errstate(all="ignore"):
        try:
            inverse = inverse_frames(frames)
        except np.linalg.LinAlgError:
            return None
        if not (norm2 * np.einsum("...ij,...ij->...", inverse[0], inverse[0]) < limit**2).all():
            return None
    return inverse


# Reproduction works on the precision form of the Gaussians. Moving a Gaussian by a frame is
# linear in its precision Λ and information vector η = Λ μ, so the moved parameters are small
# matrix products of the model's parameters (arranged once at fit) with the frame's inverse.
#
# fusion="product": a component in one frame over z = [x, t] (time last, measured from the
# middle t0 of the fitted stamps) is held as the D x (D+1) block G = [Λ | η]; with B = A^{-1},
# c = B b, H = diag(B, 1) and R = [[H, (c, 0)], [0, 1]], the moved component (precision
# H^T Λ H, information H^T (η + Λ (c, 0))) is H^T G R: Λ'_xx = B^T Λ_xx B, Λ'_xt = B^T Λ_xt,
# η'_x = B^T (η_x + Λ_xx c), Λ'_tt = Λ_tt and η'_t = η_t + Λ_tx c. Conditioning on t needs no
# inverse of the joint precision: with [v, u] = Λ_xx^{-1} [Λ_xt, η_x], the conditional mean is
# u - v t, its covariance Λ_xx^{-1}, and the time marginal has precision s = Λ_tt - Λ_tx v and
# mean b / s, b = η_t - Λ_tx u.
#
# fusion="gmr": each frame's GMR output at a step is held as [vec(Π) (d*d), n = Π m (d)]; the
# moved one is [vec(B^T Π B), B^T (n + Π c)].

_EYE2 = np.eye(2)
# The coefficients of tc^2 and tc in log r_k(t) = c_k - s_k tc^2 / 2 + b_k tc, from [s, b].
_QUADRATIC_LINEAR = np.array([-0.5, 1.0])[:, None, None]


def _product_parameters(precisions, means, t0):
    """``G = [Λ | η]`` over ``[x, t - t0]`` of every component in every frame, row by row:
    ``(P, D * K, D+1)``, row ``i * K + k`` the row ``i`` of component ``k``'s block."""
    K, P, D = means.shape
    order = np.arange(1, D + 1) % D  # [x, t]: time last
    prec = precisions[:, :, order[:, None], order]
    centred = means[:, :, order]
    centred[..., -1] -= t0
    eta = np.einsum("kpij,kpj->kpi", prec, centred)
    blocks = np.empty((P, D, K, D + 1))  # written in place: (P, D, K, D+1), rows i * K + k
    blocks[..., :D] = prec.transpose(1, 2, 0, 3)
    blocks[..., D] = eta.transpose(1, 2, 0)
    return blocks.reshape(P, D * K, D + 1)


def _homogeneous(B, c):
    """``R = [[B, 0, c], [0, 1, 0], [0, 0, 1]]`` of frame inverses, ``(..., d+2, d+2)``."""
    d = B.shape[-1]
    R = np.zeros(B.shape[:-2] + (d + 2, d + 2))
    R[..., :d, :d] = B
    R[..., :d, d + 1] = c
    R[..., d:, d:] = _EYE2
    return R


def _time_basis(times, t0):
    """``[1, tc^2, tc, -tc]`` with ``tc = t - t0``, ``(4, T)``."""
    tc = times - t0
    return np.stack([np.ones_like(tc), tc * tc, tc, -tc])


def _gmr_coefficients(B, c):
    """Linear maps of frame GMR outputs moved by frames, ``(Q, S, E, P, E)`` from (Q, S, P, ...)."""
    d = B.shape[-1]
    n = d * d
    Q, S, P = B.shape[:3]
    C = np.zeros((Q, S, n + d, P, n + d))
    C[:, :, :n, :, :n] = np.einsum("...pca,...peb->...abpce", B, B).reshape(Q, S, n, P, n)
    C[:, :, n:, :, n:] = np.einsum("...pca->...apc", B)
    C[:, :, n:, :, :n] = np.einsum("...pca,...pe->...apce", B, c).reshape(Q, S, d, P, n)
    return C


def _log_coefficients(bs, log_weights):
    """The coefficients ``(3, K, Q)`` of ``[1, tc^2, tc]`` in the log-responsibilities, from the
    time marginals ``bs = [s, b]`` ``(2, K, Q)``: ``log r_k(t) = log π_k + (log s_k - b_k^2 /
    s_k) / 2 - s_k tc^2 / 2 + b_k tc``."""
    coef = np.empty((3,) + bs.shape[1:])
    np.multiply(bs, _QUADRATIC_LINEAR, out=coef[1:])
    s, b = bs
    c = b * b
    c /= s
    log_s = np.log(s)
    log_s -= c
    log_s *= 0.5
    np.add(log_s, log_weights, out=coef[0])
    return coef


def _static_moments(coef, x, cov_k, basis, return_cov):
    """GMR on time of one Gaussian per component and query (static frames and weights).

    ``coef``: the log-responsibilities' coefficients ``(3, K, Q)`` (:func:`_log_coefficients`);
    ``x = [v, u]`` ``(d, 2, K, Q)``, the conditional means being ``u - v tc``; ``cov_k``: the
    conditional covariances ``(d, d, K, Q)`` (only read with ``return_cov``). Every moment is a
    sum over components of the responsibilities times a polynomial in time: one matrix product
    per query for all steps.
    """
    d, _, K, Q = x.shape
    T = basis.shape[1]
    log_r = (coef.reshape(3, K * Q).T @ basis[:3]).reshape(K, Q, T)
    log_r -= log_r.max(axis=0)
    e = np.exp(log_r, out=log_r)
    # Responsibilities times powers of -tc, (n, Q, T): [-tc r_k | r_k] for the mean and, for
    # the covariance, [r_k r_l | tc^2 r_k r_l | -tc r_k r_l] over the pairs k < l.
    pairs, difference = _pairs(K)
    n_pairs = len(difference)
    powers = np.empty((2 * K + (3 * n_pairs if return_cov else 0), Q, T))
    r = np.divide(e, e.sum(axis=0), out=powers[K : 2 * K])
    np.multiply(r, basis[3], out=powers[:K])
    # mean = sum_k r_k (u_k - v_k tc): [v, u] against [-tc r, r].
    coef = x.reshape(d, 2 * K, Q).transpose(2, 1, 0)
    mean = np.matmul(powers[: 2 * K].transpose(1, 2, 0), coef)  # (Q, T, d)
    if not return_cov:
        return mean, None
    # The mixture's covariance without cancellation: sum_k r_k Σ_k plus, over the pairs k < l,
    # r_k r_l (m_k - m_l)(m_k - m_l)^T, where m_k - m_l = du - tc dv is affine in time.
    rr = powers[2 * K :].reshape(3, n_pairs, Q, T)
    r_pairs = r[pairs]  # (2 * n_pairs, Q, T): the first members, then the second ones
    np.multiply(r_pairs[:n_pairs], r_pairs[n_pairs:], out=rr[0])
    np.multiply(rr[0], basis[1::2, None, None], out=rr[1:])  # times [tc^2, -tc]
    w = np.matmul(difference, x)[:, ::-1]  # [du, dv] of the pairs, (d, 2, n_pairs, Q)
    blocks = np.empty((d, d, K + 3 * n_pairs, Q))
    blocks[:, :, :K] = cov_k
    # [du du^T | dv dv^T] in one product, then du dv^T + dv du^T.
    squares = blocks[:, :, K : K + 2 * n_pairs].reshape(d, d, 2, n_pairs, Q)
    np.multiply(w[:, None], w[None], out=squares)
    cross = w[:, None, 0] * w[None, :, 1]
    np.add(cross, cross.transpose(1, 0, 2, 3), out=blocks[:, :, K + 2 * n_pairs :])
    blocks = blocks.reshape(d * d, -1, Q).transpose(2, 1, 0)
    cov = np.matmul(powers[K:].transpose(1, 2, 0), blocks)
    return mean, cov.reshape(Q, T, d, d)


@functools.cache
def _pairs(K):
    """The pairs ``k < l`` of ``K`` components: the indices ``k`` then the indices ``l``, and
    the ``(n_pairs, K)`` matrix of ``+1`` at ``k`` and ``-1`` at ``l`` (its product with an
    array is the differences of the pairs, exactly: ``a - b`` plus zeros)."""
    first, second = np.triu_indices(K, 1)
    difference = np.zeros((first.size, K))
    rows = np.arange(first.size)
    difference[rows, first] = 1.0
    difference[rows, second] = -1.0
    pairs = np.concatenate([first, second])
    for a in (pairs, difference):
        a.flags.writeable = False
    return pairs, difference


def _fuse_product(moved, log_weights, basis, weights, return_cov):
    """Weighted product over frames of moved components, then GMR on time (fusion="product").

    Parameters
    ----------
    moved : ndarray of shape (D, D+1, K, Q, S, P)
        The blocks ``[Λ | η]`` of the components moved by the frames, entry by entry (S = 1
        for static frames).
    log_weights : ndarray of shape (K,)
    basis : ndarray of shape (4, T)
        :func:`_time_basis` of the time stamps.
    weights : ndarray of shape (S_w, P) or None
        Precision scales of the frames, static (S_w = 1) or per step.
    return_cov : bool

    Returns
    -------
    mean : ndarray of shape (Q, T, d)
    cov : ndarray of shape (Q, T, d, d) or None
    """
    D, D1, K, Q, S, P = moved.shape
    d = D - 1
    T = basis.shape[1]
    if S == 1:
        # One matrix product: every entry of every component, weighted over frames.
        w = np.ones((P, 1)) if weights is None else weights.T
        fused = (moved.reshape(-1, P) @ w).reshape(D, D1, K, Q, -1)
    else:
        w = np.ones((1, P)) if weights is None else weights
        fused = np.einsum("...tp,tp->...t", moved, np.broadcast_to(w, (S, P)))
    static = fused.shape[-1] == 1
    if static:
        fused = fused[..., 0]  # (D, D+1, K, Q): one Gaussian per component and query
    L = G.ldl_soa(fused[:d, :d], "product precision")
    x = G.ldl_solve_soa(L, fused[:d, d:])  # [v, u] = Λ_xx^{-1} [Λ_xt, η_x], (d, 2, K, Q[, T])
    lam_xt = fused[:d, d]
    bs = fused[d, d:] - (lam_xt[:, None] * x).sum(axis=0)  # [s, b]
    if not bs[0].min() > 0:
        raise ValueError(
            "a product precision matrix is not symmetric positive definite; increase reg_covar, "
            "or check for duplicated or constant features."
        )
    lw = log_weights.reshape((K,) + (1,) * (bs.ndim - 2))
    if static:
        cov_k = G.ldl_inv_soa(L) if return_cov else None
        return _static_moments(_log_coefficients(bs, lw), x, cov_k, basis, return_cov)
    # One Gaussian per component and step: element-wise, in place where possible.
    schur, mu = bs
    mu /= schur  # the time mean of every component (from t0), (K, Q, T)
    tc = basis[2]
    z2 = np.subtract(tc, mu, out=mu)
    z2 *= z2
    z2 *= schur
    log_r = np.log(schur)
    log_r -= z2
    log_r *= 0.5
    log_r += lw
    log_r -= log_r.max(axis=0)
    e = np.exp(log_r, out=log_r)  # unnormalised responsibilities (K, Q, T)
    den = e.sum(axis=0)
    v, u = x[:, 0], x[:, 1]
    m = u - v * tc  # (d, K, Q, T)
    m *= e
    mean = m.sum(axis=1)
    mean /= den
    mean = mean.transpose(1, 2, 0)
    cov = None
    if return_cov:
        cov_k = G.ldl_inv_soa(L)  # (d, d, K, Q, T)
        r = e / den
        dev = (u - v * tc) - mean.transpose(2, 0, 1)[:, None]  # (d, K, Q, T)
        cov = np.empty((Q, T, d, d))
        for a in range(d):
            for b in range(a + 1):
                cov[:, :, a, b] = (r * (cov_k[a, b] + dev[a] * dev[b])).sum(axis=0)
                cov[:, :, b, a] = cov[:, :, a, b]
    return mean, cov


def _fuse_gmr(moved, weights, return_cov):
    """Weighted product over frames of the frames' moved GMR outputs (fusion="gmr")."""
    C, table = moved  # (Q, S, E, P, E), (P, E, T)
    Q, S, E, P = C.shape[:4]
    T = table.shape[-1]
    d = int(round((np.sqrt(4 * E + 1) - 1) / 2))
    n = d * d
    if weights is not None:
        table = table * weights.T[:, None, :]
    if S == 1:
        fused = (C.reshape(Q * E, P * E) @ table.reshape(P * E, T)).reshape(Q, E, T)
    else:
        fused = np.einsum("qtepf,pft->qet", C, table)
    F = fused.transpose(1, 0, 2)  # (E, Q, T)
    L = G.ldl_soa(F[:n].reshape((d, d) + F.shape[1:]), "product precision")
    mean = G.ldl_solve_soa(L, F[n:]).transpose(1, 2, 0)
    if not return_cov:
        return mean, None
    return mean, G.ldl_inv_soa(L).transpose(2, 3, 0, 1)


def frame_maps(frames, inverse=None):
    """``B = A^{-1}`` and ``c = B b`` of validated frames with a step axis: ``(Q, S, P, ...)``.

    ``frames`` is ``(Q, P, d+1, d+1)`` (static, S = 1) or ``(Q, S, P, d+1, d+1)``; ``inverse``
    is :func:`inverse_frames` of them when already computed.
    """
    if frames.ndim == 4:
        frames = frames[:, None]
    if inverse is None:
        return inverse_frames(frames)
    B, c = inverse
    if B.ndim == 4:
        B, c = B[:, None], c[:, None]
    return B, c


def _frame_gmr(log_weights, means, covariances, reg_covar, times):
    """GMR on time inside each frame, as ``[vec(Π), Π m]`` per step: ``(P, d*d + d, T)``.

    ``m`` and ``Π`` are the mean and the precision of the frame's GMR output (its covariance
    plus the frame's spatial ``reg_covar``, ``(P, D)``) at each of ``times``.
    """
    means = np.swapaxes(means, 0, 1)[:, None]  # (P, 1, K, D)
    covs = np.swapaxes(covariances, 0, 1)[:, None]
    mean, cov = G.gmr(log_weights, means, covs, times[None, :, None])
    cov = cov + reg_covar[:, None, 1:, None] * np.eye(cov.shape[-1])
    precision = G.symmetrize(G.inv_spd(cov, "frame GMR covariance"))  # (P, T, d, d)
    P, T, d = mean.shape
    info = np.einsum("ptij,ptj->pit", precision, mean)
    return np.concatenate([precision.reshape(P, T, d * d).transpose(0, 2, 1), info], axis=1)


class ProductFusion:
    """``fusion="product"``: product of the moved components over frames, then GMR on time."""

    def prepare(self, weights, means, covariances, reg_covar, times):
        """The blocks ``[Λ | η]`` of the components in every frame and the time basis."""
        precisions = G.symmetrize(G.inv_spd(covariances))
        # Time measured from the middle of the stamps keeps the quadratics in time well scaled.
        t0 = 0.5 * float(times[0] + times[-1])
        return {
            "log_weights": np.log(weights),
            "blocks": _product_parameters(precisions, means, t0),
            "t0": t0,
            "basis": _time_basis(times, t0),
        }

    def at_times(self, state, weights, means, covariances, reg_covar, times):
        """``state`` for other time stamps (only the time basis changes)."""
        return {**state, "basis": _time_basis(times, state["t0"])}

    def repeat(self, state, moved, n):
        """``state`` and ``moved`` for the time stamps repeated ``n`` times (a batch of ``n``
        weightings fused in one call, e.g. the γ grid)."""
        if moved.shape[4] > 1:
            moved = np.tile(moved, (1, 1, 1, 1, n, 1))
        return {**state, "basis": np.tile(state["basis"], (1, n))}, moved

    def frame_terms(self, B, c):
        """What :meth:`move` takes of the frames: their inverses, as they are."""
        return B, c

    def move(self, state, B, c):
        """``[Λ | η]`` moved by frame inverses ``(Q, S, P, ...)``: ``(D, D+1, K, Q, S, P)``."""
        R = _homogeneous(B, c)  # (Q, S, P, D+1, D+1)
        Q, S, P, D1 = R.shape[:4]
        D = D1 - 1
        # Rows of all components stacked: G R in one product per frame, then H^T (G R).
        right = (state["blocks"] @ R).reshape(Q, S, P, D, -1)  # (..., D, K * (D+1))
        moved = (R[..., :D, :D].transpose(0, 1, 2, 4, 3) @ right).reshape(Q, S, P, D, -1, D1)
        # Entry by entry, each contiguous over components, queries, steps and frames.
        return np.ascontiguousarray(moved.transpose(3, 5, 4, 0, 1, 2))

    def fuse(self, state, moved, weights, return_cov):
        """Means ``(Q, T, d)`` and covariances of the weighted product, conditioned on time."""
        return _fuse_product(moved, state["log_weights"], state["basis"], weights, return_cov)

    def doubles_per_query(self, K, P, D, T, per_step, moving):
        """Doubles of the temporaries of one query (sizes the chunks of ``predict``)."""
        # Per step (weights or frames that change over time): the fused parameters (D*D + 1
        # entries per component and step) and about eight (K, T) arrays per query; static: a
        # few (K, T) arrays, where larger chunks amortise the per-call overheads (the factors
        # were tuned on the benchmark's cases 4 and 6).
        return K * T * (D * D + 1 + 8 if per_step else 2) + P * K * (D * D + 1)


class GMRFusion:
    """``fusion="gmr"``: GMR on time in each frame, moved by the frames, product over frames."""

    def prepare(self, weights, means, covariances, reg_covar, times):
        """The frames' GMR outputs at ``times`` (with ``reg_covar``'s spatial part added)."""
        log_weights = np.log(weights)
        return {
            "log_weights": log_weights,
            "table": _frame_gmr(log_weights, means, covariances, reg_covar, times),
        }

    def at_times(self, state, weights, means, covariances, reg_covar, times):
        """``state`` for other time stamps (the frames' GMR outputs there)."""
        table = _frame_gmr(state["log_weights"], means, covariances, reg_covar, times)
        return {**state, "table": table}

    def repeat(self, state, moved, n):
        """``state`` and ``moved`` for the time stamps repeated ``n`` times (a batch of ``n``
        weightings fused in one call, e.g. the γ grid)."""
        C, table = moved
        if C.shape[1] > 1:
            C = np.tile(C, (1, n, 1, 1, 1))
        table = np.tile(table, (1, 1, n))
        return {**state, "table": table}, (C, table)

    def frame_terms(self, B, c):
        """What :meth:`move` takes of the frames: their inverses, as they are."""
        return B, c

    def move(self, state, B, c):
        """The linear maps of the frames ``(Q, S, E, P, E)``, with the GMR outputs to move."""
        return _gmr_coefficients(B, c), state["table"]

    def fuse(self, state, moved, weights, return_cov):
        """Means ``(Q, T, d)`` and covariances of the weighted product of the moved outputs."""
        return _fuse_gmr(moved, weights, return_cov)

    def doubles_per_query(self, K, P, D, T, per_step, moving):
        """Doubles of the temporaries of one query (sizes the chunks of ``predict``)."""
        d = D - 1
        E = d * d + d
        return T * (E + 8) + (T if moving else 1) * P * E * E


#: The reproduction kernel of each fusion order.
FUSIONS = {"product": ProductFusion(), "gmr": GMRFusion()}
