"""One EM iteration of the TP-GMM on its quadratic features, compiled (private).

The twin of :meth:`~sklearn_tpgmr._design.QuadraticDesign.expectations` (the E-step and the
M-step's sums), :meth:`~sklearn_tpgmr._design.QuadraticDesign.maximize` (the augmented matrices
from the sums, their Cholesky factors and the fast degeneracy verdict of
:func:`~sklearn_tpgmr.mixture._clearly_healthy`) and
:meth:`~sklearn_tpgmr._design.QuadraticDesign.coefficients` (the next E-step's coefficients),
in one call: the same arithmetic, with loops in place of the three dozen NumPy calls whose fixed
cost an iteration on small data is. The two products over the points are BLAS's, called from the
kernel (the same results as NumPy's); the loops over the components' small matrices sum in their
own order, which differs from LAPACK's in the last digit.
"""

import numpy as np

from . import jit


@jit
def component_max(log_prob, top):
    """``top`` (N,): the largest of ``log_prob`` (K, N) over the components (NaN propagates, as
    with np.maximum)."""
    K, N = log_prob.shape
    for n in range(N):
        top[n] = log_prob[0, n]
    for k in range(1, K):
        for n in range(N):
            v = log_prob[k, n]
            if not v <= top[n]:
                top[n] = v


@jit
def clipped_exp(v, floor, exp_floor):
    """``exp(max(v, floor))`` of ``v <= 0``: 1 at 0 and ``exp_floor`` (NumPy's) below ``floor``
    without calling exp."""
    if v == 0.0:
        return 1.0
    if v < floor:
        return exp_floor
    return np.exp(v)


@jit
def normalize(log_prob, floor, exp_floor, log_norm, top):
    """Responsibilities over the components (overwriting ``log_prob`` (K, N)) and the
    log-normalisers ``log_norm`` (N,), as :func:`~sklearn_tpgmr._em.normalize_log_prob`: terms
    below ``floor`` of the largest count as ``exp_floor``; ``top`` (N,) is work space. Component
    by component along the points, where the branches come in runs (a component is far from the
    points of other times) and the divisions vectorise."""
    K, N = log_prob.shape
    component_max(log_prob, top)
    total = log_norm  # the sums over the components, in NumPy's order, until the last pass
    for k in range(K):
        for n in range(N):
            e = clipped_exp(log_prob[k, n] - top[n], floor, exp_floor)
            log_prob[k, n] = e
            total[n] = e if k == 0 else total[n] + e
    for k in range(K):
        for n in range(N):
            log_prob[k, n] /= total[n]
    for n in range(N):
        # The others below half an ulp of the largest: log 1 = 0.
        log_norm[n] = top[n] if total[n] == 1.0 else np.log(total[n]) + top[n]


@jit
def cholesky_into(A, L):
    """Lower Cholesky factor ``L`` of a small symmetric matrix ``A``; False when a pivot is not
    positive (``A`` is not positive definite)."""
    E = A.shape[0]
    for j in range(E):
        s = A[j, j]
        for m in range(j):
            s -= L[j, m] * L[j, m]
        if not s > 0.0:
            return False
        root = np.sqrt(s)
        L[j, j] = root
        for i in range(j + 1, E):
            t = A[i, j]
            for m in range(j):
                t -= L[i, m] * L[j, m]
            L[i, j] = t / root
    return True


@jit
def lower_inverse_into(L, W):
    """``W = L^{-1}`` of a lower-triangular ``L`` by forward substitution (lower triangle)."""
    E = L.shape[0]
    for j in range(E):
        W[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, E):
            t = 0.0
            for m in range(j, i):
                t -= L[i, m] * W[m, j]
            W[i, j] = t / L[i, i]


@jit
def maximize(sums, gather, reg, n_points, count_floor, min_count, regular_bound, weights, A):
    """The M-step from the sums ``resp @ Φᵀ`` (K, C): priors ``weights`` (K,) and augmented
    matrices ``A`` (K, P, E, E) (:meth:`QuadraticDesign.extended`'s upper left blocks); whether
    :func:`~sklearn_tpgmr.mixture._clearly_healthy` clears them (no component with fewer than
    ``min_count`` points' worth, every correlation matrix's determinant above
    ``regular_bound``)."""
    K, C = sums.shape
    P, E = gather.shape[0], gather.shape[1]
    smallest = np.inf
    for k in range(K):
        counts = sums[k, C - 1] + count_floor
        weights[k] = counts / n_points
        smallest = min(smallest, weights[k])
        for p in range(P):
            for i in range(E):
                for j in range(E):
                    c = gather[p, i, j]
                    A[k, p, i, j] = sums[k, c] / counts + reg[c]
            A[k, p, 0, 0] = 1.0
    return smallest * n_points >= min_count


@jit
def correlation_determinant(M, L):
    """The determinant of the correlation matrix of the covariance in the augmented matrix
    ``M`` from its Cholesky factor ``L``: ``Π L_ii² / Σ_ii`` (``Σ_ii = M_ii - M_0i²``), in
    :func:`~sklearn_tpgmr.mixture._clearly_regular`'s order."""
    ratio = 1.0
    for i in range(1, M.shape[0]):
        root, centred = L[i, i], M[0, i]
        ratio *= root * root / (M[i, i] - centred * centred)
    return ratio


@jit
def frame_coefficients(W, gather, coef):
    """One frame's log-density coefficients (:meth:`QuadraticDesign.coefficients`) from
    ``W = L^{-1}`` (``A^{-1} = Wᵀ W``) into ``coef`` (C,) at the columns ``gather`` (E, E);
    returns the frame's term of the constant column, ``-½ (A^{-1})_00``."""
    E = W.shape[0]
    ones = 0.0
    for i in range(E):
        for j in range(i, E):
            s = 0.0
            for m in range(j, E):
                s += W[m, i] * W[m, j]
            if i == 0 and j == 0:
                ones = -0.5 * s
            elif i == 0:
                coef[gather[0, j]] = -s  # -Λμ
            elif i == j:
                coef[gather[i, i]] = -0.5 * s
            else:
                coef[gather[i, j]] = -s
    return ones


@jit
def coefficients(weights, A, gather, constant, regular_bound, coef, L, W):
    """The next E-step's coefficients ``coef`` (K, C) (:meth:`QuadraticDesign.coefficients`)
    from priors and augmented matrices (K, P, E, E), through each matrix's Cholesky factor ``L``
    and its inverse ``W`` (E, E work arrays). False when a factorisation fails or a correlation
    matrix's determinant is not above ``regular_bound`` (then
    :func:`~sklearn_tpgmr.mixture._repair` decides)."""
    K, P, E = A.shape[0], A.shape[1], A.shape[2]
    C = coef.shape[1]
    for k in range(K):
        half_log_det = 0.0
        ones = 0.0
        for p in range(P):
            M = A[k, p]
            if not cholesky_into(M, L) or not correlation_determinant(M, L) > regular_bound:
                return False
            for i in range(1, E):
                half_log_det += np.log(L[i, i])
            lower_inverse_into(L, W)
            ones += frame_coefficients(W, gather[p], coef[k])
        coef[k, C - 1] = ones + (np.log(weights[k]) - half_log_det + constant)
    return True


@jit
def iterate(phi, coef, gather, reg, constants, log_prob, log_norm, top, sums, weights, A, L, W):
    """One EM iteration: the E-step with ``coef`` (K, C), the M-step into ``weights`` and ``A``,
    the next coefficients into ``coef``; ``log_norm`` (N,) the points' log-likelihoods; ``top``
    (N,), ``sums`` (K, C), ``L`` and ``W`` (E, E) work space.

    ``constants``: the clip of the log-responsibilities and its exp, the number of points, the
    count floor, the smallest count, the determinant bound and the log-density's constant.
    Returns whether the M-step's parameters cleared the fast degeneracy verdict (``coef`` is
    then valid; otherwise the caller repairs them and computes their coefficients itself).
    """
    floor, exp_floor, n_points, count_floor, min_count, bound, constant = (
        constants[0],
        constants[1],
        constants[2],
        constants[3],
        constants[4],
        constants[5],
        constants[6],
    )
    np.dot(coef, phi, log_prob)  # BLAS, as the NumPy E-step's products
    normalize(log_prob, floor, exp_floor, log_norm, top)
    np.dot(log_prob, phi.T, sums)
    if not maximize(sums, gather, reg, n_points, count_floor, min_count, bound, weights, A):
        return False
    return coefficients(weights, A, gather, constant, bound, coef, L, W)
