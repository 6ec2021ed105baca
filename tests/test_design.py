"""EM's quadratic design (``sklearn_tpgmr._design``) against the quantities written out.

The design computes the E-step's log-densities and the M-step's moments as matrix products over
quadratic features of the data centred on their mean. Each is checked against an independent
computation (SciPy's Gaussian log-density, the two-pass weighted scatter), on the one-block path
and on the path that rebuilds the features block by block, and whole fits against the per-step
reference of ``benchmarks/reference.py`` on data whose offset, units or narrow components would
expose a loss of digits.
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import make_demos
from numpy.testing import assert_allclose
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from sklearn_tpgmr import TPGMM
from sklearn_tpgmr import _design as design_module
from sklearn_tpgmr import _gaussian as gaussian_module
from sklearn_tpgmr._design import QuadraticDesign
from sklearn_tpgmr.mixture import _coefficients, fit_tpgmm, local_data

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks import reference as R  # noqa: E402

# (points, frames, dimensions per frame, components): Data02's shape, odd K, one frame, more
# dimensions, a single point.
SHAPES = [(800, 2, 3, 3), (257, 3, 4, 5), (60, 1, 2, 1), (120, 3, 8, 4), (1, 2, 3, 2)]


def _problem(shape, seed=0, offset=100.0):
    """Local data offset from the origin, with scales three orders apart across dimensions (time
    in seconds against positions in millimetres, say), and a random mixture over them."""
    N, P, D, K = shape
    rng = np.random.default_rng(seed)
    scales = 10.0 ** rng.uniform(-1.5, 1.5, (P, D))
    data = offset + scales * rng.standard_normal((N, P, D))
    weights = rng.dirichlet(np.ones(K))
    means = offset + scales * rng.standard_normal((K, P, D))
    A = rng.standard_normal((K, P, D, D))
    correlated = A @ np.swapaxes(A, -1, -2) + D * np.eye(D)
    covariances = correlated * scales[..., :, None] * scales[..., None, :]
    return data, weights, means, covariances


def _designs(data, monkeypatch):
    """The design with Φ kept, and rebuilt in blocks of a few points (several blocks)."""
    kept = QuadraticDesign(data)
    with monkeypatch.context() as m:
        m.setattr(design_module, "_BLOCK_DOUBLES", 7 * kept.n_columns)
        blocked = QuadraticDesign(data, cache_doubles=0)
    return kept, blocked


@pytest.mark.parametrize("shape", SHAPES)
def test_log_prob_is_the_prior_times_the_frames_densities(shape, monkeypatch):
    data, weights, means, covariances = _problem(shape)
    N, P, D, K = shape
    want = np.log(weights)[:, None] + np.array(
        [
            sum(
                multivariate_normal(means[k, j], covariances[k, j]).logpdf(data[:, j]).reshape(N)
                for j in range(P)
            )
            for k in range(K)
        ]
    )
    for design in _designs(data, monkeypatch):
        got = design.log_prob(_coefficients(design, weights, design.augment(means, covariances)))
        # Both sides lose eps · cond(Σ) (up to 1e6 here, from the scales) of the largest term.
        assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("extended", [True, False])
@pytest.mark.parametrize("shape", SHAPES)
def test_factor_is_the_cholesky_factor_and_its_inverse_transpose(shape, extended, monkeypatch):
    data, _, means, covariances = _problem(shape, seed=5)
    design = QuadraticDesign(data)
    A = design.augment(means, covariances)
    if not extended:  # c I - A^{-1} not SPD: the fallback, L and its inverse apart
        monkeypatch.setattr(design_module, "_EXTENDED_DIAGONAL", 1e-300)
    L, inverse_t = design.factor(A)
    want = np.linalg.cholesky(A)
    # Relative to each entry's row and column scales (the factor's diagonals).
    root = want.diagonal(0, -2, -1)
    assert_allclose(L / root[..., None, :], want / root[..., None, :], rtol=0, atol=1e-12)
    assert np.array_equal(np.triu(L, 1), np.zeros_like(L))
    # L^{-T} Lᵀ = I, and L^{-T} L^{-1} = A^{-1} (the E-step's coefficients)
    eye = np.broadcast_to(np.eye(A.shape[-1]), A.shape)
    assert_allclose(inverse_t @ np.swapaxes(want, -1, -2), eye, rtol=0, atol=1e-12)
    # A^{-1} = L^{-T} L^{-1} (the E-step's coefficients), to eps · cond(A) of its largest entry
    inv = np.linalg.inv(A)
    bound = 1e-14 * np.linalg.cond(A) * np.abs(inv).max(axis=(-2, -1))
    err = np.abs(inverse_t @ np.swapaxes(inverse_t, -1, -2) - inv)
    assert np.all(err <= bound[..., None, None])


def test_factor_raises_on_a_matrix_that_is_not_spd():
    data, _, means, covariances = _problem((40, 2, 3, 2), seed=6)
    design = QuadraticDesign(data)
    covariances[1, 0, 0, 0] = -1.0
    with pytest.raises(np.linalg.LinAlgError):
        design.factor(design.augment(means, covariances))


@pytest.mark.parametrize("shape", SHAPES)
def test_moments_are_the_weighted_means_and_two_pass_scatter(shape, monkeypatch):
    data, *_ = _problem(shape, seed=1)
    N, P, D, K = shape
    rng = np.random.default_rng(2)
    resp = rng.dirichlet(np.ones(K), size=N).T  # (K, N)
    n = resp.sum(axis=1)
    means = np.einsum("kn,npd->kpd", resp, data) / n[:, None, None]
    diff = data[None] - means[:, None]  # (K, N, P, D)
    scatter = np.einsum("kn,knpi,knpj->kpij", resp, diff, diff)  # written out, two passes
    spread = np.sqrt(np.einsum("kpii->kpi", scatter / n[:, None, None, None]))
    for design in _designs(data, monkeypatch):
        counts, got_means, got = design.moments(design.sums(resp), floor=0.0)
        assert_allclose(counts, n, rtol=1e-13)
        assert_allclose(got_means, means, rtol=0, atol=1e-13 * np.abs(data).max())
        # Each entry relative to the product of its two standard deviations (the units); a
        # one-point component has none, and the reference's own means are off by ~1e-14.
        err = np.abs(got - scatter / n[:, None, None, None])
        floor = (1e-13 * np.abs(data).max()) ** 2
        assert np.all(err <= 1e-12 * spread[..., :, None] * spread[..., None, :] + floor)
        assert np.array_equal(got, np.swapaxes(got, -1, -2))  # exactly symmetric


def test_moments_with_hard_labels_are_numpy_cov(monkeypatch):
    data, *_ = _problem((90, 2, 3, 3), seed=3)
    labels = np.arange(90) % 3
    resp = (labels == np.arange(3)[:, None]).astype(float)
    for design in _designs(data, monkeypatch):
        counts, means, covariances = design.moments(design.sums(resp), ddof=1.0, floor=0.0)
        assert counts.tolist() == [30.0, 30.0, 30.0]
        for k in range(3):
            for j in range(2):
                members = data[labels == k, j]
                assert_allclose(means[k, j], members.mean(axis=0), rtol=1e-13)
                assert_allclose(covariances[k, j], np.cov(members.T), rtol=1e-11)


@pytest.mark.parametrize("shape", SHAPES)
def test_expectations_are_the_normalised_log_prob_and_its_sums(shape, monkeypatch):
    data, weights, means, covariances = _problem(shape, seed=4)
    kept, blocked = _designs(data, monkeypatch)
    log_prob = kept.log_prob(_coefficients(kept, weights, kept.augment(means, covariances)))
    resp = np.exp(log_prob - logsumexp(log_prob, axis=0))
    # Sums of terms of both signs: relative to the sums of their magnitudes.
    magnitude = resp @ np.abs(kept._rows(0, kept.n_points)).T
    for design in (kept, blocked):
        log_norm, sums = design.expectations(
            _coefficients(design, weights, design.augment(means, covariances))
        )
        assert_allclose(log_norm, logsumexp(log_prob, axis=0), rtol=1e-13, atol=1e-12)
        assert np.all(np.abs(sums - kept.sums(resp)) <= 1e-13 * magnitude)


def test_a_fit_is_the_same_with_the_features_rebuilt_in_blocks(monkeypatch):
    X, F = make_demos(6, 50, n_features=3, n_frames=3)
    data = local_data(X, F, np.linspace(0, 1, 50))
    kw = dict(init_params="time", reg_covar=1e-4, tol=1e-5, max_iter=100, random_state=0)
    kept = fit_tpgmm(data, n_components=5, **kw)
    monkeypatch.setattr(design_module, "_CACHE_DOUBLES", 0)
    monkeypatch.setattr(design_module, "_BLOCK_DOUBLES", 2000)  # 48 points a block
    blocked = fit_tpgmm(data, n_components=5, **kw)
    assert blocked["n_iter"] == kept["n_iter"]
    for key in ("weights", "means", "covariances"):
        assert_allclose(blocked[key], kept[key], rtol=0, atol=1e-12)


def _shifted(X, F, offset, scale):
    """Demonstrations and frames in other units (``scale``) and moved by ``offset``."""
    d = X.shape[-1]
    F = F.copy()
    F[..., :d, d] = scale * F[..., :d, d] + offset
    return scale * X + offset, F


@pytest.mark.parametrize(
    "offset, scale, time_scale",
    [(1e3, 1.0, 1.0), (1e3, 1.0, 1e3), (1e6, 1e3, 1e3), (0.0, 1e-3, 1.0)],
    ids=["offset", "offset, ms", "mm and ms, offset 1e6", "km"],
)
def test_fit_on_offset_data_in_other_units_matches_the_reference(offset, scale, time_scale):
    # The design centres the data on their mean: an offset or a change of units costs no digits,
    # so the fit stays within the fast path's 1e-10 of the two-pass reference (measured: a few
    # 1e-14 of each array's scale).
    X, F = make_demos(6, 50, n_features=3, n_frames=3, noise=0.02)
    X, F = _shifted(X, F, np.array([1.0, -2.0, 0.5]) * offset, scale)
    times = np.linspace(0, 1, 50) * time_scale
    reg = 1e-4 * scale**2
    ref = R.fit_tpgmm(X, F, times, n_components=5, reg_covar=reg)
    model = TPGMM(5, times=times, reg_covar=reg).fit(X, F)
    assert model.n_iter_ == ref["n_iter"]
    for key in ("weights", "means", "covariances"):
        want = ref[key]
        assert_allclose(getattr(model, key + "_"), want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_narrow_components_lose_at_most_the_bound_of_their_distance_to_the_mean():
    # Fifteen components a millimetre wide along trajectories a metre long, barely regularised:
    # the second moments about the data's mean lose up to eps · |μ - mean|²_Λ ≈ 2e-16 · 2.5e5
    # ≈ 6e-11 of each covariance entry's scale (σ_i σ_j), the one place where the design is less
    # exact than the two-pass reference (measured 6e-12; the two-pass code: 9e-14).
    X, F = make_demos(8, 200, n_features=2, n_frames=2, noise=1e-3)
    times = np.linspace(0, 1, 200)
    kw = dict(n_components=15, reg_covar=1e-8, max_iter=100)
    ref = R.fit_tpgmm(X, F, times, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 100 iterations do not converge at tol=1e-5
        model = TPGMM(times=times, **kw).fit(X, F)
    sd = np.sqrt(np.einsum("kpii->kpi", ref["covariances"]))
    err = np.abs(model.covariances_ - ref["covariances"]) / (sd[..., :, None] * sd[..., None, :])
    assert err.max() < 1e-10
    assert_allclose(model.means_, ref["means"], rtol=0, atol=1e-10)
    assert_allclose(model.weights_, ref["weights"], rtol=0, atol=1e-10)


def _written_out_augmented(data, resp, centre, reg):
    """``[[1, μᵀ], [μ, Σ r x xᵀ / n + reg]]`` about ``centre``, summed point by point (einsum)."""
    x = data - centre  # (N, P, D)
    n = resp.sum(axis=1) + design_module._COUNT_FLOOR  # (K,)
    first = np.einsum("kn,npi->kpi", resp, x) / n[:, None, None]
    second = np.einsum("kn,npi,npj->kpij", resp, x, x) / n[:, None, None, None]
    K, (P, D) = resp.shape[0], data.shape[1:]
    A = np.empty((K, P, D + 1, D + 1))
    A[..., 0, 0] = 1.0
    A[..., 0, 1:] = A[..., 1:, 0] = first
    A[..., 1:, 1:] = second + reg[..., :, None] * np.eye(D)
    return n, A


@pytest.mark.parametrize("shape", SHAPES)
def test_extended_is_the_augmented_matrix_beside_identities(shape, monkeypatch):
    # The M-step's one gather: the written-out moments (plus the regulariser on the diagonal)
    # upper left, I beside them and c I below right.
    data, *_ = _problem(shape, seed=7)
    N, P, D, K = shape
    resp = np.random.default_rng(8).dirichlet(np.ones(K), size=N).T
    scales = np.std(data, axis=0) + 1.0
    reg = 1e-2 * scales**2  # (P, D), per frame and dimension
    for design in _designs(data, monkeypatch):
        want_n, want = _written_out_augmented(data, resp, design.centre, reg)
        counts, extended = design.extended(design.sums(resp), design.regularizer(reg))
        E = D + 1
        assert extended.shape == (K, P, 2 * E, 2 * E)
        assert_allclose(counts, want_n, rtol=1e-13)
        magnitude = np.abs(want).max(axis=(-2, -1), keepdims=True)
        assert np.all(np.abs(extended[..., :E, :E] - want) <= 1e-13 * magnitude)
        eye = np.broadcast_to(np.eye(E), (K, P, E, E))
        assert np.array_equal(extended[..., E:, :E], eye)
        assert np.array_equal(extended[..., :E, E:], eye)
        assert np.array_equal(extended[..., E:, E:], design_module._EXTENDED_DIAGONAL * eye)


@pytest.mark.parametrize("public", [False, True], ids=["numpy gufunc", "np.linalg.cholesky"])
@pytest.mark.parametrize("shape", SHAPES)
def test_maximize_gives_the_factors_and_the_diagonals_of_the_covariances(
    shape, public, monkeypatch
):
    data, *_ = _problem(shape, seed=9)
    N, P, D, K = shape
    E = D + 1
    if public:  # a NumPy without the private gufunc: the public function, same results
        monkeypatch.setattr(gaussian_module, "_cholesky_lo", None)
    resp = np.random.default_rng(10).dirichlet(np.ones(K), size=N).T
    reg = 1e-2 * (np.std(data, axis=0) + 1.0) ** 2
    design = QuadraticDesign(data)
    _, A = _written_out_augmented(data, resp, design.centre, reg)
    with np.errstate(invalid="raise"):
        counts, extended, (L, inverse_t), root, diag = design.maximize(
            design.sums(resp), design.regularizer(reg)
        )
    want = np.linalg.cholesky(A)
    scale = want.diagonal(0, -2, -1)[..., None, :]  # each column relative to its diagonal
    assert_allclose(L / scale, want / scale, rtol=0, atol=1e-12)
    eye = np.broadcast_to(np.eye(E), A.shape)  # L^{-T} Lᵀ = I
    assert_allclose(inverse_t @ np.swapaxes(want, -1, -2), eye, rtol=0, atol=1e-12)
    covariances = A[..., 1:, 1:] - A[..., 1:, :1] * A[..., :1, 1:]  # the Schur complement
    assert_allclose(root, np.linalg.cholesky(covariances).diagonal(0, -2, -1), rtol=1e-10)
    assert_allclose(diag, covariances.diagonal(0, -2, -1), rtol=1e-12)


@pytest.mark.parametrize("public", [False, True], ids=["numpy gufunc", "np.linalg.cholesky"])
def test_maximize_tells_a_failed_factorisation(public, monkeypatch):
    # A negative regulariser leaves a second-moment matrix indefinite: no factors, no
    # diagonals (EM's repair then decides), and no RuntimeWarning.
    data, *_ = _problem((50, 2, 3, 3), seed=11)
    if public:
        monkeypatch.setattr(gaussian_module, "_cholesky_lo", None)
    resp = np.random.default_rng(12).dirichlet(np.ones(3), size=50).T
    design = QuadraticDesign(data)
    reg = np.zeros((2, 3))
    reg[1, 2] = -1e9
    with np.errstate(invalid="raise"):
        counts, extended, factor, root, diag = design.maximize(
            design.sums(resp), design.regularizer(reg)
        )
    assert factor is None and root is None and diag is None
    with pytest.raises(np.linalg.LinAlgError):
        design.factor(extended)


@pytest.mark.parametrize("shape", SHAPES)
def test_factorize_of_given_matrices_is_numpys_factor_of_their_extension(shape):
    # EM's initial matrices go through the M-step's buffers; before and after an M-step has
    # used them, the factors are NumPy's of [[A, I], [I, c I]] written out.
    data, _, means, covariances = _problem(shape, seed=13)
    K, E = shape[3], shape[2] + 1
    design = QuadraticDesign(data)
    A = design.augment(means, covariances)
    eye = np.eye(E)
    extension = np.block(
        [
            [A, np.broadcast_to(eye, A.shape)],
            [
                np.broadcast_to(eye, A.shape),
                np.broadcast_to(design_module._EXTENDED_DIAGONAL * eye, A.shape),
            ],
        ]
    )
    want = np.linalg.cholesky(extension)
    resp = np.random.default_rng(14).dirichlet(np.ones(K), size=shape[0]).T
    for _ in range(2):
        with np.errstate(invalid="raise"):
            extended, (L, inverse_t), root, diag = design.factorize(A)
        assert np.array_equal(extended, extension)
        assert_allclose(L, want[..., :E, :E], rtol=1e-13, atol=0)
        assert_allclose(inverse_t, want[..., E:, :E], rtol=1e-13, atol=0)
        assert_allclose(diag, covariances.diagonal(0, -2, -1), rtol=1e-12)
        with np.errstate(invalid="raise"):  # an M-step on the same buffers in between
            design.maximize(design.sums(resp), design.regularizer(1.0))
