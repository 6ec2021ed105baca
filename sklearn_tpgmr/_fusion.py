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

import math

import numpy as np

from . import _gaussian as G
from .frames import split

__all__ = ["FUSIONS", "frame_maps", "checked_inverse"]


def inverse_frames(frames, det=None):
    """``B = A^{-1}`` and ``c = A^{-1} b`` of validated homogeneous frames ``(..., d+1, d+1)``.

    ``det``: the determinants of the ``A`` when already computed (2 x 2 only).
    """
    A, b = split(frames)
    if A.shape[-1] == 2:
        # The adjugate: a handful of element-wise operations instead of a batched LAPACK call.
        if det is None:
            det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
        B = np.swapaxes(A[..., ::-1, ::-1], -1, -2) / det[..., None, None]  # [[d, b], [c, a]]
        B[..., 0, 1] *= -1.0
        B[..., 1, 0] *= -1.0
    else:
        B = np.linalg.inv(A)
    return B, (B @ b[..., None])[..., 0]


def checked_inverse(frames, limit):
    """:func:`inverse_frames` if ``||A||_F ||A^{-1}||_F < limit`` (a bound on cond_2) for every
    frame, else None."""
    A = frames[..., :-1, :-1]
    norm2 = np.einsum("...ij,...ij->...", A, A)
    if not (norm2 > 1e-200).all():
        return None
    if A.shape[-1] == 2:
        # For 2 x 2 matrices ||A^{-1}||_F = ||A||_F / |det A|.
        det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
        if not (norm2 < limit * np.abs(det)).all():
            return None
        return inverse_frames(frames, det)
    with np.errstate(all="ignore"):
        try:
            inverse = inverse_frames(frames)
        except np.linalg.LinAlgError:
            return None
        if not (norm2 * np.einsum("...ij,...ij->...", inverse[0], inverse[0]) < limit**2).all():
            return None
    return inverse


# Reproduction works on the precision form of the Gaussians, with the entries of the small
# matrices as separate arrays (see ``_gaussian.ldl_soa``). Moving a Gaussian by a frame is
# linear in its precision Λ and information vector η = Λ μ, so it is a matrix product of the
# model's parameters (computed once at fit) with coefficients built from the frame alone.
#
# fusion="product": a component in one frame over [t, x] is held as
#   θ = [Λ_tt, η_t, vec(Λ_xx) (d*d, row-major), then (η_x[a], Λ_xt[a]) for a = 0 .. d-1];
# with B = A^{-1} and c = B b, the moved component (precision Ã^{-T} Λ Ã^{-1}, Ã = diag(1, A))
# has Λ'_tt = Λ_tt, η'_t = η_t + Λ_tx c, Λ'_xx = B^T Λ_xx B, η'_x = B^T (η_x + Λ_xx c) and
# Λ'_xt = B^T Λ_xt. Conditioning on t needs no inverse of the joint precision: with
# [u, v] = Λ_xx^{-1} [η_x, Λ_xt], the conditional mean is u - v t, its covariance Λ_xx^{-1}, and
# the time marginal has precision s = Λ_tt - Λ_tx v and mean (η_t - Λ_tx u) / s.
#
# fusion="gmr": each frame's GMR output at a step is held as [vec(Π) (d*d), n = Π m (d)]; the
# moved one is [vec(B^T Π B), B^T (n + Π c)].


def _product_parameters(precisions, means):
    """θ of every component in every frame, ``(P, 2 + d*d + 2*d, K)``."""
    K, P, D = means.shape
    d = D - 1
    n = 2 + d * d
    prec = np.transpose(precisions, (1, 2, 3, 0))  # (P, D, D, K)
    eta = np.einsum("kpij,kpj->pik", precisions, means)  # (P, D, K)
    theta = np.empty((P, n + 2 * d, K))
    theta[:, 0] = prec[:, 0, 0]
    theta[:, 1] = eta[:, 0]
    theta[:, 2:n] = prec[:, 1:, 1:].reshape(P, d * d, K)
    theta[:, n::2] = eta[:, 1:]
    theta[:, n + 1 :: 2] = prec[:, 1:, 0]
    return theta


def _product_coefficients(B, c):
    """Linear maps ``θ -> θ'`` of components moved by frames, ``(..., E, E)`` from B, c."""
    d = B.shape[-1]
    n = 2 + d * d
    lead = B.shape[:-2]
    Bt = np.swapaxes(B, -1, -2)
    C = np.zeros(lead + (n + 2 * d, n + 2 * d))
    C[..., 0, 0] = 1.0
    C[..., 1, 1] = 1.0
    C[..., 1, n + 1 :: 2] = c
    C[..., 2:n, 2:n] = np.einsum("...ca,...eb->...abce", B, B).reshape(lead + (d * d, d * d))
    C[..., n::2, n::2] = Bt
    C[..., n::2, 2:n] = (Bt[..., :, :, None] * c[..., None, None, :]).reshape(lead + (d, d * d))
    C[..., n + 1 :: 2, n + 1 :: 2] = Bt
    return C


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


def _time_basis(times):
    """The middle ``t0`` of the stamps and ``[1, tc, tc^2]`` with ``tc = t - t0``, ``(3, T)``."""
    t0 = 0.5 * (times[0] + times[-1])
    tc = times - t0
    return t0, np.stack([np.ones_like(tc), tc, tc * tc])


def _fuse_product(moved, log_weights, time_basis, weights, return_cov):
    """Weighted product over frames of moved components, then GMR on time (fusion="product").

    Parameters
    ----------
    moved : ndarray of shape (P, E, Q, S, K)
        Parameters θ of the components moved by the frames (S = 1 for static frames).
    log_weights : ndarray of shape (K,)
    time_basis : tuple
        :func:`_time_basis` of the time stamps.
    weights : ndarray of shape (S_w, P) or None
        Precision scales of the frames, static (S_w = 1) or per step.
    return_cov : bool

    Returns
    -------
    mean : ndarray of shape (Q, T, d)
        (A view; the caller copies it into its output.)
    cov : ndarray of shape (Q, T, d, d) or None
    """
    P, E, Q, S, K = moved.shape
    d = math.isqrt(E - 1) - 1  # E = 2 + d * d + 2 * d
    n = 2 + d * d
    t0, basis = time_basis
    T = basis.shape[1]
    if S == 1:
        flat = moved.reshape(P, E * Q * K)
        fused = flat.sum(axis=0)[:, None] if weights is None else flat.T @ weights.T
        fused = fused.reshape(E, Q, K, -1)
    else:
        w = np.ones((1, P)) if weights is None else weights
        fused = np.einsum("peqtk,tp->eqkt", moved, np.broadcast_to(w, (S, P)))
    static = fused.shape[-1] == 1
    if static:
        fused = fused[..., 0]  # (E, Q, K): one Gaussian per component and query
    L = G.ldl_soa(fused[2:n].reshape((d, d) + fused.shape[1:]), "product precision")
    rhs = fused[n:].reshape((d, 2) + fused.shape[1:])  # rhs[a] = (η_x[a], Λ_xt[a])
    x = G.ldl_solve_soa(L, rhs)
    u, v = x[:, 0], x[:, 1]  # Λ_xx^{-1} η_x and Λ_xx^{-1} Λ_xt, (d, Q, K[, T])
    lam_xt = rhs[:, 1]
    schur = fused[0] - (lam_xt * v).sum(axis=0)  # precision of the time marginal
    if not (schur > 0).all():
        raise ValueError(
            "a product precision matrix is not symmetric positive definite; increase reg_covar, "
            "or check for duplicated or constant features."
        )
    mu = fused[1] - (lam_xt * u).sum(axis=0)
    mu /= schur  # the time mean of every component, (Q, K[, T])
    if static:
        # Time measured from the middle of the stamps (tc) keeps the quadratic below well scaled:
        # log r_k(t) = c - s/2 (tc - mu)^2 is a quadratic in tc, one matrix product for all steps.
        mu -= t0
        u = u - v * t0  # the conditional mean of component k is u_k - v_k * tc
        tt = basis[1]
        c = log_weights + 0.5 * np.log(schur)
        hs = 0.5 * schur
        coef = np.empty((Q, K, 3))
        coef[..., 0] = c - hs * mu * mu
        coef[..., 1] = 2.0 * hs * mu
        coef[..., 2] = -hs
        log_r = (coef.reshape(Q * K, 3) @ basis).reshape(Q, K, T)
    else:
        # One Gaussian per component and step: element-wise, in place where possible.
        tt = basis[1] + t0  # the time stamps; the conditional mean is u_k - v_k * t
        z2 = np.subtract(tt, mu, out=mu)
        z2 *= z2
        z2 *= schur
        log_r = np.log(schur)
        log_r -= z2
        log_r *= 0.5
        log_r += log_weights[:, None]
    log_r -= log_r.max(axis=1, keepdims=True)
    e = np.exp(log_r, out=log_r)  # unnormalised responsibilities (Q, K, T)
    den = e.sum(axis=1)
    if static:
        uv = np.concatenate([u, v]).transpose(1, 0, 2)  # (Q, 2d, K)
        num = np.matmul(uv, e)  # (Q, 2d, T)
        mean = ((num[:, :d] - tt * num[:, d:]) / den[:, None]).transpose(1, 0, 2)  # (d, Q, T)
    else:
        mean = np.empty((d, Q, T))
        for a in range(d):
            m = v[a] * tt
            np.subtract(u[a], m, out=m)
            m *= e
            np.divide(m.sum(axis=1), den, out=mean[a])
    cov = None
    if return_cov:
        cov_k = G.ldl_inv_soa(L)  # (d, d, Q, K[, T])
        if static:
            u, v, cov_k = u[..., None], v[..., None], cov_k[..., None]
        r = e / den[:, None]
        dev = (u - v * tt) - mean[:, :, None]  # (d, Q, K, T)
        cov = np.empty((Q, T, d, d))
        for a in range(d):
            for b in range(a + 1):
                cov[:, :, a, b] = (r * (cov_k[a, b] + dev[a] * dev[b])).sum(axis=1)
                cov[:, :, b, a] = cov[:, :, a, b]
    return mean.transpose(1, 2, 0), cov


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
    F = np.moveaxis(fused, 1, 0)  # (E, Q, T)
    L = G.ldl_soa(F[:n].reshape((d, d) + F.shape[1:]), "product precision")
    mean = np.moveaxis(G.ldl_solve_soa(L, F[n:]), 0, -1)
    if not return_cov:
        return mean, None
    return mean, np.moveaxis(G.ldl_inv_soa(L), (0, 1), (-2, -1))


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
        """The component parameters θ in every frame and the time basis of ``times``."""
        precisions = G.symmetrize(G.inv_spd(covariances))
        t0, basis = _time_basis(times)
        return {
            "log_weights": np.log(weights),
            "theta": _product_parameters(precisions, means),
            "t0": float(t0),
            "basis": basis,
        }

    def at_times(self, state, weights, means, covariances, reg_covar, times):
        """``state`` for other time stamps (only the time basis changes)."""
        t0, basis = _time_basis(times)
        return {**state, "t0": float(t0), "basis": basis}

    def repeat(self, state, moved, n):
        """``state`` and ``moved`` for the time stamps repeated ``n`` times (a batch of ``n``
        weightings fused in one call, e.g. the γ grid)."""
        if moved.shape[3] > 1:
            moved = np.tile(moved, (1, 1, 1, n, 1))
        return {**state, "basis": np.tile(state["basis"], (1, n))}, moved

    def move(self, state, B, c):
        """θ moved by the frames' inverses ``(Q, S, P, ...)``, ``(P, E, Q, S, K)``."""
        C = _product_coefficients(B.transpose(2, 0, 1, 3, 4), c.transpose(2, 0, 1, 3))
        P, Q, S, E = C.shape[:4]
        moved = np.matmul(C.reshape(P, Q * S * E, E), state["theta"])
        # Each entry contiguous over queries, steps and components.
        return np.ascontiguousarray(moved.reshape(P, Q, S, E, -1).transpose(0, 3, 1, 2, 4))

    def fuse(self, state, moved, weights, return_cov):
        """Means ``(Q, T, d)`` and covariances of the weighted product, conditioned on time."""
        basis = (state["t0"], state["basis"])
        return _fuse_product(moved, state["log_weights"], basis, weights, return_cov)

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
