"""Trajectories drawn from a trajectory model's per-step distribution, correlated over time."""

import numbers

import numpy as np
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted

from . import _gaussian as G
from ._validation import check_positive_int, check_times

__all__ = ["TrajectorySamplingMixin", "temporal_correlation_factor"]


def temporal_correlation_factor(times, length_scale):
    """``R`` with ``R R^T`` the squared-exponential correlation of the steps, unit diagonal.

    ``corr(t, t') = exp(-(t - t')^2 / (2 ℓ^2))``, factored by its eigendecomposition (a
    Cholesky factorisation fails on this matrix, numerically singular for close steps), the
    rows renormalised so that every step keeps unit variance exactly.

    Parameters
    ----------
    times : ndarray of shape (n_steps,)
    length_scale : float

    Returns
    -------
    factor : ndarray of shape (n_steps, n_steps)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr._sampling import temporal_correlation_factor
    >>> R = temporal_correlation_factor(np.array([0.0, 0.1, 5.0]), 0.1)
    >>> (R @ R.T).round(3)
    array([[1.   , 0.607, 0.   ],
           [0.607, 1.   , 0.   ],
           [0.   , 0.   , 1.   ]])
    """
    diff = (times[:, None] - times[None, :]) / length_scale
    w, V = np.linalg.eigh(np.exp(-0.5 * diff * diff))
    factor = V * np.sqrt(np.clip(w, 0.0, None))
    return factor / np.linalg.norm(factor, axis=1, keepdims=True)


class TrajectorySamplingMixin:
    """``sample``: trajectories whose per-step mean and covariance are ``predict``'s."""

    def _default_length_scale(self):
        # Each component governs the motion over about its time standard deviation.
        time_std = np.sqrt(self.covariances_[:, 0, 0, 0])
        return float(np.average(time_std, weights=self.weights_))

    def sample(self, frames, n_samples=1, *, times=None, length_scale="auto", random_state=None):
        """Draw trajectories from the model's distribution for the given frames.

        Construction: at every step the sample is Gaussian with the mean and covariance of
        ``predict(frames, return_cov=True)`` (the moments of the GMR at that step, so with
        ``fusion="product"`` the mixture over components is matched by its first two moments),
        ``y_t = μ_t + L_t z_t`` with ``L_t L_t^T = Σ_t``; the standard normal ``z_t`` are
        correlated over steps, independently per dimension, by a squared-exponential kernel
        ``exp(-(t - t')^2 / (2 ℓ^2))`` (a Gaussian process). GMR itself says nothing about how
        steps co-vary; the kernel's length scale ``ℓ`` defaults to the prior-weighted mean
        time standard deviation of the components, the span over which one component shapes
        the motion. The samples' per-step means and covariances converge to ``predict``'s.

        Parameters
        ----------
        frames : array-like of shape (n_queries, n_frames, n_features + 1, n_features + 1)
            Homogeneous task frames of each situation (or time-varying frames).
        n_samples : int, default=1
            Trajectories drawn per situation.
        times : array-like of shape (n_steps,), default=None
            Time stamps; ``None`` uses ``times_``.
        length_scale : float or "auto", default="auto"
            ``ℓ`` of the temporal correlation, in the units of the time stamps; a very large
            value moves each trajectory rigidly with one draw, a very small one gives
            independent steps.
        random_state : int, RandomState instance or None, default=None
            Seeds the draws.

        Returns
        -------
        samples : ndarray of shape (n_queries, n_samples, n_steps, n_features)

        Examples
        --------
        >>> from sklearn_tpgmr import TPGMR
        >>> from sklearn_tpgmr.datasets import make_reaching
        >>> data = make_reaching(random_state=0)
        >>> model = TPGMR(3).fit(data.X, data.frames)
        >>> model.sample(data.frames[:1], n_samples=5, random_state=0).shape
        (1, 5, 200, 2)
        """
        check_is_fitted(self)
        n_samples = check_positive_int(n_samples, "n_samples")
        if length_scale == "auto":
            length_scale = self._default_length_scale()
        elif (
            isinstance(length_scale, bool)
            or not isinstance(length_scale, numbers.Real)
            or not 0 < length_scale < np.inf
        ):
            raise ValueError(
                f"length_scale must be a positive float or 'auto'; found {length_scale!r}."
            )
        rng = check_random_state(random_state)
        mean, cov = self.predict(frames, times=times, return_cov=True)
        times = self.times_ if times is None else check_times(times, mean.shape[1])
        Q, T, d = mean.shape
        factor = temporal_correlation_factor(times, float(length_scale))
        if getattr(self, "orientation", None) is not None:
            from ._pose_model import pose_sample  # on the manifold: Exp at the predicted poses

            return pose_sample(self, mean, cov, factor, rng, n_samples)
        z = np.einsum("st,qntd->qnsd", factor, rng.standard_normal((Q, n_samples, T, d)))
        L = G.cholesky(cov, "reproduction covariance")
        return mean[:, None] + np.einsum("qtij,qntj->qnti", L, z)
