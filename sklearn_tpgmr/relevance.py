"""Frame relevance for αTP-GMR (paper section IV, eq. 6-10).

- Relevance covariances: at every step, one Gaussian fitted to the demonstrations' local
  coordinates in each frame (eq. 6).
- Weights: ``α_{n,j} = m(Σ̃_n^(j))^γ / Σ_k m(Σ̃_n^(k))^γ`` (eq. 7), computed as a softmax of
  ``γ · log m`` so that no power overflows, then smoothed over steps.
- The cost that tunes γ: the weighted squared error of the reproductions of the training
  demonstrations (eq. 8-10).

With the formula as written, ``γ < 0`` favours the frame whose demonstrations vary least (the
relevant one) and ``γ = 0`` gives uniform weights.
"""

import functools

import numpy as np
from scipy.ndimage import convolve1d

from . import _gaussian as G

__all__ = [
    "relevance_covariances",
    "log_relevance",
    "frame_relevance_weights",
    "smooth_frame_weights",
    "frame_importance",
    "weighted_trajectory_cost",
    "gamma_grid_points",
]

# The smallest |γ| of the coarse grid: below it the weights differ from uniform ones by less
# than a thousandth of the log relevance ratio between the frames, so the cost is flat there.
_GRID_MIN_ABS = 1e-3


def relevance_covariances(X_local, reg=1e-2):
    """Per-step, per-frame covariance of the demonstrations' local coordinates (eq. 6).

    Parameters
    ----------
    X_local : ndarray of shape (n_demos, n_steps, n_frames, d)
        Demonstrations in every frame's coordinates (:func:`sklearn_tpgmr.frames.to_local`).
    reg : float, default=1e-2
        Added to every diagonal (the authors' code uses 1e-2 on the maximum-likelihood,
        biased covariance).

    Returns
    -------
    covariances : ndarray of shape (n_frames, n_steps, d, d)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.relevance import relevance_covariances
    >>> X_local = np.zeros((3, 5, 2, 2))
    >>> relevance_covariances(X_local, reg=0.5)[0, 0]
    array([[0.5, 0. ],
           [0. , 0.5]])
    """
    X_local = np.asarray(X_local, dtype=float)
    if X_local.shape[0] < 2:
        raise ValueError(
            "frame relevance needs at least 2 demonstrations (it fits a Gaussian to the demos at "
            f"every step); found {X_local.shape[0]}."
        )
    diff = X_local - X_local.mean(axis=0)
    cov = np.einsum("mtpi,mtpj->ptij", diff, diff) / X_local.shape[0]
    return G.symmetrize(cov) + reg * np.eye(X_local.shape[-1])


def log_relevance(covariances, measure="det"):
    """``log m(Σ)``: log-determinant (paper) or log spectral norm (authors' code).

    Parameters
    ----------
    covariances : ndarray of shape (..., d, d)
        Symmetric positive-definite matrices.
    measure : {"det", "norm"}, default="det"

    Returns
    -------
    log_m : ndarray of shape (...)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.relevance import log_relevance
    >>> S = np.diag([2.0, 3.0])
    >>> np.exp([log_relevance(S, "det"), log_relevance(S, "norm")]).round(12)
    array([6., 3.])
    """
    covariances = np.asarray(covariances, dtype=float)
    if measure == "det":
        sign, logdet = np.linalg.slogdet(covariances)
        if np.any(sign <= 0):
            raise ValueError("relevance covariances must be positive definite.")
        return logdet
    if measure == "norm":
        return np.log(np.linalg.eigvalsh(covariances)[..., -1])
    raise ValueError(f"measure must be 'det' or 'norm'; found {measure!r}.")


def smooth_frame_weights(weights, window=1):
    """Centred moving average of frame weights over steps, renormalised per step.

    At the ends the average runs over the part of the window inside the trajectory, so the
    weights there are not pulled towards zero.

    Parameters
    ----------
    weights : ndarray of shape (..., n_frames, n_steps)
    window : int, default=1
        Odd window length in steps; 1 leaves the weights unchanged.

    Returns
    -------
    smoothed : ndarray of shape (..., n_frames, n_steps)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.relevance import smooth_frame_weights
    >>> w = np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0]])
    >>> smooth_frame_weights(w, 3).round(3)
    array([[1.   , 0.667, 0.333, 0.   ],
           [0.   , 0.333, 0.667, 1.   ]])
    """
    weights = np.asarray(weights, dtype=float)
    if window == 1:
        return weights
    total = convolve1d(weights, np.ones(window), axis=-1, mode="constant", cval=0.0)
    smoothed = total / _window_counts(weights.shape[-1], window)
    return smoothed / smoothed.sum(axis=-2, keepdims=True)


@functools.lru_cache(maxsize=8)
def _window_counts(n_steps, window):
    """How many steps of a centred ``window`` lie inside ``n_steps`` at each step (read-only;
    the same for every γ of a search)."""
    count = convolve1d(np.ones(n_steps), np.ones(window), mode="constant", cval=0.0)
    count.flags.writeable = False
    return count


def frame_relevance_weights(log_m, gamma, window=1):
    r"""Frame weights ``α`` of eq. (7) from log relevance measures.

    .. math::

        \alpha_{n,j} = \frac{m(\tilde\Sigma_n^{(j)})^{\gamma}}
                             {\sum_{k=1}^{P} m(\tilde\Sigma_n^{(k)})^{\gamma}}

    computed as a softmax of :math:`\gamma \log m` over the frames.

    Parameters
    ----------
    log_m : ndarray of shape (n_frames, n_steps)
        ``log m(Σ̃_n^(j))`` from :func:`log_relevance`.
    gamma : float or ndarray of shape (n_gammas,)
        The exponent γ; ``γ < 0`` favours the frame with less variance, ``0`` is uniform. An
        array gives the weights of every γ at once.
    window : int, default=1
        Smoothing window (see :func:`smooth_frame_weights`).

    Returns
    -------
    alpha : ndarray of shape (n_frames, n_steps) or (n_gammas, n_frames, n_steps)
        Weights in (0, 1) (up to float underflow for very large ``|γ|``) summing to 1 per step.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.relevance import frame_relevance_weights
    >>> log_m = np.log([[1.0, 4.0], [4.0, 1.0]])
    >>> frame_relevance_weights(log_m, gamma=-1.0)
    array([[0.8, 0.2],
           [0.2, 0.8]])
    """
    gamma = np.asarray(gamma, dtype=float)[..., None, None]
    alpha = G.responsibilities(gamma * np.asarray(log_m, dtype=float), axis=-2)
    return smooth_frame_weights(alpha, window)


def frame_importance(covariances):
    r"""Frame importance of Alizadeh et al. (2014): normalised precision determinants.

    :math:`F_{n,j} = |\Sigma_{n,j}^{-1}| / \sum_k |\Sigma_{n,k}^{-1}|` (paper eq. 6), computed
    in log space. It is
    :func:`frame_relevance_weights` with the determinant measure and ``γ = -1``.

    Parameters
    ----------
    covariances : ndarray of shape (n_frames, n_steps, d, d)

    Returns
    -------
    importance : ndarray of shape (n_frames, n_steps)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.relevance import frame_importance
    >>> S = np.stack([np.eye(2)[None], 2 * np.eye(2)[None]])  # 2 frames, 1 step
    >>> frame_importance(S).ravel()
    array([0.8, 0.2])
    """
    sign, logdet = np.linalg.slogdet(np.asarray(covariances, dtype=float))
    if np.any(sign <= 0):
        raise ValueError("covariances must be positive definite.")
    return G.responsibilities(-logdet, axis=0)


def weighted_trajectory_cost(y_true, y_pred, covariances, weighting="covariance", normalize=True):
    r"""The γ cost of eq. (8)-(10), a weighted sum of squared reproduction errors.

    .. math::

        J(\gamma) = \sum_{m} \sum_{n} \sigma_{m,n} \lVert e_{m,n} \rVert^2, \qquad
        \sigma_{m,n} = \frac{\lVert \Sigma_{m,n} \rVert}{\sum_{n'} \lVert \Sigma_{m,n'} \rVert}

    with :math:`e_{m,n}` the error of demonstration :math:`m`'s reproduction at step :math:`n`
    and :math:`\Sigma_{m,n}` the covariance of the generated point.

    Parameters
    ----------
    y_true, y_pred : ndarray of shape (n_demos, n_steps, d)
        Demonstrations and their reproductions from their own frames.
    covariances : ndarray of shape (n_demos, n_steps, d, d)
        Covariances of the generated points.
    weighting : {"covariance", "precision", "none"}, default="covariance"
        ``"covariance"``: ``σ_{m,n} = ||Σ_{m,n}|| / Σ_n ||Σ_{m,n}||`` (eq. 10 as written; it weights
        high-variance regions more); ``"precision"``: the same with ``Σ^{-1}`` (low-variance regions
        cost more, the text's stated intent); ``"none"``: ``σ = 1``. Norms are spectral.
    normalize : bool, default=True
        Divide each demonstration's norms by their sum over steps (eq. 10). ``False`` uses the raw
        norms, as the authors' released code does (``W = ||Σ|| I``); the two differ by a factor per
        demonstration, which changes the tuned γ.

    Returns
    -------
    cost : float

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.relevance import weighted_trajectory_cost
    >>> y = np.zeros((1, 2, 2)); e = np.array([[[1.0, 0.0], [0.0, 2.0]]])
    >>> cov = np.stack([np.eye(2), 3 * np.eye(2)])[None]
    >>> weighted_trajectory_cost(y, e, cov, "none"), weighted_trajectory_cost(y, e, cov)
    (5.0, 3.25)
    """
    return float(trajectory_costs(y_true, y_pred, covariances, weighting, normalize))


def trajectory_costs(y_true, y_pred, covariances, weighting="covariance", normalize=True):
    """:func:`weighted_trajectory_cost` of reproductions with leading axes ``(..., M, N, d)``.

    Returns an array over the leading axes (the cost of every γ of a batch).
    """
    sq_err = np.sum((np.asarray(y_true) - np.asarray(y_pred)) ** 2, axis=-1)  # (..., M, N)
    if weighting == "none":
        return np.sum(sq_err, axis=(-2, -1))
    norms = _spectral_norms(covariances, weighting == "precision")
    sigma = norms / norms.sum(axis=-1, keepdims=True) if normalize else norms
    return np.sum(sigma * sq_err, axis=(-2, -1))


def _spectral_norms(covariances, inverse=False):
    """Spectral norms of SPD matrices ``(..., d, d)`` (of their inverses with ``inverse``).

    2 x 2 matrices (planar tasks, the γ cost's usual case, evaluated for every step at every γ)
    in closed form, ``λ_max = (a + c) / 2 + hypot((a - c) / 2, b)`` and ``1 / λ_min = λ_max /
    det``: a few element-wise operations instead of a LAPACK call per matrix. Like ``eigvalsh``
    it reads the lower triangle.
    """
    if covariances.shape[-1] != 2:
        eig = np.linalg.eigvalsh(covariances)
        return 1.0 / eig[..., 0] if inverse else eig[..., -1]
    a, b, c = covariances[..., 0, 0], covariances[..., 1, 0], covariances[..., 1, 1]
    top = np.hypot(0.5 * (a - c), b)
    top += 0.5 * (a + c)
    if inverse:
        top /= a * c - b * b
    return top


def gamma_grid_points(bounds, n=25):
    """The coarse grid of the global γ search: both bounds, 0, and log-spaced ``|γ|`` between.

    The weights of eq. (7) depend on γ through ``γ · log m``, so what matters is the scale of γ:
    a grid even in ``log |γ|`` covers from ``|γ| = 10^-3`` (weights almost uniform) to the bound
    (all-or-nothing weights) with as many points per decade everywhere, where an even grid over
    ``[-125, 0]`` would put its first point at ``|γ| ≈ 5``, past most of the behaviour.

    Parameters
    ----------
    bounds : tuple of float
        ``(low, high)`` with ``low < high``, the search interval.
    n : int, default=25
        Number of points (at least 3). Where the interval holds both signs, each side gets a
        share proportional to the decades it spans, and at least 2 points.

    Returns
    -------
    gammas : ndarray of shape (about n,)
        Sorted, unique points within ``bounds``: both bounds, 0 when it lies within them, and
        log-spaced magnitudes from ``10^-3`` (or the bound nearer 0) to each bound.

    Examples
    --------
    >>> from sklearn_tpgmr.relevance import gamma_grid_points
    >>> [float(g) for g in gamma_grid_points((-125.0, 0.0), 7).round(3)]
    [-125.0, -11.954, -1.143, -0.109, -0.01, -0.001, 0.0]
    >>> gamma_grid_points((-1.0, 1.0), 7).round(3)
    array([-1.   , -0.032, -0.001,  0.   ,  0.001,  0.032,  1.   ])
    """
    low, high = (float(b) for b in bounds)
    if not low < high:
        raise ValueError(f"bounds must be (low, high) with low < high; found {bounds!r}.")
    if n < 3:
        raise ValueError(f"n must be at least 3 (the bounds and a point between); found {n}.")
    # Each side of 0 as an interval of magnitudes [inner, outer], with its sign.
    sides = []
    if low < 0:
        sides.append((-1.0, max(-high, 0.0), -low))
    if high > 0:
        sides.append((1.0, max(low, 0.0), high))
    points = [low, high]
    if low < 0 < high:
        points.append(0.0)
    starts = [inner if inner > 0 else min(_GRID_MIN_ABS, outer) for _, inner, outer in sides]
    outers = [outer for _, _, outer in sides]
    decades = np.log10(np.divide(outers, starts))
    # The points left for the sides: all but 0 where it is a point no side's grid reaches.
    free = n - (1 if low <= 0 <= high else 0)
    total = decades.sum()
    for (sign, _, outer), start, span in zip(sides, starts, decades, strict=True):
        share = free * span / total if total > 0 else free / len(sides)
        count = max(2, int(round(share)))
        points.extend(sign * np.geomspace(start, outer, count))
    return np.unique(np.clip(points, low, high))
