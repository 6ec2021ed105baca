"""The parametric Gaussian mixture model (mPGMM) baseline of Calinon et al. (IROS 2013).

One Gaussian mixture over ``ξ = [t, x]`` in global coordinates whose centres depend linearly on a
task-parameter vector ``Ω`` built from the frames: ``p(ξ | Ω) = Σ_i π_i N(ξ | Z_i Ω, Σ_i)``, the
covariances being shared across situations (PbDlib ``EM_stdPGMM.m``, after Wilson and Bobick
1999). A trajectory for new frames is obtained by GMR on time with the centres ``Z_i Ω*``.
"""

import functools
import warnings

import numpy as np
from scipy.special import logsumexp
from sklearn.base import BaseEstimator, _fit_context
from sklearn.exceptions import ConvergenceWarning
from sklearn.utils._param_validation import StrOptions
from sklearn.utils.validation import check_is_fitted

from . import _gaussian as G
from ._base import TrajectoryRegressorMixin, reproduce_in_chunks
from ._criteria import PGMMCriteriaMixin
from ._docstrings import fill_doc
from ._em import run_em
from ._params import CachedParamsMixin
from ._validation import (
    N_JOBS,
    Integers,
    check_demos,
    check_frames,
    check_n_components,
    check_times,
    warn_frame_units,
)
from .frames import split
from .mixture import TPGMM, fit_tpgmm, resolve_times

__all__ = ["MPGMM", "task_parameter_vector"]

# Relative cut-off of the Gram eigenvalues in the Z update: a hundred times the round-off of
# sums over many points (~1e-14), so any reg_covar above it acts as a plain ridge.
_GRAM_RTOL = 1e-12

# Doubles in the temporaries of one chunk of queries in predict (16 MB).
_CHUNK_DOUBLES = 2**21


def task_parameter_vector(frames, task_parameters="position_orientation"):
    """Stack the frames into the task-parameter vector ``Ω`` of a parametric GMM.

    Per frame ``j`` in order: the origin ``b_j`` and (with ``"position_orientation"``) the columns
    of ``A_j`` one after the other; then a constant 1, which carries the situation-independent
    part of the centres.

    Parameters
    ----------
    frames : ndarray of shape (..., n_frames, d + 1, d + 1)
        Homogeneous task frames (already validated).
    task_parameters : {"position_orientation", "position"}, default="position_orientation"
        Whether the orientation blocks enter ``Ω``.

    Returns
    -------
    omega : ndarray of shape (..., n_params)
        ``n_params = n_frames * (d + d * d) + 1``, or ``n_frames * d + 1`` with ``"position"``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.frames import from_affine
    >>> from sklearn_tpgmr.pgmm import task_parameter_vector
    >>> frames = from_affine(2 * np.eye(2), [1.0, 3.0])[None]  # one frame
    >>> task_parameter_vector(frames)
    array([1., 3., 2., 0., 0., 2., 1.])
    >>> task_parameter_vector(frames, "position")
    array([1., 3., 1.])
    """
    A, b = split(frames)
    parts = [b]
    if task_parameters == "position_orientation":
        # Column after column, as PbDlib stacks A(:, k).
        parts.append(np.swapaxes(A, -1, -2).reshape(A.shape[:-2] + (-1,)))
    per_frame = np.concatenate(parts, axis=-1)  # (..., P, d or d + d*d)
    omega = per_frame.reshape(per_frame.shape[:-2] + (-1,))
    return np.concatenate([omega, np.ones(omega.shape[:-1] + (1,))], axis=-1)


def _centres(coef, omega):
    """``Z_i Ω`` for every task-parameter vector: (..., K, D) from (K, D, L) and (..., L)."""
    K, D, L = coef.shape
    flat = omega.reshape(-1, L) @ coef.reshape(K * D, L).T  # one matrix product
    return flat.reshape(omega.shape[:-1] + (K, D))


class _Situations:
    """The points' task parameters, stored once per situation rather than once per point.

    Points come demonstration by demonstration, step by step; a situation is one ``Ω``: one per
    demonstration when its frames are fixed (``group`` = its steps), one per step when they move
    (``group`` = 1). Point ``n`` is in situation ``n // group``.
    """

    def __init__(self, omega, group):
        self.omega = omega  # (M, L)
        self.group = group

    @functools.cached_property
    def gram(self):
        """``Ω Ωᵀ`` (M, M) for the ridge regression's dual form, or None (see :func:`_ridge`)."""
        omega = self.omega
        return omega @ omega.T if omega.shape[0] <= omega.shape[1] else None

    def per_point(self, per_situation):
        """``(M, ...)`` repeated to ``(N, ...)``."""
        if self.group == 1:
            return per_situation
        return np.repeat(per_situation, self.group, axis=0)

    def sums(self, resp, xi):
        """``Σ_{n in m} γ_nk`` (M, K) and ``Σ_{n in m} γ_nk ξ_n`` (M, K, D) per situation."""
        M, g = self.omega.shape[0], self.group
        r = resp.reshape(M, g, -1)
        return r.sum(axis=1), np.matmul(np.swapaxes(r, 1, 2), xi.reshape(M, g, -1))


def _pinv_solve(S, B, reg_covar):
    """``S^+ B`` for ``S`` (K, n, n) = a PSD matrix + ``reg_covar * I``, with the cut-off
    ``_GRAM_RTOL`` of the eigenvalues relative to the largest.

    When ``reg_covar`` exceeds the cut-off times the trace (which bounds the largest
    eigenvalue) no eigenvalue is cut and this is a plain solve, the usual case; otherwise an
    eigendecomposition.
    """
    if np.all(reg_covar > _GRAM_RTOL * np.trace(S, axis1=-2, axis2=-1)):
        return np.linalg.solve(S, B)
    e, V = np.linalg.eigh(S)
    keep = e > _GRAM_RTOL * e[..., -1:]
    inv_e = np.where(keep, 1.0 / np.where(keep, e, 1.0), 0.0)
    return V @ (inv_e[..., None] * (np.swapaxes(V, -1, -2) @ B))


def _estimate_log_prob(xi, situations, weights, coef, covariances):
    """``log π_i + log N(ξ_n | Z_i Ω_n, Σ_i)`` of shape (N, K)."""
    centres = situations.per_point(_centres(coef, situations.omega))
    return np.log(weights) + G.log_pdf(xi[:, None, :], centres, covariances)


def _m_step(xi, situations, resp, reg_covar):
    """Priors, centre coefficients ``Z_i`` and shared covariances from responsibilities (N, K).

    ``Z_i = [Σ_n γ_ni ξ_n Ω_nᵀ] (Σ_n γ_ni Ω_n Ω_nᵀ + λI)^+`` (a ridge regression of the points on
    their task parameters) and ``Σ_i`` the weighted scatter about ``Z_i Ω_n`` plus ``λI``.
    """
    N, D = xi.shape
    nk = resp.sum(axis=0) + 10 * np.finfo(float).eps
    w, c = situations.sums(resp, xi)  # (M, K), (M, K, D)
    coef = _ridge(situations, w.T, np.swapaxes(c, 0, 1), reg_covar)
    diff = xi[:, None, :] - situations.per_point(_centres(coef, situations.omega))  # (N, K, D)
    weighted = diff * resp[:, :, None]
    covariances = np.matmul(weighted.transpose(1, 2, 0), diff.transpose(1, 0, 2))
    covariances = G.symmetrize(covariances / nk[:, None, None]) + reg_covar * np.eye(D)
    return nk / N, coef, covariances


def _ridge(situations, w, c, reg_covar):
    """``Z_k = C_kᵀ Ω (Ωᵀ W_k Ω + λI)^+`` for every component: (K, D, L).

    ``w`` (K, M) are the situations' weights and ``c`` (K, M, D) their weighted sums of points.
    With fewer situations than task parameters (the usual case) the same solution comes from
    the M x M dual, ``Z_k = B_kᵀ (A_k A_kᵀ + λI)^+ A_k`` with ``A_k = W_k^½ Ω`` and
    ``B_k = W_k^-½ C_k`` (the push-through identity, which also holds for the pseudo-inverse at
    λ = 0): a system the size of the number of demonstrations, not of Ω.
    """
    omega = situations.omega
    M, L = omega.shape
    if situations.gram is not None:
        root = np.sqrt(w)  # (K, M)
        S = root[:, :, None] * situations.gram * root[:, None, :] + reg_covar * np.eye(M)
        with np.errstate(divide="ignore", invalid="ignore"):
            B = np.where(root[..., None] > 0, c / root[..., None], 0.0)
        X = _pinv_solve(G.symmetrize(S), B, reg_covar)  # (K, M, D)
        return np.swapaxes(X * root[..., None], 1, 2) @ omega
    gram = np.matmul(np.swapaxes(omega * w[:, :, None], 1, 2), omega) + reg_covar * np.eye(L)
    cross = np.swapaxes(c, 1, 2) @ omega  # (K, D, L)
    return np.swapaxes(_pinv_solve(G.symmetrize(gram), np.swapaxes(cross, 1, 2), reg_covar), 1, 2)


def _init_from_gmm(xi, n_params, estimator):
    """A plain GMM on the global data; its means become the constant column of every ``Z_i``.

    This is PbDlib's initialisation (``init_GMM_timeBased`` then ``EM_GMM``): the TP-GMM EM of
    :mod:`sklearn_tpgmr.mixture` with a single frame is exactly that GMM.
    """
    with warnings.catch_warnings():
        # Only a starting point: the PGMM's own EM decides convergence.
        warnings.simplefilter("ignore", ConvergenceWarning)
        gmm = fit_tpgmm(
            xi[:, None, :],
            n_components=estimator.n_components,
            init_params=estimator.init_params,
            reg_covar=estimator.reg_covar,
            tol=estimator.tol,
            max_iter=estimator.max_iter,
            random_state=estimator.random_state,
            verbose=estimator.verbose,
            name="PGMM initial GMM EM",
        )
    coef = np.zeros((estimator.n_components, xi.shape[1], n_params))
    coef[:, :, -1] = gmm["means"][:, 0]
    return gmm["weights"], coef, gmm["covariances"][:, 0]


def _fit_pgmm(xi, situations, estimator):
    """EM of the parametric GMM (the package's one EM loop); returns a dict of fitted values."""
    weights, coef, covariances = _init_from_gmm(xi, situations.omega.shape[1], estimator)

    def e_step(params):
        log_prob = _estimate_log_prob(xi, situations, *params)
        log_norm = logsumexp(log_prob, axis=1)
        return log_norm, np.exp(log_prob - log_norm[:, None])

    def m_step(resp):
        return _m_step(xi, situations, resp, estimator.reg_covar)

    (weights, coef, covariances), diagnostics = run_em(
        (weights, coef, covariances),
        e_step,
        m_step,
        tol=estimator.tol,
        max_iter=estimator.max_iter,
        verbose=estimator.verbose,
        name="PGMM EM",
        stacklevel=4,  # _fit_pgmm <- fit <- _fit_context <- caller
    )
    return {"weights": weights, "centers_coef": coef, "covariances": covariances, **diagnostics}


@fill_doc
class MPGMM(PGMMCriteriaMixin, TrajectoryRegressorMixin, CachedParamsMixin, BaseEstimator):
    """Parametric Gaussian mixture model with GMR on time (the paper's mPGMM baseline).

    A single mixture over ``[t, x]`` in global coordinates whose centres are linear in a vector
    ``Ω`` of task parameters read from the frames, ``μ_i = Z_i Ω``, with covariances shared across
    situations. New frames give new centres ``Z_i Ω*``; the trajectory is the GMR of ``x`` on
    ``t``. Unlike TP-GMR the frames are not used to move local models: the model can only
    interpolate (linearly) between the demonstrated situations.

    Parameters
    ----------
    {n_components}
    {times}
    task_parameters : {"position_orientation", "position"}, default="position_orientation"
        What of the frames enters ``Ω``: every frame's origin and the columns of its ``A``, or
        only the origins; a constant 1 is always appended (see :func:`task_parameter_vector`).
    reg_covar : float, default=1e-4
        ``λ``: added to every covariance diagonal and to the diagonal of the ridge regression
        that gives ``Z_i``. Absolute, in the units of the data. (PbDlib divides its ``λI`` by the
        component's weight; here it is added after, as for :class:`TPGMM`.)
    tol : float, default=1e-5
        EM stops when the average log-likelihood improves by less than ``tol`` (after 5
        iterations, the stopping rule of :class:`TPGMM`).
    max_iter : int, default=100
        Most EM iterations (of the initial GMM and of the PGMM each).
    init_params : {"time", "kmeans", "random"}, default="time"
        Initialisation of the GMM on the global data that starts EM (``"time"``: PbDlib's equal
        time bins). Its means become the constant column of each ``Z_i``, the other columns 0.
    {random_state}
    verbose : int, default=0
        Print the log-likelihood at every EM iteration (of the initial GMM, then of the PGMM)
        when positive, with the time each took when 2 or more.
    {batch_size}
    {n_jobs}

    Attributes
    ----------
    weights_ : ndarray of shape (n_components,)
        Component priors.
    centers_coef_ : ndarray of shape (n_components, n_features + 1, n_params)
        ``Z_i``: the centre of component ``i`` in situation ``Ω`` is ``centers_coef_[i] @ Ω``
        over ``[t, x]``.
    covariances_ : ndarray of shape (n_components, n_features + 1, n_features + 1)
        Shared covariances over ``[t, x]``.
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

    See Also
    --------
    TPGMR : task-parameterised GMR, which moves local models with the frames.
    task_parameter_vector : the ``Ω`` built from frames.

    Notes
    -----
    EM: the E-step is that of a GMM whose centres differ per situation (in log space); the
    M-step sets ``Z_i = [Σ_n γ_ni ξ_n Ω_nᵀ] (Σ_n γ_ni Ω_n Ω_nᵀ + λI)^+`` and ``Σ_i`` to the
    weighted scatter about ``Z_i Ω_n`` plus ``λI``. Frames that move during a demonstration give
    one ``Ω`` per step, and the same formulas hold point by point. The sums run once per
    situation (a demonstration's fixed frames), not per point, and with fewer situations than
    task parameters the ridge regression is solved in its dual form, a system the size of the
    number of demonstrations: the cost of an iteration barely grows with the number of frames
    or the dimension (8 frames in 10-D, 881 task parameters: tens of milliseconds).

    With fewer demonstrations than task parameters (the usual case) ``Z_i`` is the ridge
    (nearly minimum-norm) solution, and parameters that do not vary across the demonstrations,
    such as a fixed frame, are absorbed by the constant.

    Unlike TP-GMR, the model is not equivariant to translations or to changes of units: moving
    every demonstration and frame by one rigid transform, or scaling positions and origins by
    ``s``, changes ``Ω`` by a linear map that is not orthogonal (the translation mixes the
    origins with the constant; the scale weighs the origins against the orientation entries),
    and the ridge ``λI`` and the minimum-norm solution are not invariant to such maps. Only
    rotations about the global origin, which act orthogonally on ``Ω`` and on ``[t, x]``,
    transform the reproductions exactly, up to round-off amplified by the condition number of
    the ridge regression, ``||Σ_n γ_ni Ω_n Ω_nᵀ|| / λ``: with a few demonstrations and
    ``λ = 1e-4`` the rotated reproductions agree to a few times 1e-8, with ``λ = 1e-2`` to
    1e-10. ``reg_covar`` is therefore absolute, in the units of the data and of ``Ω``.

    The model is Euclidean: it has no ``orientation`` parameter (unlike TP-GMR's pose model),
    and :class:`~sklearn_tpgmr.TransformedTrajectoryRegressor` refuses to give it the
    quaternion states of ``SawyerTrajectoryAdapter(state="quaternion")``; use rotation vectors
    (``state="rotvec"``) with it.

    References
    ----------
    S. Calinon, T. Alizadeh and D. G. Caldwell, "On improving the extrapolation capability of
    task-parameterized movement models", IEEE/RSJ IROS, 2013.

    A. D. Wilson and A. F. Bobick, "Parametric hidden Markov models for gesture recognition",
    IEEE Trans. PAMI, 1999.

    Examples
    --------
    Demonstrations that reach a goal frame placed along a line; the model follows a new goal.

    >>> import numpy as np
    >>> from sklearn_tpgmr import MPGMM
    >>> from sklearn_tpgmr.frames import from_affine
    >>> t = np.linspace(0, 1, 50)[:, None]
    >>> goals = np.array([[1.0, 0.0], [1.0, 0.5], [1.0, 1.0], [1.0, 1.5]])
    >>> X = t * goals[:, None, :]  # straight lines from the origin to each goal
    >>> frames = from_affine(np.eye(2), np.stack([np.zeros_like(goals), goals], axis=1))
    >>> model = MPGMM(n_components=3, task_parameters="position").fit(X, frames)
    >>> model.centers_coef_.shape
    (3, 3, 5)
    >>> new = from_affine(np.eye(2), [[[0.0, 0.0], [1.0, 0.75]]])
    >>> model.predict(new)[0, -1].round(1)
    array([1. , 0.7])
    """

    _parameter_constraints: dict = {
        # TPGMM's, but reg_covar is absolute here (no reg_covar_scale) and the state Euclidean
        # (no orientation): see the Notes.
        **{
            k: v
            for k, v in TPGMM._parameter_constraints.items()
            if k not in ("reg_covar_scale", "orientation")
        },
        "task_parameters": [StrOptions({"position_orientation", "position"})],
        "batch_size": [Integers(1), StrOptions({"auto"})],
        "n_jobs": N_JOBS,
    }

    def __init__(
        self,
        n_components=3,
        *,
        times=None,
        task_parameters="position_orientation",
        reg_covar=1e-4,
        tol=1e-5,
        max_iter=100,
        init_params="time",
        random_state=None,
        verbose=0,
        batch_size="auto",
        n_jobs=None,
    ):
        self.n_components = n_components
        self.times = times
        self.task_parameters = task_parameters
        self.reg_covar = reg_covar
        self.tol = tol
        self.max_iter = max_iter
        self.init_params = init_params
        self.random_state = random_state
        self.verbose = verbose
        self.batch_size = batch_size
        self.n_jobs = n_jobs

    def _omega(self, frames):
        """``Ω`` per situation and step, ``(n, S, n_params)`` with ``S`` 1 or ``n_steps``."""
        if frames.ndim == 4:
            frames = frames[:, None]
        return task_parameter_vector(frames, self.task_parameters)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, frames):
        """Fit the parametric mixture to demonstrations and their frames.

        Parameters
        ----------
        X : array-like of shape (n_demos, n_steps, n_features)
            Demonstrations (spatial state only; time comes from ``times``).
        frames : array-like of shape (n_demos, n_frames, n_features + 1, n_features + 1)
            Homogeneous task frames per demonstration, or
            ``(n_demos, n_steps, n_frames, n_features + 1, n_features + 1)`` when they move.

        Returns
        -------
        self : MPGMM
            The fitted estimator.
        """
        X = check_demos(X)
        n_demos, n_steps, d = X.shape
        frames = check_frames(frames, n_demos=n_demos, n_steps=n_steps, n_features=d)
        warn_frame_units(X, frames)
        check_n_components(self.n_components, n_demos * n_steps)
        times = resolve_times(self.times, n_steps)
        t = np.broadcast_to(times[None, :, None], (n_demos, n_steps, 1))
        xi = np.concatenate([t, X], axis=-1).reshape(n_demos * n_steps, d + 1)
        omega = self._omega(frames)  # (n_demos, 1 or n_steps, L)
        situations = _Situations(omega.reshape(-1, omega.shape[-1]), n_steps // omega.shape[1])
        fitted = _fit_pgmm(xi, situations, self)
        for key, value in fitted.items():
            setattr(self, key + "_", value)
        self.times_ = times
        self.n_features_in_ = d
        self.n_frames_in_ = frames.shape[-3]
        return self

    def predict(self, frames, *, times=None, return_cov=False):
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

        Returns
        -------
        y : ndarray of shape (n_queries, n_steps, n_features)
            Reproduced trajectories.
        cov : ndarray of shape (n_queries, n_steps, n_features, n_features)
            Covariances of the generated points; only when ``return_cov=True``.
        """
        check_is_fitted(self)
        times = self.times_ if times is None else check_times(times, np.size(times))
        frames = check_frames(
            frames,
            n_steps=times.shape[0],
            n_features=self.n_features_in_,
            n_frames=self.n_frames_in_,
        )
        Q, T = frames.shape[0], times.shape[0]
        K, D = self.covariances_.shape[:2]
        step = self.batch_size
        if step == "auto":  # GMR's largest temporaries hold about K * T * D * D per query
            step = max(1, _CHUNK_DOUBLES // (K * T * D * D))

        def run(start):
            centres = _centres(self.centers_coef_, self._omega(frames[start : start + step]))
            return G.gmr(
                np.log(self.weights_),
                centres,  # (Q, S, K, D)
                self.covariances_,
                times[None, :, None],
                return_cov=return_cov,
            )

        if Q <= step:
            mean, cov = run(0)
        else:
            mean, cov = reproduce_in_chunks(
                run, Q, step, self.n_jobs, (T, self.n_features_in_), return_cov
            )
        return (mean, cov) if return_cov else mean
