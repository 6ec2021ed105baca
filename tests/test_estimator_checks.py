"""The contract checks can fail: a toy model passes them; each broken variant fails its check."""

import numpy as np
import pytest
from conftest import make_demos
from estimator_checks import CHECKS, Case
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted


class MeanTrajectory(BaseEstimator):
    """The mean demonstration, plus the mean origin of the query's frames times ``scale``."""

    def __init__(self, scale=1.0):
        self.scale = scale

    def fit(self, X, frames):
        X = np.asarray(X, dtype=float)
        self.mean_ = X.mean(axis=0)
        self.n_features_in_ = X.shape[-1]
        return self

    def predict(self, frames):
        check_is_fitted(self)
        origins = np.asarray(frames, dtype=float)[:, :, :-1, -1].mean(axis=1)  # (n, d)
        return self.mean_[None] + self.scale * origins[:, None, :]

    def score(self, X, frames):
        return -float(np.sqrt(np.mean((np.asarray(X) - self.predict(frames)) ** 2)))


class ReturnsNone(MeanTrajectory):
    def fit(self, X, frames):
        super().fit(X, frames)


class SetsPublicAttribute(MeanTrajectory):
    def fit(self, X, frames):
        self.data = X
        return super().fit(X, frames)


class ChangesItsParameter(MeanTrajectory):
    def fit(self, X, frames):
        self.scale = float(self.scale) * 1.0
        return super().fit(X, frames)


class WritesIntoX(MeanTrajectory):
    def fit(self, X, frames):
        X[0, 0, 0] += 1.0
        return super().fit(X, frames)


class RemembersQueries(MeanTrajectory):
    def predict(self, frames):
        self.last_query_ = np.asarray(frames).copy()
        return super().predict(frames)


class NotIdempotent(MeanTrajectory):
    def fit(self, X, frames):
        super().fit(X, frames)
        self.mean_ = self.mean_ + getattr(self, "mean_offset_", 0.0)
        self.mean_offset_ = 1.0
        return self


class NeedsWritableInput(MeanTrajectory):
    def fit(self, X, frames):
        if isinstance(X, np.ndarray) and not X.flags.writeable:
            X = X * (1 + 1e-3)
        return super().fit(X, frames)


class NoFittedCheck(MeanTrajectory):
    def predict(self, frames):
        return getattr(self, "mean_", np.zeros((1, 1)))[None] + 0 * len(frames)


class WrongFeatureCount(MeanTrajectory):
    def fit(self, X, frames):
        super().fit(X, frames)
        self.n_features_in_ = np.shape(X)[1]
        return self


class DependsOnTheOtherQueries(MeanTrajectory):
    def predict(self, frames):
        out = super().predict(frames)
        return out - out.mean(axis=0)


def _case(estimator):
    return Case(
        type(estimator).__name__,
        estimator,
        lambda: make_demos(5, 12),
        lambda: make_demos(4, 12, random_state=1),
        {"predict": lambda m, X, F: m.predict(F), "score": lambda m, X, F: m.score(X, F)},
        ("predict",),
        n_features_in=2,
    )


#: Which check each broken variant violates.
BROKEN = {
    ReturnsNone: "check_fit_returns_self",
    SetsPublicAttribute: "check_fit_sets_only_fitted_attributes",
    ChangesItsParameter: "check_fit_sets_only_fitted_attributes",
    WritesIntoX: "check_inputs_not_mutated",
    RemembersQueries: "check_methods_leave_the_model_alone",
    NotIdempotent: "check_refit_is_idempotent",
    NeedsWritableInput: "check_read_only_and_f_ordered_input",
    NoFittedCheck: "check_not_fitted",
    WrongFeatureCount: "check_n_features_in",
    DependsOnTheOtherQueries: "check_subset_invariance",
}
# A model file of a test-only type is not loadable with the package's allow-list.
_SKIP = {"check_pickle_and_skops_round_trip"}


@pytest.mark.parametrize(
    "check", [c for c in CHECKS if c.__name__ not in _SKIP], ids=lambda c: c.__name__
)
def test_a_sound_model_passes(check):
    check(_case(MeanTrajectory(scale=0.5)))


@pytest.mark.parametrize("Broken", list(BROKEN), ids=lambda c: c.__name__)
def test_a_broken_model_fails_its_check(Broken):
    check = {c.__name__: c for c in CHECKS}[BROKEN[Broken]]
    with pytest.raises((AssertionError, pytest.fail.Exception)):
        check(_case(Broken(scale=0.5)))


def test_the_skops_check_refuses_a_type_outside_the_allow_list():
    check = {c.__name__: c for c in CHECKS}["check_pickle_and_skops_round_trip"]
    pytest.importorskip("skops.io")
    with pytest.raises(AssertionError, match="test_estimator_checks.MeanTrajectory"):
        check(_case(MeanTrajectory()))
