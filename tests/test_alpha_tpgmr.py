"""AlphaTPGMR: frame relevance weights, γ tuning, and the paper's figures on Data02."""

from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, LeaveOneOut, cross_val_score

from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import load_pbdlib, make_reaching
from sklearn_tpgmr.frames import to_local
from sklearn_tpgmr.metrics import mean_euclidean_error
from sklearn_tpgmr.model_selection import GoldenSectionSearchCV
from sklearn_tpgmr.relevance import (
    frame_importance,
    frame_relevance_weights,
    log_relevance,
    relevance_covariances,
    smooth_frame_weights,
    weighted_trajectory_cost,
)

DATA02 = Path(__file__).resolve().parents[2] / "shared" / "data" / "pbdlib" / "Data02.mat"


@pytest.fixture(scope="module")
def reaching():
    return make_reaching(random_state=0)


@pytest.fixture(scope="module")
def data02():
    if not DATA02.is_file():
        pytest.skip(f"PbDlib's Data02.mat is not at {DATA02} (shared/ data folder absent)")
    return load_pbdlib(DATA02)


# -- the relevance module -----------------------------------------------------------------------
def test_relevance_covariances_are_per_step_ml_covariances(reaching):
    local = to_local(reaching.X, reaching.frames)
    cov = relevance_covariances(local, reg=1e-2)
    n, t, p = 3, 17, 1
    expected = np.cov(local[:, t, p].T, bias=True) + 1e-2 * np.eye(2)
    assert cov.shape == (2, reaching.X.shape[1], 2, 2)
    np.testing.assert_allclose(cov[p, t], expected, rtol=1e-12, atol=1e-15)
    assert n  # the demos axis was reduced


def test_relevance_needs_two_demos(reaching):
    local = to_local(reaching.X[:1], reaching.frames[:1])
    with pytest.raises(ValueError, match="at least 2 demonstrations"):
        relevance_covariances(local)


def test_log_relevance_measures():
    rng = np.random.default_rng(0)
    B = rng.normal(size=(5, 3, 3))
    S = B @ np.swapaxes(B, -1, -2) + np.eye(3)
    np.testing.assert_allclose(log_relevance(S, "det"), np.log(np.linalg.det(S)), rtol=1e-12)
    np.testing.assert_allclose(log_relevance(S, "norm"), np.log(np.linalg.norm(S, 2, axis=(1, 2))))


def test_weights_softmax_matches_formula():
    rng = np.random.default_rng(1)
    m = rng.uniform(0.1, 3.0, size=(3, 40))
    gamma = -1.7
    alpha = frame_relevance_weights(np.log(m), gamma)
    np.testing.assert_allclose(alpha, m**gamma / (m**gamma).sum(axis=0), rtol=1e-12)


@pytest.mark.parametrize("gamma", [-1e4, -50.0, -1.0, 0.0, 2.0])
@pytest.mark.parametrize("window", [1, 5])
def test_weights_sum_to_one_and_stay_finite(gamma, window):
    rng = np.random.default_rng(2)
    log_m = rng.normal(size=(2, 60))
    alpha = frame_relevance_weights(log_m, gamma, window)
    assert np.all(np.isfinite(alpha))
    np.testing.assert_allclose(alpha.sum(axis=0), 1.0, rtol=1e-12)
    assert np.all(alpha >= 0) and np.all(alpha <= 1)
    if abs(gamma) <= 2:  # strictly inside (0, 1) where float64 can represent it
        assert np.all(alpha > 0) and np.all(alpha < 1)


def test_smoothing_is_a_centred_moving_average():
    rng = np.random.default_rng(3)
    w = rng.dirichlet([1.0, 1.0], size=30).T
    s = smooth_frame_weights(w, 5)
    np.testing.assert_allclose(s[:, 10], w[:, 8:13].mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(s[:, 0], w[:, :3].mean(axis=1), rtol=1e-12)  # edge: no shrink
    np.testing.assert_allclose(s.sum(axis=0), 1.0)
    np.testing.assert_array_equal(smooth_frame_weights(w, 1), w)


def test_frame_importance_is_alpha_with_det_and_gamma_minus_one(reaching):
    model = AlphaTPGMR(gamma=-1.0, relevance="det", smoothing_window=1)
    model.fit(reaching.X, reaching.frames)
    importance = frame_importance(model.relevance_covariances_)
    np.testing.assert_allclose(model.frame_weights_, importance, rtol=1e-12)
    # and the definition itself, |Σ^-1| / Σ_k |Σ_k^-1|
    prec_det = 1.0 / np.linalg.det(model.relevance_covariances_)
    np.testing.assert_allclose(importance, prec_det / prec_det.sum(axis=0), rtol=1e-10)


@pytest.mark.parametrize("d", [2, 3])  # the closed-form 2 x 2 norms; eigvalsh above
def test_cost_against_direct_loops(d):
    rng = np.random.default_rng(4)
    y, g = rng.normal(size=(2, 3, 7, d))
    B = rng.normal(size=(3, 7, d, d))
    cov = B @ np.swapaxes(B, -1, -2) + 0.1 * np.eye(d)
    cov[0, 0] = np.diag(10.0 ** np.arange(d))  # a diagonal one (b = 0), badly scaled
    cov[0, 1] = 2.0 * np.eye(d)  # a multiple of the identity (a = c, b = 0)
    for weighting, normalize in [
        ("covariance", True),
        ("precision", True),
        ("covariance", False),
        ("none", True),
    ]:
        expected = 0.0
        for m in range(3):
            if weighting == "covariance":
                norms = [np.linalg.norm(cov[m, n], 2) for n in range(7)]
            elif weighting == "precision":
                norms = [np.linalg.norm(np.linalg.inv(cov[m, n]), 2) for n in range(7)]
            else:
                norms = [1.0] * 7
            total = sum(norms) if normalize and weighting != "none" else 1.0
            for n in range(7):
                e = y[m, n] - g[m, n]
                expected += e @ (norms[n] / total * np.eye(d)) @ e
        got = weighted_trajectory_cost(y, g, cov, weighting, normalize)
        assert got == pytest.approx(expected, rel=1e-12)


# -- the estimator ------------------------------------------------------------------------------
@pytest.mark.parametrize("fusion", ["product", "gmr"])
def test_gamma_zero_is_uniform_and_tpgmr(reaching, fusion):
    alpha = AlphaTPGMR(gamma=0.0, fusion=fusion).fit(reaching.X, reaching.frames)
    np.testing.assert_allclose(alpha.frame_weights_, 0.5, rtol=1e-12)
    plain = TPGMR(fusion=fusion).fit(reaching.X, reaching.frames)
    np.testing.assert_allclose(
        alpha.predict(reaching.frames), plain.predict(reaching.frames), rtol=1e-10, atol=1e-12
    )


def test_swapping_frames_swaps_weights(reaching):
    a = AlphaTPGMR(gamma=-2.0).fit(reaching.X, reaching.frames)
    b = AlphaTPGMR(gamma=-2.0).fit(reaching.X, reaching.frames[:, ::-1])
    np.testing.assert_allclose(b.frame_weights_, a.frame_weights_[::-1], rtol=1e-10)
    np.testing.assert_allclose(
        b.predict(reaching.frames[:, ::-1]), a.predict(reaching.frames), rtol=1e-8, atol=1e-10
    )


@pytest.mark.parametrize("fusion", ["product", "gmr"])
def test_extreme_gamma_is_finite(reaching, fusion):
    model = AlphaTPGMR(gamma=-1e4, fusion=fusion).fit(reaching.X, reaching.frames)
    assert np.all(np.isfinite(model.frame_weights_))
    y, cov = model.predict(reaching.frames, return_cov=True)
    assert np.all(np.isfinite(y)) and np.all(np.isfinite(cov))


def test_frame_where_demos_agree_takes_all_the_weight(reaching):
    # Make every demo identical in frame 1's coordinates over the first half.
    X = reaching.X.copy()
    local = to_local(X, reaching.frames)
    T = X.shape[1]
    A, b = reaching.frames[:, 0, :2, :2], reaching.frames[:, 0, :2, 2]
    ref = local[0, : T // 2, 0]
    X[:, : T // 2] = np.einsum("nij,tj->nti", A, ref) + b[:, None]
    weights = []
    for gamma in [-1.0, -10.0, -100.0]:
        model = AlphaTPGMR(gamma=gamma, relevance_reg=1e-8, smoothing_window=1)
        weights.append(model.fit(X, reaching.frames).frame_weights_[0, : T // 2 - 5])
    assert np.all(weights[1] >= weights[0] - 1e-12)
    assert np.all(weights[2] > 1 - 1e-9)


def test_auto_gamma_records_the_search(reaching):
    model = AlphaTPGMR(gamma="auto", gamma_bounds=(-20.0, 0.0)).fit(reaching.X, reaching.frames)
    search = model.gamma_search_
    assert search["gamma"].shape == search["cost"].shape and search["gamma"].size > 3
    assert -20.0 <= model.gamma_ <= 0.0
    assert (
        model.gamma_ in set(search["gamma"].tolist())
        or np.isclose(search["gamma"], model.gamma_).any()
    )
    assert search["cost"][np.isclose(search["gamma"], model.gamma_)].min() == pytest.approx(
        search["cost"].min()
    )
    assert not hasattr(AlphaTPGMR(gamma=-1.0).fit(reaching.X, reaching.frames), "gamma_search_")


def test_predict_on_other_time_stamps_interpolates_weights(reaching):
    model = AlphaTPGMR(gamma=-3.0).fit(reaching.X, reaching.frames)
    times = model.times_[::4]
    sub = model.predict(reaching.frames, times=times)
    np.testing.assert_allclose(sub, model.predict(reaching.frames)[:, ::4], rtol=1e-10)
    mid = 0.5 * (model.times_[:-1] + model.times_[1:])
    assert np.all(np.isfinite(model.predict(reaching.frames[:1], times=mid)))


@pytest.mark.parametrize(
    "params, match",
    [
        ({"gamma": "big"}, "gamma"),
        ({"gamma": np.nan}, "gamma"),
        ({"gamma_bounds": (0.0, -1.0)}, "gamma_bounds"),
        ({"gamma_bounds": (-1.0, np.inf)}, "gamma_bounds"),
        ({"gamma_bounds": (1.0,)}, "gamma_bounds"),
        ({"smoothing_window": 4}, "smoothing_window"),
        ({"smoothing_window": 0}, "smoothing_window"),
        ({"smoothing_window": 401}, "smoothing_window"),
        ({"relevance": "trace"}, "relevance"),
        ({"cost_weighting": "variance"}, "cost_weighting"),
        ({"relevance_reg": -1.0}, "relevance_reg"),
        ({"xatol": 0.0}, "xatol"),
    ],
)
def test_invalid_parameters_fail_before_fitting(reaching, params, match):
    model = AlphaTPGMR(**params)
    with pytest.raises(ValueError, match=match):
        model.fit(reaching.X, reaching.frames)
    assert not hasattr(model, "weights_")


def test_one_demo_is_rejected(reaching):
    with pytest.raises(ValueError, match="at least 2 demonstrations"):
        AlphaTPGMR(gamma=-1.0).fit(reaching.X[:1], reaching.frames[:1])


# -- the paper's data -----------------------------------------------------------------------------
def _loo(model, data):
    folds = []
    for k in range(len(data.X)):
        train = np.arange(len(data.X)) != k
        fitted = clone(model).fit(data.X[train], data.frames[train])
        folds.append((fitted, fitted.predict(data.frames[~train])))
    return folds


@pytest.mark.parametrize("fusion, expected", [("gmr", 0.2144), ("product", 0.2096)])
def test_data02_papers_search_beats_tpgmr_by_15_percent(data02, fusion, expected):
    # The paper's bounded search alone (gamma_grid=0) ends on the bound -125 in most folds, a
    # local minimum of the training cost that generalises well on this data set (the global
    # search's figures are in test_data02_global_search_against_tpgmr).
    times = 0.1 * data02.times
    cv = LeaveOneOut()
    tp = -cross_val_score(TPGMR(times=times, fusion=fusion), data02.X, data02.frames, cv=cv)
    model = AlphaTPGMR(times=times, fusion=fusion, gamma="auto", gamma_grid=0)
    alpha = -cross_val_score(model, data02.X, data02.frames, cv=cv)
    assert alpha.mean() <= 0.85 * tp.mean()
    assert alpha.mean() == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("fusion, expected", [("gmr", 0.2551), ("product", 0.2678)])
def test_data02_global_search_against_tpgmr(data02, fusion, expected):
    # The default search finds the global minimum of the training cost (at |γ| < 1 in every
    # fold), which generalises worse than the bound on Data02, though still better than
    # TP-GMR. No γ whose training cost is at most that of γ = 0 does better in every fold:
    # the best such γ per fold gives 0.2372 ("product") and 0.2272 ("gmr"), see the tuning page
    # (gamma_cost="leave-one-out" does better: tests/test_gamma_search.py).
    times = 0.1 * data02.times
    cv = LeaveOneOut()
    tp = -cross_val_score(TPGMR(times=times, fusion=fusion), data02.X, data02.frames, cv=cv)
    model = AlphaTPGMR(times=times, fusion=fusion, gamma="auto")
    alpha = -cross_val_score(model, data02.X, data02.frames, cv=cv)
    assert alpha.mean() <= 0.9 * tp.mean()
    assert alpha.mean() == pytest.approx(expected, abs=1e-4)


def test_data02_authors_settings_reproduce_their_code(data02):
    model = AlphaTPGMR(
        times=data02.times,
        fusion="gmr",
        reg_covar=1e-8,
        relevance="norm",
        relevance_reg=1e-2,
        smoothing_window=5,
        cost_weighting="covariance",
        normalize_cost=False,
        gamma_bounds=(-125.0, 0.0),
    )
    folds = _loo(model, data02)
    errors = [mean_euclidean_error(data02.X[[k]], y) for k, (_, y) in enumerate(folds)]
    assert np.mean(errors) == pytest.approx(0.210, abs=0.002)
    assert np.std(errors, ddof=1) == pytest.approx(0.125, abs=0.002)
    gammas = [m.gamma_ for m, _ in folds]
    np.testing.assert_allclose(gammas, [-0.48, -0.55, -1.07, -0.44], atol=0.01)


def test_data02_golden_section_matches_grid_with_fewer_fits(data02):
    model = AlphaTPGMR(times=0.1 * data02.times, gamma=0.0)
    grid = GridSearchCV(model, {"gamma": np.linspace(-125.0, 0.0, 21)}, cv=LeaveOneOut())
    grid.fit(data02.X, data02.frames)
    search = GoldenSectionSearchCV(model, "gamma", (-125.0, 0.0), cv=LeaveOneOut(), xatol=0.1)
    search.fit(data02.X, data02.frames)
    assert search.best_score_ >= grid.best_score_ - 0.02 * abs(grid.best_score_)
    assert search.n_evaluations_ < 21
    assert len(search.cv_results_["mean_test_score"]) == search.n_evaluations_
