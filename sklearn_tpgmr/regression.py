"""Task-parameterised Gaussian mixture regression: fit on demonstrations, reproduce for new frames.

Two fusion orders are offered (see the user guide):

- ``"product"`` (paper eq. 3, Calinon's tutorial): for each component, the product over frames of
  the components moved by the new frames, in the joint ``(t, x)`` space; then GMR on time.
- ``"gmr"`` (PbDlib's ``demo_TPGMR01.m``, the authors' code): GMR on time inside each frame, each
  step's Gaussian moved by its frame, then the product over frames.

Both accept per-step frame weights, applied by scaling precisions (paper eq. 5).
"""

import math
import numbers

import numpy as np
from scipy.optimize import minimize_scalar
from sklearn.base import BaseEstimator, _fit_context
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from . import _gaussian as G
from ._base import TrajectoryRegressorMixin, reproduce_in_chunks
from ._validation import (
    MAX_FRAME_CONDITION,
    check_demos,
    check_frame_weights,
    check_frames,
    check_times,
)
from .frames import split
from .mixture import TPGMM, fit_on_demos, regularization_scale
from .relevance import (
    frame_relevance_weights,
    log_relevance,
    relevance_covariances,
    weighted_trajectory_cost,
)

__all__ = ["TPGMR", "AlphaTPGMR"]

# Doubles that the temporary arrays of one chunk of queries touch (1 MB: cache-sized, where the
# element-wise passes of the reproduction run fastest); see TPGMR._chunk_size.
_CHUNK_DOUBLES = 2**17


def _inverse_frames(frames, det=None):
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


def _checked_inverse(frames, limit):
    """:func:`_inverse_frames` if ``||A||_F ||A^{-1}||_F < limit`` (a bound on cond_2) for every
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
        return _inverse_frames(frames, det)
    with np.errstate(all="ignore"):
        try:
            inverse = _inverse_frames(frames)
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


class TPGMR(TrajectoryRegressorMixin, BaseEstimator):
    """Task-parameterised Gaussian mixture regression (TP-GMR).

    Learns a TP-GMM from demonstrations seen in their task frames and reproduces trajectories for
    new frames by moving the local models with the frames, fusing them by a product of Gaussians
    and conditioning on time.

    Parameters
    ----------
    n_components : int, default=3
        Number of mixture components ``K``.
    times : array-like of shape (n_steps,), default=None
        Time stamps of the demonstrations' steps; ``None`` means ``np.linspace(0, 1, n_steps)``.
        (PbDlib's reaching demo uses ``1e-3 * np.arange(1, 201)``.)
    fusion : {"product", "gmr"}, default="product"
        Order of the reproduction: ``"product"`` fuses the frames' components then regresses on
        time (paper eq. 3); ``"gmr"`` regresses in each frame then fuses (PbDlib's demo).
    init_params : {"time", "kmeans", "random"}, default="time"
        EM initialisation (see :class:`TPGMM`).
    reg_covar : float, default=1e-4
        Added to every covariance diagonal in EM and, with ``fusion="gmr"``, to each frame's GMR
        output covariance before the product; see ``reg_covar_scale`` for its units.
    reg_covar_scale : {"absolute", "relative"}, default="absolute"
        ``"absolute"``: ``reg_covar`` is in the units of the local data ``[t, local x]``
        (PbDlib's convention), so the reproductions depend on the units: scaling the positions
        and the frames' origins by ``s`` scales the reproductions by ``s`` only up to the
        regulariser's effect, which grows as ``s`` shrinks. ``"relative"``: ``reg_covar`` is a
        fraction of the data's variance (see :class:`TPGMM`), and the reproductions scale
        exactly with the positions (and do not change when the times are rescaled).
    tol : float, default=1e-5
        EM convergence threshold on the average log-likelihood.
    max_iter : int, default=100
        Most EM iterations.
    random_state : int, RandomState instance or None, default=None
        Seeds ``"kmeans"`` and ``"random"`` initialisation.
    verbose : int, default=0
        EM progress messages when positive.
    batch_size : int or "auto", default="auto"
        Queries reproduced together by ``predict``. ``"auto"`` sizes the chunks so that their
        temporary arrays stay within a few megabytes (about the CPU cache, where the
        reproduction runs fastest); memory then grows only with the output, e.g. 10,000
        trajectories of 200 two-dimensional steps take 32 MB (96 MB with ``return_cov``).
        Results do not depend on it.
    n_jobs : int, default=None
        Parallel jobs over the chunks of queries in ``predict`` (joblib, threads by default;
        ``joblib.parallel_config`` selects another backend); ``-1`` uses all processors.
        ``None`` means 1 even inside a joblib context: the chunks are too fine-grained to be
        sent to other workers, e.g. from within tasks that already run on a Dask cluster.

    Attributes
    ----------
    weights_ : ndarray of shape (n_components,)
        Component priors.
    means_ : ndarray of shape (n_components, n_frames, n_features + 1)
        Per-frame component means over ``[t, local x]``.
    covariances_ : ndarray of shape (n_components, n_frames, n_features + 1, n_features + 1)
        Per-frame component covariances over ``[t, local x]``.
    converged_ : bool
        Whether EM met ``tol`` before ``max_iter``.
    n_iter_ : int
        EM iterations run.
    lower_bound_ : float
        Average log-likelihood of the last E-step.
    lower_bounds_ : ndarray of shape (n_iter,)
        Average log-likelihood of every E-step.
    n_features_in_ : int
        Spatial features ``d`` of the demonstrations.
    n_frames_in_ : int
        Frames ``P`` per demonstration.
    times_ : ndarray of shape (n_steps,)
        Time stamps used for fitting and, by default, for prediction.
    reg_covar_ : ndarray of shape (n_frames, n_features + 1)
        The regulariser added to the covariance diagonals in each frame, over ``[t, local x]``.

    See Also
    --------
    AlphaTPGMR : TP-GMR with frame relevance weights (the paper's method).
    TPGMM : the mixture alone.

    References
    ----------
    S. Calinon, "A tutorial on task-parameterized movement learning and retrieval",
    Intelligent Service Robotics, 2016.

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> data = make_reaching(random_state=0)
    >>> model = TPGMR(n_components=3).fit(data.X, data.frames)
    >>> model.predict(data.frames).shape
    (4, 200, 2)
    >>> round(model.score(data.X, data.frames), 2) <= 0
    True
    """

    _parameter_constraints: dict = {
        **TPGMM._parameter_constraints,
        "fusion": [StrOptions({"product", "gmr"})],
        "batch_size": [Interval(numbers.Integral, 1, None, closed="left"), StrOptions({"auto"})],
        "n_jobs": [numbers.Integral, None],
    }

    def __init__(
        self,
        n_components=3,
        *,
        times=None,
        fusion="product",
        init_params="time",
        reg_covar=1e-4,
        reg_covar_scale="absolute",
        tol=1e-5,
        max_iter=100,
        random_state=None,
        verbose=0,
        batch_size="auto",
        n_jobs=None,
    ):
        self.n_components = n_components
        self.times = times
        self.fusion = fusion
        self.init_params = init_params
        self.reg_covar = reg_covar
        self.reg_covar_scale = reg_covar_scale
        self.tol = tol
        self.max_iter = max_iter
        self.random_state = random_state
        self.verbose = verbose
        self.batch_size = batch_size
        self.n_jobs = n_jobs

    # -- fitting ---------------------------------------------------------------------------
    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, frames):
        """Fit the TP-GMM to demonstrations and their frames.

        Parameters
        ----------
        X : array-like of shape (n_demos, n_steps, n_features)
            Demonstrations (spatial state only; time comes from ``times``).
        frames : array-like of shape (n_demos, n_frames, n_features + 1, n_features + 1)
            Homogeneous task frames per demonstration, or
            ``(n_demos, n_steps, n_frames, n_features + 1, n_features + 1)`` when they move.

        Returns
        -------
        self : TPGMR
            The fitted estimator.
        """
        X, frames, data = fit_on_demos(self, X, frames)
        self._prepare_reproduction()
        self._fit_extra(X, frames, data)
        return self

    def _fit_extra(self, X, frames, data):
        """Hook for subclasses: more fitting after the mixture (frame relevance, γ)."""

    def _prepare_reproduction(self):
        """Everything that depends only on the model and the time stamps, computed once."""
        self._precisions_ = G.symmetrize(G.inv_spd(self.covariances_))
        self._log_weights_ = np.log(self.weights_)
        if self.fusion == "product":
            self._theta_ = _product_parameters(self._precisions_, self.means_)
            self._time_basis_ = _time_basis(self.times_)
        else:
            self._frame_gmr_ = self._frame_gmr(self.times_)

    def _frame_gmr(self, times):
        """GMR on time inside each frame, as ``[vec(Π), Π m]`` per step: ``(P, d*d + d, T)``.

        ``m`` and ``Π`` are the mean and the precision of the frame's GMR output (its covariance
        plus the frame's spatial ``reg_covar_``) at each of ``times``.
        """
        means = np.swapaxes(self.means_, 0, 1)[:, None]  # (P, 1, K, D)
        covs = np.swapaxes(self.covariances_, 0, 1)[:, None]
        mean, cov = G.gmr(self._log_weights_, means, covs, times[None, :, None])
        cov = cov + self.reg_covar_[:, None, 1:, None] * np.eye(cov.shape[-1])
        precision = G.symmetrize(G.inv_spd(cov, "frame GMR covariance"))  # (P, T, d, d)
        P, T, d = mean.shape
        info = np.einsum("ptij,ptj->pit", precision, mean)
        return np.concatenate([precision.reshape(P, T, d * d).transpose(0, 2, 1), info], axis=1)

    # -- reproduction ----------------------------------------------------------------------
    def _step_weights(self, times):
        """Per-step frame precision scales ``(n_steps or 1, n_frames)``; None = plain product."""
        return None

    def _move(self, frames, times, table=None, inverse=None):
        """The local models moved by validated frames ``(Q, [S,] P, ...)``.

        The part of the reproduction that does not depend on frame weights: for ``"product"``
        the parameters of every component in every new frame, ``(P, E, Q, S, K)``; for
        ``"gmr"`` the linear maps of the frames, ``(Q, S, E, P, E)``, with the frames' GMR
        outputs at ``times`` (S is 1 for static frames, else the number of steps). ``table``
        (the GMR outputs) and ``inverse`` (``_inverse_frames`` of the frames) may be passed
        when already computed.
        """
        if frames.ndim == 4:
            frames = frames[:, None]
        if inverse is None:
            B, c = _inverse_frames(frames)  # (Q, S, P, d, d), (Q, S, P, d)
        else:
            B, c = inverse
            if B.ndim == 4:
                B, c = B[:, None], c[:, None]
        if self.fusion == "product":
            C = _product_coefficients(B.transpose(2, 0, 1, 3, 4), c.transpose(2, 0, 1, 3))
            P, Q, S, E = C.shape[:4]
            moved = np.matmul(C.reshape(P, Q * S * E, E), self._theta_)
            # (P, E, Q, S, K): each entry contiguous over queries, steps and components.
            return np.ascontiguousarray(moved.reshape(P, Q, S, E, -1).transpose(0, 3, 1, 2, 4))
        if table is None:
            table = self._frame_gmr_ if times is self.times_ else self._frame_gmr(times)
        return _gmr_coefficients(B, c), table

    def _fuse_moved(self, moved, times, weights, return_cov):
        """Weighted product over frames of moved models, then (``"product"``) GMR on time."""
        if self.fusion == "product":
            basis = self._time_basis_ if times is self.times_ else _time_basis(times)
            return _fuse_product(moved, self._log_weights_, basis, weights, return_cov)
        return _fuse_gmr(moved, weights, return_cov)

    def _chunk_size(self, frames, times, weights):
        """Queries per chunk: ``batch_size``, or what keeps the temporaries near the cache."""
        if self.batch_size != "auto":
            return self.batch_size
        K, P, D = self.means_.shape
        T = times.shape[0]
        per_step = frames.ndim == 5 or (weights is not None and weights.shape[0] > 1)
        d = D - 1
        if self.fusion == "product":
            # Per step (weights or frames that change over time): the fused parameters (D*D + 1
            # entries per component and step) and about eight (K, T) arrays per query; static:
            # a few (K, T) arrays, where larger chunks amortise the per-call overheads (the
            # factors were tuned on the benchmark's cases 4 and 6).
            per_query = K * T * (D * D + 1 + 8 if per_step else 2) + P * K * (D * D + 1)
        else:
            E = d * d + d
            per_query = T * (E + 8) + (T if frames.ndim == 5 else 1) * P * E * E
        return max(1, _CHUNK_DOUBLES // per_query)

    def _reproduce(self, frames, times, weights, return_cov, inverse=None):
        """Means ``(Q, T, d)`` (and covariances) for validated frames, chunk by chunk."""
        table = None
        if self.fusion == "gmr":
            table = self._frame_gmr_ if times is self.times_ else self._frame_gmr(times)
        Q = frames.shape[0]
        step = Q if Q == 1 else self._chunk_size(frames, times, weights)
        if Q <= step:
            moved = self._move(frames, times, table, inverse)
            return self._fuse_moved(moved, times, weights, return_cov)

        def run(start):
            part = slice(start, start + step)
            inv = None if inverse is None else (inverse[0][part], inverse[1][part])
            moved = self._move(frames[part], times, table, inv)
            return self._fuse_moved(moved, times, weights, return_cov)

        return reproduce_in_chunks(
            run, Q, step, self.n_jobs, (times.shape[0], self.n_features_in_), return_cov
        )

    def _check_query_frames(self, frames, n_steps):
        """``check_frames`` for predict, with a fast path for valid float arrays.

        Returns the frames and, when the fast path computed them, their inverses. Frames the
        fast path does not accept go through :func:`check_frames`, which gives the verdict (and
        the error message).
        """
        d, P = self.n_features_in_, self.n_frames_in_
        if (
            type(frames) is np.ndarray
            and frames.dtype == np.float64
            and frames.shape[-3:] == (P, d + 1, d + 1)
            and (frames.ndim == 4 or (frames.ndim == 5 and frames.shape[1] in (1, n_steps)))
            and frames.size > 0
        ):
            unit = np.zeros(d + 1)
            unit[d] = 1.0
            if np.isfinite(frames).all() and np.abs(frames[..., d, :] - unit).max() <= 1e-12:
                inverse = _checked_inverse(frames, 1e-1 * MAX_FRAME_CONDITION)
                if inverse is not None:
                    return frames, inverse
        frames = check_frames(frames, n_steps=n_steps, n_features=d, n_frames=P)
        return frames, None

    def predict(self, frames, *, times=None, return_cov=False, frame_weights=None):
        """Reproduce one trajectory per situation given by new frames.

        Parameters
        ----------
        frames : array-like of shape (n_queries, n_frames, n_features + 1, n_features + 1)
            Homogeneous task frames of each situation, or
            ``(n_queries, n_steps, n_frames, n_features + 1, n_features + 1)`` when they move.
        times : array-like of shape (n_steps,), default=None
            Time stamps to reproduce at; ``None`` uses ``times_``.
        return_cov : bool, default=False
            Also return the covariance of every generated point.
        frame_weights : array-like of shape (n_frames,) or (n_frames, n_steps), default=None
            Non-negative confidence weights scaling each frame's precisions (paper eq. 5, Huang et
            al. 2018); ones give the plain product, ``(1, 0)`` the first frame alone. ``None``
            uses the estimator's own weights (uniform for TPGMR).

        Returns
        -------
        y : ndarray of shape (n_queries, n_steps, n_features)
            Reproduced trajectories.
        cov : ndarray of shape (n_queries, n_steps, n_features, n_features)
            Covariances of the generated points; only when ``return_cov=True``.
        """
        check_is_fitted(self, "_log_weights_")
        times = self.times_ if times is None else check_times(times, np.size(times))
        frames, inverse = self._check_query_frames(frames, times.shape[0])
        if frame_weights is None:
            weights = self._step_weights(times)
        else:
            weights = check_frame_weights(frame_weights, self.n_frames_in_, times.shape[0])
        mean, cov = self._reproduce(frames, times, weights, return_cov, inverse)
        return (mean, cov) if return_cov else mean


class AlphaTPGMR(TPGMR):
    """Relevance-weighted TP-GMR (αTP-GMR; Sena, Michael and Howard, IROS 2019).

    TP-GMR whose frames are weighted, at every step, by how consistently the demonstrations
    behave in them: a Gaussian is fitted to the demonstrations' local coordinates at each step
    and frame (eq. 6), and the weights ``α_{n,j} ∝ m(Σ̃_n^(j))^γ`` (eq. 7) scale the frames'
    precisions in the product (eq. 5). γ is a hyper-parameter: set it, tune it with
    :class:`~sklearn.model_selection.GridSearchCV` or
    :class:`~sklearn_tpgmr.model_selection.GoldenSectionSearchCV`, or let ``gamma="auto"`` run
    the paper's bounded golden-section search on the reproduction cost of eq. (8)-(10).

    The weights (which sum to 1 over the ``P`` frames) enter the product as precision scales
    ``P · α``, so that uniform relevance (``γ = 0``) is exactly TP-GMR in both fusion orders.

    Parameters
    ----------
    n_components : int, default=3
        Number of mixture components ``K``.
    gamma : float or "auto", default="auto"
        Exponent of the relevance measure. With the formula as written, ``γ < 0`` favours the
        frame whose demonstrations vary least and ``γ = 0`` gives uniform weights; ``"auto"``
        tunes it within ``gamma_bounds`` on the training demonstrations.
    gamma_bounds : tuple of float, default=(-125.0, 0.0)
        Search interval for ``gamma="auto"`` (the authors' interval).
    relevance : {"det", "norm"}, default="det"
        Measure ``m`` of a relevance covariance: determinant (paper) or spectral norm (the
        authors' code).
    relevance_reg : float, default=1e-2
        Added to the diagonal of each per-step relevance covariance (maximum-likelihood estimate),
        in the units of ``reg_covar_scale``: as is (``"absolute"``), or times the mean variance
        of the frame's local coordinates (``"relative"``, which leaves α unchanged by a change of
        units).
    smoothing_window : int, default=11
        Odd length, in steps, of the centred moving average applied to α (the paper's smoothing
        step); 1 turns it off. It must not exceed the number of steps.
    cost_weighting : {"covariance", "precision", "none"}, default="covariance"
        Step weights of the γ cost (see :func:`~sklearn_tpgmr.relevance.weighted_trajectory_cost`).
    normalize_cost : bool, default=True
        Normalise the cost's step weights per demonstration as eq. (10); ``False`` uses the raw
        norms like the authors' released code.
    xatol : float, default=1e-4
        Absolute tolerance on γ of the golden-section search (MATLAB ``fminbnd``'s default).
    times : array-like of shape (n_steps,), default=None
        Time stamps of the demonstrations' steps; ``None`` means ``np.linspace(0, 1, n_steps)``.
    fusion : {"product", "gmr"}, default="product"
        Order of the reproduction (see :class:`TPGMR`).
    init_params : {"time", "kmeans", "random"}, default="time"
        EM initialisation.
    reg_covar : float, default=1e-4
        EM covariance regularisation (see :class:`TPGMR`).
    reg_covar_scale : {"absolute", "relative"}, default="absolute"
        Units of ``reg_covar`` and ``relevance_reg``: as given, or fractions of the data's
        variance (see :class:`TPGMR`).
    tol : float, default=1e-5
        EM convergence threshold.
    max_iter : int, default=100
        Most EM iterations.
    random_state : int, RandomState instance or None, default=None
        Seeds ``"kmeans"`` and ``"random"`` initialisation.
    verbose : int, default=0
        Progress messages when positive.
    batch_size : int or "auto", default="auto"
        Queries reproduced together by ``predict``. ``"auto"`` sizes the chunks so that their
        temporary arrays stay within a few megabytes (about the CPU cache, where the
        reproduction runs fastest); memory then grows only with the output, e.g. 10,000
        trajectories of 200 two-dimensional steps take 32 MB (96 MB with ``return_cov``).
        Results do not depend on it.
    n_jobs : int, default=None
        Parallel jobs over the chunks of queries in ``predict`` (joblib, threads by default;
        ``joblib.parallel_config`` selects another backend); ``-1`` uses all processors.
        ``None`` means 1 even inside a joblib context: the chunks are too fine-grained to be
        sent to other workers, e.g. from within tasks that already run on a Dask cluster.

    Attributes
    ----------
    weights_ : ndarray of shape (n_components,)
        Component priors.
    means_ : ndarray of shape (n_components, n_frames, n_features + 1)
        Per-frame component means over ``[t, local x]``.
    covariances_ : ndarray of shape (n_components, n_frames, n_features + 1, n_features + 1)
        Per-frame component covariances over ``[t, local x]``.
    converged_ : bool
        Whether EM met ``tol`` before ``max_iter``.
    n_iter_ : int
        EM iterations run.
    lower_bound_ : float
        Average log-likelihood of the last E-step.
    lower_bounds_ : ndarray of shape (n_iter,)
        Average log-likelihood of every E-step.
    n_features_in_ : int
        Spatial features ``d`` of the demonstrations.
    n_frames_in_ : int
        Frames ``P`` per demonstration.
    times_ : ndarray of shape (n_steps,)
        Time stamps used.
    reg_covar_ : ndarray of shape (n_frames, n_features + 1)
        The regulariser added to the covariance diagonals in each frame, over ``[t, local x]``.
    relevance_covariances_ : ndarray of shape (n_frames, n_steps, n_features, n_features)
        Per-step covariances of the demonstrations in each frame (eq. 6).
    gamma_ : float
        The γ used (``gamma``, or the tuned value).
    frame_weights_ : ndarray of shape (n_frames, n_steps)
        α over the training time stamps (each column sums to 1).
    gamma_search_ : dict
        Only when ``gamma="auto"``: ``{"gamma": ndarray, "cost": ndarray}``, every γ the search
        evaluated and its cost, in order.

    See Also
    --------
    TPGMR : the unweighted model.
    sklearn_tpgmr.relevance : the relevance computations on their own.

    References
    ----------
    A. Sena, B. Michael and M. Howard, "Improving Task-Parameterised Movement Learning
    Generalisation with Frame-Weighted Trajectory Generation", IROS 2019.

    Examples
    --------
    >>> from sklearn_tpgmr import AlphaTPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> data = make_reaching(random_state=0)
    >>> model = AlphaTPGMR(gamma=-1.0).fit(data.X, data.frames)
    >>> model.frame_weights_.shape
    (2, 200)
    >>> bool(abs(model.frame_weights_.sum(axis=0) - 1).max() < 1e-12)
    True
    """

    _parameter_constraints: dict = {
        **TPGMR._parameter_constraints,
        "gamma": [Interval(numbers.Real, None, None, closed="neither"), StrOptions({"auto"})],
        "gamma_bounds": [tuple, list],
        "relevance": [StrOptions({"det", "norm"})],
        "relevance_reg": [Interval(numbers.Real, 0.0, None, closed="left")],
        "smoothing_window": [Interval(numbers.Integral, 1, None, closed="left")],
        "cost_weighting": [StrOptions({"covariance", "precision", "none"})],
        "normalize_cost": ["boolean"],
        "xatol": [Interval(numbers.Real, 0.0, None, closed="neither")],
    }

    def __init__(
        self,
        n_components=3,
        *,
        gamma="auto",
        gamma_bounds=(-125.0, 0.0),
        relevance="det",
        relevance_reg=1e-2,
        smoothing_window=11,
        cost_weighting="covariance",
        normalize_cost=True,
        xatol=1e-4,
        times=None,
        fusion="product",
        init_params="time",
        reg_covar=1e-4,
        reg_covar_scale="absolute",
        tol=1e-5,
        max_iter=100,
        random_state=None,
        verbose=0,
        batch_size="auto",
        n_jobs=None,
    ):
        super().__init__(
            n_components,
            times=times,
            fusion=fusion,
            init_params=init_params,
            reg_covar=reg_covar,
            reg_covar_scale=reg_covar_scale,
            tol=tol,
            max_iter=max_iter,
            random_state=random_state,
            verbose=verbose,
            batch_size=batch_size,
            n_jobs=n_jobs,
        )
        self.gamma = gamma
        self.gamma_bounds = gamma_bounds
        self.relevance = relevance
        self.relevance_reg = relevance_reg
        self.smoothing_window = smoothing_window
        self.cost_weighting = cost_weighting
        self.normalize_cost = normalize_cost
        self.xatol = xatol

    def _check_alpha_params(self, X):
        if self.smoothing_window % 2 != 1:
            raise ValueError(
                f"smoothing_window must be an odd int (1 = off); found {self.smoothing_window}."
            )
        if self.smoothing_window > X.shape[1]:
            raise ValueError(
                f"smoothing_window={self.smoothing_window} is longer than the demonstrations "
                f"({X.shape[1]} steps)."
            )
        bounds = np.asarray(self.gamma_bounds, dtype=float)
        if bounds.shape != (2,) or not np.all(np.isfinite(bounds)) or not bounds[0] < bounds[1]:
            raise ValueError(
                f"gamma_bounds must be two finite floats (low, high) with low < high; found "
                f"{self.gamma_bounds!r}."
            )
        if X.shape[0] < 2:
            raise ValueError(
                "AlphaTPGMR needs at least 2 demonstrations to estimate frame relevance (a "
                f"Gaussian per step and frame); found {X.shape[0]}."
            )
        return float(bounds[0]), float(bounds[1])

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, frames):
        """Fit the TP-GMM, the frame relevance and (``gamma="auto"``) γ.

        Parameters
        ----------
        X : array-like of shape (n_demos, n_steps, n_features)
            Demonstrations (at least 2).
        frames : array-like of shape (n_demos, n_frames, n_features + 1, n_features + 1)
            Homogeneous task frames, or ``(n_demos, n_steps, n_frames, ...)`` when they move.

        Returns
        -------
        self : AlphaTPGMR
            The fitted estimator.
        """
        bounds = self._check_alpha_params(check_demos(X))
        X, frames, data = fit_on_demos(self, X, frames)
        self._prepare_reproduction()
        n, T = X.shape[:2]
        local = data.reshape(n, T, self.n_frames_in_, -1)[..., 1:]
        scale = regularization_scale(data, self.reg_covar_scale)[:, 1, None, None, None]
        self.relevance_covariances_ = relevance_covariances(local, self.relevance_reg * scale)
        self._log_relevance_ = log_relevance(self.relevance_covariances_, self.relevance)
        if self.gamma == "auto":
            self.gamma_, self.gamma_search_ = self._tune_gamma(X, frames, bounds)
        else:
            self.gamma_ = float(self.gamma)
        self.frame_weights_ = frame_relevance_weights(
            self._log_relevance_, self.gamma_, self.smoothing_window
        )
        return self

    def _tune_gamma(self, X, frames, bounds):
        """Bounded golden-section search of the paper's reproduction cost over γ."""
        moved = self._move(frames, self.times_)  # independent of γ: computed once
        P = self.n_frames_in_
        evaluated = []

        def cost(gamma):
            alpha = frame_relevance_weights(self._log_relevance_, gamma, self.smoothing_window)
            mean, cov = self._fuse_moved(moved, self.times_, P * alpha.T, True)
            value = weighted_trajectory_cost(X, mean, cov, self.cost_weighting, self.normalize_cost)
            evaluated.append((float(gamma), value))
            if self.verbose:
                print(f"gamma {gamma:.6g}: cost {value:.6g}")
            return value

        result = minimize_scalar(
            cost, bounds=bounds, method="bounded", options={"xatol": self.xatol}
        )
        gammas, costs = (np.asarray(v) for v in zip(*evaluated, strict=True))
        return float(result.x), {"gamma": gammas, "cost": costs}

    def _step_weights(self, times):
        """``P · α`` per step, ``(n_steps, n_frames)``, interpolated at other time stamps."""
        alpha = self.frame_weights_
        if times is not self.times_:
            alpha = np.stack([np.interp(times, self.times_, a) for a in alpha])
            alpha = alpha / alpha.sum(axis=0, keepdims=True)
        return self.n_frames_in_ * alpha.T
