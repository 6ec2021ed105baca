"""Local data as quadratic features: EM's log-densities and sums as one matrix product each.

A Gaussian's log-density is a quadratic in the point, ``log N(x | μ, Σ) = -½ xᵀΛx + xᵀΛμ + c``
with ``Λ = Σ^{-1}``, so over the rows of a design matrix ``Φ`` holding, for every point, the
products ``x_i x_j`` (``i <= j``) of its coordinates in each frame, the coordinates themselves
and a 1, the log-probabilities of every component are ``coef @ Φ`` (``coef`` (K, C) built from
the components' parameters), and every sum of the M-step (the counts ``Σ r``, the first moments
``Σ r x`` and the second moments ``Σ r x xᵀ``) is ``resp @ Φᵀ``. An EM iteration is then two
matrix products over the data, whatever the number of frames and components.

The coordinates are centred on the data's mean (per frame and dimension) before their products
are taken: the second moments about that point then lose only the digits of the components' own
spread against their distance from it (``eps · |μ - mean|²_Λ`` relative), a few in practice, and a
shift or a change of units of the data changes nothing. ``Φ`` is built once per fit when it holds
at most ``_CACHE_DOUBLES`` doubles; larger data are worked through in cache-sized blocks of
points whose rows are built again at each pass, so that memory stays bounded.
"""

import numpy as np

from ._em import normalize_log_prob

__all__ = ["QuadraticDesign"]

_LOG_2PI = np.log(2.0 * np.pi)
# Φ is kept for the whole fit up to this many doubles (16 MB); beyond, it is built block by
# block at every pass, each block about _BLOCK_DOUBLES doubles (2 MB, cache-sized).
_CACHE_DOUBLES = 2**21
_BLOCK_DOUBLES = 2**18
# Added to every count, as PbDlib does (an empty component divides by it, not by zero).
_COUNT_FLOOR = 10 * np.finfo(float).eps


class QuadraticDesign:
    """The quadratic features ``Φ`` (C, N) of local data ``(N, P, D)``.

    Rows, in order: for every frame, ``x_i x_j`` for ``i <= j`` (``P · D(D+1)/2`` rows); the
    coordinates ``x`` (``P · D`` rows); a row of ones. ``x`` is centred on ``centre`` (P, D).

    Parameters
    ----------
    data : ndarray of shape (n_points, n_frames, n_dims)
        Local data (:func:`~sklearn_tpgmr._local_data.local_data`).
    cache_doubles : int, default=None
        Keep ``Φ`` when it holds at most this many doubles, else build it block by block
        (None: ``_CACHE_DOUBLES``).
    """

    def __init__(self, data, cache_doubles=None):
        N, P, D = data.shape
        self.shape, self.n_points = (P, D), N
        # One row per frame and dimension: every pass then runs along the points.
        self._points = np.ascontiguousarray(data.reshape(N, P * D).T)
        self.centre = self._points.mean(axis=1).reshape(P, D)
        iu, ju = np.triu_indices(D)
        offsets = D * np.arange(P)[:, None]
        self._left, self._right = (offsets + iu).ravel(), (offsets + ju).ravel()
        self.n_quadratic = P * iu.size
        self.n_columns = self.n_quadratic + P * D + 1
        self._half_log_2pi = 0.5 * P * D * _LOG_2PI
        # Where each entry (i <= j) of Λ sits in Λ.reshape(K, P * D * D), and its coefficient:
        # -½ on the diagonal, -1 off it (x_i x_j and x_j x_i share one row).
        self._upper = (D * D * np.arange(P)[:, None] + D * iu + ju).ravel()
        self._quadratic_factor = np.tile(np.where(iu == ju, -0.5, -1.0), P)
        # The quadratic row of every entry (i, j) of a (P, D, D) second-moment matrix.
        row = np.empty((D, D), dtype=np.intp)
        row[iu, ju] = row[ju, iu] = np.arange(iu.size)
        self._second = iu.size * np.arange(P)[:, None, None] + row
        self._block = max(1, _BLOCK_DOUBLES // self.n_columns)
        self._phi = None
        if self.n_columns * N <= (_CACHE_DOUBLES if cache_doubles is None else cache_doubles):
            self._phi = self._rows(0, N)

    def _rows(self, start, stop):
        """``Φ`` for the points ``start:stop``, ``(C, stop - start)``."""
        x = self._points[:, start:stop] - self.centre.reshape(-1, 1)
        phi = np.empty((self.n_columns, x.shape[1]))
        np.multiply(x[self._left], x[self._right], out=phi[: self.n_quadratic])
        phi[self.n_quadratic : -1] = x
        phi[-1] = 1.0
        return phi

    def _blocks(self):
        """``(start, stop, Φ[:, start:stop])``: the whole of ``Φ`` at once when it is kept."""
        if self._phi is not None:
            yield 0, self.n_points, self._phi
            return
        for start in range(0, self.n_points, self._block):
            stop = min(start + self._block, self.n_points)
            yield start, stop, self._rows(start, stop)

    def coefficients(self, weights, means, precisions, log_det):
        """Coefficients ``(K, C)`` of ``log π_k + Σ_j log N(x^(j) | μ_k^(j), Σ_k^(j))`` on ``Φ``.

        ``precisions`` (K, P, D, D) are the inverse covariances, ``log_det`` (K,) the log
        determinants of the covariances summed over frames.
        """
        K = weights.shape[0]
        n_quadratic = self.n_quadratic
        centred = (means - self.centre).reshape(K, 1, -1)
        coef = np.empty((K, self.n_columns))
        linear = coef[:, n_quadratic:-1]
        # Λ (μ - centre), frame by frame, written straight into its columns.
        np.matmul(
            precisions, centred.reshape(means.shape + (1,)), out=linear.reshape(means.shape + (1,))
        )
        np.multiply(
            precisions.reshape(K, -1)[:, self._upper],
            self._quadratic_factor,
            out=coef[:, :n_quadratic],
        )
        maha = np.matmul(centred, linear[..., None]).reshape(K)  # (μ - centre)ᵀ Λ (μ - centre)
        maha += log_det
        maha *= -0.5
        coef[:, -1] = np.log(weights) + maha - self._half_log_2pi
        return coef

    def log_prob(self, coef):
        """Log-probabilities ``coef @ Φ`` of every component at every point, ``(K, N)``."""
        out = np.empty((coef.shape[0], self.n_points))
        for start, stop, phi in self._blocks():
            np.matmul(coef, phi, out=out[:, start:stop])
        return out

    def expectations(self, coef):
        """The E-step and the M-step's sums in one pass over the points.

        Returns the log-likelihood of every point ``(N,)`` and the sums ``resp @ Φᵀ`` (K, C)
        of the responsibilities of the components with ``coef``, which :meth:`moments` reads.
        """
        if self._phi is not None:  # one block: the fewest calls
            log_norm, resp = normalize_log_prob(coef @ self._phi, axis=0)
            return log_norm, resp @ self._phi.T
        log_norm = np.empty(self.n_points)
        sums = np.zeros((coef.shape[0], self.n_columns))
        for start, stop, phi in self._blocks():
            log_norm[start:stop], resp = normalize_log_prob(coef @ phi, axis=0)
            sums += resp @ phi.T
        return log_norm, sums

    def sums(self, resp):
        """``resp @ Φᵀ`` (K, C) of responsibilities ``(K, N)`` (hard or soft)."""
        sums = np.zeros((resp.shape[0], self.n_columns))
        for start, stop, phi in self._blocks():
            sums += resp[:, start:stop] @ phi.T
        return sums

    def moments(self, sums, ddof=0.0, floor=_COUNT_FLOOR):
        """Counts ``(K,)``, means ``(K, P, D)`` and covariances from the sums ``resp @ Φᵀ``.

        The counts are ``Σ r + floor`` (PbDlib's 10 eps: an empty component divides by it, not
        by zero); the covariances ``(Σ r x xᵀ - n μ μᵀ) / (n - ddof)``, ``x`` and ``μ`` about
        :attr:`centre`, exactly symmetric.
        """
        K = sums.shape[0]
        counts = sums[:, -1] + floor
        n = counts.reshape(K, 1, 1, 1)
        centred = sums[:, self.n_quadratic : -1].reshape(K, -1, self.shape[1], 1) / n
        second = np.take(sums, self._second, axis=1)  # (K, P, D, D), C-contiguous
        if ddof:
            second -= n * (centred * centred.transpose(0, 1, 3, 2))
            second /= n - ddof
        else:  # EM's M-step: one operation fewer
            second /= n
            second -= centred * centred.transpose(0, 1, 3, 2)
        return counts, centred.reshape(K, -1, self.shape[1]) + self.centre, second
