"""The 3-D contract suite over every estimator, meta-estimator and transformer of the package.

One :class:`~estimator_checks.Case` per configuration; the checks are in ``estimator_checks.py``.
To add an estimator, append a case to ``CASES`` (its data, the outputs a fitted model gives, the
outputs with one row per query, and the checks that do not apply with their reason).
"""

import copy
import functools

import numpy as np
import pytest
from conftest import make_demos
from estimator_checks import CHECKS, Case, parametrize_with_contract
from sklearn.base import BaseEstimator
from sklearn.model_selection import KFold

import sklearn_tpgmr
from sklearn_tpgmr import (
    MPGMM,
    TPGMM,
    TPGMR,
    AlphaTPGMR,
    SawyerTrajectoryAdapter,
    TransformedTrajectoryRegressor,
)
from sklearn_tpgmr.datasets import make_horticulture
from sklearn_tpgmr.model_selection import GoldenSectionSearchCV


def _copied(make):
    """Data made once, handed out as a fresh deep copy to every check."""
    cached = functools.cache(make)
    return lambda: copy.deepcopy(cached())


demos = _copied(lambda: make_demos(5, 24))
other_demos = _copied(lambda: make_demos(4, 24, random_state=1))


@functools.cache
def _study():
    return make_horticulture(n_participants=2, random_state=0)


def _recordings(participant):
    study = _study()
    adapter = SawyerTrajectoryAdapter(n_steps=40, position_scale=100.0)
    frames = adapter.frames_for(study.targets[participant], study.bucket, study.home)
    return list(study.recordings[participant]), frames


recordings = _copied(lambda: _recordings(0))
other_recordings = _copied(lambda: _recordings(1))
recordings_only = _copied(lambda: (_recordings(0)[0], None))
other_recordings_only = _copied(lambda: (_recordings(1)[0], None))

# What a fitted model is used for, by kind.
REGRESSOR = {
    "predict": lambda m, X, F: m.predict(F),
    "predict(return_cov=True)": lambda m, X, F: m.predict(F, return_cov=True),
    "score": lambda m, X, F: m.score(X, F),
}
DENSITY = {
    "score_samples": lambda m, X, F: m.score_samples(X, F),
    "score": lambda m, X, F: m.score(X, F),
}
SEARCH = {"predict": REGRESSOR["predict"], "score": REGRESSOR["score"]}
COMPOSED = {
    **REGRESSOR,
    "predict_states": lambda m, X, F: m.predict_states(F),
    "transform": lambda m, X, F: m.transform(X),
}
ADAPTER = {
    "transform": lambda m, X, _: m.transform(X),
    "inverse_transform": lambda m, X, _: m.inverse_transform(m.transform(X)),
}
_NO_FEATURE_AXIS = (
    "X is a list of recordings (files, bags or arrays of different lengths): there is no "
    "feature axis to count; the state features are the adapter's get_feature_names_out()"
)


def _models(name, estimator, outputs, per_sample, **kwargs):
    return Case(name, estimator, demos, other_demos, outputs, per_sample, n_features_in=2, **kwargs)


CASES = [
    _models("TPGMM-time", TPGMM(2), DENSITY, ("score_samples",)),
    _models(
        "TPGMM-kmeans",
        TPGMM(3, init_params="kmeans", random_state=0),
        DENSITY,
        ("score_samples",),
    ),
    _models("TPGMR-product", TPGMR(2), REGRESSOR, ("predict", "predict(return_cov=True)")),
    _models(
        "TPGMR-gmr-times",
        TPGMR(3, fusion="gmr", times=np.arange(1.0, 25.0)),
        REGRESSOR,
        ("predict", "predict(return_cov=True)"),
    ),
    _models(
        "AlphaTPGMR-auto",
        AlphaTPGMR(2, gamma="auto"),
        REGRESSOR,
        ("predict", "predict(return_cov=True)"),
    ),
    _models(
        "AlphaTPGMR-fixed-gmr",
        AlphaTPGMR(3, gamma=-2.0, fusion="gmr", smoothing_window=3),
        REGRESSOR,
        ("predict", "predict(return_cov=True)"),
    ),
    _models(
        "MPGMM",
        MPGMM(2, task_parameters="position"),
        REGRESSOR,
        ("predict", "predict(return_cov=True)"),
    ),
    _models(
        "GoldenSectionSearchCV",
        GoldenSectionSearchCV(AlphaTPGMR(2), "gamma", (-5.0, 0.0), cv=KFold(3), max_iter=3),
        SEARCH,
        ("predict",),
        # The search's mean score changes in the last digits with the summation order, which
        # can move the chosen gamma by as much as xatol.
        rtol=1e-9,
    ),
    Case(
        "TransformedTrajectoryRegressor",
        TransformedTrajectoryRegressor(
            AlphaTPGMR(3, gamma=-1.0), SawyerTrajectoryAdapter(n_steps=40, position_scale=100.0)
        ),
        recordings,
        other_recordings,
        COMPOSED,
        ("predict", "predict(return_cov=True)", "predict_states", "transform"),
        not_applicable={"check_n_features_in": _NO_FEATURE_AXIS},
    ),
    Case(
        "SawyerTrajectoryAdapter",
        SawyerTrajectoryAdapter(n_steps=40, position_scale=100.0),
        recordings_only,
        other_recordings_only,
        ADAPTER,
        ("transform", "inverse_transform"),
        not_applicable={"check_n_features_in": _NO_FEATURE_AXIS},
    ),
]


@parametrize_with_contract(CASES)
def test_contract(case, check):
    check(case)


def test_every_public_estimator_has_a_case():
    """The suite covers every estimator the package exports (and GoldenSectionSearchCV)."""
    public = {
        name
        for name in sklearn_tpgmr.__all__
        if isinstance(getattr(sklearn_tpgmr, name), type)
        and issubclass(getattr(sklearn_tpgmr, name), BaseEstimator)
    }
    covered = {type(case.estimator).__name__ for case in CASES}
    assert public | {"GoldenSectionSearchCV"} <= covered, sorted(public - covered)


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_cases_are_well_formed(case):
    """Per-sample outputs are outputs, and every skipped check is named and has its reason."""
    assert set(case.per_sample) <= set(case.outputs)
    names = {c.__name__ for c in CHECKS}
    assert all(k in names and len(v) > 20 for k, v in case.not_applicable.items())
