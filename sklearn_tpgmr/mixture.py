"""The task-parameterised Gaussian mixture model (TP-GMM), fitted by EM over frames.

The model holds ``K`` components shared across ``P`` frames: priors ``π_i`` and, per frame, a mean
``μ_i^(j)`` and covariance ``Σ_i^(j)`` over ``[t, local x]`` (Calinon 2016; PbDlib
``EM_tensorGMM.m``). The E-step is done in log space; the initialisation and stopping rule follow
PbDlib so that the same data and settings give PbDlib's parameters.
"""

import contextlib
import numbers
import warnings

import numpy as np
from scipy.special import logsumexp
from sklearn.base import BaseEstimator, DensityMixin, _fit_context
from sklearn.exceptions import ConvergenceWarning
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions

from . import _gaussian as G
from ._base import DemonstrationTagsMixin, check_fitted_input
from ._blas import single_thread_blas
from ._criteria import TPGMMCriteriaMixin
from ._design import QuadraticDesign
from ._docstrings import fill_doc
from ._em import MIN_ITER, normalize_log_prob, run_em
from ._em_init import _diagonal, _init_resp, _init_time
from ._local_data import local_data, regularization_scale, resolve_times
from ._params import CachedParamsMixin
from ._validation import (
    MAX_ABS_VALUE,
    Integers,
    check_demos,
    check_frames,
    check_n_components,
    warn_frame_units,
)

__all__ = ["TPGMM", "local_data"]

# A component whose effective number of points ``n_k`` falls below this is empty, and one whose
# correlation matrix (the covariance scaled to a unit diagonal, so that the test does not depend
# on the units of time and positions) has an eigenvalue below this, in some frame, has collapsed
# onto a point or a line: EM re-seeds both (see ``_reseed``).
_MIN_COUNT = 1.0
_SINGULAR_RTOL = 1e-12


# Above this many (point coordinates x components), EM runs with single-threaded BLAS, as
# scikit-learn's KMeans does: its products are cache-sized blocks, which a second BLAS thread
# barely speeds up, and which it slows down many times over when the other cores are busy.
_SINGLE_THREAD_ABOVE = 2**20


def _em_blas_threads(size):
    """Context for EM on ``size`` point coordinates times components (see above); one limit
    at a time, set and restored by one thread (:mod:`._blas`), so concurrent fits cannot leak it."""
    if size < _SINGLE_THREAD_ABOVE:
        return contextlib.nullcontext()
    return single_thread_blas()


def _estimate_log_prob(data, weights, means, covariances):
    """``log π_i + Σ_j log N(x^(j) | μ_i^(j), Σ_i^(j))`` of shape (N, K)."""
    design = QuadraticDesign(data)
    coef = _coefficients(design, weights, design.augment(means, covariances))
    return design.log_prob(coef).T


def _coefficients(design, weights, augmented, factor=None, half_log_det=None):
    """The E-step's coefficients on ``design`` (:meth:`QuadraticDesign.coefficients`).

    ``factor`` (the Cholesky factors of the augmented matrices and their inverses' transposes,
    :meth:`QuadraticDesign.factor`) and ``half_log_det`` (K,) (half the covariances'
    log-determinants summed over frames) when the caller has them, as the degeneracy check of
    :func:`_repair` does; otherwise they are computed here, which also tells a covariance that
    is not SPD.
    """
    if factor is None:
        try:
            factor = design.factor(augmented)
        except np.linalg.LinAlgError:
            E = design.shape[1] + 1
            G.cholesky(augmented[..., :E, :E])  # raises the error that names the problem
            raise
    if half_log_det is None:
        half_log_det = _half_log_det(factor[0].diagonal(0, -2, -1)[..., 1:])
    return design.coefficients(weights, factor, half_log_det)


def _clearly_regular(root, diag):
    """Whether every correlation matrix is far from singular, from the diagonals of the
    covariances' Cholesky factors ``root`` and of the covariances ``diag`` (both (K, P, D)).

    The correlation matrix C has trace D, so its largest eigenvalue is at most D and its
    smallest at least det(C) / D^(D-1); det(C) is the product of ``root² / diag`` (each in
    (0, 1]), cheaper than the eigenvalues. False says only that the bound does not clear the
    threshold. (The ufuncs' own reductions: the array methods add a Python call each.)
    """
    ratio = root * root
    ratio /= diag
    bound = _regular_bound(diag.shape[-1])
    return bool(np.minimum.reduce(np.multiply.reduce(ratio, axis=-1), axis=None) > bound)


def _regular_bound(D):
    """:func:`_clearly_regular`'s threshold on the determinant of a correlation matrix."""
    return _SINGULAR_RTOL * D ** (D - 1) * (1.0 + 1e-9)


def _clearly_healthy(weights, N, root, diag):
    """Whether no component is empty and every one clearly regular (:func:`_clearly_regular`):
    the smallest prior's count is enough (w -> w N is monotone)."""
    return float(np.minimum.reduce(weights)) * N >= _MIN_COUNT and _clearly_regular(root, diag)


def _checked(design, weights, N, extended, factor, root, diag):
    """EM's parameters after :meth:`QuadraticDesign.maximize` or ``factorize``: with the factors
    and half the summed log-determinants when :func:`_repair`'s fast verdict clears, else with
    None for both (then :func:`_repair` decides)."""
    if factor is not None and _clearly_healthy(weights, N, root, diag):
        return weights, extended, factor, _half_log_det(root)
    return weights, extended, None, None


def _compiled_params(design, weights, augmented, factor, half_log_det):
    """EM's parameters on the compiled path (:meth:`QuadraticDesign.iterate`): the priors, the
    augmented matrices and the E-step's coefficients, or None for those when ``factor`` is
    (the E-step then factorises, as the NumPy one)."""
    if factor is None:
        return weights, augmented, None
    return weights, augmented, _coefficients(design, weights, augmented, factor, half_log_det)


def _half_log_det(root):
    """Half the log-determinants summed over frames ``(K,)`` from Cholesky diagonals
    ``(K, P, D)`` (the E-step's term, without a doubling and halving)."""
    return np.add.reduce(np.log(root), axis=(1, 2))


def _degenerate(weights, covariances, N, factor=None):
    """Components that are empty (``n_k < 1``) or singular in some frame, the singular ones, and
    half the log-determinants of the covariances summed over frames when they were computed (the
    next E-step's, :func:`_coefficients`).

    ``factor``: the covariances' Cholesky factors when the caller has them (None: computed
    here, or the covariances are not positive definite).
    """
    L = factor
    if L is None:
        try:
            L = np.linalg.cholesky(covariances)
        except np.linalg.LinAlgError:
            pass
    diag = covariances.diagonal(0, -2, -1)  # (K, P, D)
    if L is not None:
        # Fast path, the same verdict; the eigenvalues only when the bound does not clear.
        root = L.diagonal(0, -2, -1)
        if _clearly_regular(root, diag):
            singular = np.zeros(weights.shape[0], dtype=bool)
            return weights * N < _MIN_COUNT, singular, _half_log_det(root)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = 1.0 / np.sqrt(diag)
        eig = np.linalg.eigvalsh(
            np.nan_to_num(covariances * scale[..., :, None] * scale[..., None, :], posinf=0.0)
        )[..., 0]
    singular = np.any(~(diag > 0).all(axis=-1) | ~(eig > _SINGULAR_RTOL), axis=1)
    return (weights * N < _MIN_COUNT) | singular, singular, None


def _reseed(design, data, weights, means, covariances, bad):
    """Move the degenerate components ``bad`` onto the points the other components explain worst.

    Each re-seeded component is centred, in every frame, on one of those points, with the
    prior-weighted average covariance of the healthy components and the prior ``1 / K``.
    """
    good = ~bad
    if not np.any(good):
        raise ValueError(
            "every component of the mixture collapsed (its covariance is singular in some frame): "
            "the local data are degenerate, e.g. a coordinate that never varies. Set reg_covar > 0 "
            "or use fewer components."
        )
    coef = _coefficients(design, weights[good], design.augment(means[good], covariances[good]))
    log_norm = normalize_log_prob(design.log_prob(coef), axis=0)[0]
    worst = np.argsort(log_norm, kind="stable")[: np.count_nonzero(bad)]
    weights, means, covariances = weights.copy(), means.copy(), covariances.copy()
    means[bad] = data[worst]
    covariances[bad] = np.average(covariances[good], axis=0, weights=weights[good])
    weights[bad] = 1.0 / weights.shape[0]
    return weights / weights.sum(), means, covariances


def _repair(design, data, weights, augmented, n_iter, reseeds, spent):
    """Re-seed the degenerate components, each at most once per fit.

    ``reseeds`` records ``(n_iter, count)`` and ``spent`` (K,) the components already re-seeded:
    re-seeding one again would only chase data that do not support it, so it is kept if
    ``reg_covar`` holds it positive definite, and is an error if its covariance is singular.
    Returns the parameters (priors and augmented matrices, or their extended matrices,
    :meth:`QuadraticDesign.extended`) with, when computed, the Cholesky factors of the
    augmented matrices with their inverses (:meth:`QuadraticDesign.factor`) and half the
    covariances' summed log-determinants (the next E-step's).
    """
    # One factorisation for the check and the E-step: the lower block of the augmented
    # matrices' factor is the covariances' own.
    try:
        factor = design.factor(augmented)
    except np.linalg.LinAlgError:
        factor = None
    N = data.shape[0]
    if factor is not None:  # the usual case: _degenerate's fast path on the diagonals alone
        E = design.shape[1] + 1
        root = factor[0].diagonal(0, -2, -1)[..., 1:]
        centred = augmented[..., 0, 1:E]
        diag = augmented.diagonal(0, -2, -1)[..., 1:E] - centred * centred
        if _clearly_healthy(weights, N, root, diag):
            return weights, augmented, factor, _half_log_det(root)
    means, covariances = design.parameters(augmented)
    bad, singular, half_log_det = _degenerate(
        weights, covariances, N, None if factor is None else factor[0][..., 1:, 1:]
    )
    if not bad.any():
        return weights, augmented, factor, half_log_det
    again = np.flatnonzero(bad & spent & singular)
    if again.size:
        raise ValueError(
            f"component(s) {again.tolist()} of the mixture collapsed again after being re-seeded "
            "(a singular covariance): the data support fewer components. Use fewer components "
            "or reg_covar > 0."
        )
    fresh = bad & ~spent
    if not np.any(fresh):
        return weights, augmented, factor, half_log_det
    spent |= fresh
    reseeds.append((n_iter, int(np.count_nonzero(fresh))))
    weights, means, covariances = _reseed(design, data, weights, means, covariances, fresh)
    return weights, design.augment(means, covariances), None, None


def fit_tpgmm(
    data,
    *,
    n_components,
    init_params,
    reg_covar,
    tol,
    max_iter,
    random_state,
    verbose=0,
    name="EM",
    reg_covar_init=None,
):
    """EM for a TP-GMM on local data ``(N, P, D)``; returns a dict of fitted arrays.

    ``reg_covar`` (EM) and ``reg_covar_init`` (the initial covariances; None: ``reg_covar``)
    are floats, or per frame and dimension ``(P, D)`` (see :func:`regularization_scale`). A
    component that empties or collapses is re-seeded (once) at the points the model explains
    worst, with a :class:`~sklearn.exceptions.ConvergenceWarning`; one left with fewer than
    ``D + 1`` points' worth of data is kept, regularised, with a warning. ``name`` is what the
    ``verbose`` printout and the warnings call the loop.
    """
    N, P, D = data.shape
    check_n_components(n_components, N)
    rng = check_random_state(random_state)
    with _em_blas_threads(data.size * n_components):
        init_reg = reg_covar if reg_covar_init is None else reg_covar_init
        design = QuadraticDesign(data)
        if init_params == "time":
            weights, means, covariances = _init_time(data, n_components, init_reg, design)
        else:
            resp = _init_resp(data, n_components, init_params, rng)
            counts, means, covariances = design.moments(design.sums(resp.T))
            covariances += _diagonal(init_reg, D)
            weights = counts / N

        reseeds = []  # (iteration, number of components re-seeded after its M-step); 0 = init
        spent = np.zeros(n_components, dtype=bool)
        # EM holds each component's augmented second-moment matrices (QuadraticDesign) and
        # carries their Cholesky factors from the degeneracy check to the next E-step: one
        # factorisation per iteration, in the M-step (and one of the initial matrices).
        reg = design.regularizer(reg_covar)

        compiled = design.compiled(n_components)
        if compiled:  # both steps and the next E-step's coefficients in one compiled call
            bound, m_step = _regular_bound(D), None

            def e_step(params):
                weights, augmented, coef = params
                if coef is None:  # after a repair that did not factorise (the NumPy E-step's)
                    coef = _coefficients(design, weights, augmented)
                log_norm, *params = design.iterate(coef, reg, _MIN_COUNT, bound)
                return log_norm, tuple(params)

        else:

            def e_step(params):
                # The log-likelihoods and the M-step's sums (the "responsibilities" run_em
                # passes on).
                return design.expectations(_coefficients(design, *params))

            def m_step(sums):
                # The M-step with its factorisation and _repair's fast verdict, in the design's
                # buffers: when it clears, repair has nothing to do.
                counts, *factorized = design.maximize(sums, reg)
                return _checked(design, counts / N, N, *factorized)

        def repair(params, n_iter):
            if params[-1] is None:  # the M-step's verdict did not clear: _repair decides
                count = len(reseeds)
                params = _repair(design, data, *params[:2], n_iter, reseeds, spent)
                params = _compiled_params(design, *params) if compiled else params
                return params, len(reseeds) > count
            return params, False

        # NumPy's Cholesky (QuadraticDesign.maximize, factorize) tells a failure by the flag.
        with np.errstate(invalid="raise"):
            params = _checked(
                design, weights, N, *design.factorize(design.augment(means, covariances))
            )
            if params[3] is None:
                params = _repair(design, data, *params[:2], 0, reseeds, spent)
            if compiled:
                params = _compiled_params(design, *params)
            (weights, augmented, *_), diagnostics = run_em(
                params,
                e_step,
                m_step,
                tol=tol,
                max_iter=max_iter,
                repair=repair,
                verbose=verbose,
                name=name,
                stacklevel=5,  # fit_tpgmm <- _fit_mixture <- fit <- _fit_context <- caller
            )
        means, covariances = design.parameters(augmented)
    if reseeds:
        warnings.warn(
            f"EM re-seeded {sum(n for _, n in reseeds)} component(s) that emptied (less than "
            f"{_MIN_COUNT:g} point's worth of data) or collapsed (a singular covariance), after "
            f"iteration(s) {[i for i, _ in reseeds][:10]} (0 = the initialisation): the data may "
            "support fewer components. Use fewer components or a larger reg_covar.",
            ConvergenceWarning,
            stacklevel=5,
        )
    thin = np.flatnonzero(weights * N < D + 1)
    if thin.size:
        warnings.warn(
            f"component(s) {thin.tolist()} of the mixture hold only "
            f"{np.round(weights[thin] * N, 2).tolist()} points' worth of data, fewer than the "
            f"{D + 1} a full covariance over [t, x] needs: their covariances rest on reg_covar. "
            "Use fewer components.",
            ConvergenceWarning,
            stacklevel=5,
        )
    return {"weights": weights, "means": means, "covariances": covariances, **diagnostics}


class TPGMMFitMixin(CachedParamsMixin):
    """EM on demonstrations with the estimator's own TP-GMM parameters, for every estimator
    built on a TP-GMM (:class:`TPGMM`, :class:`~sklearn_tpgmr.TPGMR`,
    :class:`~sklearn_tpgmr.AlphaTPGMR`).

    The estimator has :class:`TPGMM`'s parameters (``n_components``, ``times``,
    ``init_params``, ``reg_covar``, ``reg_covar_init``, ``reg_covar_scale``, ``tol``,
    ``max_iter``, ``random_state``, ``verbose``); scikit-learn's parameter metadata is held
    per class (:class:`~sklearn_tpgmr._params.CachedParamsMixin`).
    """

    def _fit_mixture(self, X, frames):
        """Validate the frames, run EM on validated demonstrations ``X``, set the fitted mixture.

        Sets ``times_``, ``reg_covar_``, the mixture (``weights_``, ``means_``,
        ``covariances_``), the EM diagnostics (``converged_``, ``n_iter_``, ``lower_bound_``,
        ``lower_bounds_``), ``n_features_in_`` and ``n_frames_in_``; returns the validated
        frames and the local data EM ran on (:func:`local_data`, ``(n_demos * n_steps,
        n_frames, n_features + 1)``).
        """
        n_demos, n_steps, d = X.shape
        if getattr(self, "orientation", None) is not None:
            from ._pose_model import fit_pose_mixture  # a pose model (its module imports this)

            self.times_ = resolve_times(self.times, n_steps)
            return fit_pose_mixture(self, X, frames, self.times_, _em_blas_threads)
        frames = check_frames(frames, n_demos=n_demos, n_steps=n_steps, n_features=d)
        warn_frame_units(X, frames)
        times = resolve_times(self.times, n_steps)
        data = local_data(X, frames, times)
        scale = regularization_scale(data, self.reg_covar_scale)
        reg_covar = self.reg_covar * scale
        init = self.reg_covar if self.reg_covar_init is None else self.reg_covar_init
        fitted = fit_tpgmm(
            data,
            n_components=self.n_components,
            init_params=self.init_params,
            reg_covar=reg_covar,
            tol=self.tol,
            max_iter=self.max_iter,
            random_state=self.random_state,
            verbose=self.verbose,
            reg_covar_init=init * scale,
        )
        self.times_ = times
        self.reg_covar_ = reg_covar
        self.weights_ = fitted["weights"]
        self.means_ = fitted["means"]
        self.covariances_ = fitted["covariances"]
        self.converged_ = fitted["converged"]
        self.n_iter_ = fitted["n_iter"]
        self.lower_bound_ = fitted["lower_bound"]
        self.lower_bounds_ = fitted["lower_bounds"]
        self.n_features_in_ = d
        self.n_frames_in_ = frames.shape[-3]
        return frames, data


@fill_doc
class TPGMM(TPGMMCriteriaMixin, TPGMMFitMixin, DemonstrationTagsMixin, DensityMixin, BaseEstimator):
    """Task-parameterised Gaussian mixture model fitted by EM over frames.

    Each component has one prior and, in every frame, a Gaussian over ``[t, local x]``. The
    responsibilities multiply the frames' densities (summed in log space).

    Parameters
    ----------
    {n_components}
    {times}
    init_params : {"time", "kmeans", "random"}, default="time"
        ``"time"``: K equal time bins (PbDlib's ``init_tensorGMM_timeBased``); ``"kmeans"``:
        k-means on the stacked local data; ``"random"``: random responsibilities.
    reg_covar : float, default=1e-4
        Added to every covariance diagonal; see ``reg_covar_scale`` for its units.
    {reg_covar_init}
    reg_covar_scale : {"absolute", "relative"}, default="absolute"
        ``"absolute"``: ``reg_covar`` is in the units of the local data ``[t, local x]`` and
        added as is (PbDlib's convention). The model then depends on the units: positions in
        millimetres instead of metres (frames' origins with them) see a regulariser a million
        times smaller relative to their spread. ``"relative"``: ``reg_covar`` is a fraction of
        the data's variance (of the time stamps for time and, per frame, the mean variance of
        the local coordinates), so that a change of units of the positions or of the times
        scales the fitted model and its outputs exactly with it. The regulariser used is
        ``reg_covar_``.
    {tol}
    {max_iter}
    {random_state}
    verbose : int, default=0
        Print the log-likelihood at every iteration when positive.
    orientation : int, array-like of 4 int or None, default=None
        The columns of ``X`` that hold a unit quaternion ``(x, y, z, w)`` (the first of four
        consecutive columns, or their indices) for a pose model on ``R × R^e × S^3``: E-step in
        the tangent space at each component's mean, Gauss–Newton means, covariances in the
        tangent space (see :class:`~sklearn_tpgmr.TPGMR` and the user guide's "Poses" page).
        ``None``: the Euclidean model.

    Attributes
    ----------
    weights_ : ndarray of shape (n_components,)
        Component priors.
    means_ : ndarray of shape (n_components, n_frames, n_features + 1)
        Per-frame means over ``[t, local x]`` (a pose model: the local mean orientation's
        quaternion in the ``orientation`` columns).
    covariances_ : ndarray of shape (n_components, n_frames, n_features + 1, n_features + 1)
        Per-frame covariances over ``[t, local x]``; a pose model's are ``(..., n_features,
        n_features)``, over the tangent space at the mean (the quaternion's four columns
        replaced by its three body-frame rotation-vector coordinates, radians).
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
        The regulariser added to the diagonal of the covariances in each frame, over
        ``[t, local x]``: ``reg_covar`` times the factors of ``reg_covar_scale``.

    See Also
    --------
    TPGMR : regression on this model.

    Notes
    -----
    A component that empties (less than one point's worth of responsibility) or collapses (a
    singular covariance, possible with ``reg_covar=0``) during EM is re-seeded, once, on the
    points the other components explain worst, with a
    :class:`~sklearn.exceptions.ConvergenceWarning`. One that degenerates again, or is left
    with fewer than ``n_features + 2`` points' worth of data (too few for a full covariance over
    ``[t, x]``), is kept, its covariance held positive definite by ``reg_covar``, also with a
    warning; with ``reg_covar=0`` a second collapse is a ``ValueError``. Neither happens on data
    that support the number of components, where EM is PbDlib's.

    References
    ----------
    S. Calinon, "A tutorial on task-parameterized movement learning and retrieval",
    Intelligent Service Robotics, 2016.

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMM
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> data = make_reaching(random_state=0)
    >>> gmm = TPGMM(n_components=3).fit(data.X, data.frames)
    >>> gmm.means_.shape
    (3, 2, 3)
    """

    _parameter_constraints: dict = {
        "n_components": [Integers(1)],
        "times": ["array-like", None],
        "init_params": [StrOptions({"time", "kmeans", "random"})],
        "reg_covar": [Interval(numbers.Real, 0.0, MAX_ABS_VALUE, closed="both")],
        "reg_covar_init": [Interval(numbers.Real, 0.0, MAX_ABS_VALUE, closed="both"), None],
        "reg_covar_scale": [StrOptions({"absolute", "relative"})],
        "tol": [Interval(numbers.Real, 0.0, None, closed="left")],
        "max_iter": [Integers(MIN_ITER + 1)],
        "random_state": ["random_state"],
        "verbose": ["verbose"],
        "orientation": [None, Interval(numbers.Integral, 0, None, closed="left"), "array-like"],
    }

    def __init__(
        self,
        n_components=3,
        *,
        times=None,
        init_params="time",
        reg_covar=1e-4,
        reg_covar_init=None,
        reg_covar_scale="absolute",
        tol=1e-5,
        max_iter=100,
        random_state=None,
        verbose=0,
        orientation=None,
    ):
        self.n_components = n_components
        self.times = times
        self.init_params = init_params
        self.reg_covar = reg_covar
        self.reg_covar_init = reg_covar_init
        self.reg_covar_scale = reg_covar_scale
        self.tol = tol
        self.max_iter = max_iter
        self.random_state = random_state
        self.verbose = verbose
        self.orientation = orientation

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, frames):
        """Fit the mixture to demonstrations seen from their frames.

        Parameters
        ----------
        X : array-like of shape (n_demos, n_steps, n_features)
            Demonstrations (spatial state only; time comes from ``times``).
        frames : array-like of shape (n_demos, n_frames, n_features + 1, n_features + 1)
            Homogeneous task frames, or ``(n_demos, n_steps, n_frames, ...)`` when they move.

        Returns
        -------
        self : TPGMM
        """
        self._fit_mixture(check_demos(X), frames)
        return self

    def score_samples(self, X, frames):
        """Log-likelihood of every step of every demonstration, ``(n_demos, n_steps)``."""
        X, frames = check_fitted_input(self, X, frames)
        if self.orientation is not None:
            from ._pose_model import pose_score_samples

            return pose_score_samples(self, X, frames, self.times_)
        data = local_data(X, frames, self.times_)
        log_prob = _estimate_log_prob(data, self.weights_, self.means_, self.covariances_)
        return logsumexp(log_prob, axis=1).reshape(X.shape[:2])

    def score(self, X, frames):
        """Average log-likelihood per point."""
        return float(np.mean(self.score_samples(X, frames)))
