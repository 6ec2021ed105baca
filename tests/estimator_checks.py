"""The 3-D contract every estimator and transformer of the package keeps, as check functions.

scikit-learn's common checks feed 2-D ``(n_samples, n_features)`` data; the package's estimators
take demonstrations ``(n_demos, n_steps, n_features)`` (or raw recordings) with the frames where
``y`` goes. In the way imbalanced-learn ships checks for its own API, each check here runs one
guarantee of scikit-learn's contract on data the estimator really takes, described by a
:class:`Case`. :func:`parametrize_with_contract` turns a list of cases into pytest parameters;
``tests/test_contract.py`` holds the cases. A new estimator (e.g. a pose model) joins the suite
by adding one :class:`Case` there.
"""

import io
import pickle
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import joblib
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import ConvergenceWarning, NotFittedError

from sklearn_tpgmr.persistence import trusted_types


@dataclass
class Case:
    """How to exercise one estimator: its data, what it outputs, which checks do not apply.

    Parameters
    ----------
    name : str
        Test id.
    estimator : estimator
        An unfitted instance, cloned by every check.
    data : callable
        ``data() -> (X, y)``: the fit arguments (``y`` is the frames, or ``None``). ``X`` and
        ``y`` are indexed along their first axis (a list stays a list) for the order and
        subset checks.
    other_data : callable
        Different fit arguments, for the refit check.
    outputs : dict of str to callable
        ``name -> f(fitted, X, y)``: everything a fitted estimator is used for, each an array or
        a tuple of arrays (or a scalar). Each must raise ``NotFittedError`` before fit.
    per_sample : tuple of str
        The outputs with one entry per row of ``X`` / ``y`` (order and subset checks).
    n_features_in : int or None
        The ``n_features_in_`` expected after fitting on ``data()``.
    not_applicable : dict of str to str
        ``check name -> reason`` for the checks that do not apply to this estimator.
    rtol : float
        Relative tolerance where only the floating-point summation order changes (F-ordered
        input); every other comparison is exact.
    """

    name: str
    estimator: Any
    data: Callable
    other_data: Callable
    outputs: dict
    per_sample: tuple = ()
    n_features_in: Any = None
    not_applicable: dict = field(default_factory=dict)
    rtol: float = 1e-12


# -- helpers ------------------------------------------------------------------------------------
def _take(value, index):
    """Rows ``index`` of an array or a list (a list stays a list, like sklearn's indexing)."""
    if value is None:
        return None
    if isinstance(value, np.ndarray):
        return value[index]
    return [value[i] for i in index]


def _n_samples(X):
    return len(X)


def _arrays(value):
    """An output as a list of arrays, whatever it was (array, tuple of arrays, scalar, Bunch)."""
    if isinstance(value, tuple):
        return [np.asarray(v) for v in value]
    return [np.asarray(value)]


def _fit(estimator, X, y):
    with warnings.catch_warnings():
        # Tiny data: EM may stop at max_iter; the contract is not about convergence.
        warnings.simplefilter("ignore", ConvergenceWarning)
        return estimator.fit(X) if y is None else estimator.fit(X, y)


def _outputs(case, fitted, X, y, names=None):
    names = case.outputs if names is None else names
    return {name: _arrays(case.outputs[name](fitted, X, y)) for name in names}


def assert_same_outputs(a, b, *, rtol=0.0, where=""):
    """Every output array equal: exactly, or up to round-off ``rtol`` of each array's scale.

    With a tolerance, an entry may differ by ``rtol`` times the array's largest magnitude: a
    covariance matrix's small off-diagonal entries carry the round-off of its large ones.
    """
    assert list(a) == list(b), where
    for name in a:
        assert len(a[name]) == len(b[name]), f"{where} {name}"
        for x, z in zip(a[name], b[name], strict=True):
            if rtol == 0:
                assert_array_equal(x, z, err_msg=f"{where} {name}")
            else:
                atol = rtol * float(np.max(np.abs(z), initial=0.0))
                assert_allclose(x, z, rtol=rtol, atol=atol, err_msg=f"{where} {name}")


def _signature(params):
    """Parameters compared by value; nested estimators by their own parameters."""
    return {
        key: (type(v), _signature(v.get_params(deep=False)))
        if isinstance(v, BaseEstimator)
        else joblib.hash(v)
        for key, v in params.items()
    }


def _fingerprint(obj):
    """Bytes that change when anything reachable from ``obj`` changes (pickle handles masked
    arrays, e.g. a search's ``cv_results_``, which ``joblib.hash`` does not)."""
    return pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)


def _public_fitted(estimator):
    return {k for k in vars(estimator) if k.endswith("_") and not k.startswith("_")}


def _read_only(value):
    """A read-only copy of an array, or of each array of a list."""
    if value is None:
        return None
    if isinstance(value, np.ndarray) and value.dtype != object:
        copy = value.copy()
        copy.setflags(write=False)
        return copy
    return [_read_only(np.asarray(v)) for v in value]


def _fortran(value):
    if value is None:
        return None
    if isinstance(value, np.ndarray) and value.dtype != object:
        return np.asfortranarray(value)
    return [np.asfortranarray(v) for v in value]


# -- the checks ---------------------------------------------------------------------------------
def check_clone(case):
    """``clone`` copies the parameters by value and none of the fitted state."""
    X, y = case.data()
    fitted = _fit(clone(case.estimator), X, y)
    twin = clone(fitted)
    assert type(twin) is type(fitted)
    assert _signature(twin.get_params()) == _signature(case.estimator.get_params())
    assert not _public_fitted(twin), _public_fitted(twin)


def check_get_set_params_round_trip(case):
    """``set_params(**get_params())`` returns self and changes nothing; unknown names fail."""
    estimator = clone(case.estimator)
    params = estimator.get_params(deep=False)
    before = _signature(estimator.get_params())
    assert estimator.set_params(**params) is estimator
    assert _signature(estimator.get_params()) == before
    deep = estimator.get_params(deep=True)
    assert estimator.set_params(**deep) is estimator
    assert _signature(estimator.get_params()) == before
    with pytest.raises(ValueError, match="Invalid parameter"):
        estimator.set_params(not_a_parameter=1)


def check_fit_returns_self(case):
    """``fit`` returns the estimator itself."""
    estimator = clone(case.estimator)
    X, y = case.data()
    assert _fit(estimator, X, y) is estimator


def check_fit_sets_only_fitted_attributes(case):
    """``fit`` adds public attributes ending in ``_`` only and leaves the parameters alone."""
    estimator = clone(case.estimator)
    params = estimator.get_params(deep=False)
    before = set(vars(estimator))
    signature = _signature(estimator.get_params())
    _fit(estimator, *case.data())
    added = {k for k in set(vars(estimator)) - before if not k.startswith("_")}
    assert added, "fit set no public fitted attribute"
    assert all(k.endswith("_") for k in added), sorted(added)
    for key, value in params.items():
        assert estimator.get_params(deep=False)[key] is value, key
    assert _signature(estimator.get_params()) == signature


def check_inputs_not_mutated(case):
    """Neither ``fit`` nor any method writes into ``X`` or ``y``."""
    X, y = case.data()
    before = _fingerprint((X, y))
    fitted = _fit(clone(case.estimator), X, y)
    assert _fingerprint((X, y)) == before, "fit changed its input"
    for name in case.outputs:
        _outputs(case, fitted, X, y, [name])
        assert _fingerprint((X, y)) == before, f"{name} changed its input"


def check_methods_leave_the_model_alone(case):
    """Calling the fitted estimator's methods leaves its ``__dict__`` as it was."""
    X, y = case.data()
    fitted = _fit(clone(case.estimator), X, y)
    state = _fingerprint(vars(fitted))
    _outputs(case, fitted, X, y)
    assert _fingerprint(vars(fitted)) == state


def check_refit_is_idempotent(case):
    """Refitting on the same data, even after other data, gives the same outputs exactly."""
    X, y = case.data()
    estimator = clone(case.estimator)
    first = _outputs(case, _fit(estimator, X, y), X, y)
    _fit(estimator, *case.other_data())
    again = _outputs(case, _fit(estimator, X, y), X, y)
    assert_same_outputs(first, again, where="refit")
    fresh = _outputs(case, _fit(clone(case.estimator), X, y), X, y)
    assert_same_outputs(first, fresh, where="fresh clone")


def check_pickle_and_skops_round_trip(case):
    """pickle, joblib and skops (trusting only the package's allow-list) give identical outputs."""
    sio = pytest.importorskip("skops.io")
    X, y = case.data()
    fitted = _fit(clone(case.estimator), X, y)
    expected = _outputs(case, fitted, X, y)
    buffer = io.BytesIO()
    joblib.dump(fitted, buffer)
    buffer.seek(0)
    dumped = sio.dumps(fitted)
    # persistence.load trusts exactly this list: a model file needs nothing outside it.
    untrusted = set(sio.get_untrusted_types(data=dumped)) - set(trusted_types())
    assert not untrusted, sorted(untrusted)
    loaded = {
        "pickle": pickle.loads(pickle.dumps(fitted)),
        "joblib": joblib.load(buffer),
        "skops": sio.loads(dumped, trusted=trusted_types()),
    }
    for how, model in loaded.items():
        assert type(model) is type(fitted), how
        assert_same_outputs(_outputs(case, model, X, y), expected, where=how)


def check_read_only_and_f_ordered_input(case):
    """Read-only input gives the same model exactly; F-ordered input up to summation order."""
    X, y = case.data()
    reference = _outputs(case, _fit(clone(case.estimator), X, y), X, y)
    X_ro, y_ro = _read_only(X), _read_only(y)
    model = _fit(clone(case.estimator), X_ro, y_ro)
    assert_same_outputs(_outputs(case, model, X_ro, y_ro), reference, where="read-only")
    X_f, y_f = _fortran(X), _fortran(y)
    model = _fit(clone(case.estimator), X_f, y_f)
    assert_same_outputs(_outputs(case, model, X_f, y_f), reference, rtol=case.rtol, where="F-order")


def check_not_fitted(case):
    """Every method of an unfitted estimator raises ``NotFittedError``."""
    X, y = case.data()
    estimator = clone(case.estimator)
    for name, method in case.outputs.items():
        with pytest.raises(NotFittedError):
            method(estimator, X, y)
        assert not _public_fitted(estimator), name


def check_n_features_in(case):
    """``n_features_in_`` is the number of features of the fitted data."""
    X, y = case.data()
    estimator = clone(case.estimator)
    assert not hasattr(estimator, "n_features_in_")
    fitted = _fit(estimator, X, y)
    assert fitted.n_features_in_ == case.n_features_in


def check_sample_order_invariance(case):
    """Per-sample outputs follow a permutation of the queries."""
    X, y = case.data()
    fitted = _fit(clone(case.estimator), X, y)
    whole = _outputs(case, fitted, X, y, case.per_sample)
    perm = np.random.default_rng(0).permutation(_n_samples(X))
    permuted = _outputs(case, fitted, _take(X, perm), _take(y, perm), case.per_sample)
    expected = {k: [a[perm] for a in v] for k, v in whole.items()}
    assert_same_outputs(permuted, expected, rtol=1e-12, where="permuted")


def check_subset_invariance(case):
    """Per-sample outputs on two parts of the queries, joined, are the outputs on all of them."""
    X, y = case.data()
    fitted = _fit(clone(case.estimator), X, y)
    whole = _outputs(case, fitted, X, y, case.per_sample)
    n = _n_samples(X)
    parts = [
        _outputs(case, fitted, _take(X, idx), _take(y, idx), case.per_sample)
        for idx in (np.arange(n // 2), np.arange(n // 2, n))
    ]
    joined = {
        k: [np.concatenate([p[k][i] for p in parts]) for i in range(len(whole[k]))] for k in whole
    }
    assert_same_outputs(joined, whole, rtol=1e-12, where="subsets")


CHECKS = (
    check_clone,
    check_get_set_params_round_trip,
    check_fit_returns_self,
    check_fit_sets_only_fitted_attributes,
    check_inputs_not_mutated,
    check_methods_leave_the_model_alone,
    check_refit_is_idempotent,
    check_pickle_and_skops_round_trip,
    check_read_only_and_f_ordered_input,
    check_not_fitted,
    check_n_features_in,
    check_sample_order_invariance,
    check_subset_invariance,
)


def parametrize_with_contract(cases):
    """``pytest.mark.parametrize`` over every (case, check), skipping what a case rules out.

    A check a case lists in ``not_applicable`` is reported as skipped with the case's reason,
    so the report shows each exception and why.
    """
    params = []
    for case in cases:
        unknown = set(case.not_applicable) - {c.__name__ for c in CHECKS}
        assert not unknown, f"{case.name}: no such checks {sorted(unknown)}"
        for check in CHECKS:
            reason = case.not_applicable.get(check.__name__)
            marks = [pytest.mark.skip(reason=reason)] if reason else []
            params.append(
                pytest.param(case, check, id=f"{case.name}-{check.__name__}", marks=marks)
            )
    return pytest.mark.parametrize(("case", "check"), params)
