"""Property-based tests (hypothesis) over random valid demonstrations and frames.

The profile is fixed (``derandomize=True``, a bounded number of examples, no deadline, no
example database), so the suite explores the same inputs on every run, in CI as locally, in
bounded time.

Properties:

- predictions (and their covariances) are finite;
- equivariance: one rigid transform applied to every demonstration and every frame moves the
  reproductions with it, to 1e-8, for TPGMR, AlphaTPGMR and, for rotations about the origin,
  MPGMM (whose linear task parameters and ridge make it depend on translations, as its
  documentation says; a test shows it). With ``gamma="auto"`` the γ cost is equivariant to
  1e-8, and the reproductions for a given γ; the golden-section search itself compares costs
  that agree only to round-off, so where the cost is flat the two searches may stop at
  different γ within it;
- MPGMM carries the round-off of its ridge regression amplified by its condition number
  ``||Σ Ω Ωᵀ|| / λ``: the properties hold to 1e-8 with ``reg_covar = 1e-2`` and, with the
  default 1e-4, to ``100 eps`` times that condition number (up to about 1e-7 here);
- units: with ``reg_covar_scale="relative"`` scaling the positions and the frames' origins by
  1e-3 or 1e3 scales the reproductions by the same factor (covariances by its square), and
  rescaling the times changes nothing, to 1e-8; with the absolute default they do not (a test
  measures by how much);
- invariance to the order of the demonstrations and of the frames;
- α invariants: non-negative, summing to one at every step, uniform at γ = 0, permuted with the
  frames, unchanged by rigid transforms and (relative regularisation) by units;
- the EM lower bound never decreases with ``reg_covar=0``.
"""

import warnings

import numpy as np
import pytest
from conftest import make_demos
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from sklearn.exceptions import ConvergenceWarning

from sklearn_tpgmr import MPGMM, TPGMM, TPGMR, AlphaTPGMR
from sklearn_tpgmr.frames import from_affine
from sklearn_tpgmr.pgmm import task_parameter_vector

PROFILE = settings(
    derandomize=True,
    max_examples=40,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
EQUIVARIANCE_RTOL = 1e-8
EPS = np.finfo(float).eps


ONE_TO_THREE = st.integers(1, 3)


@st.composite
def problems(draw, n_frames=ONE_TO_THREE, n_features=ONE_TO_THREE):
    """Demonstrations, their frames and new query frames, of random sizes and geometry."""
    n_demos = draw(st.integers(2, 5))
    n_steps = draw(st.integers(16, 32))
    d, P = draw(n_features), draw(n_frames)
    seed = draw(st.integers(0, 2**16))
    noise = draw(st.sampled_from([0.005, 0.02, 0.1]))
    X, F = make_demos(n_demos, n_steps, d, P, noise=noise, random_state=seed)
    queries = make_demos(3, n_steps, d, P, random_state=seed + 1)[1]
    return X, F, queries


@st.composite
def rigid_transforms(draw, d, rotation_only=False):
    """A proper rigid transform of R^d as a homogeneous matrix (d + 1, d + 1)."""
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    Q, R = np.linalg.qr(rng.standard_normal((d, d)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    t = np.zeros(d) if rotation_only else rng.uniform(-5.0, 5.0, d)
    return from_affine(Q, t)


def transform_points(T, Y):
    return Y @ T[:-1, :-1].T + T[:-1, -1]


def relative_error(actual, expected):
    return float(np.max(np.abs(actual - expected)) / np.max(np.abs(expected)))


def quiet_fit(model, X, F):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return model.fit(X, F)


def mpgmm_rtol(model, X, F):
    """1e-8, or 100 eps times the condition number of MPGMM's ridge regression if larger."""
    omega = task_parameter_vector(F.reshape((-1,) + F.shape[-3:]))
    gram = X.shape[1] * np.linalg.norm(omega.T @ omega, 2)
    return max(EQUIVARIANCE_RTOL, 100 * EPS * gram / model.reg_covar)


def assert_same_search(a, b, scale=1.0):
    """Two γ searches: wherever they evaluated the same γ, the costs agree up to ``scale``."""
    ga, gb = a.gamma_search_["gamma"], b.gamma_search_["gamma"]
    common = np.flatnonzero(ga[: len(gb)] == gb[: len(ga)])
    assert common.size >= 2 and common[0] == 0 and common[1] == 1  # the bracket's first points
    ca, cb = a.gamma_search_["cost"][common], b.gamma_search_["cost"][common]
    assert relative_error(cb, scale * ca) < EQUIVARIANCE_RTOL


def pinned(model, gamma):
    """The same estimator with γ fixed (its reproductions, not its search)."""
    return model.__class__(**{**model.get_params(), "gamma": gamma})


ESTIMATORS = {
    "TPGMR": lambda **kw: TPGMR(3, **kw),
    "TPGMR-gmr": lambda **kw: TPGMR(3, fusion="gmr", **kw),
    "AlphaTPGMR": lambda **kw: AlphaTPGMR(3, gamma=-3.0, smoothing_window=5, **kw),
    "AlphaTPGMR-auto": lambda **kw: AlphaTPGMR(3, smoothing_window=5, xatol=1e-3, **kw),
    "AlphaTPGMR-gmr": lambda **kw: AlphaTPGMR(3, gamma=-1.0, fusion="gmr", relevance="norm", **kw),
}


# -- finiteness ---------------------------------------------------------------------------------
@PROFILE
@given(problem=problems(), name=st.sampled_from([*ESTIMATORS, "MPGMM"]))
def test_predictions_are_finite(problem, name):
    X, F, queries = problem
    model = quiet_fit(MPGMM(3) if name == "MPGMM" else ESTIMATORS[name](), X, F)
    mean, cov = model.predict(queries, return_cov=True)
    assert mean.shape == (3, X.shape[1], X.shape[2])
    assert np.isfinite(mean).all() and np.isfinite(cov).all()
    assert np.all(np.linalg.eigvalsh(cov) > 0)


@PROFILE
@given(problem=problems(), extreme=st.sampled_from([-1e4, -200.0, 50.0]))
def test_extreme_gamma_and_moving_frames_stay_finite(problem, extreme):
    X, F, queries = problem
    model = quiet_fit(AlphaTPGMR(2, gamma=extreme, smoothing_window=1), X, F)
    moving = np.repeat(queries[:, None], X.shape[1], axis=1).copy()
    moving[..., :-1, -1] += np.linspace(0.0, 0.5, X.shape[1])[None, :, None, None]
    assert np.isfinite(model.predict(moving)).all()
    assert np.isfinite(model.frame_weights_).all()


# -- equivariance to rigid transforms ------------------------------------------------------------
@PROFILE
@given(data=st.data(), name=st.sampled_from(list(ESTIMATORS)))
def test_rigid_transform_of_demos_and_frames_moves_the_reproductions(data, name):
    X, F, queries = data.draw(problems())
    T = data.draw(rigid_transforms(X.shape[2]))
    base = quiet_fit(ESTIMATORS[name](), X, F)
    moved = quiet_fit(ESTIMATORS[name](), transform_points(T, X), T @ F)
    if name.endswith("auto"):
        assert_same_search(base, moved)
        moved = quiet_fit(pinned(moved, base.gamma_), transform_points(T, X), T @ F)
    mean, cov = base.predict(queries, return_cov=True)
    mean_t, cov_t = moved.predict(T @ queries, return_cov=True)
    assert relative_error(mean_t, transform_points(T, mean)) < EQUIVARIANCE_RTOL
    R = T[:-1, :-1]
    assert relative_error(cov_t, R @ cov @ R.T) < EQUIVARIANCE_RTOL
    if hasattr(base, "frame_weights_"):  # the local data, hence α, do not move
        assert_allclose(moved.frame_weights_, base.frame_weights_, rtol=0, atol=1e-9)


@PROFILE
@given(data=st.data(), reg_covar=st.sampled_from([1e-2, 1e-4]))
def test_mpgmm_is_equivariant_to_rotations_about_the_origin(data, reg_covar):
    X, F, queries = data.draw(problems())
    R = data.draw(rigid_transforms(X.shape[2], rotation_only=True))
    base = quiet_fit(MPGMM(3, reg_covar=reg_covar), X, F)
    rotated = quiet_fit(MPGMM(3, reg_covar=reg_covar), transform_points(R, X), R @ F)
    mean = base.predict(queries)
    rtol = mpgmm_rtol(base, X, F)
    assert rtol == EQUIVARIANCE_RTOL or reg_covar < 1e-2
    assert relative_error(rotated.predict(R @ queries), transform_points(R, mean)) < rtol


def test_mpgmm_is_not_equivariant_to_translations_as_documented():
    # The translation mixes the frames' origins with the constant task parameter and the ridge
    # weighs them in their raw units: a documented limitation of mPGMM, not round-off.
    X, F = make_demos(5, 30, n_frames=2, random_state=0)
    queries = make_demos(3, 30, random_state=1)[1]
    T = from_affine(np.eye(2), [4.0, -3.0])
    base = MPGMM(3).fit(X, F).predict(queries)
    moved = MPGMM(3).fit(transform_points(T, X), T @ F).predict(T @ queries)
    assert relative_error(moved, transform_points(T, base)) > 1e-3
    assert "not equivariant to translations" in " ".join(MPGMM.__doc__.split())


# -- units ---------------------------------------------------------------------------------------
def _scaled(X, F, queries, s):
    S = np.diag([s] * X.shape[2] + [1.0])
    S_inv = np.diag([1.0 / s] * X.shape[2] + [1.0])
    return s * X, S @ F @ S_inv, S @ queries @ S_inv


@PROFILE
@given(
    problem=problems(),
    name=st.sampled_from(list(ESTIMATORS)),
    s=st.sampled_from([1e-3, 1e3]),
    c=st.sampled_from([1e-3, 1.0, 60.0]),
)
def test_relative_regularisation_makes_the_model_unit_free(problem, name, s, c):
    X, F, queries = problem
    times = c * np.linspace(0.0, 1.0, X.shape[1])
    kw = {"reg_covar_scale": "relative"}
    base = quiet_fit(ESTIMATORS[name](**kw), X, F)
    Xs, Fs, Qs = _scaled(X, F, queries, s)
    scaled = quiet_fit(ESTIMATORS[name](times=times, **kw), Xs, Fs)
    if name.endswith("auto"):  # the cost scales with s², the search compares it
        assert_same_search(base, scaled, scale=s**2)
        scaled = quiet_fit(pinned(scaled, base.gamma_), Xs, Fs)
    mean, cov = base.predict(queries, return_cov=True)
    mean_s, cov_s = scaled.predict(Qs, return_cov=True)
    assert relative_error(mean_s, s * mean) < EQUIVARIANCE_RTOL
    assert relative_error(cov_s, s**2 * cov) < EQUIVARIANCE_RTOL
    if hasattr(base, "frame_weights_"):  # relevance_reg follows reg_covar_scale: α is unit-free
        assert_allclose(scaled.frame_weights_, base.frame_weights_, rtol=0, atol=1e-9)


@pytest.mark.parametrize("s", [1e-3, 1e3])
def test_absolute_regularisation_depends_on_the_units(s):
    # The default (PbDlib's) adds reg_covar = 1e-4 in the data's units, which here (a spread of
    # about 0.1) shapes the model; in millimetres (s = 1e3) it becomes negligible, in kilometres
    # (s = 1e-3) it swamps the spread of the demonstrations: either way the model changes.
    X, F = make_demos(5, 40, random_state=0)
    queries = make_demos(3, 40, random_state=1)[1]
    Xs, Fs, Qs = _scaled(X, F, queries, s)
    absolute = relative_error(
        TPGMR(3).fit(Xs, Fs).predict(Qs), s * TPGMR(3).fit(X, F).predict(queries)
    )
    assert absolute > 1e-3
    alpha = AlphaTPGMR(3, gamma=-3.0)
    alpha_s = AlphaTPGMR(3, gamma=-3.0).fit(Xs, Fs)
    assert np.abs(alpha_s.frame_weights_ - alpha.fit(X, F).frame_weights_).max() > 1e-3
    relative = TPGMR(3, reg_covar_scale="relative")
    rel_error = relative_error(
        TPGMR(3, reg_covar_scale="relative").fit(Xs, Fs).predict(Qs),
        s * relative.fit(X, F).predict(queries),
    )
    assert rel_error < EQUIVARIANCE_RTOL < absolute


def test_relative_regulariser_is_reg_covar_times_the_variance():
    X, F = make_demos(4, 30, random_state=0)
    model = TPGMR(2, reg_covar=1e-3, reg_covar_scale="relative").fit(X, F)
    local = np.concatenate(
        [
            np.broadcast_to(model.times_[None, :, None, None], X.shape[:2] + (2, 1)),
            np.linalg.solve(
                F[:, None, :, :2, :2], (X[:, :, None] - F[:, None, :, :2, 2])[..., None]
            )[..., 0],
        ],
        axis=-1,
    ).reshape(-1, 2, 3)
    var = local.var(axis=0)
    expected = 1e-3 * np.column_stack([var[:, 0], var[:, 1:].mean(axis=1), var[:, 1:].mean(axis=1)])
    assert_allclose(model.reg_covar_, expected, rtol=1e-12)
    assert_allclose(TPGMR(2, reg_covar=1e-3).fit(X, F).reg_covar_, np.full((2, 3), 1e-3))


# -- invariance to order -------------------------------------------------------------------------
@PROFILE
@given(data=st.data(), name=st.sampled_from([*ESTIMATORS, "MPGMM"]))
def test_order_of_demonstrations_and_frames_does_not_matter(data, name):
    X, F, queries = data.draw(problems(n_frames=st.integers(2, 3)))
    demo_order = np.array(data.draw(st.permutations(range(X.shape[0]))))
    frame_order = np.array(data.draw(st.permutations(range(F.shape[1]))))

    def make():
        return MPGMM(3) if name == "MPGMM" else ESTIMATORS[name]()

    base = quiet_fit(make(), X, F)
    rtol = mpgmm_rtol(base, X, F) if name == "MPGMM" else EQUIVARIANCE_RTOL
    expected = base.predict(queries)
    by_demos = quiet_fit(make(), X[demo_order], F[demo_order])
    by_frames = quiet_fit(make(), X, F[:, frame_order])
    if name.endswith("auto"):
        assert_same_search(base, by_demos)
        assert_same_search(base, by_frames)
        by_demos = quiet_fit(pinned(by_demos, base.gamma_), X[demo_order], F[demo_order])
        by_frames = quiet_fit(pinned(by_frames, base.gamma_), X, F[:, frame_order])
    assert relative_error(by_demos.predict(queries), expected) < rtol
    assert relative_error(by_frames.predict(queries[:, frame_order]), expected) < rtol
    if hasattr(base, "frame_weights_"):
        assert_allclose(by_frames.frame_weights_, base.frame_weights_[frame_order], atol=1e-9)


# -- α invariants --------------------------------------------------------------------------------
@PROFILE
@given(
    problem=problems(n_frames=st.integers(2, 3)),
    gamma=st.floats(-50.0, 50.0, allow_nan=False),
    window=st.sampled_from([1, 3, 7]),
    relevance=st.sampled_from(["det", "norm"]),
)
def test_frame_weights_are_a_distribution_over_frames(problem, gamma, window, relevance):
    X, F, queries = problem
    model = quiet_fit(
        AlphaTPGMR(2, gamma=gamma, smoothing_window=window, relevance=relevance), X, F
    )
    alpha = model.frame_weights_
    assert alpha.shape == (F.shape[1], X.shape[1])
    assert np.all(alpha >= 0) and np.all(alpha <= 1)
    assert_allclose(alpha.sum(axis=0), 1.0, rtol=0, atol=1e-12)
    # γ = 0 is uniform, and then αTP-GMR is TP-GMR.
    uniform = quiet_fit(
        AlphaTPGMR(2, gamma=0.0, smoothing_window=window, relevance=relevance), X, F
    )
    assert_allclose(uniform.frame_weights_, 1.0 / F.shape[1], rtol=0, atol=1e-12)
    tpgmr = quiet_fit(TPGMR(2), X, F)
    assert relative_error(uniform.predict(queries), tpgmr.predict(queries)) < 1e-10
    # On other time stamps the weights are interpolated and still sum to one.
    fine = np.linspace(0.0, 1.0, 2 * X.shape[1] + 1)
    weights = model._step_weights(fine) / F.shape[1]
    assert_allclose(weights.sum(axis=1), 1.0, atol=1e-12)


# -- EM ------------------------------------------------------------------------------------------
@PROFILE
@given(
    problem=problems(),
    n_components=st.integers(1, 4),
    init_params=st.sampled_from(["time", "kmeans", "random"]),
)
def test_em_lower_bound_never_decreases_without_regularisation(problem, n_components, init_params):
    X, F, _ = problem
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            gmm = TPGMM(
                n_components, init_params=init_params, reg_covar=0.0, tol=1e-10, random_state=0
            ).fit(X, F)
        except ValueError as exc:  # degenerate data for reg_covar = 0: said, not NaN
            assert "collapsed" in str(exc) or "positive definite" in str(exc)
            assume(False)
    # A re-seeded component restarts EM from a new point: monotone from there on only.
    assume(not any("re-seeded" in str(w.message) for w in caught))
    bounds = gmm.lower_bounds_
    assert np.isfinite(bounds).all()
    assert np.all(np.diff(bounds) >= -1e-12 * np.abs(bounds[1:]).clip(1.0))
