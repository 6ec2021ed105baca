"""Every bad input the robustness issue lists, at every public entry point, and EM's edge cases.

Each bad input must raise ValueError (TypeError for a wrong kind of object) whose message names
the argument and says what was expected and what was found, before any work is done.
``tests/test_validation.py`` holds the same table for TPGMR and TPGMM; here it runs through
AlphaTPGMR, MPGMM, GoldenSectionSearchCV, TransformedTrajectoryRegressor and the metrics (files
and the command line: ``tests/test_loaders.py``). EM edge cases follow: a component that
empties or collapses is re-seeded or kept regularised with a warning, never NaN; identical
demonstrations; a single demonstration.
"""

import warnings
from unittest import mock

import numpy as np
import pytest
from conftest import make_demos
from numpy.testing import assert_allclose
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import KFold

from sklearn_tpgmr import (
    MPGMM,
    TPGMM,
    TPGMR,
    AlphaTPGMR,
    SawyerTrajectoryAdapter,
    TransformedTrajectoryRegressor,
    metrics,
)
from sklearn_tpgmr import mixture as mixture_module
from sklearn_tpgmr.datasets import make_horticulture
from sklearn_tpgmr.model_selection import GoldenSectionSearchCV, neg_trajectory_rmse_scorer
from sklearn_tpgmr.preprocessing import resample_demos
from sklearn_tpgmr.relevance import relevance_covariances

N_DEMOS, N_STEPS = 4, 24


@pytest.fixture(scope="module")
def data():
    return make_demos(N_DEMOS, N_STEPS)


def _set(array, index, value):
    array = np.array(array, dtype=float)
    array[index] = value
    return array


# -- fit: one table of bad inputs, run through every estimator that fits on demos -----------------
def fit_cases(X, F):
    """name -> (X, frames, estimator parameters, exception type, message regex)."""
    return {
        "NaN in X": (
            _set(X, (2, 5, 1), np.nan),
            F,
            {},
            ValueError,
            r"X must be finite.*\(2, 5, 1\)",
        ),
        "inf in X": (_set(X, (0, 0, 0), -np.inf), F, {}, ValueError, "X must be finite"),
        "NaN in frames": (
            X,
            _set(F, (1, 0, 1, 2), np.nan),
            {},
            ValueError,
            r"frames must be finite.*\(1, 0, 1, 2\)",
        ),
        "huge value in X": (_set(X, (0, 1, 0), 1e200), F, {}, ValueError, "too large for float64"),
        "ragged demos": (
            [X[0], X[1][:15], X[2], X[3][:20]],
            F,
            {},
            ValueError,
            r"X is ragged.*resample_demos.*SawyerTrajectoryAdapter",
        ),
        "2-D X": (X[0], F[:1], {}, ValueError, r"X must be a 3-D array.*found 2-D.*X\[None\]"),
        "4-D X": (X[None], F, {}, ValueError, "X must be a 3-D array .* found 4-D"),
        "3-D frames": (X, F[0], {}, ValueError, "frames must have shape .* found 3-D array"),
        "frame count": (X, F[:3], {}, ValueError, "frames has 3 entries along axis 0, but X has 4"),
        "frame dimension": (
            X,
            np.broadcast_to(np.eye(4), (N_DEMOS, 2, 4, 4)),
            {},
            ValueError,
            r"frames are \(4, 4\) matrices, but the data has 2 features",
        ),
        "non-homogeneous last row": (
            X,
            _set(F, (3, 1, 2, 1), 0.25),
            {},
            ValueError,
            r"last row is \[0.0, 0.0, 1.0\]; found a last row \[0.0, 0.25, 1.0\]",
        ),
        "singular A": (
            X,
            _set(F, (0, 0, slice(0, 2), slice(0, 2)), [[1.0, 2.0], [0.5, 1.0]]),
            {},
            ValueError,
            r"(singular|ill-conditioned) orientation block A \(condition number",
        ),
        "ill-conditioned A": (
            X,
            _set(F, (2, 1, slice(0, 2), slice(0, 2)), [[1.0, 0.0], [0.0, 1e-14]]),
            {},
            ValueError,
            r"ill-conditioned orientation block A \(condition number 1e\+14, limit 1e\+12\)",
        ),
        "time-varying frames with the wrong steps": (
            X,
            np.broadcast_to(F[:, None], (N_DEMOS, 5) + F.shape[1:]),
            {},
            ValueError,
            f"time-varying frames have 5 steps, expected {N_STEPS}",
        ),
        "non-increasing times": (
            X,
            F,
            {"times": np.r_[np.linspace(0, 1, N_STEPS - 1), 0.5]},
            ValueError,
            rf"times must be strictly increasing; found times\[{N_STEPS - 2}\] = 1",
        ),
        "mismatched times": (
            X,
            F,
            {"times": np.linspace(0, 1, 10)},
            ValueError,
            f"times has 10 stamps, but X has {N_STEPS} steps",
        ),
        "NaN in times": (
            X,
            F,
            {"times": _set(np.linspace(0, 1, N_STEPS), 3, np.nan)},
            ValueError,
            r"times must be finite.*\(3,\)",
        ),
        "too many components": (X[:1, :6], F[:1], {"n_components": 7}, ValueError, None),
        "complex X": (X + 0j, F, {}, ValueError, "Complex data not supported: X"),
        "strings in X": (np.full(X.shape, "x"), F, {}, TypeError, "X must be an array of numbers"),
        "no frames": (X, None, {}, ValueError, "frames is required; found None"),
    }


def _alpha(**params):
    return AlphaTPGMR(**{"n_components": 2, "gamma": -1.0, "smoothing_window": 1, **params})


def _alpha_auto(**params):
    return AlphaTPGMR(**{"n_components": 2, "smoothing_window": 1, **params})


def _mpgmm(**params):
    return MPGMM(**{"n_components": 2, **params})


def _search(**params):
    return GoldenSectionSearchCV(_alpha_auto(**params), "gamma", (-5.0, 0.0), cv=2, max_iter=3)


FITTERS = {"AlphaTPGMR": _alpha, "AlphaTPGMR-auto": _alpha_auto, "MPGMM": _mpgmm}
# What the estimator's own message says when n_components exceeds what 6 points support.
TOO_MANY = {
    "AlphaTPGMR": "AlphaTPGMR needs at least 2 demonstrations",  # checked first: 1 demo here
    "AlphaTPGMR-auto": "AlphaTPGMR needs at least 2 demonstrations",
    "MPGMM": r"n_components=7 is larger than the number of points \(6\)",
}


@pytest.mark.parametrize("fitter", sorted(FITTERS))
@pytest.mark.parametrize("case", list(fit_cases(*make_demos(N_DEMOS, N_STEPS))))
def test_fit_rejects_bad_input_before_any_work(fitter, case, data):
    X, F, params, error, match = fit_cases(*data)[case]
    match = TOO_MANY[fitter] if match is None else match
    with (
        mock.patch.object(mixture_module, "fit_tpgmm", side_effect=AssertionError("EM ran")),
        mock.patch("sklearn_tpgmr.pgmm._fit_pgmm", side_effect=AssertionError("EM ran")),
    ):
        with pytest.raises(error, match=match):
            FITTERS[fitter](**params).fit(X, F)


# GoldenSectionSearchCV hands X and the frames to scikit-learn's cross-validation, which checks
# that they have as many entries, then to the estimator, whose message comes through unchanged.
SEARCH_DIFFERENT = {
    "NaN in X": (ValueError, r"X must be finite; found NaN or inf \(1 values"),  # in a fold
    "2-D X": (ValueError, r"inconsistent numbers of samples: \[24, 1\]"),
    "4-D X": (ValueError, r"inconsistent numbers of samples: \[1, 4\]"),
    "3-D frames": (ValueError, r"inconsistent numbers of samples: \[4, 2\]"),
    "frame count": (ValueError, r"inconsistent numbers of samples: \[4, 3\]"),
    "too many components": (
        ValueError,
        "n_splits=2 greater than the number of samples: n_samples=1",
    ),
    # The search itself asks for the frames before any fold runs.
    "no frames": (ValueError, r"needs y \(the frames, passed as fit\(X, frames\)\); found None"),
}


@pytest.mark.parametrize("case", list(fit_cases(*make_demos(N_DEMOS, N_STEPS))))
def test_golden_section_search_rejects_bad_input(case, data):
    X, F, params, error, match = fit_cases(*data)[case]
    error, match = SEARCH_DIFFERENT.get(case, (error, match))
    with pytest.raises(error, match=match):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            _search(**params).fit(X, F)


def test_search_with_ragged_folds_points_to_resampling(data):
    X, F = data
    ragged = [X[0], X[1][:15], X[2], X[3][:15]]  # every training fold mixes two lengths
    search = GoldenSectionSearchCV(TPGMR(2), "reg_covar", (1e-5, 1e-3), cv=KFold(2), max_iter=3)
    with pytest.raises(ValueError, match="X is ragged.*resample_demos"):
        search.fit(ragged, F)
    # ... and the helper the message names makes them fit.
    even = resample_demos(ragged, N_STEPS)
    assert even.shape == X.shape
    assert np.isfinite(search.fit(even, F).predict(F)).all()


# -- predict: the fitted models against frames, times and weights that do not match --------------
@pytest.fixture(scope="module")
def fitted(data):
    X, F = data
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        search = GoldenSectionSearchCV(
            _alpha_auto(),
            "gamma",
            (-5.0, 0.0),
            cv=2,
            max_iter=3,
            scoring=neg_trajectory_rmse_scorer,
        ).fit(X, F)
        return {
            "AlphaTPGMR": _alpha().fit(X, F),
            "AlphaTPGMR-gmr": _alpha(fusion="gmr").fit(X, F),
            "MPGMM": _mpgmm().fit(X, F),
            "GoldenSectionSearchCV": search,
        }


def predict_cases(F):
    eye = np.broadcast_to(np.eye(3), (2, 2, 3, 3))
    return {
        "NaN in frames": (_set(F, (0, 1, 0, 0), np.nan), {}, "frames must be finite"),
        "inf in frames": (_set(F, (0, 1, 0, 2), np.inf), {}, "frames must be finite"),
        "3-D frames": (F[0], {}, "frames must have shape .* found 3-D array"),
        "wrong frame count": (
            np.broadcast_to(np.eye(3), (2, 3, 3, 3)),
            {},
            "frames has 3 frames per situation, but the model has 2",
        ),
        "wrong dimension": (
            np.broadcast_to(np.eye(4), (2, 2, 4, 4)),
            {},
            r"frames are \(4, 4\) matrices, but the data has 2 features",
        ),
        "non-homogeneous last row": (_set(F, (1, 0, 2, 0), 1e-3), {}, "last row is"),
        "singular A": (
            _set(F, (1, 1, slice(0, 2), slice(0, 2)), 0.0),
            {},
            r"singular orientation block A \(condition number inf",
        ),
        "ill-conditioned A": (
            _set(F, (0, 0, slice(0, 2), slice(0, 2)), [[1e-13, 0.0], [0.0, 1.0]]),
            {},
            r"ill-conditioned orientation block A \(condition number 1e\+13",
        ),
        "time-varying frames with the wrong steps": (
            np.broadcast_to(F[:, None], (N_DEMOS, 7) + F.shape[1:]),
            {},
            "have 7 steps, expected 24",
        ),
        "non-increasing times": (eye, {"times": [0.0, 0.4, 0.4]}, r"times\[1\] = 0.4 followed"),
        "NaN in times": (eye, {"times": [0.0, np.nan, 1.0]}, "times must be finite"),
        "2-D times": (eye, {"times": np.ones((3, 1))}, "times must be 1-D"),
    }


WEIGHT_CASES = {
    "negative frame weights": (
        [1.0, -0.5],
        r"frame_weights must be non-negative; found minimum -0.5",
    ),
    "all-zero frame weights": ([0.0, 0.0], "frame_weights are all zero at step 0"),
    "all zero at one step": (
        _set(np.ones((2, N_STEPS)), (slice(None), 9), 0.0),
        "frame_weights are all zero at step 9",
    ),
    "NaN frame weights": ([1.0, np.nan], "frame_weights must be finite"),
    "wrong shape": (np.ones((2, 5)), rf"frame_weights must have shape \(2,\) or \(2, {N_STEPS}\)"),
    "3-D frame weights": (np.ones((2, N_STEPS, 1)), "frame_weights must have shape"),
}


@pytest.mark.parametrize(
    "model", ["AlphaTPGMR", "AlphaTPGMR-gmr", "MPGMM", "GoldenSectionSearchCV"]
)
@pytest.mark.parametrize("case", list(predict_cases(make_demos(N_DEMOS, N_STEPS)[1])))
def test_predict_rejects_bad_input(model, case, fitted, data):
    frames, kwargs, match = predict_cases(data[1])[case]
    with pytest.raises(ValueError, match=match):
        fitted[model].predict(frames, **kwargs)


@pytest.mark.parametrize("model", ["AlphaTPGMR", "AlphaTPGMR-gmr", "GoldenSectionSearchCV"])
@pytest.mark.parametrize("case", list(WEIGHT_CASES))
def test_frame_weights_are_checked(model, case, fitted, data):
    weights, match = WEIGHT_CASES[case]
    with pytest.raises(ValueError, match=match):
        fitted[model].predict(data[1], frame_weights=weights)


def test_mpgmm_takes_no_frame_weights(fitted, data):
    with pytest.raises(TypeError, match="unexpected keyword argument 'frame_weights'"):
        fitted["MPGMM"].predict(data[1], frame_weights=[1.0, 1.0])


@pytest.mark.parametrize("model", ["AlphaTPGMR", "MPGMM"])
def test_score_rejects_data_that_do_not_match(model, fitted, data):
    X, F = data
    with pytest.raises(ValueError, match="X has 10 steps, but the model"):
        fitted[model].score(X[:, :10], F)
    with pytest.raises(ValueError, match="X has 3 features per step, but the model was fitted"):
        fitted[model].score(np.zeros((N_DEMOS, N_STEPS, 3)), F)
    with pytest.raises(ValueError, match="frames has 3 entries along axis 0, but X has 4"):
        fitted[model].score(X, F[:3])


def test_search_score_with_a_scorer_compares_shapes(fitted, data):
    X, F = data
    search = fitted["GoldenSectionSearchCV"]  # scoring=neg_trajectory_rmse_scorer
    with pytest.raises(ValueError, match=r"same shape; found \(4, 10, 2\) and \(4, 24, 2\)"):
        search.score(X[:, :10], F)
    with pytest.raises(ValueError, match=r"same shape; found \(4, 24, 2\) and \(3, 24, 2\)"):
        search.score(X, F[:3])
    with pytest.raises(ValueError, match="y_true must be finite"):
        search.score(_set(X, (0, 0, 0), np.nan), F)


# -- the other listed cases: too few demonstrations, too many components ------------------------
def test_relevance_needs_two_demonstrations(data):
    X, F = data
    for model in (_alpha(), _alpha_auto(), _alpha(fusion="gmr")):
        with pytest.raises(ValueError, match="AlphaTPGMR needs at least 2 demonstrations.*found 1"):
            model.fit(X[:1], F[:1])
    with pytest.raises(ValueError, match="frame relevance needs at least 2 demonstrations"):
        relevance_covariances(np.zeros((1, 5, 2, 2)))
    with pytest.raises(ValueError, match="n_splits=2 greater than the number of samples"):
        _search().fit(X[:1], F[:1])


@pytest.mark.parametrize("fitter", [_alpha, _mpgmm, TPGMM])
def test_more_components_than_the_data_support(fitter, data):
    X, F = data
    with pytest.raises(ValueError, match=r"n_components=60 is larger than the number of points"):
        fitter(n_components=60).fit(X[:2, :25], F[:2])
    with pytest.raises(
        ValueError, match="at least 2 points in each of the n_components=13 time bins"
    ):
        fitter(n_components=13).fit(X[:2, :12], F[:2])


def test_smoothing_window_longer_than_the_demonstrations(data):
    X, F = data
    with pytest.raises(ValueError, match="smoothing_window=31 is longer than the demonstrations"):
        AlphaTPGMR(2, smoothing_window=31).fit(X, F)


# -- TransformedTrajectoryRegressor: recordings, frames and weights ----------------------------
@pytest.fixture(scope="module")
def sawyer():
    study = make_horticulture(n_participants=1, random_state=0)
    adapter = SawyerTrajectoryAdapter(n_steps=40, position_scale=100.0)
    frames = adapter.frames_for(study.targets[0], study.bucket, study.home)
    model = TransformedTrajectoryRegressor(_alpha(n_components=3), adapter)
    return study.recordings[0], frames, model.fit(study.recordings[0], frames)


def test_transformed_regressor_rejects_bad_recordings_and_frames(sawyer):
    recordings, frames, model = sawyer
    unfitted = TransformedTrajectoryRegressor(_alpha(n_components=3), model.transformer)
    nan = [_set(recordings[0], (4, 2), np.nan)] + list(recordings[1:])
    with pytest.raises(ValueError, match=r"recording 0: NaN or missing .* row 4 \(y\)"):
        unfitted.fit(nan, frames)
    with pytest.raises(ValueError, match=r"recording 1: an in-memory recording must have shape"):
        unfitted.fit([recordings[0], recordings[1][:, :5]], frames[:2])
    with pytest.raises(ValueError, match="frames has 2 entries along axis 0, but X has 3"):
        unfitted.fit(recordings, frames[:2])
    with pytest.raises(ValueError, match="frames must be finite"):
        unfitted.fit(recordings, _set(frames, (0, 0, 0, 3), np.nan))
    d = frames.shape[-1] - 1
    with pytest.raises(ValueError, match="last row is"):
        model.predict(_set(frames, (0, 1, d, 0), 0.5))
    with pytest.raises(ValueError, match="singular orientation block A"):
        model.predict(_set(frames, (0, 1, slice(0, d), slice(0, d)), 0.0))
    with pytest.raises(ValueError, match="frames has 2 frames per situation"):
        model.predict(frames[:, :2])
    with pytest.raises(ValueError, match="frame_weights must be non-negative"):
        model.predict(frames, frame_weights=[1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="frame_weights are all zero"):
        model.predict_states(frames, frame_weights=[0.0, 0.0, 0.0])
    # Recordings of different lengths are what the adapter is for: not an error.
    assert len({len(r) for r in recordings}) > 1
    assert np.isfinite(model.predict(frames)).all()


# -- metrics ------------------------------------------------------------------------------------
TRAJECTORY_METRICS = [
    metrics.trajectory_rmse,
    metrics.mean_euclidean_error,
    metrics.end_point_error,
]


@pytest.mark.parametrize("metric", TRAJECTORY_METRICS, ids=lambda m: m.__name__)
def test_metrics_reject_bad_trajectories(metric, data):
    X = data[0]
    with pytest.raises(ValueError, match="y_pred must be finite"):
        metric(X, _set(X, (0, 3, 1), np.nan))
    with pytest.raises(ValueError, match="y_true must be finite"):
        metric(_set(X, (1, 1, 1), np.inf), X)
    with pytest.raises(ValueError, match=r"y_true must have shape \(n_trajectories, n_steps"):
        metric(X[0], X[0])
    with pytest.raises(ValueError, match=r"\(4, 24, 2\) and \(3, 24, 2\)"):
        metric(X, X[:3])


def test_path_length_and_constraint_metrics_reject_bad_input(data):
    X, F = data
    with pytest.raises(ValueError, match="y must be finite"):
        metrics.path_length(_set(X, (0, 0, 0), np.nan))
    with pytest.raises(ValueError, match="y must have shape"):
        metrics.path_length(X[0])
    with pytest.raises(ValueError, match="X must be finite"):
        metrics.constraint_boxes(_set(X, (0, 0, 0), np.nan), F)
    boxes = metrics.constraint_boxes(X, F)
    with pytest.raises(ValueError, match="frames must be finite"):
        metrics.constraint_error(boxes, X, _set(F, (0, 0, 0, 0), np.nan))
    with pytest.raises(ValueError, match="do not match the 4 trajectories"):
        metrics.constraint_error(boxes, X, F[:3])
    with pytest.raises(ValueError, match="frame_indices"):
        metrics.constraint_boxes(X, F, frame_indices=(0, 5))


@pytest.mark.parametrize(
    "case",
    ["ragged y_true", "strings", "last row", "singular A"],
)
def test_metrics_name_the_argument_for_every_listed_input(case, data):
    X, F = data
    boxes = metrics.constraint_boxes(X, F)
    calls = {
        "ragged y_true": (
            lambda: metrics.trajectory_rmse([X[0], X[1][:5]], X[:2]),
            "y_true is ragged",
        ),
        "strings": (lambda: metrics.trajectory_rmse(np.full(X.shape, "a"), X), "y_true must be"),
        "last row": (
            lambda: metrics.constraint_error(boxes, X, _set(F, (0, 0, 2, 0), 0.5)),
            "last row is",
        ),
        "singular A": (
            lambda: metrics.constraint_boxes(X, _set(F, (0, 1, slice(0, 2), slice(0, 2)), 0.0)),
            "singular orientation block A",
        ),
    }
    call, match = calls[case]
    with pytest.raises((ValueError, TypeError)) as excinfo:
        call()
    assert excinfo.match(match)


# -- EM edge cases ------------------------------------------------------------------------------
def _fit_recording_warnings(model, X, F):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model.fit(X, F)
    return [str(w.message) for w in caught if issubclass(w.category, ConvergenceWarning)]


def _assert_sound(model, F):
    """Finite parameters, SPD covariances, finite reproductions with finite covariances."""
    for name in ("weights_", "means_", "centers_coef_", "covariances_"):
        assert np.isfinite(getattr(model, name, 0.0)).all(), name
    assert np.all(np.linalg.eigvalsh(model.covariances_) > 0)
    assert_allclose(model.weights_.sum(), 1.0, rtol=1e-12)
    if hasattr(model, "predict"):
        mean, cov = model.predict(F, return_cov=True)
        assert np.isfinite(mean).all() and np.isfinite(cov).all()


def test_a_component_that_collapses_without_regularisation_is_reseeded():
    # Random responsibilities on two short demonstrations, reg_covar = 0: one component
    # collapses onto a handful of points (a singular covariance) and is re-seeded.
    X, F = make_demos(2, 20, random_state=2)
    model = TPGMR(6, init_params="random", reg_covar=0.0, random_state=2)
    caught = _fit_recording_warnings(model, X, F)
    assert any("EM re-seeded 1 component(s)" in m and "collapsed" in m for m in caught), caught
    _assert_sound(model, F)


def test_a_component_that_empties_is_reseeded_and_kept_regularised_with_warnings():
    X, F = make_demos(2, 15, random_state=1)
    model = TPGMM(8, init_params="random", reg_covar=1e-4, random_state=1)
    caught = _fit_recording_warnings(model, X, F)
    assert any("EM re-seeded 1 component(s) that emptied" in m for m in caught), caught
    thin = [m for m in caught if "points' worth of data, fewer than the 4" in m]
    assert thin and "rest on reg_covar" in thin[0]
    _assert_sound(model, F)
    assert np.all(np.linalg.eigvalsh(model.covariances_) >= 1e-4 * (1 - 1e-9))
    assert np.isfinite(model.score_samples(X, F)).all()


def test_reseeding_is_bounded_and_a_second_collapse_without_regularisation_is_an_error():
    # Six components for twenty points and no regulariser: re-seeding cannot help twice.
    X, F = make_demos(2, 10, random_state=0)
    with pytest.raises(ValueError, match=r"component\(s\) \[2\] of the mixture collapsed again"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            TPGMM(6, init_params="random", reg_covar=0.0, random_state=0).fit(X, F)
    # With a regulariser the same fit ends, each component re-seeded at most once.
    model = TPGMM(6, init_params="random", reg_covar=1e-4, random_state=0)
    caught = _fit_recording_warnings(model, X, F)
    reseeded = [m for m in caught if m.startswith("EM re-seeded")]
    assert len(reseeded) == 1 and int(reseeded[0].split()[2]) <= 6, caught
    _assert_sound(model, F)


def test_every_component_singular_is_an_error_not_nan():
    # Planar demonstrations in 3-D with the frames in the plane: the local z never varies.
    X, F = make_demos(3, 20, n_features=3)
    X[..., 2] = 0.0
    F = np.broadcast_to(np.eye(4), F.shape).copy()
    F[..., :2, 3] = make_demos(3, 20)[1][..., :2, 2]
    with pytest.raises(ValueError, match="every component of the mixture collapsed.*reg_covar > 0"):
        TPGMR(3, reg_covar=0.0).fit(X, F)
    _assert_sound(TPGMR(3, reg_covar=1e-6).fit(X, F), F)  # regularised, the same data are fine


@pytest.mark.parametrize("Estimator", [TPGMR, _alpha, _alpha_auto, MPGMM])
def test_identical_demonstrations(Estimator):
    X, F = make_demos(1, 30)
    X, F = np.repeat(X, 4, axis=0), np.repeat(F, 4, axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)  # nothing degenerates
        model = Estimator(n_components=3).fit(X, F)
    _assert_sound(model, F)
    fresh = make_demos(3, 30, random_state=7)[1]
    assert np.isfinite(model.predict(fresh)).all()


def test_identical_demonstrations_give_uniform_relevance(data):
    X, F = make_demos(1, 30)
    X, F = np.repeat(X, 4, axis=0), np.repeat(F, 4, axis=0)
    alpha = AlphaTPGMR(3, gamma=-20.0).fit(X, F)
    assert_allclose(alpha.frame_weights_, 0.5, rtol=0, atol=1e-12)
    assert_allclose(alpha.predict(F), TPGMR(3).fit(X, F).predict(F), rtol=0, atol=1e-12)


def test_a_single_demonstration_for_tpgmr():
    X, F = make_demos(1, 40, noise=0.0)
    for fusion in ("product", "gmr"):
        model = TPGMR(4, fusion=fusion).fit(X, F)
        _assert_sound(model, F)
        # With one demonstration the model reproduces it for its own frames (GMR smooths it).
        error = metrics.trajectory_rmse(X, model.predict(F))
        assert error < 0.05 * np.ptp(X, axis=1).max()
        assert np.isfinite(model.predict(make_demos(5, 40, random_state=3)[1])).all()


def test_relative_regularisation_needs_data_that_vary():
    X = np.full((3, 20, 2), 0.3)
    F = np.broadcast_to(np.eye(3), (3, 2, 3, 3))
    with pytest.raises(ValueError, match="reg_covar_scale='relative'.*frame 0 do not vary"):
        TPGMR(2, reg_covar_scale="relative").fit(X, F)
    _assert_sound(TPGMR(2).fit(X, F), F)  # absolute: the regulariser alone, still sound
