"""Local data as quadratic features: EM's log-densities and sums as one matrix product each.

A Gaussian's log-density is a quadratic in the point, ``log N(x | μ, Σ) = -½ xᵀΛx + xᵀΛμ + c``
with ``Λ = Σ^{-1}``, so over the rows of a design matrix ``Φ`` holding, for every point, the
products ``x_i x_j`` (``i <= j``) of its coordinates in each frame, the coordinates themselves
and a 1, the log-probabilities of every component are ``coef @ Φ`` (``coef`` (K, C) built from
the components' parameters), and every sum of the M-step (the counts ``Σ r``, the first moments
``Σ r x`` and the second moments ``Σ r x xᵀ``) is ``resp @ Φᵀ``. An EM iteration is then two
matrix products over the data, whatever the number of frames and components.

Between the two, EM holds each component in each frame as its augmented second-moment matrix
``A = [[1, μᵀ], [μ, E[x xᵀ] + reg]]`` (read from the sums by one gather): the covariance
``Σ = E[x xᵀ] + reg - μ μᵀ`` is its Schur complement, so the Cholesky factor of ``A`` holds
that of ``Σ`` in its lower block, and ``A^{-1} = [[1 + μᵀΛμ, -μᵀΛ], [-Λμ, Λ]]`` holds every
coefficient of the log-density. One factorisation per iteration gives both the factor and its
inverse: the Cholesky factor of ``[[A, I], [I, c I]]`` holds ``L^{-T}`` below ``L``
(:meth:`QuadraticDesign.factor`).

The coordinates are centred on the data's mean (per frame and dimension) before their products
are taken: the second moments about that point then lose only the digits of the components' own
spread against their distance from it (``eps · |μ - mean|²_Λ`` relative), a few in practice, and a
shift or a change of units of the data changes nothing. ``Φ`` is built once per fit when it holds
at most ``_CACHE_DOUBLES`` doubles; larger data are worked through in cache-sized blocks of
points whose rows are built again at each pass, so that memory stays bounded.
"""

import functools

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
# The lower right block c I of the extended matrices [[A, I], [I, c I]] (QuadraticDesign.factor):
# far above any entry of A^{-1} whose square is a double, so that c I - A^{-1} stays SPD.
_EXTENDED_DIAGONAL = 1e150


@functools.lru_cache(maxsize=16)
def _layout(P, D):
    """Where everything sits in ``Φ`` for ``P`` frames of ``D`` dimensions (read-only arrays).

    ``left``, ``right``: the coordinates whose product each quadratic row holds; ``gather``:
    the column of the sums ``resp @ Φᵀ`` behind each entry of the augmented matrices
    ``(P, D + 1, D + 1)``; ``coef_map``: the log-density's coefficients on ``Φ`` as a linear map
    of the entries of ``A^{-1}`` (``(P (D + 1)², C)``: ``-½ Λ_ii`` and ``-Λ_ij`` on the quadratic
    rows, ``Λμ = -(A^{-1})_{i0}`` on the linear rows, ``-½ (1 + μᵀΛμ)`` per frame on the ones).
    """
    E = D + 1
    iu, ju = np.triu_indices(D)
    T = iu.size
    n_quadratic = P * T
    n_columns = n_quadratic + P * D + 1
    frames = np.arange(P)[:, None]
    left, right = (D * frames + iu).ravel(), (D * frames + ju).ravel()
    row = np.empty((D, D), dtype=np.intp)
    row[iu, ju] = row[ju, iu] = np.arange(T)
    gather = np.empty((P, E, E), dtype=np.intp)
    gather[:, 0, 0] = n_columns - 1
    gather[:, 0, 1:] = gather[:, 1:, 0] = n_quadratic + D * frames + np.arange(D)
    gather[:, 1:, 1:] = T * frames[:, :, None] + row
    coef_map = np.zeros((P, E, E, n_columns))
    p = np.arange(P)[:, None]
    coef_map[p, 1 + iu, 1 + ju, T * p + np.arange(T)] = np.where(iu == ju, -0.5, -1.0)
    coef_map[p, 1 + np.arange(D), 0, n_quadratic + D * p + np.arange(D)] = -1.0
    coef_map[:, 0, 0, -1] = -0.5
    out = {
        "left": left,
        "right": right,
        "gather": gather,
        "coef_map": coef_map.reshape(P * E * E, n_columns),
        "n_quadratic": n_quadratic,
        "n_columns": n_columns,
        # -½ P D log 2π, and the ones of the A^{-1}[0, 0] = 1 + μᵀΛμ taken above.
        "constant": 0.5 * P * (1.0 - D * _LOG_2PI),
    }
    for value in out.values():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return out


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
        # np.mean's own sum and division, without its Python wrapper.
        self.centre = (np.add.reduce(self._points, axis=1) / N).reshape(P, D)
        self._layout = _layout(P, D)
        self.n_quadratic = self._layout["n_quadratic"]
        self.n_columns = self._layout["n_columns"]
        self._block = max(1, _BLOCK_DOUBLES // self.n_columns)
        self._phi = None
        self._extended = {}  # QuadraticDesign.factor's constant blocks, per shape
        if self.n_columns * N <= (_CACHE_DOUBLES if cache_doubles is None else cache_doubles):
            self._phi = self._rows(0, N)

    def _rows(self, start, stop):
        """``Φ`` for the points ``start:stop``, ``(C, stop - start)``."""
        x = self._points[:, start:stop] - self.centre.reshape(-1, 1)
        phi = np.empty((self.n_columns, x.shape[1]))
        np.multiply(x[self._layout["left"]], x[self._layout["right"]], out=phi[: self.n_quadratic])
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

    # -- parameters ------------------------------------------------------------------------------
    def augmented(self, sums, reg=None, floor=_COUNT_FLOOR):
        """Counts ``(K,)`` and augmented matrices ``(K, P, D + 1, D + 1)`` from ``resp @ Φᵀ``.

        ``A = [[1, μᵀ], [μ, Σ r x xᵀ / n + reg]]`` about :attr:`centre`, with the counts
        ``n = Σ r + floor`` (PbDlib's 10 eps: an empty component divides by it, not by zero);
        ``reg`` from :meth:`regularizer`.
        """
        counts = sums[:, -1] + floor
        A = sums.take(self._layout["gather"], axis=1)
        A /= counts.reshape(-1, 1, 1, 1)
        A[..., 0, 0] = 1.0
        if reg is not None:
            A += reg
        return counts, A

    def regularizer(self, reg_covar):
        """``reg_covar`` (a float, or per frame and dimension ``(P, D)``) as the augmented
        matrices' diagonal ``(P, D + 1, D + 1)`` (nothing on the first row and column)."""
        P, D = self.shape
        reg = np.zeros((P, D + 1, D + 1))
        reg[:, 1:, 1:] = np.asarray(reg_covar, dtype=float)[..., None] * np.eye(D)
        return reg

    def parameters(self, A):
        """Means ``(K, P, D)`` and covariances (the Schur complements, exactly symmetric)."""
        centred = A[..., 0, 1:]
        covariances = A[..., 1:, 1:] - centred[..., :, None] * centred[..., None, :]
        return centred + self.centre, covariances

    def augment(self, means, covariances):
        """The augmented matrices of means ``(K, P, D)`` and covariances about :attr:`centre`."""
        centred = means - self.centre
        K, P, D = centred.shape
        A = np.empty((K, P, D + 1, D + 1))
        A[..., 0, 0] = 1.0
        A[..., 0, 1:] = A[..., 1:, 0] = centred
        A[..., 1:, 1:] = covariances + centred[..., :, None] * centred[..., None, :]
        return A

    def factor(self, A):
        """Lower Cholesky factors ``L`` of the augmented matrices ``A`` and their ``L^{-T}``.

        One factorisation gives both: the factor of ``[[A, I], [I, c I]]`` is
        ``[[L, 0], [L^{-T}, chol(c I - A^{-1})]]``, and with ``c`` (``_EXTENDED_DIAGONAL``) far
        above every entry of ``A^{-1}`` the matrix is SPD whenever ``A`` is (LAPACK forms
        ``L^{-T}`` by the forward substitution of ``L X = I``). Should it fail for an ``A`` that
        is SPD (an inverse beyond the doubles' range), ``L`` and its inverse are computed
        apart. Raises :class:`numpy.linalg.LinAlgError` when ``A`` is not SPD.
        """
        E = A.shape[-1]
        template = self._extended.get(A.shape)
        if template is None:  # the constant blocks, once per shape
            template = np.zeros(A.shape[:-2] + (2 * E, 2 * E))
            template[..., E:, :E] = template[..., :E, E:] = np.eye(E)
            template[..., E:, E:] = _EXTENDED_DIAGONAL * np.eye(E)
            self._extended[A.shape] = template
        extended = template.copy()
        extended[..., :E, :E] = A
        try:
            factor = np.linalg.cholesky(extended)
        except np.linalg.LinAlgError:
            L = np.linalg.cholesky(A)  # raises when A is not SPD
            return L, np.linalg.inv(L).transpose(0, 1, 3, 2)
        return factor[..., :E, :E], factor[..., E:, :E]

    def coefficients(self, weights, factor, half_log_det):
        """Coefficients ``(K, C)`` of ``log π_k + Σ_j log N(x^(j) | μ_k^(j), Σ_k^(j))`` on ``Φ``.

        ``factor``: the lower Cholesky factors ``L`` of the augmented matrices
        (:meth:`augmented`) and their ``L^{-T}`` (:meth:`factor`); ``half_log_det`` (K,) half
        the log-determinants of the covariances summed over frames.
        """
        inverse_t = factor[1]  # A^{-1} = L^{-T} L^{-1}
        entries = np.matmul(inverse_t, inverse_t.transpose(0, 1, 3, 2))
        coef = entries.reshape(weights.shape[0], -1) @ self._layout["coef_map"]
        coef[:, -1] += np.log(weights) - half_log_det + self._layout["constant"]
        return coef

    # -- passes over the points ------------------------------------------------------------------
    def log_prob(self, coef):
        """Log-probabilities ``coef @ Φ`` of every component at every point, ``(K, N)``."""
        out = np.empty((coef.shape[0], self.n_points))
        for start, stop, phi in self._blocks():
            np.matmul(coef, phi, out=out[:, start:stop])
        return out

    def expectations(self, coef):
        """The E-step and the M-step's sums in one pass over the points.

        Returns the log-likelihood of every point ``(N,)`` and the sums ``resp @ Φᵀ`` (K, C)
        of the responsibilities of the components with ``coef``, which :meth:`augmented` reads.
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
        if self._phi is not None:
            return resp @ self._phi.T
        sums = np.zeros((resp.shape[0], self.n_columns))
        for start, stop, phi in self._blocks():
            sums += resp[:, start:stop] @ phi.T
        return sums

    def moments(self, sums, ddof=0.0, floor=_COUNT_FLOOR):
        """Counts ``(K,)``, means ``(K, P, D)`` and covariances ``Σ r (x - μ)(x - μ)ᵀ / (n - ddof)``
        from the sums ``resp @ Φᵀ`` (counts as in :meth:`augmented`)."""
        counts, A = self.augmented(sums, floor=floor)
        means, covariances = self.parameters(A)
        if ddof:
            covariances *= (counts / (counts - ddof)).reshape(-1, 1, 1, 1)
        return counts, means, covariances
