"""The compiled EM iteration (``sklearn_tpgmr._compiled.em``, ``QuadraticDesign.iterate``).

One iteration is checked against the NumPy steps it replaces (``expectations``, ``maximize``,
the next ``coefficients``) and against an EM step written out with SciPy's Gaussian
log-density and plain weighted moments per frame and component, on shapes other than Data02's;
whole fits with the kernels on and off (``SKLEARN_TPGMR_NUMBA=0``) must agree to 1e-12 with the
same number of iterations, on every data set at hand and on data whose components empty or
collapse (the same warnings, re-seeds and errors both ways).
"""

import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import make_demos
from numpy.testing import assert_allclose
from scipy.special import logsumexp
from scipy.stats import multivariate_normal
from sklearn.exceptions import ConvergenceWarning

from sklearn_tpgmr import TPGMM, TPGMR, _compiled
from sklearn_tpgmr import _design as design_module
from sklearn_tpgmr._design import QuadraticDesign
from sklearn_tpgmr.frames import from_affine
from sklearn_tpgmr.mixture import (
    _MIN_COUNT,
    _coefficients,
    _regular_bound,
    fit_tpgmm,
    local_data,
)

MORE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "more"
# (points, frames, dimensions per frame, components): d = 2 and 3, P = 2 and 3, odd K, one
# component, one frame.
SHAPES = [(150, 2, 3, 3), (257, 3, 4, 5), (90, 3, 3, 1), (64, 1, 4, 7), (200, 2, 4, 2)]
REG = 1e-3


@pytest.fixture
def kernels(monkeypatch):
    """The compiled kernels on, even where the run switches them off (SKLEARN_TPGMR_NUMBA=0)."""
    pytest.importorskip("numba", reason="numba (the speed extra) is not installed")
    monkeypatch.setenv(_compiled.ENV, "1")


def _problem(shape, seed=0):
    """Local data with time in [0, 1], a mixture over them that explains them (means on data
    points, covariances about the data's spread) and random priors."""
    N, P, D, K = shape
    rng = np.random.default_rng(seed)
    scales = 10.0 ** rng.uniform(-1.0, 1.0, (P, D))
    data = rng.uniform(-1.0, 1.0, (P, D)) + scales * rng.standard_normal((N, P, D))
    data[..., 0] = np.linspace(0.0, 1.0, N)[:, None]
    scales[:, 0] = 1.0
    means = data[rng.choice(N, K, replace=False)]
    A = rng.standard_normal((K, P, D, D))
    covariances = (
        (A @ np.swapaxes(A, -1, -2) + D * np.eye(D))
        * scales[..., None]
        * scales[..., None, :]
        / (4 * D)
    )
    return data, rng.dirichlet(np.ones(K)), means, covariances


def _numpy_iteration(design, weights, means, covariances, reg):
    """The NumPy steps the kernel replaces: E-step, M-step, the next E-step's coefficients."""
    coef = _coefficients(design, weights, design.augment(means, covariances))
    log_norm, sums = design.expectations(coef)
    with np.errstate(invalid="raise"):
        counts, extended, factor, root, diag = design.maximize(sums, reg)
    half_log_det = np.add.reduce(np.log(root), axis=(1, 2))
    weights = counts / design.n_points
    next_coef = _coefficients(design, weights, extended, factor, half_log_det)
    return log_norm.copy(), weights, *design.parameters(extended), next_coef


def _compiled_iteration(design, weights, means, covariances, reg):
    coef = _coefficients(design, weights, design.augment(means, covariances))
    bound = _regular_bound(means.shape[-1])
    log_norm, weights, augmented, coef = design.iterate(coef, reg, _MIN_COUNT, bound)
    return log_norm, weights, *design.parameters(augmented), coef


def _written_out_iteration(data, weights, means, covariances, reg_covar):
    """EM's step written out: SciPy log-densities per frame and component, logsumexp, and the
    weighted means and covariances (two-pass) per frame and component, plus the regulariser."""
    N, P, D = data.shape
    K = weights.shape[0]
    log_prob = np.log(weights)[None, :].repeat(N, axis=0)
    for k in range(K):
        for j in range(P):
            log_prob[:, k] += multivariate_normal(means[k, j], covariances[k, j]).logpdf(data[:, j])
    log_norm = logsumexp(log_prob, axis=1)
    resp = np.exp(log_prob - log_norm[:, None])
    counts = resp.sum(axis=0) + 10 * np.finfo(float).eps
    new_means = np.einsum("nk,njd->kjd", resp, data) / counts[:, None, None]
    new_covs = np.empty((K, P, D, D))
    for k in range(K):
        for j in range(P):
            diff = data[:, j] - new_means[k, j]
            new_covs[k, j] = (resp[:, k, None] * diff).T @ diff / counts[k] + reg_covar * np.eye(D)
    return log_norm, counts / N, new_means, new_covs


@pytest.mark.parametrize("shape", SHAPES)
def test_an_iteration_is_the_numpy_steps_and_the_step_written_out(kernels, shape):
    data, weights, means, covariances = _problem(shape)
    design = QuadraticDesign(data)
    reg = design.regularizer(REG)
    assert design.compiled(shape[-1])
    got = _compiled_iteration(design, weights, means, covariances, reg)
    twin = _numpy_iteration(QuadraticDesign(data), weights, means, covariances, reg)
    for name, a, b in zip(
        ["log_norm", "weights", "means", "covariances", "coef"], got, twin, strict=True
    ):
        assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max(), err_msg=name)
    written = _written_out_iteration(data, weights, means, covariances, REG)
    for name, a, b in zip(
        ["log_norm", "weights", "means", "covariances"], got[:4], written, strict=True
    ):
        assert_allclose(a, b, rtol=1e-9, atol=1e-10 * np.abs(b).max(), err_msg=name)
    # The next coefficients are the E-step's of the new parameters: its log-probabilities.
    next_log_prob = design.log_prob(got[4]).T
    expected = _written_out_iteration(data, *got[1:4], REG)[0]
    assert_allclose(logsumexp(next_log_prob, axis=1), expected, rtol=1e-9)


def test_zero_responsibilities_and_an_empty_component_are_told_not_cleared(kernels):
    # A component far from every point takes no responsibility (below e^-600 of the others):
    # its count is PbDlib's floor, so the fast verdict does not clear and the caller repairs.
    data, weights, means, covariances = _problem((120, 2, 3, 3), seed=1)
    means = means.copy()
    means[1] += 1e3
    design = QuadraticDesign(data)
    log_norm, new_weights, augmented, coef = design.iterate(
        _coefficients(design, weights, design.augment(means, covariances)),
        design.regularizer(REG),
        _MIN_COUNT,
        _regular_bound(3),
    )
    assert coef is None
    assert new_weights[1] * 120 < 1e-14 and np.isfinite(log_norm).all()  # the floor, 10 eps
    twin = _numpy_iteration(design, weights, means, covariances, design.regularizer(REG))
    assert_allclose(new_weights, twin[1], rtol=1e-12, atol=1e-300)


def test_a_matrix_that_is_not_positive_definite_is_told_not_cleared(kernels):
    # An augmented matrix whose covariance block is not positive definite: NumPy's factor
    # raises, the kernel's coefficients say False (the caller then repairs, as after NumPy's).
    from sklearn_tpgmr._compiled import em as kernels

    data, weights, means, covariances = _problem((40, 2, 3, 3), seed=2)
    covariances[2, 1] = np.diag([1.0, -1e-3, 1.0])
    design = QuadraticDesign(data)
    A = design.augment(means, covariances)
    with pytest.raises(np.linalg.LinAlgError):
        design.factor(A)
    gather = np.ascontiguousarray(design._layout["gather"], dtype=np.int64)
    coef, work = np.zeros((3, design.n_columns)), np.zeros((2, 4, 4))
    assert not kernels.coefficients(weights, A, gather, 0.0, 0.0, coef, *work)
    covariances[2, 1] = np.eye(3)
    assert kernels.coefficients(weights, design.augment(means, covariances), gather, 0.0, 0.0,
                                coef, *work)  # fmt: skip


def test_the_compiled_iteration_runs_only_where_it_pays(monkeypatch):
    data = _problem((150, 2, 3, 3))[0]
    design = QuadraticDesign(data)
    monkeypatch.setenv(_compiled.ENV, "0")
    assert not design.compiled(3)
    monkeypatch.setenv(_compiled.ENV, "1")
    pytest.importorskip("numba", reason="numba (the speed extra) is not installed")
    assert design.compiled(3)
    monkeypatch.setattr(design_module, "_COMPILED_MAX_RESPONSIBILITIES", 150 * 2)
    assert design.compiled(2) and not design.compiled(3)
    assert not QuadraticDesign(data, cache_doubles=0).compiled(3)  # Φ rebuilt in blocks


# -- whole fits, kernels on and off --------------------------------------------------------------
def _fits(monkeypatch, fit):
    """``fit()`` with the kernels on and off: (result, ConvergenceWarning messages) each; the
    compiled iteration must have run with them on, and only then."""
    calls = []
    iterate = QuadraticDesign.iterate

    def counted(self, *args):
        calls.append(1)
        return iterate(self, *args)

    monkeypatch.setattr(QuadraticDesign, "iterate", counted)
    out = []
    for flag in ("1", "0"):
        monkeypatch.setenv(_compiled.ENV, flag)
        calls.clear()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = fit()
        assert bool(calls) == (flag == "1")
        messages = [str(w.message) for w in caught if issubclass(w.category, ConvergenceWarning)]
        out.append((result, messages))
    return out


def _assert_same_fit(on, off):
    assert on.n_iter_ == off.n_iter_ and on.converged_ == off.converged_
    for name in ("weights_", "means_", "covariances_", "lower_bounds_"):
        a, b = getattr(on, name), getattr(off, name)
        assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()), err_msg=name)


def _more_sets():
    if not MORE.is_dir():
        return []
    return sorted(MORE.glob("*.npz"))


@pytest.mark.parametrize("init_params", ["time", "kmeans", "random"])
@pytest.mark.parametrize("n_components", [3, 5])
def test_fits_on_reaching_data_are_the_same_with_kernels_on_and_off(
    kernels, monkeypatch, init_params, n_components
):
    X, F = make_demos(4, 60, random_state=3)
    (on, w_on), (off, w_off) = _fits(
        monkeypatch,
        lambda: TPGMR(n_components, init_params=init_params, random_state=0).fit(X, F),
    )
    _assert_same_fit(on, off)
    assert w_on == w_off
    assert_allclose(on.predict(F), off.predict(F), rtol=0, atol=1e-12)


def test_data02_fit_is_the_same_with_kernels_on_and_off(kernels, monkeypatch, data02):
    times = 1e-3 * np.arange(1, 201)
    for tol in (1e-5, 1e-10):
        (on, _), (off, _) = _fits(
            monkeypatch, lambda tol=tol: TPGMR(3, times=times, tol=tol).fit(data02.X, data02.frames)
        )
        _assert_same_fit(on, off)


@pytest.mark.parametrize("path", _more_sets(), ids=lambda p: p.stem)
def test_fits_on_more_data_sets_are_the_same_with_kernels_on_and_off(kernels, monkeypatch, path):
    with np.load(path) as f:
        X, F, times = f["X"], from_affine(f["A"], f["b"]), f["times"]
    for K in (3, 5):
        (on, _), (off, _) = _fits(
            monkeypatch,
            lambda K=K: TPGMM(K, times=times, reg_covar_scale="relative").fit(X, F),
        )
        _assert_same_fit(on, off)


def test_three_frames_in_three_dimensions_are_the_same_with_kernels_on_and_off(
    kernels, monkeypatch
):
    X, F = make_demos(5, 50, n_features=3, n_frames=3, random_state=4)
    (on, _), (off, _) = _fits(monkeypatch, lambda: TPGMM(7, tol=1e-8).fit(X, F))
    _assert_same_fit(on, off)


@pytest.mark.parametrize(
    "demos, model",
    [
        # collapses without a regulariser, re-seeded once
        ((2, 20, 2), lambda: TPGMR(6, init_params="random", reg_covar=0.0, random_state=2)),
        # empties, re-seeded, then kept thin on the regulariser
        ((2, 15, 1), lambda: TPGMM(8, init_params="random", reg_covar=1e-4, random_state=1)),
        # every re-seed spent
        ((2, 10, 0), lambda: TPGMM(6, init_params="random", reg_covar=1e-4, random_state=0)),
    ],
)
def test_degenerate_components_are_handled_the_same_with_kernels_on_and_off(
    kernels, monkeypatch, demos, model
):
    n, T, seed = demos
    X, F = make_demos(n, T, random_state=seed)
    (on, w_on), (off, w_off) = _fits(monkeypatch, lambda: model().fit(X, F))
    assert any("re-seeded" in m for m in w_on)
    assert w_on == w_off
    _assert_same_fit(on, off)


def test_a_second_collapse_is_the_same_error_with_kernels_on_and_off(kernels, monkeypatch):
    X, F = make_demos(2, 10, random_state=0)
    messages = []
    for flag in ("1", "0"):
        monkeypatch.setenv(_compiled.ENV, flag)
        with pytest.raises(ValueError, match="collapsed again") as excinfo:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                TPGMM(6, init_params="random", reg_covar=0.0, random_state=0).fit(X, F)
        messages.append(str(excinfo.value))
    assert messages[0] == messages[1]


def test_max_iter_and_the_convergence_warning_are_the_same_with_kernels_on_and_off(
    kernels, monkeypatch
):
    data = local_data(*make_demos(3, 40, random_state=5), np.linspace(0.0, 1.0, 40))
    (on, w_on), (off, w_off) = _fits(
        monkeypatch,
        lambda: fit_tpgmm(
            data,
            n_components=4,
            init_params="time",
            reg_covar=1e-4,
            tol=-1.0,
            max_iter=9,
            random_state=0,
        ),
    )
    assert on["n_iter"] == off["n_iter"] == 9 and not on["converged"]
    assert len(w_on) == len(w_off) == 1 and "max_iter=9" in w_on[0]
    for name in ("weights", "means", "covariances", "lower_bounds"):
        assert_allclose(on[name], off[name], rtol=0, atol=1e-12 * np.abs(off[name]).max())
