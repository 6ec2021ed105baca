"""Information criteria of the package's mixtures: ``bic`` and ``aic``, as scikit-learn's
:class:`~sklearn.mixture.GaussianMixture` has them.

Both need the model's total log-likelihood of demonstrations and its number of free parameters;
a mixin per kind of mixture supplies the two, the criteria are written once.
"""

import textwrap

import numpy as np
from scipy.special import logsumexp

from . import _gaussian as G
from ._base import check_fitted_input

__all__ = ["PGMMCriteriaMixin", "TPGMMCriteriaMixin", "moved_components"]

_PARAMETER_COUNTS = """
The number of free parameters ``p`` of a TP-GMM with ``K`` components, ``P`` frames and
``d`` spatial features, each component holding a prior and, in every frame, a mean and a
full covariance over ``D = d + 1`` dimensions (time and the local coordinates), is

``p = (K - 1) + K P D + K P D (D + 1) / 2``

(each frame's time mean and variance counted, as EM fits them). The log-likelihood is that
of the demonstrations in global coordinates: for each demonstration's frames, the mixture of
every component's product over the frames, ``Σ_n log Σ_k π_k N(ξ_n | μ̂_k, Σ̂_k)`` with
``ξ_n = [t_n, x_n]`` (the Gaussians that TP-GMR's product fusion regresses on, paper
eq. 3), over the ``N = n_demos · n_steps`` points. EM's own objective, the product of the
frames' local densities that ``TPGMM.score_samples`` returns, counts the time and every point
once per frame and is not normalised over the points: with it the criteria keep preferring
more components. The relevance weights and γ of αTP-GMR do not enter the likelihood. For
:class:`~sklearn_tpgmr.MPGMM`, whose likelihood is that of ``ξ = [t, x]`` given the
task-parameter vector ``Ω`` of length ``L``, ``p = (K - 1) + K D L + K D (D + 1) / 2``
(every entry of the centre coefficients ``Z_k`` counted, although with fewer distinct
situations than ``L`` the data determine fewer). Compare criteria within one kind of model
on the same data only."""
# Indented as the docstrings it goes into.
_PARAMETER_COUNTS = textwrap.indent(_PARAMETER_COUNTS.strip(), " " * 8).lstrip()


def moved_components(means, covariances, frames, weights=None):
    """A TP-GMM's components moved by frames, and their (weighted) product over the frames.

    Parameters
    ----------
    means : ndarray of shape (K, P, D)
        Per-frame means over ``[t, local x]``.
    covariances : ndarray of shape (K, P, D, D)
    frames : ndarray of shape (n, P, d+1, d+1) or (n, S, P, d+1, d+1)
        Validated frames (static, or one set per step).
    weights : ndarray broadcastable to (n, S, K, P), default=None
        Precision scales of the frames in the product (paper eq. 5); None is the plain product.

    Returns
    -------
    moved_means, moved_covariances : ndarrays of shape (n, S, K, P, D[, D])
        Every component seen from each frame in global coordinates (time unchanged).
    mean, cov : ndarrays of shape (n, S, K, D[, D])
        Their product over the frames: the Gaussians of paper eq. (3).
    """
    if frames.ndim == 4:
        frames = frames[:, None]
    d = frames.shape[-1] - 1
    A = np.zeros(frames.shape[:3] + (d + 1, d + 1))
    A[..., 0, 0] = 1.0
    A[..., 1:, 1:] = frames[..., :d, :d]
    b = np.zeros(frames.shape[:3] + (d + 1,))
    b[..., 1:] = frames[..., :d, d]
    A = A[:, :, None]  # (n, S, 1, P, D, D)
    moved_means = np.einsum("nskpij,kpj->nskpi", A, means) + b[:, :, None]
    moved_covs = G.symmetrize(A @ covariances @ np.swapaxes(A, -1, -2))
    B = np.linalg.inv(A)
    precisions = np.swapaxes(B, -1, -2) @ G.inv_spd(covariances) @ B
    if weights is not None:
        precisions = precisions * np.asarray(weights)[..., None, None]
    info = np.einsum("...pij,...pj->...i", precisions, moved_means)
    cov = G.inv_spd(G.symmetrize(precisions.sum(axis=-3)), "product precision")
    return moved_means, moved_covs, np.einsum("...ij,...j->...i", cov, info), cov


class _InformationCriteriaMixin:
    """``bic`` and ``aic`` from ``_log_likelihood(X, frames) -> (total, n_points)`` and
    ``_n_parameters()``."""

    def _checked(self, X, frames):
        return check_fitted_input(self, X, frames)

    def bic(self, X, frames):
        """Bayesian information criterion of the model on demonstrations: lower is better.

        ``BIC = -2 log L + p log N``, with ``log L`` the total log-likelihood of the ``N``
        points of ``X`` (``n_demos · n_steps``) and ``p`` the number of free parameters (below).

        Parameters
        ----------
        X : array-like of shape (n_demos, n_steps, n_features)
            Demonstrations sampled at the fitted time stamps ``times_``.
        frames : array-like of shape (n_demos, n_frames, n_features + 1, n_features + 1)
            Their frames (or time-varying frames).

        Returns
        -------
        bic : float

        Notes
        -----
        {counts}

        Examples
        --------
        >>> from sklearn_tpgmr import TPGMR
        >>> from sklearn_tpgmr.datasets import make_reaching
        >>> data = make_reaching(random_state=0)
        >>> bics = [TPGMR(k).fit(data.X, data.frames).bic(data.X, data.frames) for k in (1, 3)]
        >>> bool(bics[1] < bics[0])
        True
        """
        log_likelihood, n_points = self._log_likelihood(X, frames)
        return -2.0 * log_likelihood + self._n_parameters() * np.log(n_points)

    def aic(self, X, frames):
        """Akaike information criterion of the model on demonstrations: lower is better.

        ``AIC = -2 log L + 2 p``, with ``log L`` the total log-likelihood of the points of ``X``
        and ``p`` the number of free parameters (below).

        Parameters
        ----------
        X : array-like of shape (n_demos, n_steps, n_features)
            Demonstrations sampled at the fitted time stamps ``times_``.
        frames : array-like of shape (n_demos, n_frames, n_features + 1, n_features + 1)
            Their frames (or time-varying frames).

        Returns
        -------
        aic : float

        Notes
        -----
        {counts}

        Examples
        --------
        >>> from sklearn_tpgmr import TPGMM
        >>> from sklearn_tpgmr.datasets import make_reaching
        >>> data = make_reaching(random_state=0)
        >>> model = TPGMM(3).fit(data.X, data.frames)
        >>> bool(model.aic(data.X, data.frames) < model.bic(data.X, data.frames))
        True
        """
        log_likelihood, _ = self._log_likelihood(X, frames)
        return -2.0 * log_likelihood + 2.0 * self._n_parameters()

    bic.__doc__ = bic.__doc__.replace("{counts}", _PARAMETER_COUNTS)
    aic.__doc__ = aic.__doc__.replace("{counts}", _PARAMETER_COUNTS)


class TPGMMCriteriaMixin(_InformationCriteriaMixin):
    """BIC and AIC of the TP-GMM under TPGMM, TPGMR and AlphaTPGMR."""

    def _n_parameters(self):
        # D: the dimension of each frame's Gaussian (a pose model's orientation counts 3).
        K, P, D = self.covariances_.shape[:3]
        return (K - 1) + K * P * D + K * P * D * (D + 1) // 2

    def _log_likelihood(self, X, frames):
        X, frames = self._checked(X, frames)
        if getattr(self, "orientation", None) is not None:
            from ._pose_model import pose_log_likelihood  # a pose model, on its manifold

            return pose_log_likelihood(self, X, frames)
        n, T, _ = X.shape
        # The product over each demonstration's (or step's) frames: (n, S, K, D[, D]).
        _, _, mean, cov = moved_components(self.means_, self.covariances_, frames)
        xi = np.concatenate([np.broadcast_to(self.times_[None, :, None], (n, T, 1)), X], axis=-1)
        log_prob = np.log(self.weights_) + G.log_pdf(xi[:, :, None], mean, cov)  # (n, T, K)
        return float(logsumexp(log_prob, axis=-1).sum()), n * T


class PGMMCriteriaMixin(_InformationCriteriaMixin):
    """BIC and AIC of MPGMM: the likelihood of ``[t, x]`` given the task parameters."""

    def _n_parameters(self):
        K, D, L = self.centers_coef_.shape
        return (K - 1) + K * D * L + K * D * (D + 1) // 2

    def _log_likelihood(self, X, frames):
        from .pgmm import _estimate_log_prob, _Situations  # pgmm.py uses this mixin

        X, frames = self._checked(X, frames)
        n, T, d = X.shape
        t = np.broadcast_to(self.times_[None, :, None], (n, T, 1))
        xi = np.concatenate([t, X], axis=-1).reshape(n * T, d + 1)
        omega = self._omega(frames)  # (n, 1 or T, L)
        situations = _Situations(omega.reshape(-1, omega.shape[-1]), T // omega.shape[1])
        log_prob = _estimate_log_prob(
            xi, situations, self.weights_, self.centers_coef_, self.covariances_
        )
        return float(logsumexp(log_prob, axis=1).sum()), n * T
