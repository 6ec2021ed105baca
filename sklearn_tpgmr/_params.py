"""scikit-learn's parameter metadata of the package's estimators, read once per class (private).

scikit-learn reads an estimator's parameter names from the signature of ``__init__`` at every
``get_params`` (``inspect.signature``) and turns every entry of ``_parameter_constraints`` into
a constraint object at every ``fit``; both are fixed per class, and on a small fit the two were
a tenth of the time. :class:`CachedParamsMixin` holds them per class; the verdicts, and the
error messages (scikit-learn's own function writes them), are unchanged.
"""

import functools

from sklearn.base import BaseEstimator
from sklearn.utils._param_validation import make_constraint

__all__ = ["CachedParamsMixin"]


@functools.cache
def _param_names(cls):
    """scikit-learn's parameter names of an estimator class, once per class."""
    return tuple(BaseEstimator._get_param_names.__func__(cls))


@functools.cache
def _constraints(cls):
    """The constraint objects of ``cls._parameter_constraints``, once per class (scikit-learn's
    ``make_constraint`` of every entry; ``"no_validation"`` entries left out)."""
    return {
        name: tuple(make_constraint(constraint) for constraint in constraints)
        for name, constraints in cls._parameter_constraints.items()
        if not (isinstance(constraints, str) and constraints == "no_validation")
    }


class CachedParamsMixin:
    """``_get_param_names`` and ``_validate_params`` from metadata held per class (put it
    before :class:`~sklearn.base.BaseEstimator` in the bases)."""

    @classmethod
    def _get_param_names(cls):
        return list(_param_names(cls))

    def _validate_params(self):
        constraints = _constraints(type(self))
        for name, value in self.get_params(deep=False).items():
            for constraint in constraints.get(name, ()):
                if constraint.is_satisfied_by(value):
                    break
            else:
                if name in constraints:  # no constraint holds: scikit-learn's own message
                    super()._validate_params()
