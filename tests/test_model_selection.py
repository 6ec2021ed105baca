"""GoldenSectionSearchCV and the trajectory scorers."""

import pickle

import numpy as np
import pytest
from sklearn.model_selection import GridSearchCV, KFold, LeaveOneOut, cross_val_score
from sklearn.utils.validation import check_is_fitted

from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.metrics import end_point_error, mean_euclidean_error, trajectory_rmse
from sklearn_tpgmr.model_selection import (
    GoldenSectionSearchCV,
    make_trajectory_scorer,
    neg_end_point_error_scorer,
    neg_mean_euclidean_error_scorer,
    neg_trajectory_rmse_scorer,
)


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
