"""Parameter metadata held per class (``sklearn_tpgmr._params``) against scikit-learn's own.

The estimators keep their parameter names and constraint objects once per class; every verdict
and every message must be the one scikit-learn's ``validate_parameter_constraints`` gives on the
same parameters.
"""

import numpy as np
import pytest
from sklearn.base import BaseEstimator
from sklearn.utils._param_validation import InvalidParameterError, validate_parameter_constraints

from sklearn_tpgmr import MPGMM, TPGMM, TPGMR, AlphaTPGMR

ESTIMATORS = [TPGMM, TPGMR, AlphaTPGMR, MPGMM]
# Values of every kind: most break some constraint, some satisfy others.
VALUES = [-1, 0, 1, 2.5, 1e-4, 3, 100, -0.5, "bad", "auto", "time", None, True, np.nan, [1.0]]


def _outcome(check):
    try:
        check()
    except InvalidParameterError as exc:
        return str(exc)
    return None


@pytest.mark.parametrize("cls", ESTIMATORS, ids=lambda c: c.__name__)
def test_verdicts_and_messages_are_scikit_learns(cls):
    checked = 0
    names = [name for name in cls._get_param_names() if name in cls._parameter_constraints]
    for name in names:
        for value in VALUES:
            estimator = cls().set_params(**{name: value})
            want = _outcome(
                lambda e=estimator: validate_parameter_constraints(
                    cls._parameter_constraints, e.get_params(deep=False), caller_name=cls.__name__
                )
            )
            assert _outcome(estimator._validate_params) == want, (name, value)
            checked += want is not None
    assert checked > 2 * len(names)  # most values break something


@pytest.mark.parametrize("cls", ESTIMATORS, ids=lambda c: c.__name__)
def test_parameter_names_are_scikit_learns(cls):
    assert cls._get_param_names() == BaseEstimator._get_param_names.__func__(cls)


def test_fit_raises_scikit_learns_message_before_any_work():
    X = np.zeros((2, 5, 2))  # no frames needed: the parameters are checked first
    with pytest.raises(InvalidParameterError, match="'n_components' parameter of TPGMR must be"):
        TPGMR(n_components=0).fit(X, None)
    with pytest.raises(InvalidParameterError, match="'max_iter' parameter of MPGMM must be"):
        MPGMM(max_iter=-3).fit(X, None)
