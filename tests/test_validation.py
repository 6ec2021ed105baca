"""Bad input fails early with an error that names the argument, the expectation and the finding."""

from unittest import mock

import numpy as np
import pytest
from conftest import make_demos
from scipy import sparse
from sklearn.utils._param_validation import InvalidParameterError

from sklearn_tpgmr import TPGMM, TPGMR
from sklearn_tpgmr import mixture as mixture_module
from sklearn_tpgmr._validation import check_frame_weights, check_times
from sklearn_tpgmr.metrics import mean_euclidean_error, trajectory_rmse

ESTIMATORS = [TPGMR, TPGMM]


@pytest.fixture(scope="module")
def data():
    return make_demos(4, 20)


def with_frame(frames, index, value):
    frames = frames.copy()
    frames[index] = value
    return frames


def bad_fit_inputs(X, F):
    """(X, frames, expected message) triples, each wrong in one way."""
    nan_X = X.copy()
    nan_X[1, 3, 0] = np.nan
    inf_F = with_frame(F, (2, 1, 0, 2), np.inf)
    singular = with_frame(F, (0, 1, slice(0, 2), slice(0, 2)), [[1.0, 2.0], [2.0, 4.0]])
    zero = with_frame(F, (0, 1, slice(0, 2), slice(0, 2)), 0.0)
    ill = with_frame(F, (3, 0, slice(0, 2), slice(0, 2)), [[1.0, 0.0], [0.0, 1e-13]])
    return {
        "nan X": (nan_X, F, r"X must be finite; found NaN or inf .* index \(1, 3, 0\)"),
        "inf X": (np.where(X > 0.5, np.inf, X), F, "X must be finite"),
        "inf frames": (X, inf_F, r"frames must be finite.*index \(2, 1, 0, 2\)"),
        "2-D X": (
            X[0],
            F,
            r"X must be a 3-D array .* found 2-D array of shape \(20, 2\).*X\[None\]",
        ),
        "4-D X": (X[None], F, "X must be a 3-D array"),
        "empty X": (X[:, :0], F, "X must not be empty"),
        "frames count": (X, F[:3], "frames has 3 entries along axis 0, but X has 4 demonstrations"),
        "frames dimension": (
            X,
            np.broadcast_to(np.eye(4), (4, 2, 4, 4)),
            r"\(4, 4\) matrices, but",
        ),
        "frames ndim": (X, F[0], "frames must have shape .* found 3-D array"),
        "non-square frames": (X, F[..., :2], "square"),
        "last row": (
            X,
            with_frame(F, (1, 0, 2, 0), 0.5),
            r"last row is \[0.0, 0.0, 1.0\]; found a last row \[0.5",
        ),
        "singular A": (X, zero, "singular orientation block A"),
        "rank-deficient A": (X, singular, "ill-conditioned orientation block A"),
        "ill-conditioned A": (
            X,
            ill,
            "ill-conditioned orientation block A .*condition number 1e\\+13",
        ),
        "time-varying steps": (
            X,
            np.broadcast_to(F[:, None], (4, 7) + F.shape[1:]),
            "have 7 steps, expected 20",
        ),
        "ragged X": ([X[0], X[1, :10]], F[:2], "X is ragged.*resample"),
        "sparse X": (sparse.csr_array(X[0]), F, "sparse"),
        "complex X": (X + 1j, F, "Complex data not supported: X"),
        "strings": (np.full(X.shape, "a"), F, "X must be an array of numbers"),
        "no frames": (X, None, "frames is required; found None"),
    }


CASES = list(bad_fit_inputs(*make_demos(4, 20)).keys())


@pytest.mark.parametrize("Estimator", ESTIMATORS)
@pytest.mark.parametrize("case", CASES)
def test_fit_rejects_bad_input_before_any_work(Estimator, case, data):
    X, F, match = bad_fit_inputs(*data)[case]
    with mock.patch.object(mixture_module, "fit_tpgmm", side_effect=AssertionError("EM ran")):
        with pytest.raises((ValueError, TypeError), match=match):
            Estimator(2).fit(X, F)


@pytest.mark.parametrize("Estimator", ESTIMATORS)
def test_too_many_components(Estimator):
    X, F = make_demos(1, 3)
    with pytest.raises(
        ValueError, match=r"n_components=4 is larger than the number of points \(3\)"
    ):
        Estimator(4).fit(X, F)
    X, F = make_demos(1, 8)
    with pytest.raises(
        ValueError, match="at least 2 points in each of the n_components=5 time bins"
    ):
        Estimator(5).fit(X, F)


@pytest.mark.parametrize("Estimator", ESTIMATORS)
@pytest.mark.parametrize(
    "times, match",
    [
        (
            np.r_[np.linspace(0, 1, 19), 0.5],
            r"times must be strictly increasing; found times\[18\]",
        ),
        (np.ones(20), "strictly increasing"),
        (np.linspace(0, 1, 10), "times has 10 stamps, but X has 20 steps"),
        (np.r_[np.linspace(0, 1, 19), np.nan], "times must be finite"),
        (np.ones((20, 1)), "times must be 1-D"),
    ],
)
def test_bad_times(Estimator, times, match, data):
    with pytest.raises(ValueError, match=match):
        Estimator(2, times=times).fit(*data)


@pytest.mark.parametrize("Estimator", ESTIMATORS)
@pytest.mark.parametrize(
    "params, name",
    [
        ({"n_components": 0}, "n_components"),
        ({"n_components": 2.5}, "n_components"),
        ({"init_params": "bogus"}, "init_params"),
        ({"reg_covar": -1.0}, "reg_covar"),
        ({"max_iter": 2}, "max_iter"),
        ({"tol": "small"}, "tol"),
        ({"random_state": "seed"}, "random_state"),
        ({"times": "linspace"}, "times"),
    ],
)
def test_invalid_parameters_fail_before_the_data_are_read(Estimator, params, name):
    # The data are garbage too: the parameter error must come first.
    with pytest.raises(InvalidParameterError, match=f"'{name}' parameter of {Estimator.__name__}"):
        Estimator(**params).fit(None, None)


def test_invalid_fusion():
    with pytest.raises(InvalidParameterError, match="'fusion' parameter of TPGMR"):
        TPGMR(fusion="sum").fit(None, None)


@pytest.fixture(scope="module")
def model(data):
    return TPGMR(2).fit(*data)


@pytest.mark.parametrize(
    "frames, kwargs, match",
    [
        (
            np.broadcast_to(np.eye(3), (2, 3, 3, 3)),
            {},
            "3 frames per situation, but the model has 2",
        ),
        (np.broadcast_to(np.eye(4), (2, 2, 4, 4)), {}, r"\(4, 4\) matrices, but the data has 2"),
        (np.broadcast_to(np.eye(3), (2, 5, 2, 3, 3)), {}, "have 5 steps, expected 20"),
        (np.full((2, 2, 3, 3), np.nan), {}, "frames must be finite"),
        (
            np.broadcast_to(np.eye(3), (2, 2, 3, 3)),
            {"times": [0.0, 0.5, 0.4]},
            "strictly increasing",
        ),
        (
            np.broadcast_to(np.eye(3), (2, 2, 3, 3)),
            {"frame_weights": [1.0]},
            r"frame_weights must have shape \(2,\)",
        ),
        (np.broadcast_to(np.eye(3), (2, 2, 3, 3)), {"frame_weights": [1.0, -1.0]}, "non-negative"),
        (
            np.broadcast_to(np.eye(3), (2, 2, 3, 3)),
            {"frame_weights": [0.0, 0.0]},
            "all zero at step 0",
        ),
        (
            np.broadcast_to(np.eye(3), (2, 2, 3, 3)),
            {"frame_weights": np.ones((2, 7))},
            r"\(2, 20\)",
        ),
    ],
)
def test_predict_rejects_frames_that_do_not_match_the_model(model, frames, kwargs, match):
    with pytest.raises(ValueError, match=match):
        model.predict(frames, **kwargs)


def test_score_rejects_data_that_do_not_match(model, data):
    X, F = data
    with pytest.raises(ValueError, match="frames has 3 entries along axis 0, but X has 4"):
        model.score(X, F[:3])
    with pytest.raises(ValueError, match="X has 10 steps, but the model reproduces 20"):
        model.score(X[:, :10], F)
    with pytest.raises(
        ValueError, match="X has 3 features per step, but the model was fitted with 2"
    ):
        model.score(np.zeros((4, 20, 3)), F)


def test_score_samples_rejects_data_that_do_not_match(data):
    X, F = data
    gmm = TPGMM(2).fit(X, F)
    with pytest.raises(ValueError, match="X has 10 steps, but the model was fitted on 20"):
        gmm.score_samples(X[:, :10], F)
    with pytest.raises(ValueError, match="3 frames per situation, but the model has 2"):
        gmm.score_samples(X, np.broadcast_to(np.eye(3), (4, 3, 3, 3)))


def test_validators_accept_good_input():
    assert check_times([0.0, 0.1, 0.3], 3).dtype == float
    assert check_frame_weights([1.0, 2.0], 2, 5).shape == (1, 2)
    assert check_frame_weights(np.ones((2, 5)), 2, 5).shape == (5, 2)


@pytest.mark.parametrize("metric", [trajectory_rmse, mean_euclidean_error])
def test_metrics_reject_bad_arrays(metric):
    y = np.zeros((2, 5, 2))
    with pytest.raises(ValueError, match="y_true must have shape"):
        metric(y[0], y[0])
    with pytest.raises(ValueError, match="same shape"):
        metric(y, y[:1])
    with pytest.raises(ValueError, match="y_pred must be finite"):
        metric(y, np.full_like(y, np.nan))


def test_the_condition_bound_accepts_only_frames_the_exact_check_accepts():
    # check_frames skips the singular values when ||A||_F ||A^-1||_F (>= cond_2) is 100 times
    # below the limit; whatever it accepts that way has cond_2 below the limit, and the frames it
    # does not accept get the exact verdict (a condition number near the limit either way).
    from sklearn_tpgmr._validation import MAX_FRAME_CONDITION, _well_conditioned, check_frames
    from sklearn_tpgmr.frames import from_pose, planar_rotation

    rng = np.random.default_rng(0)
    for log_cond in np.linspace(0, 14, 29):
        U, V = planar_rotation(rng.uniform(-np.pi, np.pi, (2, 50)))
        A = U @ (np.diag([1.0, 10.0**-log_cond]) * rng.uniform(0.1, 10.0, (50, 1, 1))) @ V
        cond = np.linalg.cond(A)
        if _well_conditioned(A):
            assert np.all(cond < 1e-2 * MAX_FRAME_CONDITION * (1 + 1e-9))
        frames = from_pose(rng.uniform(-1, 1, (50, 2)), A)[:, None]
        if np.all(cond < MAX_FRAME_CONDITION):
            check_frames(frames)
        elif np.all(cond > MAX_FRAME_CONDITION * (1 + 1e-6)):
            with pytest.raises(ValueError, match="ill-conditioned orientation block"):
                check_frames(frames)
    assert not _well_conditioned(np.eye(3)[None])  # 3 x 3: the exact check decides


def _unit_warning_written_out(X, frames):
    """The frame-unit rule with SciPy's pairwise distances: warn when the median distance from
    an origin to its nearest point exceeds half the points' extent and some power of ten on
    the origins brings it below a tenth (frames and points of the coordinates some frame
    offsets; every row, the sizes here are below the subsampling)."""
    from scipy.spatial.distance import cdist

    b = frames[..., :-1, -1]
    active = np.any(b.reshape(-1, b.shape[-1]) != 0, axis=0)
    if not active.any():
        return False
    origins, points = (
        b[..., active].reshape(-1, active.sum()),
        X[..., active].reshape(-1, active.sum()),
    )
    extent = np.linalg.norm(points.max(axis=0) - points.min(axis=0))
    as_given = np.median(cdist(origins, points).min(axis=1))
    if as_given <= 0.5 * extent:
        return False
    scaled = [
        np.median(cdist(s * origins, points).min(axis=1)) for s in (1e-3, 1e-2, 0.1, 10, 100, 1e3)
    ]
    return min(scaled) < 0.1 * as_given


@pytest.mark.parametrize("seed", range(6))
def test_frame_unit_warning_follows_the_written_out_rule(seed):
    # Frames from the demonstrations' own ends, then moved off by a factor, a shift or not at
    # all; one coordinate never offset (left out of the check), moving frames for some seeds.
    import warnings

    from sklearn_tpgmr._validation import warn_frame_units

    rng = np.random.default_rng(seed)
    n, T, d = 3 + seed, 40 + 17 * seed, 3
    X = np.cumsum(rng.normal(size=(n, T, d)), axis=1)
    X[..., 2] = 0.0 if seed % 3 == 0 else X[..., 2]
    ends = np.stack([X[:, 0], X[:, -1]], axis=1)  # (n, 2, d)
    ends = ends * [1.0, 100.0, 1e-3, 1.0, 30.0, 1.0][seed] + [0.0, 0.0, 0.0, 0.0, 0.0, 50.0][seed]
    frames = np.broadcast_to(np.eye(d + 1), (n, 2, d + 1, d + 1)).copy()
    frames[..., :d, d] = ends
    if seed == 1:  # moving frames (456 origins, below the subsampling): the same ends each step
        frames = np.repeat(frames[:, None], T, axis=1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warn_frame_units(X, frames)
    warned = any("frame origins look" in str(w.message) for w in caught)
    assert warned == _unit_warning_written_out(X, frames), seed


@pytest.mark.parametrize(
    "value, error",
    [
        (0.0, None),
        (1e100, None),  # the bound itself passes
        (-1e100, None),
        (np.nextafter(1e100, np.inf), "too large for float64"),
        (-1e101, "too large for float64"),
        (np.nan, "must be finite"),
        (np.inf, "must be finite"),
        (-np.inf, "must be finite"),
    ],
)
def test_finite_check_verdicts_and_messages(value, error):
    # The two-reduction fast path gives the written-out verdict: an error when some value is
    # not finite (named first) or beyond MAX_ABS_VALUE in magnitude.
    from sklearn_tpgmr._validation import MAX_ABS_VALUE, _check_finite

    X = np.arange(24.0).reshape(2, 3, 4)
    X[1, 2, 3] = value
    if error is None:
        assert not (~np.isfinite(X)).any() and np.abs(X).max() <= MAX_ABS_VALUE
        _check_finite(X, "X")
    else:
        with pytest.raises(ValueError, match=error):
            _check_finite(X, "X")
    _check_finite(np.empty((0, 3)), "X")  # nothing to check
