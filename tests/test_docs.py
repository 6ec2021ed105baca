"""Docstrings against the code: documented attributes exist after fit, fitted ones are documented.

Every public estimator (a :class:`~sklearn.base.BaseEstimator` subclass exported by the package or
one of its public submodules) is fitted on small generated data; the ``Attributes`` section of
its numpydoc docstring must list exactly the public fitted attributes (names ending in ``_`` that
do not start with ``_``) that fitting creates. An attribute that exists only for some parameters
(``gamma_search_`` with ``gamma="auto"``) is covered by fitting more than one configuration.
"""

import importlib
import inspect
import pkgutil
import warnings

import pytest
from numpydoc.docscrape import ClassDoc
from sklearn.base import BaseEstimator
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import LeaveOneOut

import sklearn_tpgmr
from sklearn_tpgmr.datasets import make_reaching


def _public_estimators():
    """Every BaseEstimator subclass in ``__all__`` of the package and its public submodules."""
    modules = [sklearn_tpgmr]
    for info in pkgutil.walk_packages(sklearn_tpgmr.__path__, "sklearn_tpgmr."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            try:
                modules.append(importlib.import_module(info.name))
            except ImportError:  # an optional dependency is missing: nothing public to check
                continue
    found = {}
    for module in modules:
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name, None)
            if inspect.isclass(obj) and issubclass(obj, BaseEstimator):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return [found[key] for key in sorted(found)]


ESTIMATORS = _public_estimators()


@pytest.fixture(scope="module")
def reaching():
    data = make_reaching(n_demos=4, n_steps=60, random_state=0)
    return data.X, data.frames


@pytest.fixture(scope="module")
def recordings():
    """A simulated Sawyer study of one participant (three recordings)."""
    from sklearn_tpgmr.datasets import make_horticulture

    return make_horticulture(n_participants=1, random_state=0)


def _fitted_configurations(cls, reaching, request):
    """Fitted instances of ``cls``, one per configuration whose fitted attributes differ."""
    X, frames = reaching
    name = cls.__name__
    if name == "AlphaTPGMR":
        return [cls(gamma="auto").fit(X, frames), cls(gamma=-1.0).fit(X, frames)]
    if name == "GoldenSectionSearchCV":
        TPGMR = sklearn_tpgmr.TPGMR
        search = cls(TPGMR(), "reg_covar", (1e-5, 1e-3), cv=LeaveOneOut(), max_iter=3)
        no_refit = cls(TPGMR(), "reg_covar", (1e-5, 1e-3), cv=2, max_iter=3, refit=False)
        return [search.fit(X, frames), no_refit.fit(X, frames)]
    if name in ("SawyerTrajectoryAdapter", "TransformedTrajectoryRegressor"):
        study = request.getfixturevalue("recordings")
        from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter

        adapter = SawyerTrajectoryAdapter(n_steps=50, position_scale=100.0)
        if name == "SawyerTrajectoryAdapter":
            return [adapter.fit(study.recordings[0])]
        frames = adapter.frames_for(study.targets[0], study.bucket, study.home)
        model = cls(sklearn_tpgmr.TPGMR(n_components=3), adapter)
        return [model.fit(study.recordings[0], frames)]
    # Every other estimator takes demonstrations and their frames.
    return [cls().fit(X, frames)]


def _documented_attributes(cls):
    names = set()
    for item in ClassDoc(cls)["Attributes"]:
        names.update(part.strip() for part in item.name.split(","))
    return names


def _fitted_attributes(estimator):
    return {k for k in vars(estimator) if k.endswith("_") and not k.startswith("_")}


def test_estimators_found():
    names = {cls.__name__ for cls in ESTIMATORS}
    assert {"TPGMM", "TPGMR"} <= names


@pytest.mark.parametrize("cls", ESTIMATORS, ids=lambda cls: cls.__name__)
def test_attributes_documented(cls, reaching, request):
    documented = _documented_attributes(cls)
    assert documented, f"{cls.__name__} documents no Attributes."
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        fitted = _fitted_configurations(cls, reaching, request)
    seen = set()
    for estimator in fitted:
        attributes = _fitted_attributes(estimator)
        undocumented = attributes - documented
        assert not undocumented, (
            f"{cls.__name__} sets {sorted(undocumented)} in fit but its docstring's Attributes "
            "section does not list them."
        )
        seen |= attributes
    missing = {name for name in documented - seen if not hasattr(fitted[0], name)}
    assert not missing, (
        f"{cls.__name__} documents {sorted(missing)} under Attributes, but no fitted "
        "configuration has them."
    )


def test_checker_catches_a_gap(reaching):
    """The two checks fail when the docstring and the code disagree."""
    X, frames = reaching

    class Undocumented(sklearn_tpgmr.TPGMR):
        """TP-GMR with a docstring that lists one attribute that fit never sets.

        Attributes
        ----------
        weights_ : ndarray
            Component priors.
        never_set_ : float
            Not an attribute.
        """

    estimator = Undocumented().fit(X, frames)
    documented = _documented_attributes(Undocumented)
    assert "means_" in _fitted_attributes(estimator) - documented
    assert not hasattr(estimator, "never_set_") and "never_set_" in documented
