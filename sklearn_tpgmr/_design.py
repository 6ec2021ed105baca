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
(:meth:`QuadraticDesign.factor`). EM's M-step gathers those extended matrices straight from the
scaled sums and factorises them in buffers the design keeps per number of components
(:meth:`QuadraticDesign.maximize`): an iteration is a few dozen small NumPy calls, and their
number, not the arithmetic, is its cost on small data.

The coordinates are centred on the data's mean (per frame and dimension) before their products
are taken: the second moments about that point then lose only the digits of the components' own
spread against their distance from it (``eps · |μ - mean|²_Λ`` relative), a few in practice, and a
shift or a change of units of the data changes nothing. ``Φ`` is built once per fit when it holds
at most ``_CACHE_DOUBLES`` doubles; larger data are worked through in cache-sized blocks of
points whose rows are built again at each pass, so that memory stays bounded.
"""

import functools

import numpy as np

from . import _compiled
from . import _gaussian as G
from ._em import _LOG_FLOOR, normalize_log_prob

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
# The compiled EM iteration (QuadraticDesign.iterate) runs up to this many points x components:
# its exp and log are the C library's, one value at a time, where NumPy's run vectorised, so
# beyond some 10,000 responsibilities the fixed cost it saves no longer pays for them (measured
# on Data02, the more/ sets and the benchmark's larger cases: 0.4-0.9 of the NumPy steps' time
# below 2^13, 1.0 at 12,000, 1.2 at 160,000).
_COMPILED_MAX_RESPONSIBILITIES = 2**13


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
    # The extended matrices [[A, I], [I, c I]] (QuadraticDesign.factor) in one gather from the
    # scaled sums followed by three constant columns 0, 1 and c (QuadraticDesign.extended).
    zero, one, big = n_columns, n_columns + 1, n_columns + 2
    extended = np.full((P, 2 * E, 2 * E), zero, dtype=np.intp)
    extended[:, :E, :E] = gather
    extended[:, 0, 0] = one
    diagonal = np.arange(E)
    extended[:, E + diagonal, diagonal] = extended[:, diagonal, E + diagonal] = one
    extended[:, E + diagonal, E + diagonal] = big
    out = {
        "left": left,
        "right": right,
        "gather": gather,
        "extended": extended,
        # The scaled sums' columns that hold the diagonal second moments E[x_i²], (P, D).
        "diagonal": T * frames + row[np.arange(D), np.arange(D)],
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
        self._extended = {}  # QuadraticDesign.extend's constant blocks, per shape
        self._workspaces = {}  # EM's buffers, per number of components (_Workspace)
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
    # EM holds each component in each frame as its augmented matrix A (D + 1, D + 1) or as the
    # extended matrix [[A, I], [I, c I]] that factor() takes; whatever reads A reads the first
    # D + 1 rows and columns, so the two serve alike.
    def extended(self, sums, reg=None, floor=_COUNT_FLOOR):
        """Counts ``(K,)`` and extended matrices ``(K, P, 2 (D + 1), 2 (D + 1))`` from
        ``resp @ Φᵀ``.

        The upper left block is the augmented matrix ``A = [[1, μᵀ], [μ, Σ r x xᵀ / n + reg]]``
        about :attr:`centre`, the rest ``[[·, I], [I, c I]]`` (:meth:`factor`); the counts are
        ``n = Σ r + floor`` (PbDlib's 10 eps: an empty component divides by it, not by zero);
        ``reg`` from :meth:`regularizer`. One gather from the scaled sums and three constant
        columns (0, 1 and c) builds the whole matrix, in a buffer of the design's that the next
        call overwrites (EM's M-steps follow one another).
        """
        counts = sums[:, -1] + floor
        work = self._workspace(sums.shape[0])
        np.divide(sums, counts[:, None], out=work.head)
        if reg is not None:
            np.add(work.scaled, reg, out=work.scaled)
        # mode="clip": the indices are in range, and the other modes buffer the output.
        work.scaled.take(self._layout["extended"], axis=1, out=work.extended, mode="clip")
        return counts, work.extended

    def maximize(self, sums, reg):
        """EM's M-step: :meth:`extended`, then their factors (:meth:`factor`) and the
        diagonals that tell a degenerate covariance, in the design's buffers.

        Returns the counts ``(K,)``, the extended matrices, the factors ``(L, L^{-T})`` and
        the diagonals ``(K, P, D)`` of the covariances' Cholesky factors and of the covariances
        themselves; the factors and diagonals are None when the factorisation fails (call
        :meth:`factor` for the verdict). Run it under ``np.errstate(invalid="raise")``:
        NumPy's Cholesky reports a failure through that flag (and otherwise warns).
        """
        counts, extended = self.extended(sums, reg)
        return (counts, *self._factorize(self._workspaces[sums.shape[0]]))

    def factorize(self, A):
        """:meth:`maximize`'s factorisation of augmented matrices ``A`` ``(K, P, D + 1, D + 1)``
        (EM's initial ones): the extended matrices, in the design's buffer, their factors and
        the diagonals, or None for those three (same conditions)."""
        work = self._workspace(A.shape[0])
        E = A.shape[-1]
        work.extended[..., :E, :E] = A  # the other blocks hold their constants
        return self._factorize(work)

    @staticmethod
    def _factorize(work):
        try:
            G.cholesky_lower(work.extended, out=work.factor)
        except (FloatingPointError, np.linalg.LinAlgError):
            return work.extended, None, None, None
        diag = work.augmented_diagonal - work.centred * work.centred
        return work.extended, work.factors, work.root, diag

    def _workspace(self, K):
        """EM's buffers for ``K`` components (:class:`_Workspace`), made at the first use."""
        work = self._workspaces.get(K)
        if work is None:
            work = self._workspaces[K] = _Workspace(self, K)
        return work

    def regularizer(self, reg_covar):
        """``reg_covar`` (a float, or per frame and dimension ``(P, D)``) as the row that
        :meth:`extended` adds to the scaled sums: on the columns of the diagonal second moments,
        so on the diagonal of the augmented matrices' lower block."""
        P, D = self.shape
        reg = np.zeros(self.n_columns + 3)
        reg[self._layout["diagonal"]] = reg_covar  # a float or (P, D), broadcast to (P, D)
        return reg

    def parameters(self, A):
        """Means ``(K, P, D)`` and covariances (the Schur complements, exactly symmetric) of the
        augmented (or extended) matrices."""
        E = self.shape[1] + 1
        centred = A[..., 0, 1:E]
        covariances = A[..., 1:E, 1:E] - centred[..., :, None] * centred[..., None, :]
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

    def extend(self, A):
        """The extended matrices ``[[A, I], [I, c I]]`` of augmented matrices ``A``
        (:meth:`factor`)."""
        E = A.shape[-1]
        template = self._extended.get(A.shape)
        if template is None:  # the constant blocks, once per shape
            template = np.zeros(A.shape[:-2] + (2 * E, 2 * E))
            template[..., E:, :E] = template[..., :E, E:] = np.eye(E)
            template[..., E:, E:] = _EXTENDED_DIAGONAL * np.eye(E)
            self._extended[A.shape] = template
        extended = template.copy()
        extended[..., :E, :E] = A
        return extended

    def factor(self, A):
        """Lower Cholesky factors ``L`` of the augmented matrices ``A`` and their ``L^{-T}``.

        ``A``: augmented matrices ``(..., D + 1, D + 1)`` or their extended matrices
        (:meth:`extend`, :meth:`extended`). One factorisation gives both: the factor of
        ``[[A, I], [I, c I]]`` is ``[[L, 0], [L^{-T}, chol(c I - A^{-1})]]``, and with ``c``
        (``_EXTENDED_DIAGONAL``) far above every entry of ``A^{-1}`` the matrix is SPD whenever
        ``A`` is (LAPACK forms ``L^{-T}`` by the forward substitution of ``L X = I``). Should it
        fail for an ``A`` that is SPD (an inverse beyond the doubles' range), ``L`` and its
        inverse are computed apart. Raises :class:`numpy.linalg.LinAlgError` when ``A`` is not
        SPD.
        """
        E = self.shape[1] + 1
        if A.shape[-1] == E:
            A = self.extend(A)
        try:
            factor = np.linalg.cholesky(A)
        except np.linalg.LinAlgError:
            L = np.linalg.cholesky(A[..., :E, :E])  # raises when A is not SPD
            return L, np.linalg.inv(L).swapaxes(-1, -2)
        return factor[..., :E, :E], factor[..., E:, :E]

    def coefficients(self, weights, factor, half_log_det):
        """Coefficients ``(K, C)`` of ``log π_k + Σ_j log N(x^(j) | μ_k^(j), Σ_k^(j))`` on ``Φ``.

        ``factor``: the lower Cholesky factors ``L`` of the augmented matrices
        (:meth:`extended`) and their ``L^{-T}`` (:meth:`factor`); ``half_log_det`` (K,) half
        the log-determinants of the covariances summed over frames.
        """
        inverse_t = factor[1]  # A^{-1} = L^{-T} L^{-1}
        entries = np.matmul(inverse_t, inverse_t.swapaxes(-1, -2))
        coef = entries.reshape(weights.shape[0], -1) @ self._layout["coef_map"]
        coef[:, -1] += np.log(weights) - half_log_det + self._layout["constant"]
        return coef

    # -- the compiled iteration ------------------------------------------------------------------
    def compiled(self, K):
        """Whether EM on ``K`` components runs :meth:`iterate`: the kernels run
        (:func:`~sklearn_tpgmr._compiled.load`), ``Φ`` is kept, and the data are small enough
        for the loops to beat the NumPy steps (``_COMPILED_MAX_RESPONSIBILITIES``)."""
        if self._phi is None or self.n_points * K > _COMPILED_MAX_RESPONSIBILITIES:
            return False
        return _compiled.load("em") is not None

    def iterate(self, coef, reg, min_count, regular_bound):
        """One EM iteration by the compiled kernel (:func:`._compiled.em.iterate`): the
        E-step with ``coef`` (:meth:`coefficients`), the M-step (:meth:`maximize`, ``reg`` from
        :meth:`regularizer`) and the next E-step's coefficients, which overwrite ``coef``.

        Returns the log-likelihood of every point ``(N,)``, the priors ``(K,)``, the augmented
        matrices ``(K, P, D + 1, D + 1)`` (buffers the next call overwrites) and ``coef``, or
        None in its place when the parameters did not clear the fast degeneracy verdict
        (fewer than ``min_count`` points' worth in a component, a correlation determinant not
        above ``regular_bound``, or a failed factorisation): the caller repairs them.
        """
        work = self._workspace(coef.shape[0])
        if work.compiled is None:
            work.compiled = _CompiledBuffers(self, coef.shape[0], min_count, regular_bound)
        c = work.compiled
        clear = c.kernels.iterate(
            self._phi, coef, c.gather, reg, c.constants, work.log_prob,
            c.log_norm, c.top, c.sums, c.weights, c.augmented, c.lower, c.inverse,
        )  # fmt: skip
        return c.log_norm, c.weights, c.augmented, coef if clear else None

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
        of the responsibilities of the components with ``coef``, which :meth:`extended` reads.
        """
        if self._phi is not None:  # one block: the fewest calls, in a buffer
            log_prob = np.matmul(coef, self._phi, out=self._workspace(coef.shape[0]).log_prob)
            log_norm, resp = normalize_log_prob(log_prob, axis=0)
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
        from the sums ``resp @ Φᵀ`` (counts as in :meth:`extended`)."""
        counts, A = self.extended(sums, floor=floor)
        means, covariances = self.parameters(A)
        if ddof:
            covariances *= (counts / (counts - ddof)).reshape(-1, 1, 1, 1)
        return counts, means, covariances


class _Workspace:
    """EM's buffers for one number of components ``K``, and views into them that stay valid.

    ``scaled`` (K, C + 3): the sums over the counts, then the constants 0, 1 and c that
    :meth:`QuadraticDesign.extended` gathers from (``head``: its first C columns);
    ``extended`` (K, P, 2E, 2E) and ``factor``, its Cholesky factor; ``log_prob`` (K, N) when
    ``Φ`` is kept. The views: ``factors`` (``L``, ``L^{-T}``), ``root`` the diagonal of the
    covariances' factors, ``centred`` the means about the centre and ``augmented_diagonal``
    the diagonal of the second moments ``E[x xᵀ] + reg`` (``(K, P, D)`` each).
    """

    def __init__(self, design, K):
        P, D = design.shape
        E, C = D + 1, design.n_columns
        self.scaled = np.empty((K, C + 3))
        self.scaled[:, C:] = (0.0, 1.0, _EXTENDED_DIAGONAL)
        self.head = self.scaled[:, :C]
        self.extended = design.extend(np.zeros((K, P, E, E)))  # the constant blocks in place
        self.factor = np.empty_like(self.extended)
        self.log_prob = None if design._phi is None else np.empty((K, design.n_points))
        self.factors = self.factor[..., :E, :E], self.factor[..., E:, :E]
        self.root = self.factor.diagonal(0, -2, -1)[..., 1:E]
        self.centred = self.extended[..., 0, 1:E]
        self.augmented_diagonal = self.extended.diagonal(0, -2, -1)[..., 1:E]
        self.compiled = None  # the compiled iteration's (_CompiledBuffers), at its first use


class _CompiledBuffers:
    """The compiled iteration's arrays for one number of components (:meth:`~QuadraticDesign.
    iterate`): the gather of the augmented matrices as int64, the kernel's constants and its
    outputs."""

    def __init__(self, design, K, min_count, regular_bound):
        P, D = design.shape
        E = D + 1
        self.kernels = _compiled.load("em")
        self.gather = np.ascontiguousarray(design._layout["gather"], dtype=np.int64)
        # In the kernel's order: the clip of the log-responsibilities and its exp (NumPy's),
        # the points, the count floor, min_count, regular_bound, the log-density's constant.
        self.constants = np.array(
            [_LOG_FLOOR, np.exp(_LOG_FLOOR), design.n_points, _COUNT_FLOOR, min_count,
             regular_bound, design._layout["constant"]]
        )  # fmt: skip
        self.log_norm, self.top = np.empty(design.n_points), np.empty(design.n_points)
        self.sums = np.empty((K, design.n_columns))
        self.weights = np.empty(K)
        self.augmented = np.empty((K, P, E, E))
        self.lower, self.inverse = np.zeros((E, E)), np.zeros((E, E))
