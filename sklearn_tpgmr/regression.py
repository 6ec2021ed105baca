"""Task-parameterised Gaussian mixture regression: fit on demonstrations, reproduce for new frames.

Two fusion orders are offered (see the user guide):

- ``"product"`` (paper eq. 3, Calinon's tutorial): for each component, the product over frames of
  the components moved by the new frames, in the joint ``(t, x)`` space; then GMR on time.
- ``"gmr"`` (PbDlib's ``demo_TPGMR01.m``, the authors' code): GMR on time inside each frame, each
  step's Gaussian moved by its frame, then the product over frames.

Both accept per-step frame weights, applied by scaling precisions (paper eq. 5).
"""

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, _fit_context
from sklearn.utils._param_validation import StrOptions
from sklearn.utils.validation import check_is_fitted

from . import _gaussian as G
from ._validation import check_demos, check_frame_weights, check_frames, check_times
from .frames import split
from .metrics import trajectory_rmse
from .mixture import TPGMM, fit_on_demos

__all__ = ["TPGMR"]


def _with_time(frames):
    """Time-augmented ``A^{-1}`` and ``b`` (time block 1 and 0, paper eq. 11-12)."""
    A, b = split(frames)
    d = A.shape[-1]
    A_inv = np.zeros(A.shape[:-2] + (d + 1, d + 1))
    A_inv[..., 0, 0] = 1.0
    A_inv[..., 1:, 1:] = np.linalg.inv(A)
    b_full = np.concatenate([np.zeros(b.shape[:-1] + (1,)), b], axis=-1)
    return A_inv, b_full


def _move_precisions(A_inv, b, precisions, means):
    """Precision and information vector of ``N(A μ + b, A Σ A^T)`` from those of ``N(μ, Σ)``.

    ``Λ' = A^{-T} Λ A^{-1}`` and ``Λ'(A μ + b) = A^{-T}(Λ μ + Λ A^{-1} b)``; inputs broadcast.
    """
    A_inv_T = np.swapaxes(A_inv, -1, -2)
    lam = A_inv_T @ precisions @ A_inv
    local_b = np.einsum("...ij,...j->...i", A_inv, b)
    eta = np.einsum(
        "...ij,...j->...i", A_inv_T, np.einsum("...ij,...j->...i", precisions, means + local_b)
    )
    return G.symmetrize(lam), eta


def _fuse(lam, eta, weights):
    """Weighted sum over the frame axis (-3 of ``lam``), then the Gaussian it defines."""
    if weights is not None:
        lam = lam * weights[..., None, None]
        eta = eta * weights[..., None]
    cov = G.inv_spd(G.symmetrize(lam.sum(axis=-3)), "product precision")
    mean = np.einsum("...ij,...j->...i", cov, eta.sum(axis=-2))
    return mean, cov


class TPGMR(RegressorMixin, BaseEstimator):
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
        output covariance before the product. Absolute, in the units of the local data.
    tol : float, default=1e-5
        EM convergence threshold on the average log-likelihood.
    max_iter : int, default=100
        Most EM iterations.
    random_state : int, RandomState instance or None, default=None
        Seeds ``"kmeans"`` and ``"random"`` initialisation.
    verbose : int, default=0
        EM progress messages when positive.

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
    lower_bounds_ : ndarray of shape (n_iter_,)
        Average log-likelihood of every E-step.
    n_features_in_ : int
        Spatial features ``d`` of the demonstrations.
    n_frames_in_ : int
        Frames ``P`` per demonstration.
    times_ : ndarray of shape (n_steps,)
        Time stamps used for fitting and, by default, for prediction.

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
    }

    def __init__(
        self,
        n_components=3,
        *,
        times=None,
        fusion="product",
        init_params="time",
        reg_covar=1e-4,
        tol=1e-5,
        max_iter=100,
        random_state=None,
        verbose=0,
    ):
        self.n_components = n_components
        self.times = times
        self.fusion = fusion
        self.init_params = init_params
        self.reg_covar = reg_covar
        self.tol = tol
        self.max_iter = max_iter
        self.random_state = random_state
        self.verbose = verbose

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
        self._precisions_ = G.inv_spd(self.covariances_)
        self._log_weights_ = np.log(self.weights_)
        if self.fusion == "gmr":
            self._frame_gmr_ = self._frame_gmr(self.times_)

    def _frame_gmr(self, times):
        """GMR on time inside each frame: local means ``(P, T, d)`` and precisions."""
        means = np.swapaxes(self.means_, 0, 1)[:, None]  # (P, 1, K, D)
        covs = np.swapaxes(self.covariances_, 0, 1)[:, None]
        mean, cov = G.gmr(self._log_weights_, means, covs, times[None, :, None])
        cov = cov + self.reg_covar * np.eye(cov.shape[-1])
        precision = G.inv_spd(cov, "frame GMR covariance")
        return mean, precision

    # -- reproduction ----------------------------------------------------------------------
    def _step_weights(self, times):
        """Per-step frame precision scales ``(n_steps or 1, n_frames)``; None = plain product."""
        return None

    def _move(self, frames, times):
        """Frames' precisions and information vectors of the moved local models.

        The part of the reproduction that does not depend on frame weights: for ``"product"``
        the components in each new frame, ``(Q, S, K, P, D, D)``; for ``"gmr"`` each frame's GMR
        output at every step, ``(Q, T, P, d, d)``. ``frames`` are validated, ``(Q, [S,] P, ...)``.
        """
        if frames.ndim == 4:
            frames = frames[:, None]
        if self.fusion == "product":
            A_inv, b = _with_time(frames)  # (Q, S, P, D, D), (Q, S, P, D)
            # Components on axis 2, frames on axis 3: (Q, S, K, P, ...).
            return _move_precisions(
                A_inv[:, :, None], b[:, :, None], self._precisions_, self.means_
            )
        if times is self.times_:
            frame_mean, frame_prec = self._frame_gmr_
        else:
            frame_mean, frame_prec = self._frame_gmr(times)
        A, b = split(frames)
        return _move_precisions(
            np.linalg.inv(A), b, np.swapaxes(frame_prec, 0, 1), np.swapaxes(frame_mean, 0, 1)
        )

    def _fuse_moved(self, moved, times, weights, return_cov):
        """Weighted product over frames of moved models, then (``"product"``) GMR on time."""
        lam, eta = moved
        if self.fusion == "product":
            w = None if weights is None else weights[:, None, :]  # (S_w, 1, P)
            mean_k, cov_k = _fuse(lam, eta, w)  # (Q, S, K, D)
            return G.gmr(
                self._log_weights_, mean_k, cov_k, times[None, :, None], return_cov=return_cov
            )
        mean, cov = _fuse(lam, eta, weights)
        return mean, (cov if return_cov else None)

    def _reproduce(self, frames, times, weights, return_cov):
        """Means ``(Q, T, d)`` (and covariances) for validated frames."""
        return self._fuse_moved(self._move(frames, times), times, weights, return_cov)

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
        check_is_fitted(self)
        times = self.times_ if times is None else check_times(times, np.size(times))
        frames = check_frames(
            frames,
            n_steps=times.shape[0],
            n_features=self.n_features_in_,
            n_frames=self.n_frames_in_,
        )
        if frame_weights is None:
            weights = self._step_weights(times)
        else:
            weights = check_frame_weights(frame_weights, self.n_frames_in_, times.shape[0])
        mean, cov = self._reproduce(frames, times, weights, return_cov)
        return (mean, cov) if return_cov else mean

    def score(self, X, frames):
        """Negative trajectory RMSE of the reproductions for the demonstrations' own frames.

        ``sqrt`` of the mean over steps of the squared Euclidean error, averaged over
        demonstrations; larger is better, so ``cross_val_score(TPGMR(), X, frames,
        cv=LeaveOneOut())`` runs the paper's leave-one-out protocol.

        Parameters
        ----------
        X : array-like of shape (n_demos, n_steps, n_features)
        frames : array-like of shape (n_demos, n_frames, n_features + 1, n_features + 1)

        Returns
        -------
        score : float
        """
        check_is_fitted(self)
        X = check_demos(X, n_features=self.n_features_in_)
        return -trajectory_rmse(X, self.predict(frames))

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        tags.target_tags.required = True
        return tags
