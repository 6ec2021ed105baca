"""Reliability, second pass (issue 20): nonsense refused before any work with a message naming the
argument, computable ranges checked instead of "not SPD", and no process-wide side effects."""

import warnings

import numpy as np
import pytest
from conftest import make_demos
from sklearn.base import clone
from sklearn.exceptions import ConvergenceWarning, NotFittedError
from sklearn.utils._param_validation import InvalidParameterError

from sklearn_tpgmr import MPGMM, TPGMM, TPGMR, AlphaTPGMR
from sklearn_tpgmr.model_selection import GoldenSectionSearchCV


@pytest.fixture(scope="module")
def demos():
    return make_demos(4, 30)


@pytest.fixture(scope="module")
def fitted(demos):
    X, F = demos
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return {
            "TPGMR": TPGMR(3).fit(X, F),
            "TPGMR-gmr": TPGMR(3, fusion="gmr").fit(X, F),
            "AlphaTPGMR": AlphaTPGMR(3, gamma=-1.0).fit(X, F),
            "MPGMM": MPGMM(3).fit(X, F),
            "GoldenSectionSearchCV": GoldenSectionSearchCV(
                AlphaTPGMR(3), "gamma", (-2.0, 0.0), cv=2, max_iter=2
            ).fit(X, F),
        }


@pytest.mark.parametrize(
    "name", ["TPGMR", "TPGMR-gmr", "AlphaTPGMR", "MPGMM", "GoldenSectionSearchCV"]
)
def test_predict_at_no_time_stamps_is_refused(fitted, demos, name):
    with pytest.raises(ValueError, match="times must hold at least one time stamp; found an empty"):
        fitted[name].predict(demos[1], times=[])


@pytest.mark.parametrize(
    "make, param, value",
    [
        (TPGMM, "n_components", True),
        (TPGMR, "n_components", np.True_),
        (TPGMR, "max_iter", True),
        (TPGMM, "tol", -1e-3),
        (TPGMR, "reg_covar", 1e308),
        (TPGMR, "batch_size", True),
        (MPGMM, "batch_size", True),
        (TPGMR, "n_jobs", 0),
        (MPGMM, "n_jobs", 0),
        (AlphaTPGMR, "smoothing_window", True),
    ],
)
def test_nonsense_parameters_are_refused(demos, make, param, value):
    X, F = demos
    with pytest.raises(InvalidParameterError, match=f"'{param}' parameter of {make.__name__}"):
        make(**{param: value}).fit(X, F)


def test_n_jobs_zero_is_refused_by_the_search(demos):
    X, F = demos
    search = GoldenSectionSearchCV(AlphaTPGMR(3), "gamma", (-2.0, 0.0), cv=2, n_jobs=0)
    with pytest.raises(InvalidParameterError, match="'n_jobs' parameter of GoldenSectionSearchCV"):
        search.fit(X, F)


def test_tol_zero_and_negative_n_jobs_stay_valid(demos):
    X, F = demos
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        model = TPGMR(3, tol=0.0, max_iter=8, n_jobs=-1).fit(X, F)
    assert model.predict(F).shape == X.shape


@pytest.mark.parametrize("what", ["X", "frames"])
def test_numeric_strings_are_refused(demos, what):
    X, F = demos
    args = {"X": X, "frames": F}
    args[what] = args[what].astype(str)
    with pytest.raises(TypeError, match=f"{what} must be an array of numbers; found strings"):
        TPGMR(3).fit(args["X"], args["frames"])
    objects = args[what].astype(object)  # strings inside an object array, as from pandas
    with pytest.raises(TypeError, match=f"{what} must be an array of numbers; found strings"):
        TPGMR(3).fit(**{**args, what: objects})


def test_numeric_strings_are_refused_as_times_and_weights(fitted, demos):
    model = fitted["TPGMR"]
    with pytest.raises(
        TypeError, match=r"times must be an array of numbers; found strings \(dtype <U3, e.g. '0'\)"
    ):
        model.predict(demos[1], times=["0", "1_0"])
    with pytest.raises(TypeError, match="frame_weights must be an array of numbers; found str"):
        model.predict(demos[1], frame_weights=["1", "2"])


def test_masked_arrays_are_refused_unless_nothing_is_masked(demos, fitted):
    X, F = demos
    masked = np.ma.masked_greater(X, 0.5)
    assert masked.mask.any()
    with pytest.raises(TypeError, match=r"X is a masked array with \d+ masked values"):
        TPGMR(3).fit(masked, F)
    frames = np.ma.masked_array(F, mask=np.zeros(F.shape, bool))
    frames.mask[0, 0, 0, 0] = True
    with pytest.raises(TypeError, match=r"frames is a masked array with 1 masked values"):
        fitted["TPGMR"].predict(frames)
    # Nothing masked: the data are the array's, nothing dropped.
    unmasked = np.ma.masked_array(X, mask=False)
    np.testing.assert_array_equal(TPGMR(3).fit(unmasked, F).predict(F), fitted["TPGMR"].predict(F))


@pytest.mark.parametrize(
    "params, match",
    [
        ({"gamma": 1e308}, r"gamma=1e\+308 overflows float64: .* \|γ\| must be below"),
        ({"gamma": -1e308}, r"gamma=-1e\+308 overflows float64"),
        (
            {"gamma": "auto", "gamma_bounds": (-1e308, 1e308)},
            r"gamma_bounds=\(-1e\+308, 1e\+308\) overflows float64",
        ),
        ({"gamma": "auto", "gamma_bounds": ("a", "b")}, r"gamma_bounds must be two finite floats"),
    ],
)
def test_gamma_out_of_the_computable_range_is_named(demos, params, match):
    X, F = demos
    with pytest.raises(ValueError, match=match):
        AlphaTPGMR(3, **params).fit(X, F)


@pytest.mark.parametrize("fusion", ["product", "gmr"])
def test_gamma_just_inside_the_range_gives_finite_reproductions(demos, fusion):
    X, F = demos
    model = AlphaTPGMR(3, gamma=-1e307, fusion=fusion).fit(X, F)
    assert np.isfinite(model.frame_weights_).all() and np.isfinite(model.predict(F)).all()
    # |γ| that large selects, at every step, the frame of highest relevance alone.
    best = np.argmax(-model._log_relevance_, axis=0)
    np.testing.assert_array_equal(model.frame_weights_.argmax(axis=0), best)


@pytest.mark.parametrize("relevance", ["det", "norm"])
def test_zero_relevance_variance_names_frame_step_and_relevance_reg(demos, relevance):
    X, F = demos
    X, F = X.copy(), F.copy()
    F[:, 0] = np.eye(3)  # frame 0 at the origin, and every demonstration starting there
    X[:, 0] = 0.0
    with pytest.raises(
        ValueError, match=r"covariance of frame 0 at step 0 is singular.*relevance_reg > 0"
    ):
        AlphaTPGMR(3, gamma=-1.0, relevance_reg=0.0, relevance=relevance).fit(X, F)


@pytest.mark.parametrize("name", ["TPGMR", "AlphaTPGMR"])
def test_changing_fusion_after_fit_asks_for_a_refit(fitted, demos, name):
    model = clone(fitted[name]).fit(*demos)
    expected = model.predict(demos[1])
    model.set_params(fusion="gmr")
    with pytest.raises(NotFittedError, match=r"fitted with fusion='product', and fusion='gmr'"):
        model.predict(demos[1])
    model.set_params(fusion="product")
    np.testing.assert_array_equal(model.predict(demos[1]), expected)
    refitted = model.set_params(fusion="gmr").fit(*demos)
    assert np.isfinite(refitted.predict(demos[1])).all()


def _blas_threads():
    from threadpoolctl import threadpool_info

    return [info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"]


@pytest.fixture
def blas_before():
    """The process's BLAS thread counts before the test; skip where one would hide a leak."""
    pytest.importorskip("threadpoolctl")
    before = _blas_threads()
    if not before or min(before) < 2:
        pytest.skip(f"needs a multithreaded BLAS library; found thread counts {before}")
    return before


def test_overlapping_single_thread_blocks_restore_the_original_count(blas_before):
    # The order that leaked: A enters, B enters, A leaves, B leaves. With a limit each, B saved
    # A's 1 and restored it last, leaving BLAS at one thread for the rest of the process.
    import threading

    from sklearn_tpgmr.mixture import _SINGLE_THREAD_ABOVE, _em_blas_threads

    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
    seen = {}

    def first():
        with _em_blas_threads(_SINGLE_THREAD_ABOVE):
            a_in.set()
            b_in.wait(10)
            seen["both inside"] = _blas_threads()
        a_out.set()

    def second():
        a_in.wait(10)
        with _em_blas_threads(_SINGLE_THREAD_ABOVE):
            b_in.set()
            a_out.wait(10)
            seen["second alone"] = _blas_threads()

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert seen["both inside"] == [1] * len(blas_before)
    assert seen["second alone"] == blas_before  # the first restored its own limit on leaving
    assert _blas_threads() == blas_before


def test_concurrent_large_fits_in_threads_leave_blas_as_it_was(blas_before):
    from concurrent.futures import ThreadPoolExecutor

    from sklearn_tpgmr.mixture import _SINGLE_THREAD_ABOVE

    X, F = make_demos(40, 300, random_state=1)
    assert X.shape[0] * X.shape[1] * F.shape[1] * 3 * 15 >= _SINGLE_THREAD_ABOVE  # a large fit
    # The first submitted fits less long: the order (A in, B in, A out, B out) that leaked.
    models = [TPGMM(15, tol=0.0, max_iter=n, random_state=0) for n in (8, 20)]
    for _ in range(5):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            with ThreadPoolExecutor(2) as pool:
                fits = [pool.submit(clone(model).fit, X, F) for model in models]
                for fit in fits:
                    fit.result()
        assert _blas_threads() == blas_before
