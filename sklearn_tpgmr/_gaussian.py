"""Batched Gaussian algebra on stacked arrays.

Every function takes arrays with arbitrary leading batch axes (queries, steps, components,
frames) and works on the trailing vector / matrix axes, so that callers never loop in Python.
Densities are handled in log space; products are formed by adding (scaled) precisions.
"""

import numpy as np

try:  # NumPy's batched Cholesky itself, without np.linalg.cholesky's checks and error state
    from numpy.linalg._umath_linalg import cholesky_lo as _cholesky_lo
except ImportError:  # pragma: no cover - a NumPy without it: the public function
    _cholesky_lo = None

_LOG_2PI = np.log(2.0 * np.pi)


def symmetrize(S):
    """``(S + S^T) / 2`` over the last two axes."""
    return 0.5 * (S + np.swapaxes(S, -1, -2))


def cholesky(S, name="covariance"):
    """Lower Cholesky factors, with an error that says what is wrong when ``S`` is not SPD."""
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise ValueError(
            f"a {name} matrix is not symmetric positive definite; increase reg_covar, or check "
            "for duplicated or constant features."
        ) from None


def cholesky_lower(S, out=None):
    """Lower Cholesky factors of symmetric matrices ``(..., n, n)`` by NumPy's batched gufunc,
    without ``np.linalg.cholesky``'s wrapper (as costly as the factorisation on small matrices).

    The one place that uses NumPy's private gufunc; a NumPy without it gets the public function.
    Call it under ``np.errstate(invalid="raise")``: a failure then raises FloatingPointError
    (LinAlgError from the public function) instead of warning and returning NaN.
    """
    if _cholesky_lo is None:
        L = np.linalg.cholesky(S)
        if out is None:
            return L
        out[...] = L
        return out
    return _cholesky_lo(S, signature="d->d", out=out)


def cholesky_or_none(S):
    """Lower Cholesky factors of symmetric matrices ``(..., n, n)``, or None when one of them is
    not positive definite (for callers with a fallback that gives the verdict)."""
    with np.errstate(invalid="raise"):
        try:
            return cholesky_lower(S)
        except (FloatingPointError, np.linalg.LinAlgError):
            return None


def inv_spd(S, name="covariance"):
    """Inverse of symmetric positive-definite matrices through their Cholesky factors."""
    L = cholesky(S, name)
    L_inv = np.linalg.inv(L)  # LAPACK's gesv with B = I, as np.linalg.solve(L, I), without I
    return np.swapaxes(L_inv, -1, -2) @ L_inv


def log_pdf(x, mean, cov):
    """Log-density of ``N(mean, cov)`` at ``x``, broadcast over leading axes.

    Parameters
    ----------
    x, mean : ndarray of shape (..., D)
    cov : ndarray of shape (..., D, D)

    Returns
    -------
    log_density : ndarray of shape (...)
    """
    L = cholesky(cov)
    # Invert the factors on the covariances' own batch shape, then apply them to every point.
    L_inv = np.linalg.solve(L, np.broadcast_to(np.eye(L.shape[-1]), L.shape))
    z = np.einsum("...ij,...j->...i", L_inv, np.asarray(x) - mean)
    log_det = 2.0 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
    return -0.5 * (mean.shape[-1] * _LOG_2PI + log_det + np.sum(z * z, axis=-1))


def condition(mean, cov, x_in, n_in=1):
    """Gaussian of the trailing dimensions given the first ``n_in`` ones.

    Parameters
    ----------
    mean : ndarray of shape (..., D)
    cov : ndarray of shape (..., D, D)
    x_in : ndarray of shape (..., n_in)
        Values of the input dimensions.

    Returns
    -------
    mean_out : ndarray of shape (..., D - n_in)
    cov_out : ndarray of shape (..., D - n_in, D - n_in)
    log_marginal : ndarray of shape (...)
        Log-density of the input marginal at ``x_in`` (the GMR responsibilities' kernel).
    """
    S_ii = cov[..., :n_in, :n_in]
    S_oi = cov[..., n_in:, :n_in]
    S_oo = cov[..., n_in:, n_in:]
    gain = np.swapaxes(np.linalg.solve(S_ii, np.swapaxes(S_oi, -1, -2)), -1, -2)
    diff = x_in - mean[..., :n_in]
    mean_out = mean[..., n_in:] + np.einsum("...ij,...j->...i", gain, diff)
    cov_out = symmetrize(S_oo - gain @ np.swapaxes(S_oi, -1, -2))
    return mean_out, cov_out, log_pdf(x_in, mean[..., :n_in], S_ii)


def responsibilities(log_weights, axis=-1):
    """Normalise log-weights into probabilities along ``axis`` (softmax, in log space)."""
    # A plain max / exp / sum: scipy's logsumexp also handles signs and infinities, which
    # log-weights never need, at several times the cost on small arrays.
    resp = np.exp(log_weights - log_weights.max(axis=axis, keepdims=True))
    resp /= resp.sum(axis=axis, keepdims=True)
    return resp


def mix_moments(resp, means, covs):
    """Mean and covariance of a Gaussian mixture (law of total covariance).

    Parameters
    ----------
    resp : ndarray of shape (..., K)
    means : ndarray of shape (..., K, D)
    covs : ndarray of shape (..., K, D, D) or None

    Returns
    -------
    mean : ndarray of shape (..., D)
    cov : ndarray of shape (..., D, D) or None
    """
    mean = np.einsum("...k,...kd->...d", resp, means)
    if covs is None:
        return mean, None
    dev = means - mean[..., None, :]
    cov = np.einsum("...k,...kij->...ij", resp, covs) + np.einsum(
        "...k,...ki,...kj->...ij", resp, dev, dev
    )
    return mean, symmetrize(cov)


def gmr(log_priors, means, covs, x_in, n_in=1, return_cov=True):
    """Gaussian mixture regression: the moment-matched conditional ``p(out | in = x_in)``.

    Parameters
    ----------
    log_priors : ndarray of shape (..., K)
    means : ndarray of shape (..., K, D)
    covs : ndarray of shape (..., K, D, D)
    x_in : ndarray of shape (..., n_in)
        Inputs, broadcast against the batch axes (one per query / step).

    Returns
    -------
    mean : ndarray of shape (..., D - n_in)
    cov : ndarray of shape (..., D - n_in, D - n_in) or None
    """
    mean_k, cov_k, log_marg = condition(means, covs, np.asarray(x_in)[..., None, :], n_in)
    resp = responsibilities(log_priors + log_marg)
    return mix_moments(resp, mean_k, cov_k if return_cov else None)


# -- small matrices stored entry by entry -------------------------------------------------------
# The reproduction solves millions of tiny (d x d, d = 2 or 3) systems. LAPACK's batched calls
# cost ~10 us per call plus ~0.1 us per matrix; with the entries of the matrices as separate
# arrays ("structure of arrays", matrix axes first) an unrolled LDL^T factorisation (Cholesky
# without square roots; one reciprocal per pivot, no other division) is a few dozen element-wise
# operations over the whole batch. The loops below run over the matrix indices (at most d^3 / 6
# steps), never over data.


def ldl_soa(M, name="covariance"):
    """``M = L D L^T`` factors of SPD matrices stored entry by entry.

    Parameters
    ----------
    M : ndarray of shape (d, d, ...)
        ``M[i, j]`` holds entry ``(i, j)`` of every matrix (any batch shape, views welcome); only
        the lower triangle is read.
    name : str, default="covariance"
        What the matrices are, for the error message.

    Returns
    -------
    factors : tuple
        ``(L, inv_pivots)``: ``L[i][j]`` (``j < i``) the entries of the unit lower-triangular
        factor, ``inv_pivots[i]`` the reciprocals of the diagonal of ``D``.

    Raises
    ------
    ValueError
        If a pivot is not positive (the matrix is not positive definite).
    """
    d = M.shape[0]
    L = [[None] * i for i in range(d)]
    LD = [[None] * i for i in range(d)]  # L[i][k] * D[k]
    inv_pivots = [None] * d
    for j in range(d):
        pivot = M[j, j]
        for k in range(j):
            pivot = pivot - L[j][k] * LD[j][k]
        if not pivot.min() > 0:  # NaN fails too
            raise ValueError(
                f"a {name} matrix is not symmetric positive definite; increase reg_covar, or "
                "check for duplicated or constant features."
            )
        inv_pivots[j] = 1.0 / pivot
        for i in range(j + 1, d):
            s = M[i, j]
            for k in range(j):
                s = s - L[i][k] * LD[j][k]
            LD[i][j] = s
            L[i][j] = s * inv_pivots[j]
    return L, inv_pivots


def ldl_solve_soa(factors, rhs, out=None):
    """Solve ``L D L^T x = rhs`` with factors from :func:`ldl_soa`.

    Parameters
    ----------
    factors : tuple
    rhs : ndarray of shape (d, ...)
        ``rhs[i]`` is entry ``i`` of every right-hand side; it broadcasts against the factors'
        entries (an extra axis holds several right-hand sides at once).
    out : ndarray of shape (d, ...), default=None
        Where to write the solutions.

    Returns
    -------
    x : ndarray of shape (d, ...)
    """
    L, inv_pivots = factors
    d = len(L)
    x = [None] * d
    for i in range(d):
        s = rhs[i]
        for k in range(i):
            s = s - L[i][k] * x[k]
        x[i] = s
    for i in reversed(range(d)):
        if out is None:
            s = x[i] * inv_pivots[i]
            out = np.empty((d,) + s.shape)
            out[i] = s
            s = out[i]
        else:
            s = np.multiply(x[i], inv_pivots[i], out=out[i])
        for k in range(i + 1, d):
            s -= L[k][i] * out[k]
    return out


def ldl_inv_soa(factors, out=None):
    """Inverses ``(L D L^T)^{-1} = L^{-T} D^{-1} L^{-1}`` entry by entry, ``(d, d, ...)``.

    ``out``: where to write them (a ``(d, d, ...)`` array, views welcome).
    """
    L, inv_pivots = factors
    d = len(L)
    W = [[None] * i for i in range(d)]  # strictly lower entries of L^{-1} (unit diagonal)
    for j in range(d):
        for i in range(j + 1, d):
            s = -L[i][j]
            for k in range(j + 1, i):
                s = s - L[i][k] * W[k][j]
            W[i][j] = s
    # WD[k][i] = W[k][i] / D[k], once per entry; entry (i, j), i >= j, of the inverse is
    # 1 / D[i] (i = j) or WD[i][j] (i > j), plus sum_{k > i} WD[k][i] W[k][j].
    WD = [[W[k][i] * inv_pivots[k] for i in range(k)] for k in range(d)]
    if out is None:
        shape = np.broadcast_shapes(*(p.shape for p in inv_pivots))
        out = np.empty((d, d) + shape)
    for i in range(d):
        for j in range(i + 1):
            s = inv_pivots[i] if i == j else WD[i][j]
            for k in range(i + 1, d):
                s = s + WD[k][i] * W[k][j]
            out[i, j] = s
            if i != j:
                out[j, i] = s
    return out
