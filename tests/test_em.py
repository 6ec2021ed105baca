"""The one EM driver (``_em.run_em``) with toy steps: stopping rule, repairs, warning, printout."""

import numpy as np
import pytest
from sklearn.exceptions import ConvergenceWarning

from sklearn_tpgmr._em import MIN_ITER, normalize_log_prob, run_em


def _steps(gains):
    """E/M steps whose average log-likelihood after iteration i is ``cumsum(gains)[i - 1]``."""
    levels = np.cumsum(gains)

    def e_step(i):
        return np.full(4, levels[i]), i  # the "responsibilities" carry the iteration

    def m_step(i):
        return i + 1

    return e_step, m_step


def test_stops_at_the_first_small_gain_after_the_minimum_iterations():
    gains = [1.0] * 8 + [1e-9] * 10
    params, diag = run_em(0, *_steps(gains), tol=1e-6, max_iter=50, stacklevel=1)
    assert diag["converged"] and diag["n_iter"] == 9 and params == 9
    np.testing.assert_array_equal(diag["lower_bounds"], np.cumsum(gains)[:9])
    assert diag["lower_bound"] == diag["lower_bounds"][-1]
    # A small gain before MIN_ITER iterations is no test (PbDlib's nbMinSteps).
    _, diag = run_em(0, *_steps([1.0] + [0.0] * 20), tol=1e-6, max_iter=50, stacklevel=1)
    assert diag["n_iter"] == MIN_ITER + 1


def test_the_comparison_spanning_a_repair_is_no_test():
    def repair(params, n_iter):
        return params, n_iter == 7

    gains = [1.0] * 6 + [0.0] * 20
    _, plain = run_em(0, *_steps(gains), tol=1e-6, max_iter=50, stacklevel=1)
    _, repaired = run_em(0, *_steps(gains), tol=1e-6, max_iter=50, repair=repair, stacklevel=1)
    assert plain["n_iter"] == 7 and repaired["n_iter"] == 9


def test_warns_when_max_iter_is_reached_and_prints_progress(capsys):
    with pytest.warns(ConvergenceWarning, match="toy EM did not converge in max_iter=8") as rec:
        _, diag = run_em(
            0, *_steps([1.0] * 20), tol=1e-6, max_iter=8, verbose=1, name="toy EM", stacklevel=1
        )
    assert rec[0].filename == __file__  # stacklevel=1 points at run_em's caller
    assert not diag["converged"] and diag["n_iter"] == 8
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 8 and out[2] == "toy EM iteration 3: average log-likelihood 3.000000"


def test_normalize_log_prob_matches_logsumexp():
    from scipy.special import logsumexp

    rng = np.random.default_rng(0)
    log_prob = rng.normal(scale=300.0, size=(5, 7))
    for axis in (0, 1):
        log_norm, resp = normalize_log_prob(log_prob.copy(), axis=axis)
        np.testing.assert_allclose(log_norm, logsumexp(log_prob, axis=axis), rtol=1e-14)
        np.testing.assert_allclose(
            resp, np.exp(log_prob - logsumexp(log_prob, axis=axis, keepdims=True)), atol=1e-15
        )
