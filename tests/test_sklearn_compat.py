"""scikit-learn behaviour: the common checks, and the project's 3-D versions of what they guard.

The estimators take demonstrations ``(n_demos, n_steps, n_features)`` and frames where
scikit-learn passes ``y``, and their tags say so (``three_d_array=True``,
``two_d_array=False``). scikit-learn skips every common check for an estimator without 2-D
support, so :func:`test_sklearn_common_checks` runs them on a test-only view of each estimator
that claims 2-D support: the checks that need no data then really run, and those that feed 2-D
data are listed in ``EXPECTED_FAILED_CHECKS`` with the reason and the test below that checks the
same guarantee on 3-D data. :func:`test_expected_failures_are_the_3d_requirement` makes sure each
of them fails for that reason and no other.
"""

import inspect
import re

import numpy as np
import pytest
from conftest import make_demos
from numpy.testing import assert_allclose
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, KFold, LeaveOneOut, cross_val_score
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import FunctionTransformer
from sklearn.utils import get_tags
from sklearn.utils.estimator_checks import check_estimator, parametrize_with_checks

from sklearn_tpgmr import TPGMM, TPGMR

TWO_D_ERROR = r"X must be a 3-D array of shape \(n_demos, n_steps, n_features\); found 2-D array"
_TWO_D = "feeds 2-D X (n_samples, n_features); the estimator needs (n_demos, n_steps, n_features)"


def _in_contract(check):
    """Where the contract suite checks a guarantee on 3-D data."""
    return f"test_contract.py::{check}"


def _reason(guarantee, test):
    return f"{_TWO_D} and frames. The 3-D version of '{guarantee}': {test}."


_COMMON = {
    "check_fit_score_takes_y": _reason("fit/score take y", "test_fit_and_score_take_frames_as_y"),
    "check_estimators_overwrite_params": _reason(
        "fit leaves params alone", _in_contract("check_fit_sets_only_fitted_attributes")
    ),
    "check_dont_overwrite_parameters": _reason(
        "fit sets only trailing-underscore attributes",
        _in_contract("check_fit_sets_only_fitted_attributes"),
    ),
    "check_estimators_fit_returns_self": _reason(
        "fit returns self", _in_contract("check_fit_returns_self")
    ),
    "check_readonly_memmap_input": _reason(
        "read-only input", _in_contract("check_read_only_and_f_ordered_input")
    ),
    "check_n_features_in_after_fitting": _reason(
        "n_features_in_", _in_contract("check_n_features_in")
    ),
    "check_positive_only_tag_during_fit": _reason(
        "negative values are accepted", "every test (the demos have negative coordinates)"
    ),
    "check_estimators_dtypes": _reason("float32/int input", "test_input_layouts_and_dtypes"),
    "check_dtype_object": _reason("object arrays", "test_input_layouts_and_dtypes"),
    "check_estimators_empty_data_messages": _reason(
        "empty input is rejected", "test_validation.py 'empty X'"
    ),
    "check_pipeline_consistency": _reason("in a Pipeline", "test_pipeline_final_step"),
    "check_estimators_nan_inf": _reason("NaN/inf rejected", "test_validation.py 'nan X', 'inf X'"),
    "check_estimators_pickle": _reason(
        "pickle round trip", _in_contract("check_pickle_and_skops_round_trip")
    ),
    "check_estimators_pickle(readonly_memmap=True)": _reason(
        "pickle round trip", _in_contract("check_pickle_and_skops_round_trip")
    ),
    "check_f_contiguous_array_estimator": _reason(
        "F-ordered input", _in_contract("check_read_only_and_f_ordered_input")
    ),
    "check_methods_sample_order_invariance": _reason(
        "order of samples", _in_contract("check_sample_order_invariance")
    ),
    "check_methods_subset_invariance": _reason(
        "predicting on subsets", _in_contract("check_subset_invariance")
    ),
    "check_fit2d_1sample": _reason(
        "one sample", "test_one_demonstration_and_one_feature (a single demo is valid input)"
    ),
    "check_fit2d_1feature": _reason(
        "one feature", "test_one_demonstration_and_one_feature (one feature is valid input)"
    ),
    "check_dict_unchanged": _reason(
        "predict leaves __dict__ alone", _in_contract("check_methods_leave_the_model_alone")
    ),
    "check_fit_idempotent": _reason(
        "refit gives the same result", _in_contract("check_refit_is_idempotent")
    ),
    "check_fit_check_is_fitted": _reason("check_is_fitted", _in_contract("check_not_fitted")),
    "check_n_features_in": _reason("n_features_in_", _in_contract("check_n_features_in")),
    "check_fit2d_predict1d": _reason(
        "1-D input to predict is rejected", "test_validation.py 'frames ndim'"
    ),
    "check_requires_y_none": _reason("y is required", "test_validation.py 'no frames'"),
}
_REGRESSOR = {
    "check_regressors_train": _reason("regressors learn", "test_tpgmr.py"),
    "check_regressors_train(readonly_memmap=True)": _reason(
        "regressors learn, read-only", "test_input_layouts_and_dtypes"
    ),
    "check_regressors_train(readonly_memmap=True,X_dtype=float32)": _reason(
        "regressors learn, float32", "test_input_layouts_and_dtypes"
    ),
    "check_regressor_data_not_an_array": _reason("list input", "test_input_layouts_and_dtypes"),
    "check_regressors_no_decision_function": _reason(
        "no decision_function", "test_fit_and_score_take_frames_as_y"
    ),
    "check_supervised_y_2d": _reason("y shapes", "test_validation.py 'frames ndim'"),
    "check_regressors_int": _reason("int input", "test_input_layouts_and_dtypes"),
    "check_non_transformer_estimators_n_iter": _reason("n_iter_ >= 1", "test_fitted_counts"),
}
EXPECTED_FAILED_CHECKS = {"TPGMR": {**_COMMON, **_REGRESSOR}, "TPGMM": _COMMON}


def _claiming_2d_support(cls):
    """A subclass, same name and behaviour, whose tags let scikit-learn run its checks."""

    def __sklearn_tags__(self):
        tags = cls.__sklearn_tags__(self)
        tags.input_tags.two_d_array = True
        return tags

    return type(cls.__name__, (cls,), {"__sklearn_tags__": __sklearn_tags__})


VIEWS = [_claiming_2d_support(TPGMR)(), _claiming_2d_support(TPGMM)()]
_XFAIL_STRICT = (
    {"xfail_strict": True}
    if "xfail_strict" in inspect.signature(parametrize_with_checks).parameters
    else {}
)


def _expected_failed_checks(estimator):
    return EXPECTED_FAILED_CHECKS[type(estimator).__name__]


@parametrize_with_checks(VIEWS, expected_failed_checks=_expected_failed_checks, **_XFAIL_STRICT)
def test_sklearn_common_checks(estimator, check, request):
    if request.node.get_closest_marker("xfail") is None:
        check(estimator)
        return
    try:
        check(estimator)
    except Exception as exc:
        # An expected failure: drop the traceback, whose report through scikit-learn's long
        # estimator_checks module takes pytest about 0.2 s per check to format.
        raise exc.with_traceback(None) from None


@pytest.mark.parametrize("estimator", VIEWS, ids=lambda e: type(e).__name__)
def test_expected_failures_are_the_3d_requirement(estimator):
    expected = _expected_failed_checks(estimator)
    results = check_estimator(
        estimator, expected_failed_checks=expected, on_fail=None, on_skip=None
    )
    failed = [r for r in results if r["status"] == "failed"]
    assert not failed, [(r["check_name"], r["exception"]) for r in failed]
    xfailed = [r for r in results if r["status"] == "xfail"]
    # check_estimator names a check without its keyword arguments, e.g. (readonly_memmap=True).
    assert len(xfailed) == len(expected)
    assert {r["check_name"] for r in xfailed} == {name.split("(")[0] for name in expected}
    for r in xfailed:
        # Some checks re-raise our ValueError inside their own AssertionError: follow the chain.
        exc, chain = r["exception"], []
        while exc is not None:
            chain.append(exc)
            exc = exc.__cause__ or exc.__context__
        assert any(isinstance(e, ValueError) and re.search(TWO_D_ERROR, str(e)) for e in chain), (
            r["check_name"],
            chain,
        )
    passed = {r["check_name"] for r in results if r["status"] == "passed"}
    assert {"check_no_attributes_set_in_init", "check_estimators_unfitted"} <= passed


@pytest.mark.parametrize("Estimator", [TPGMR, TPGMM])
def test_tags_declare_3d_input_and_required_frames(Estimator):
    tags = get_tags(Estimator())
    assert tags.input_tags.three_d_array and not tags.input_tags.two_d_array
    assert tags.target_tags.required
    assert not tags.input_tags.sparse


# -- the project's own 3-D versions ---------------------------------------------------------


@pytest.fixture(scope="module")
def data():
    return make_demos(5, 24)


ESTIMATORS = [
    TPGMR(2),
    TPGMR(3, fusion="gmr", times=np.arange(1.0, 25.0)),
    TPGMM(2),
    TPGMM(3, init_params="kmeans", random_state=0),
]
IDS = ["TPGMR-product", "TPGMR-gmr-times", "TPGMM-time", "TPGMM-kmeans"]
FITTED = ("weights_", "means_", "covariances_", "lower_bounds_", "times_")


def outputs(est, X, F):
    """What a fitted estimator says about data: predictions or log-likelihoods."""
    if isinstance(est, TPGMR):
        mean, cov = est.predict(F, return_cov=True)
        return [mean, cov, np.array(est.score(X, F))]
    return [est.score_samples(X, F), np.array(est.score(X, F))]


def assert_same_model(a, b, **tol):
    for name in FITTED:
        assert_allclose(getattr(a, name), getattr(b, name), **tol)


@pytest.fixture(params=range(len(ESTIMATORS)), ids=IDS)
def estimator(request):
    return clone(ESTIMATORS[request.param])


def test_fit_and_score_take_frames_as_y(estimator, data):
    # Pipeline and the model-selection tools pass y positionally: frames take its place.
    X, F = data
    for method in (estimator.fit, estimator.score):
        assert list(inspect.signature(method).parameters)[:2] == ["X", "frames"]
    estimator.fit(X, F)
    assert np.isfinite(estimator.score(X, F))
    assert not hasattr(estimator, "decision_function")


def test_fitted_counts(estimator, data):
    X, F = data
    estimator.fit(X, F)
    assert estimator.n_frames_in_ == 2
    assert estimator.n_iter_ >= 1
    assert isinstance(estimator.converged_, bool)


def test_order_of_demos_does_not_change_the_model(estimator, data):
    # The order of the queries is the contract suite's; here the order of the training demos.
    X, F = data
    if estimator.init_params != "time":
        pytest.skip("k-means' seeding depends on the order of the points")
    perm = np.random.default_rng(0).permutation(X.shape[0])
    model = clone(estimator).fit(X, F)
    assert_same_model(clone(estimator).fit(X[perm], F[perm]), model, rtol=1e-9, atol=1e-12)


def test_input_layouts_and_dtypes(estimator, data):
    X, F = data
    reference = clone(estimator).fit(X, F)
    # Read-only and F-ordered input: test_contract.py::check_read_only_and_f_ordered_input.
    variants = {
        "lists": (X.tolist(), F.tolist()),
        "object": (X.astype(object), F.astype(object)),
    }
    for name, (Xv, Fv) in variants.items():
        model = clone(estimator).fit(Xv, Fv)
        assert_same_model(model, reference, rtol=1e-12, atol=1e-14, err_msg=name)
        for a, b in zip(outputs(model, Xv, Fv), outputs(reference, X, F), strict=True):
            assert_allclose(a, b, rtol=1e-12, atol=1e-14, err_msg=name)
    # Lower precision and integers are converted to float64 (results change with the data only).
    X32 = clone(estimator).fit(X.astype(np.float32), F.astype(np.float32))
    assert X32.means_.dtype == np.float64
    assert_allclose(X32.means_, reference.means_, rtol=1e-4, atol=1e-5)
    X_int = np.round(100 * X).astype(int)
    assert clone(estimator).fit(X_int, F).means_.dtype == np.float64


def test_one_demonstration_and_one_feature(estimator):
    X, F = make_demos(1, 24)
    assert clone(estimator).fit(X, F).n_features_in_ == 2
    X1, F1 = make_demos(4, 24, n_features=1)
    model = clone(estimator).fit(X1, F1)
    assert model.n_features_in_ == 1 and model.means_.shape[-1] == 2


@pytest.mark.parametrize("Estimator", [TPGMR, TPGMM])
def test_documented_attributes_are_the_fitted_ones(Estimator, data):
    doc = Estimator.__doc__
    section = doc[doc.index("Attributes\n") : doc.index("See Also")]
    documented = set(re.findall(r"^    (\w+_) :", section, flags=re.MULTILINE))
    model = Estimator(2).fit(*data)
    fitted = {k for k in vars(model) if k.endswith("_") and not k.startswith("_")}
    assert documented == fitted


def test_cross_val_score_is_the_leave_one_out_protocol(data):
    X, F = data
    scores = cross_val_score(TPGMR(2), X, F, cv=LeaveOneOut())
    assert scores.shape == (5,)
    for i, score in enumerate(scores):
        keep = np.arange(5) != i
        model = TPGMR(2).fit(X[keep], F[keep])
        assert score == pytest.approx(model.score(X[i : i + 1], F[i : i + 1]), rel=1e-12)


def test_grid_search_over_components_and_fusion(data):
    X, F = data
    grid = {"n_components": [2, 3], "fusion": ["product", "gmr"]}
    search = GridSearchCV(TPGMR(), grid, cv=KFold(5)).fit(X, F)
    assert search.best_params_["n_components"] in (2, 3)
    for params, mean in zip(
        search.cv_results_["params"], search.cv_results_["mean_test_score"], strict=True
    ):
        manual = cross_val_score(TPGMR(**params), X, F, cv=KFold(5)).mean()
        assert mean == pytest.approx(manual, rel=1e-12)
    best = TPGMR(**search.best_params_).fit(X, F)
    assert_allclose(search.predict(F), best.predict(F), rtol=1e-12)
    assert search.score(X, F) == pytest.approx(best.score(X, F))


def test_pipeline_final_step(data):
    # Pipeline passes y (the frames) to the final step's fit and score untouched, but predict's
    # only argument (the frames) goes through the earlier steps: those must leave it alone, so
    # in practice they are "passthrough" or an identity FunctionTransformer.
    X, F = data
    bare = TPGMR(2).fit(X, F)
    for pipe in (
        make_pipeline("passthrough", TPGMR(2)),
        Pipeline([("identity", FunctionTransformer()), ("tpgmr", TPGMR(2))]),
    ):
        pipe.fit(X, F)
        assert_allclose(pipe.predict(F), bare.predict(F), rtol=0, atol=0)
        assert pipe.score(X, F) == bare.score(X, F)
    search = GridSearchCV(pipe, {"tpgmr__n_components": [2, 3]}, cv=KFold(5)).fit(X, F)
    assert search.best_estimator_.named_steps["tpgmr"].n_components in (2, 3)
