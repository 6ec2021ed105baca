"""GoldenSectionSearchCV and the trajectory scorers."""

import pickle

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import FitFailedWarning
from sklearn.model_selection import (
    GridSearchCV,
    KFold,
    LeaveOneGroupOut,
    LeaveOneOut,
    cross_val_score,
)
from sklearn.utils.validation import check_is_fitted

from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.metrics import end_point_error, mean_euclidean_error, trajectory_rmse
from sklearn_tpgmr.model_selection import (
    GoldenSectionSearchCV,
    _is_integer_parameter,
    get_trajectory_scorer,
    make_trajectory_scorer,
    neg_end_point_error_scorer,
    neg_mean_euclidean_error_scorer,
    neg_trajectory_rmse_scorer,
)
from sklearn_tpgmr.relevance import gamma_grid_points


@pytest.fixture(scope="module")
def reaching():
    return make_reaching(n_demos=5, n_steps=80, random_state=1)


def test_scorers_are_negated_metrics(reaching):
    model = TPGMR().fit(reaching.X, reaching.frames)
    y = model.predict(reaching.frames)
    assert neg_trajectory_rmse_scorer(model, reaching.X, reaching.frames) == pytest.approx(
        -trajectory_rmse(reaching.X, y)
    )
    assert neg_mean_euclidean_error_scorer(model, reaching.X, reaching.frames) == pytest.approx(
        -mean_euclidean_error(reaching.X, y)
    )
    assert neg_end_point_error_scorer(model, reaching.X, reaching.frames) == pytest.approx(
        -end_point_error(reaching.X, y)
    )
    assert neg_trajectory_rmse_scorer(model, reaching.X, reaching.frames) == pytest.approx(
        model.score(reaching.X, reaching.frames)
    )


def test_custom_scorer_in_cross_val_score(reaching):
    def max_error(y_true, y_pred, *, power=1.0):
        return float(np.max(np.linalg.norm(y_true - y_pred, axis=-1)) ** power)

    scorer = make_trajectory_scorer(max_error, power=2.0)
    scores = cross_val_score(TPGMR(), reaching.X, reaching.frames, cv=KFold(5), scoring=scorer)
    assert scores.shape == (5,) and np.all(scores < 0)
    positive = make_trajectory_scorer(max_error, greater_is_better=True)
    assert positive(TPGMR().fit(reaching.X, reaching.frames), reaching.X, reaching.frames) > 0
    with pytest.raises(TypeError, match="metric must be callable"):
        make_trajectory_scorer("rmse")
    restored = pickle.loads(pickle.dumps(make_trajectory_scorer(trajectory_rmse)))
    assert restored.metric is trajectory_rmse


def test_golden_section_search_finds_the_grid_optimum(reaching):
    base = AlphaTPGMR(gamma=0.0, smoothing_window=1)
    search = GoldenSectionSearchCV(base, "gamma", (-10.0, 0.0), cv=LeaveOneOut(), xatol=0.05)
    search.fit(reaching.X, reaching.frames)
    grid = GridSearchCV(base, {"gamma": np.linspace(-10.0, 0.0, 11)}, cv=LeaveOneOut())
    grid.fit(reaching.X, reaching.frames)
    assert search.best_score_ >= grid.best_score_ - 0.02 * abs(grid.best_score_)
    res = search.cv_results_
    n = search.n_evaluations_
    assert res["param_gamma"].shape == (n,) and len(res["params"]) == n
    assert res["rank_test_score"][search.best_index_] == 1
    assert search.best_params_["gamma"] == res["param_gamma"][search.best_index_]
    np.testing.assert_allclose(
        res["mean_test_score"],
        np.mean([res[f"split{k}_test_score"] for k in range(search.n_splits_)], axis=0),
    )
    # the refitted model is the best value fitted on everything, and predict delegates
    check_is_fitted(search.best_estimator_)
    assert search.best_estimator_.gamma == search.best_params_["gamma"]
    np.testing.assert_array_equal(
        search.predict(reaching.frames), search.best_estimator_.predict(reaching.frames)
    )
    assert search.score(reaching.X, reaching.frames) == pytest.approx(
        search.best_estimator_.score(reaching.X, reaching.frames)
    )


def test_search_with_scoring_and_nested_parameter(reaching):
    from sklearn.pipeline import Pipeline

    pipe = Pipeline([("model", AlphaTPGMR(gamma=0.0, smoothing_window=1))])
    search = GoldenSectionSearchCV(
        pipe,
        "model__gamma",
        (-5.0, 0.0),
        cv=3,
        scoring=neg_mean_euclidean_error_scorer,
        max_iter=6,
    ).fit(reaching.X, reaching.frames)
    assert search.n_evaluations_ <= 6
    assert search.score(reaching.X, reaching.frames) == pytest.approx(
        neg_mean_euclidean_error_scorer(search.best_estimator_, reaching.X, reaching.frames)
    )


def test_no_refit_has_no_predict(reaching):
    search = GoldenSectionSearchCV(
        AlphaTPGMR(gamma=0.0), "gamma", (-2.0, 0.0), cv=2, refit=False, max_iter=4
    ).fit(reaching.X, reaching.frames)
    assert not hasattr(search, "best_estimator_")
    with pytest.raises(AttributeError, match="refit=True"):
        search.predict(reaching.frames)


def test_parallel_folds_give_the_serial_result(reaching):
    kwargs = dict(cv=LeaveOneOut(), max_iter=5)
    serial = GoldenSectionSearchCV(AlphaTPGMR(gamma=0.0), "gamma", (-4.0, 0.0), **kwargs)
    parallel = GoldenSectionSearchCV(
        AlphaTPGMR(gamma=0.0), "gamma", (-4.0, 0.0), n_jobs=2, **kwargs
    )
    a = serial.fit(reaching.X, reaching.frames).cv_results_["mean_test_score"]
    b = parallel.fit(reaching.X, reaching.frames).cv_results_["mean_test_score"]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"bounds": (0.0, -1.0)}, "bounds"),
        ({"bounds": (0.0, np.nan)}, "bounds"),
        ({"param_name": "alpha"}, "param_name 'alpha'"),
        ({"xatol": -1.0}, "xatol"),
        ({"max_iter": 0}, "max_iter"),
    ],
)
def test_invalid_search_parameters(reaching, kwargs, match):
    params = {"param_name": "gamma", "bounds": (-1.0, 0.0), **kwargs}
    with pytest.raises(ValueError, match=match):
        GoldenSectionSearchCV(AlphaTPGMR(gamma=0.0), **params).fit(reaching.X, reaching.frames)


def test_search_names_missing_or_mismatched_frames(reaching):
    search = GoldenSectionSearchCV(AlphaTPGMR(gamma=0.0), "gamma", (-1.0, 0.0), cv=2)
    with pytest.raises(ValueError, match="needs y \\(the frames"):
        search.fit(reaching.X)
    with pytest.raises(ValueError, match="inconsistent numbers of samples: \\[5, 4\\]"):
        search.fit(reaching.X, reaching.frames[:4])


# -- the search on scikit-learn's machinery (issue 17) -------------------------------------------
@pytest.fixture(scope="module")
def six():
    return make_reaching(n_demos=6, n_steps=60, random_state=3)


def _alpha():
    return AlphaTPGMR(n_components=2, gamma=0.0, smoothing_window=1)


def test_leave_one_group_out_matches_a_loop_over_groups(six):
    groups = np.array([0, 0, 1, 1, 2, 2])
    search = GoldenSectionSearchCV(
        _alpha(), "gamma", (-5.0, 0.0), cv=LeaveOneGroupOut(), max_iter=4
    )
    search.fit(six.X, six.frames, groups=groups)
    assert search.n_splits_ == 3
    res = search.cv_results_
    for row, params in enumerate(res["params"]):
        for k, g in enumerate(np.unique(groups)):
            train, test = groups != g, groups == g
            model = _alpha().set_params(**params).fit(six.X[train], six.frames[train])
            expected = model.score(six.X[test], six.frames[test])
            assert res[f"split{k}_test_score"][row] == pytest.approx(expected, rel=1e-12)
    best = np.argmax(res["mean_test_score"])
    assert search.best_params_ == res["params"][best] and search.best_index_ == best


def test_multi_metric_scoring_searches_and_refits_on_the_named_metric(six):
    scoring = {"rmse": neg_trajectory_rmse_scorer, "end": neg_end_point_error_scorer}
    search = GoldenSectionSearchCV(
        _alpha(), "gamma", (-5.0, 0.0), cv=3, scoring=scoring, refit="rmse", max_iter=4
    ).fit(six.X, six.frames)
    res = search.cv_results_
    assert search.multimetric_ and set(search.scorer_) == {"rmse", "end"}
    for name in ("rmse", "end"):
        assert {f"mean_test_{name}", f"std_test_{name}", f"rank_test_{name}"} <= set(res)
    assert search.best_index_ == int(np.argmax(res["mean_test_rmse"]))
    assert search.best_score_ == res["mean_test_rmse"][search.best_index_]
    # the package's scorer names work as well, and give the same scores
    named = GoldenSectionSearchCV(
        _alpha(),
        "gamma",
        (-5.0, 0.0),
        cv=3,
        scoring=["neg_trajectory_rmse", "neg_end_point_error"],
        refit="neg_trajectory_rmse",
        max_iter=4,
    ).fit(six.X, six.frames)
    np.testing.assert_allclose(
        named.cv_results_["mean_test_neg_trajectory_rmse"], res["mean_test_rmse"]
    )
    with pytest.raises(ValueError, match="refit must be set to a scorer key"):
        GoldenSectionSearchCV(_alpha(), "gamma", (-5.0, 0.0), cv=3, scoring=scoring).fit(
            six.X, six.frames
        )


def test_search_follows_scikit_learns_search_patterns(six):
    search = GoldenSectionSearchCV(
        _alpha(),
        "gamma",
        (-5.0, 0.0),
        cv=3,
        max_iter=3,
        return_train_score=True,
        scoring="neg_mean_euclidean_error",
    )
    unfitted = clone(search)
    assert unfitted.get_params()["param_name"] == "gamma" and unfitted is not search
    search.fit(six.X, six.frames)
    n = search.n_evaluations_
    keys = {
        "mean_fit_time",
        "std_fit_time",
        "mean_score_time",
        "std_score_time",
        "param_gamma",
        "params",
        "mean_test_score",
        "std_test_score",
        "rank_test_score",
        "mean_train_score",
        "std_train_score",
    } | {f"split{k}_{s}_score" for k in range(3) for s in ("test", "train")}
    assert set(search.cv_results_) == keys
    assert all(len(search.cv_results_[k]) == n for k in keys)
    assert isinstance(search.cv_results_["param_gamma"], np.ma.MaskedArray)
    # the same scores as the scorer object, through cross_val_score
    best = search.best_params_
    expected = cross_val_score(
        _alpha().set_params(**best),
        six.X,
        six.frames,
        cv=KFold(3),
        scoring=neg_mean_euclidean_error_scorer,
    ).mean()
    assert search.best_score_ == pytest.approx(expected, rel=1e-12)
    restored = pickle.loads(pickle.dumps(search))
    np.testing.assert_array_equal(restored.predict(six.frames), search.predict(six.frames))
    assert restored.best_estimator_.gamma == best["gamma"]
    mean, cov = search.predict(six.frames, return_cov=True)
    assert cov.shape == mean.shape + (2,)


def test_error_score_numeric_keeps_searching_past_failing_values(six):
    first = six.X[0, 0, 0]

    class FailsBelow(AlphaTPGMR):
        """Fails below gamma = -2.5: on every fold, or (``partly``) when demo 0 is in training."""

        def __init__(self, gamma=0.0, partly=False):
            super().__init__(n_components=2, gamma=gamma, smoothing_window=1)
            self.partly = partly

        def fit(self, X, frames):
            if self.gamma < -2.5 and (not self.partly or first in X[:, 0, 0]):
                raise ValueError("failing on purpose")
            return super().fit(X, frames)

    with pytest.raises(ValueError, match="failing on purpose"):
        GoldenSectionSearchCV(FailsBelow(), "gamma", (-5.0, 0.0), cv=2, max_iter=4).fit(
            six.X, six.frames
        )
    kwargs = dict(cv=KFold(2), max_iter=6, error_score=np.nan)
    with pytest.warns(FitFailedWarning, match="every fit failed for gamma in"):
        search = GoldenSectionSearchCV(FailsBelow(), "gamma", (-5.0, 0.0), **kwargs)
        search.fit(six.X, six.frames)
    tried = search.cv_results_["param_gamma"].data.astype(float)
    assert np.all(tried >= -2.5) and search.n_evaluations_ > len(tried)
    with pytest.warns(FitFailedWarning, match="failing on purpose"):
        search = GoldenSectionSearchCV(FailsBelow(partly=True), "gamma", (-5.0, 0.0), **kwargs)
        search.fit(six.X, six.frames)
    tried = search.cv_results_["param_gamma"].data.astype(float)
    failed = np.isnan(search.cv_results_["split1_test_score"])  # demo 0 trains split 1
    assert np.any(tried < -2.5) and np.array_equal(failed, tried < -2.5)
    assert search.best_params_["gamma"] >= -2.5


def test_string_scorers_of_scikit_learn_meet_a_clear_error(six):
    grid = GridSearchCV(
        AlphaTPGMR(n_components=2, gamma=0.0),
        {"gamma": [0.0, -1.0]},
        cv=2,
        scoring="neg_mean_squared_error",
    )
    with pytest.warns(UserWarning, match="shaped like demonstrations.*neg_trajectory_rmse_scorer"):
        grid.fit(six.X, six.frames)
    grid.set_params(error_score="raise")
    with pytest.raises(ValueError, match="string scorers .* call predict\\(X_test\\)"):
        grid.fit(six.X, six.frames)
    with pytest.raises(ValueError, match="neg_end_point_error_scorer"):
        TPGMR(2).fit(six.X, six.frames).predict(six.X)
    with pytest.raises(ValueError, match="no trajectory scorer called 'rmse'"):
        get_trajectory_scorer("rmse")


def test_integer_parameter_is_searched_over_rounded_values(six):
    search = GoldenSectionSearchCV(TPGMR(), "n_components", (1.0, 6.0), cv=3, max_iter=20)
    search.fit(six.X, six.frames)
    tried = list(search.cv_results_["param_n_components"])
    assert all(isinstance(v, (int, np.integer)) for v in tried)
    assert len(tried) == len(set(tried)) and set(tried) <= set(range(1, 7))
    assert isinstance(search.best_estimator_.n_components, int)
    # with the coarse grid first: its points rounded, each integer once, the bounds included
    gridded = GoldenSectionSearchCV(TPGMR(), "n_components", (1.0, 6.0), grid=5, cv=3)
    tried = list(gridded.fit(six.X, six.frames).cv_results_["param_n_components"])
    assert len(tried) == len(set(tried)) and {1, 6} <= set(tried) <= set(range(1, 7))
    # the real parameter next to it is not rounded
    assert not _is_integer_parameter(AlphaTPGMR(gamma=0), "gamma")
    with pytest.raises(ValueError, match="takes integers, and bounds .* hold none"):
        GoldenSectionSearchCV(TPGMR(), "n_components", (1.2, 1.8), cv=3).fit(six.X, six.frames)


def test_grid_then_refine_finds_the_global_optimum_the_plain_search_misses(six):
    # A score with a shallow local optimum near the lower bound and the global one near -0.3.
    def bimodal(estimator, X, frames):
        g = estimator.gamma
        return float(np.exp(-((g + 0.3) ** 2) / 0.01) + 0.5 * np.exp(-((g + 110.0) ** 2) / 200))

    base = AlphaTPGMR(n_components=2, gamma=0.0, smoothing_window=1)
    kwargs = dict(cv=2, scoring=bimodal, xatol=1e-3, refit=False)
    plain = GoldenSectionSearchCV(base, "gamma", (-125.0, 0.0), **kwargs).fit(six.X, six.frames)
    gridded = GoldenSectionSearchCV(base, "gamma", (-125.0, 0.0), grid=25, **kwargs)
    gridded.fit(six.X, six.frames)
    assert plain.best_params_["gamma"] < -50.0
    assert gridded.best_params_["gamma"] == pytest.approx(-0.3, abs=2e-3)
    tried = gridded.cv_results_["param_gamma"].data.astype(float)
    grid = gamma_grid_points((-125.0, 0.0), 25)
    np.testing.assert_array_equal(tried[: len(grid)], grid)  # the grid first, in order
