"""Task-parameterised Gaussian mixture regression: fit on demonstrations, reproduce for new frames.

Two fusion orders are offered (see the user guide):

- ``"product"`` (paper eq. 3, Calinon's tutorial): for each component, the product over frames of
  the components moved by the new frames, in the joint ``(t, x)`` space; then GMR on time.
- ``"gmr"`` (PbDlib's ``demo_TPGMR01.m``, the authors' code): GMR on time inside each frame, each
  step's Gaussian moved by its frame, then the product over frames.

Both accept per-step frame weights, applied by scaling precisions (paper eq. 5).
"""

import numbers

import numpy as np
from sklearn.base import BaseEstimator, _fit_context
from sklearn.exceptions import NotFittedError
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ._base import TrajectoryRegressorMixin
from ._criteria import TPGMMCriteriaMixin
from ._docstrings import fill_doc
from ._gamma_search import tune_gamma
from ._pose_model import pose_relevance_covariances
from ._reproduction import ReproductionMixin
from ._sampling import TrajectorySamplingMixin
from ._validation import (
    N_JOBS,
    Integers,
    check_demos,
    check_frame_weights,
    check_gamma_range,
    check_relevance_covariances,
    check_times,
)
from .mixture import TPGMM, TPGMMFitMixin, regularization_scale
from .relevance import (
    frame_relevance_weights,
    log_relevance,
    relevance_covariances,
)

__all__ = ["TPGMR", "AlphaTPGMR"]


@fill_doc
class TPGMR(
    TPGMMCriteriaMixin,
    TrajectorySamplingMixin,
    TPGMMFitMixin,
    ReproductionMixin,
    TrajectoryRegressorMixin,
    BaseEstimator,
):
    """Task-parameterised Gaussian mixture regression (TP-GMR).

    Learns a TP-GMM from demonstrations seen in their task frames and reproduces trajectories for
    new frames by moving the local models with the frames, fusing them by a product of Gaussians
    and conditioning on time.

    Parameters
    ----------
    {n_components}
    {times}
    fusion : {"product", "gmr"}, default="product"
        Order of the reproduction: ``"product"`` fuses the frames' components then regresses on
        time (paper eq. 3); ``"gmr"`` regresses in each frame then fuses (PbDlib's demo).
    init_params : {"time", "kmeans", "random"}, default="time"
        EM initialisation (see :class:`TPGMM`).
    reg_covar : float, default=1e-4
        Added to every covariance diagonal in EM and, with ``fusion="gmr"``, to each frame's GMR
        output covariance before the product; see ``reg_covar_scale`` for its units.
    {reg_covar_init}
    reg_covar_scale : {"absolute", "relative"}, default="absolute"
        ``"absolute"``: ``reg_covar`` is in the units of the local data ``[t, local x]``
        (PbDlib's convention), so the reproductions depend on the units: scaling the positions
        and the frames' origins by ``s`` scales the reproductions by ``s`` only up to the
        regulariser's effect, which grows as ``s`` shrinks. ``"relative"``: ``reg_covar`` is a
        fraction of the data's variance (see :class:`TPGMM`), and the reproductions scale
        exactly with the positions (and do not change when the times are rescaled).
    {tol}
    {max_iter}
    {random_state}
    verbose : int, default=0
        EM progress messages when positive.
    {batch_size}
    {n_jobs}
    orientation : int, array-like of 4 int or None, default=None
        The columns of ``X`` that hold a unit quaternion ``(x, y, z, w)``: the first of four
        consecutive columns, or their indices. ``None`` is the Euclidean model. Set, this is a
        pose model on ``R × R^e × S^3`` (see the user guide's "Poses" page): the other columns
        are Euclidean, the first three of them the position; frames stay
        ``(n_features + 1)``-square, with the quaternion rows and columns of the identity, and
        the rotation of a frame (the polar factor of its position block) turns orientations,
        ``q^(j) = q_j⁻¹ ⊗ q``; any scale in ``A`` acts on positions only.

    Attributes
    ----------
    weights_ : ndarray of shape (n_components,)
        Component priors.
    means_ : ndarray of shape (n_components, n_frames, n_features + 1)
        Per-frame component means over ``[t, local x]`` (a pose model: the local mean
        orientation's quaternion in the ``orientation`` columns).
    covariances_ : ndarray of shape (n_components, n_frames, n_features + 1, n_features + 1)
        Per-frame component covariances over ``[t, local x]``; a pose model's are
        ``(..., n_features, n_features)``, over the tangent space at the mean, the quaternion's
        four columns replaced by its three rotation-vector coordinates (body frame, radians).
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
        "batch_size": [Integers(1), StrOptions({"auto"})],
        "n_jobs": N_JOBS,
    }

    def __init__(
        self,
        n_components=3,
        *,
        times=None,
        fusion="product",
        init_params="time",
        reg_covar=1e-4,
        reg_covar_init=None,
        reg_covar_scale="absolute",
        tol=1e-5,
        max_iter=100,
        random_state=None,
        verbose=0,
        batch_size="auto",
        n_jobs=None,
        orientation=None,
    ):
        self.n_components = n_components
        self.times = times
        self.fusion = fusion
        self.init_params = init_params
        self.reg_covar = reg_covar
        self.reg_covar_init = reg_covar_init
        self.reg_covar_scale = reg_covar_scale
        self.tol = tol
        self.max_iter = max_iter
        self.random_state = random_state
        self.verbose = verbose
        self.batch_size = batch_size
        self.n_jobs = n_jobs
        self.orientation = orientation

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
        # C order, so that the sums (and the γ search's path through a flat cost) are the same
        # whatever the order of the input arrays; subclasses (masked arrays) go to the checks.
        X = np.ascontiguousarray(check_demos(X))
        if type(frames) is np.ndarray:
            frames = np.ascontiguousarray(frames)
        self._check_fit_data(X)
        frames, data = self._fit_mixture(X, frames)
        self._fitted_fusion_ = self.fusion  # the state below is this order's
        self._reproduction_ = self._kernel().prepare(
            self.weights_, self.means_, self.covariances_, self.reg_covar_, self.times_
        )
        self._fit_extra(X, frames, data)
        return self

    def _check_fit_data(self, X):
        """Hook for subclasses: checks of their parameters against the validated ``X``, before
        any work."""

    def _fit_extra(self, X, frames, data):
        """Hook for subclasses: more fitting after the mixture (frame relevance, γ)."""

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
            al. 2018). Only their ratios count: each step's weights are scaled to sum to the
            number of frames P, as αTP-GMR's ``P · α``, in both fusion orders; so ones (or any
            constant) give the plain product, ``(1, 0)`` the first frame alone (at P times its
            precision), and an AlphaTPGMR's ``frame_weights_`` its own output. ``None`` uses the
            estimator's own weights (uniform for TPGMR).

        Returns
        -------
        y : ndarray of shape (n_queries, n_steps, n_features)
            Reproduced trajectories.
        cov : ndarray of shape (n_queries, n_steps, n_features, n_features)
            Covariances of the generated points; only when ``return_cov=True``. A pose model's
            are ``(..., n_features - 1, n_features - 1)``, in the tangent space at the predicted
            pose (body-frame rotation vectors in place of the quaternion columns).
        """
        if not hasattr(self, "_reproduction_"):
            check_is_fitted(self, "_reproduction_")  # raises NotFittedError
        if self.fusion != getattr(self, "_fitted_fusion_", self.fusion):
            raise NotFittedError(
                f"This {type(self).__name__} was fitted with fusion={self._fitted_fusion_!r}, and "
                f"fusion={self.fusion!r} was set afterwards; call fit again (or set it back)."
            )
        times = self.times_ if times is None else check_times(times, np.size(times))
        frames, inverse = self._check_query_frames(frames, times.shape[0])
        if frame_weights is None:
            weights = self._step_weights(times)
        else:
            weights = check_frame_weights(frame_weights, self.n_frames_in_, times.shape[0])
        mean, cov = self._reproduce(frames, times, weights, return_cov, inverse)
        return (mean, cov) if return_cov else mean


@fill_doc
class AlphaTPGMR(TPGMR):
    r"""Relevance-weighted TP-GMR (αTP-GMR; Sena, Michael and Howard, IROS 2019).

    TP-GMR whose frames are weighted, at every step, by how consistently the demonstrations
    behave in them: a Gaussian of covariance :math:`\tilde\Sigma_n^{(j)}` is fitted to the
    demonstrations' local coordinates at each step :math:`n` and frame :math:`j` (eq. 6), and the
    weights (eq. 7)

    .. math::

        \alpha_{n,j} = \frac{m(\tilde\Sigma_n^{(j)})^{\gamma}}
                             {\sum_{k=1}^{P} m(\tilde\Sigma_n^{(k)})^{\gamma}}

    scale the frames' precisions in the product of the moved Gaussians (eq. 5):

    .. math::

        \hat\Sigma_n^{-1} = \sum_{j=1}^{P} P \alpha_{n,j} \Sigma_{n,j}^{-1}, \qquad
        \hat\mu_n = \hat\Sigma_n \sum_{j=1}^{P} P \alpha_{n,j} \Sigma_{n,j}^{-1} \mu_{n,j}.

    γ is a hyper-parameter: set it, tune it with
    :class:`~sklearn.model_selection.GridSearchCV` or
    :class:`~sklearn_tpgmr.model_selection.GoldenSectionSearchCV`, or let ``gamma="auto"``
    minimise the reproduction cost of eq. (8)-(10) on the training demonstrations: a coarse
    grid over the scales of γ, then the paper's bounded golden-section search around the best
    grid point (``gamma_grid=0``: the paper's search alone, which assumes a single minimum).

    The weights (which sum to 1 over the ``P`` frames) enter the product as precision scales
    ``P · α``, so that uniform relevance (``γ = 0``) is exactly TP-GMR in both fusion orders.

    Parameters
    ----------
    {n_components}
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
    gamma_grid : int, default=25
        Points of the coarse grid of ``gamma="auto"``
        (:func:`~sklearn_tpgmr.relevance.gamma_grid_points`: both bounds, 0, and ``|γ|``
        log-spaced from ``1e-3`` to the bounds), evaluated in batches; the bounded search then
        refines γ between the best point's neighbours, and γ is the best value evaluated, so
        its cost is never above that of γ = 0 (plain TP-GMR) when 0 lies within the bounds.
        ``0``: the paper's bounded search over the whole interval alone (MATLAB's ``fminbnd``,
        the authors' code), which finds one local minimum of a cost that often has several.
    gamma_cost : {"training", "leave-one-out"}, default="training"
        What ``gamma="auto"`` minimises. ``"training"``: the paper's cost, the training
        demonstrations reproduced by the model fitted on all of them. ``"leave-one-out"``: the
        same cost, each demonstration reproduced by the model (mixture and relevance) fitted
        without it: an error on demonstrations the model has not seen, for one more fit per
        demonstration (it needs at least 3).
    xatol : float, default=1e-4
        Absolute tolerance on γ of the golden-section search (MATLAB ``fminbnd``'s default).
    {times}
    fusion : {"product", "gmr"}, default="product"
        Order of the reproduction (see :class:`TPGMR`).
    init_params : {"time", "kmeans", "random"}, default="time"
        EM initialisation.
    reg_covar : float, default=1e-4
        EM covariance regularisation (see :class:`TPGMR`).
    {reg_covar_init}
    reg_covar_scale : {"absolute", "relative"}, default="absolute"
        Units of ``reg_covar`` and ``relevance_reg``: as given, or fractions of the data's
        variance (see :class:`TPGMR`).
    {tol}
    {max_iter}
    {random_state}
    verbose : int, default=0
        Progress messages when positive.
    {batch_size}
    {n_jobs}
    orientation : int, array-like of 4 int or None, default=None
        The quaternion columns of ``X`` for a pose model (see :class:`TPGMR`); the frame
        relevance is then computed in the tangent space at each step's mean local pose and the
        γ cost on the tangent-space error. ``None``: the Euclidean model.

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
        Per-step covariances of the demonstrations in each frame (eq. 6); a pose model's are
        ``(..., n_features - 1, n_features - 1)``, in the tangent space at the step's mean local
        pose.
    gamma_ : float
        The γ used (``gamma``, or the tuned value).
    frame_weights_ : ndarray of shape (n_frames, n_steps)
        α over the training time stamps (each column sums to 1).
    gamma_search_ : dict
        Only when ``gamma="auto"``: ``{"gamma": ndarray, "cost": ndarray}``, every γ the search
        evaluated and its cost, in order (the grid first, then the refinement).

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
        "smoothing_window": [Integers(1)],
        "cost_weighting": [StrOptions({"covariance", "precision", "none"})],
        "normalize_cost": ["boolean"],
        "gamma_grid": [Interval(numbers.Integral, 0, None, closed="left")],
        "gamma_cost": [StrOptions({"training", "leave-one-out"})],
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
        gamma_grid=25,
        gamma_cost="training",
        xatol=1e-4,
        times=None,
        fusion="product",
        init_params="time",
        reg_covar=1e-4,
        reg_covar_init=None,
        reg_covar_scale="absolute",
        tol=1e-5,
        max_iter=100,
        random_state=None,
        verbose=0,
        batch_size="auto",
        n_jobs=None,
        orientation=None,
    ):
        super().__init__(
            n_components,
            times=times,
            fusion=fusion,
            init_params=init_params,
            reg_covar=reg_covar,
            reg_covar_init=reg_covar_init,
            reg_covar_scale=reg_covar_scale,
            tol=tol,
            max_iter=max_iter,
            random_state=random_state,
            verbose=verbose,
            batch_size=batch_size,
            n_jobs=n_jobs,
            orientation=orientation,
        )
        self.gamma = gamma
        self.gamma_bounds = gamma_bounds
        self.relevance = relevance
        self.relevance_reg = relevance_reg
        self.smoothing_window = smoothing_window
        self.cost_weighting = cost_weighting
        self.normalize_cost = normalize_cost
        self.gamma_grid = gamma_grid
        self.gamma_cost = gamma_cost
        self.xatol = xatol

    def _check_fit_data(self, X):
        if self.smoothing_window % 2 != 1:
            raise ValueError(
                f"smoothing_window must be an odd int (1 = off); found {self.smoothing_window}."
            )
        if self.smoothing_window > X.shape[1]:
            raise ValueError(
                f"smoothing_window={self.smoothing_window} is longer than the demonstrations "
                f"({X.shape[1]} steps)."
            )
        try:
            bounds = np.asarray(self.gamma_bounds, dtype=float)
        except (TypeError, ValueError):
            bounds = np.full(1, np.nan)  # reported below, with the parameter's name
        if bounds.shape != (2,) or not np.all(np.isfinite(bounds)) or not bounds[0] < bounds[1]:
            raise ValueError(
                f"gamma_bounds must be two finite floats (low, high) with low < high; found "
                f"{self.gamma_bounds!r}."
            )
        if 0 < self.gamma_grid < 3:
            raise ValueError(
                "gamma_grid must be 0 (the paper's bounded search alone) or at least 3 (the "
                f"bounds and a point between); found {self.gamma_grid}."
            )
        if self.gamma == "auto" and self.gamma_cost == "leave-one-out" and X.shape[0] < 3:
            raise ValueError(
                "gamma_cost='leave-one-out' fits the model without each demonstration in turn, "
                f"which needs at least 3 demonstrations; found {X.shape[0]}."
            )
        if X.shape[0] < 2:
            raise ValueError(
                "AlphaTPGMR needs at least 2 demonstrations to estimate frame relevance (a "
                f"Gaussian per step and frame); found {X.shape[0]}."
            )

    def _fit_extra(self, X, frames, data):
        """The frame relevance (eq. 6) and, with ``gamma="auto"``, γ."""
        if self.orientation is not None:
            self.relevance_covariances_ = pose_relevance_covariances(
                self, X, data, self.relevance_reg
            )
        else:
            n, T = X.shape[:2]
            local = data.reshape(n, T, self.n_frames_in_, -1)[..., 1:]
            scale = regularization_scale(data, self.reg_covar_scale)[:, 1, None, None, None]
            self.relevance_covariances_ = relevance_covariances(local, self.relevance_reg * scale)
        check_relevance_covariances(self.relevance_covariances_)
        self._log_relevance_ = log_relevance(self.relevance_covariances_, self.relevance)
        auto = isinstance(self.gamma, str)
        check_gamma_range(
            self.gamma_bounds if auto else self.gamma,
            self._log_relevance_,
            "gamma_bounds" if auto else "gamma",
        )
        if self.gamma == "auto":
            self.gamma_, self.gamma_search_ = tune_gamma(self, X, frames)
        else:
            self.gamma_ = float(self.gamma)
        self.frame_weights_ = frame_relevance_weights(
            self._log_relevance_, self.gamma_, self.smoothing_window
        )

    def _step_weights(self, times):
        """``P · α`` per step, ``(n_steps, n_frames)``, interpolated at other time stamps."""
        alpha = self.frame_weights_
        if times is not self.times_:
            alpha = np.stack([np.interp(times, self.times_, a) for a in alpha])
            alpha = alpha / alpha.sum(axis=0, keepdims=True)
        return self.n_frames_in_ * alpha.T
