"""The one EM loop of the package, with the model's E- and M-steps passed in (private).

Every mixture of the package (the TP-GMM of :mod:`~sklearn_tpgmr.mixture`, the parametric GMM of
:mod:`~sklearn_tpgmr.pgmm`) is fitted by :func:`run_em`: the model supplies its parameters and
two functions, the driver owns the loop, PbDlib's stopping rule, the progress printout, the
:class:`~sklearn.exceptions.ConvergenceWarning` and the diagnostics (as scikit-learn's
``BaseMixture.fit_predict`` does for its mixtures through ``_e_step`` / ``_m_step``).
"""

import time
import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning

__all__ = ["MIN_ITER", "normalize_log_prob", "run_em"]

# PbDlib runs at least this many EM iterations before testing convergence (nbMinSteps).
MIN_ITER = 5
_LOG_FLOOR = -600.0


def normalize_log_prob(log_prob, axis=0):
    """Log-normaliser and responsibilities of finite log-probabilities, along ``axis``.

    A plain max / exp / sum (scipy's ``logsumexp`` handles infinities and signs, which EM's
    log-probabilities never have, at several times the cost on small arrays). The
    responsibilities overwrite ``log_prob``.
    """
    # The ufuncs' own reductions: the array methods add a Python call each.
    top = np.maximum.reduce(log_prob, axis=axis, keepdims=True)
    resp = np.subtract(log_prob, top, out=log_prob)
    # Below e^-600 of the largest, a term changes no sum (nor, at 1e-261, any product after it);
    # clipped there, exp and the products that follow stay off the slow path of subnormals.
    np.maximum(resp, _LOG_FLOOR, out=resp)
    np.exp(resp, out=resp)
    total = np.add.reduce(resp, axis=axis, keepdims=True)
    resp /= total
    log_norm = np.log(total)
    log_norm += top
    return log_norm.squeeze(axis), resp


def run_em(params, e_step, m_step, *, tol, max_iter, repair=None, verbose=0, name="EM", stacklevel):
    """Iterate E- and M-steps until the average log-likelihood gains less than ``tol``.

    Parameters
    ----------
    params : object
        The initial model parameters, passed to the steps as they are (a tuple of arrays, say).
    e_step : callable
        ``e_step(params) -> (log_norm, resp)``: the log-likelihood of every point, ``(N,)``, and
        the responsibilities in whatever layout ``m_step`` takes.
    m_step : callable or None
        ``m_step(resp) -> params``; None when ``e_step`` runs both steps (a compiled
        iteration): ``e_step(params) -> (log_norm, params)``.
    tol : float
        Stop when the average log-likelihood improves by less than this, after
        :data:`MIN_ITER` iterations (PbDlib's rule).
    max_iter : int
        Most iterations.
    repair : callable, default=None
        ``repair(params, n_iter) -> (params, changed)`` after every M-step (re-seeding degenerate
        components, say); the first comparison after a change spans it and is no test.
    verbose : int, default=0
        Print the average log-likelihood of every iteration when positive, and the seconds each
        iteration took when 2 or more.
    name : str, default="EM"
        What the printout and the warning call the loop.
    stacklevel : int
        Of the ConvergenceWarning, counted from the caller of ``run_em`` (1 = that caller).

    Returns
    -------
    params : object
        The fitted parameters.
    diagnostics : dict
        ``converged``, ``n_iter``, ``lower_bound`` and ``lower_bounds`` (the average
        log-likelihood of the model before each M-step, as PbDlib records it).
    """
    lower_bounds = []
    converged = False
    after = 0  # the first iteration whose comparison is a test
    for n_iter in range(1, max_iter + 1):
        start = time.perf_counter()
        log_norm, resp = e_step(params)
        params = resp if m_step is None else m_step(resp)
        lower_bounds.append(float(np.add.reduce(log_norm)) / log_norm.shape[0])  # np.mean's sum
        if verbose:
            took = f" ({time.perf_counter() - start:.3g} s)" if verbose >= 2 else ""
            print(f"{name} iteration {n_iter}: average log-likelihood {lower_bounds[-1]:.6f}{took}")
        if repair is not None:
            params, changed = repair(params, n_iter)
            if changed:
                after = n_iter + 1
        if n_iter > max(MIN_ITER, after) and lower_bounds[-1] - lower_bounds[-2] < tol:
            converged = True
            break
    if not converged:
        warnings.warn(
            f"{name} did not converge in max_iter={max_iter} iterations (last change of the "
            f"average log-likelihood {lower_bounds[-1] - lower_bounds[-2]:.3g} >= tol={tol}). "
            "Increase max_iter or tol.",
            ConvergenceWarning,
            stacklevel=stacklevel + 1,
        )
    return params, {
        "converged": converged,
        "n_iter": n_iter,
        "lower_bound": lower_bounds[-1],
        "lower_bounds": np.asarray(lower_bounds),
    }
