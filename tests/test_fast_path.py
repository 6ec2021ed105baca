"""The package's batched fast path against the plain per-step reference in ``benchmarks/``.

The reference (``benchmarks/reference.py``) is the textbook algorithm with explicit loops over
queries, steps, components and frames, in covariance form; the package works in precision form on
stacked arrays, with everything that depends only on the model and the time stamps computed at fit
time. Both must give the same numbers to 1e-10.
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import make_demos, random_frames
from numpy.testing import assert_allclose

from sklearn_tpgmr import MPGMM, TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching

# The reference lives in the repository's benchmarks/ folder, beside tests/.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks import reference as R  # noqa: E402

ATOL = 1e-10
FUSIONS = ["product", "gmr"]


@pytest.fixture(scope="module")
def reaching():
    data = make_reaching(n_demos=4, n_steps=60, random_state=3)
    return data.X, data.frames, data.times


@pytest.fixture(scope="module")
def queries(reaching):
    X, F, _ = reaching
    rng = np.random.default_rng(7)
    return np.concatenate([F, random_frames(rng, (3, F.shape[1]), X.shape[2])])


def _pair(reaching, fusion, **kw):
    X, F, times = reaching
    model = TPGMR(fusion=fusion, **kw).fit(X, F)
    ref = R.fit_tpgmr(X, F, times, fusion=fusion, **kw)
    return model, ref


@pytest.mark.parametrize("fusion", FUSIONS)
def test_em_matches_the_reference(reaching, fusion):
    model, ref = _pair(reaching, fusion)
    assert model.n_iter_ == ref["n_iter"]
    assert_allclose(model.weights_, ref["weights"], rtol=0, atol=ATOL)
    assert_allclose(model.means_, ref["means"], rtol=0, atol=ATOL)
    assert_allclose(model.covariances_, ref["covariances"], rtol=0, atol=ATOL)


@pytest.mark.parametrize("fusion", FUSIONS)
def test_tpgmr_predict_matches_the_reference(reaching, queries, fusion):
    model, ref = _pair(reaching, fusion)
    mean, cov = model.predict(queries, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, queries)
    assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
    assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)
    assert_allclose(model.predict(queries), ref_mean, rtol=0, atol=ATOL)


def _summing_to_p(weights):
    """User frame weights ``(n_steps, P)`` as predict fuses them: scaled per step to sum to P."""
    return weights * (weights.shape[1] / weights.sum(axis=1, keepdims=True))


@pytest.mark.parametrize("fusion", FUSIONS)
def test_frame_weights_and_other_times_match_the_reference(reaching, queries, fusion):
    model, ref = _pair(reaching, fusion)
    times = np.linspace(-0.1, 1.2, 23)
    w = np.linspace(0.1, 2.0, 2 * 23).reshape(2, 23)
    mean, cov = model.predict(queries, times=times, frame_weights=w, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, queries, times, _summing_to_p(w.T))
    assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
    assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)
    # One weight per frame, the same at every step.
    mean = model.predict(queries, frame_weights=[0.3, 1.7])
    expected = R.predict(ref, queries, None, _summing_to_p(np.array([[0.3, 1.7]]))[0])[0]
    assert_allclose(mean, expected, atol=ATOL)


@pytest.mark.parametrize("fusion", FUSIONS)
def test_moving_frames_match_the_reference(reaching, queries, fusion):
    model, ref = _pair(reaching, fusion)
    T = reaching[0].shape[1]
    moving = np.repeat(queries[:, None], T, axis=1)
    moving[:, T // 2 :, 0, :-1, -1] += 0.2  # the start frame jumps half-way
    mean, cov = model.predict(moving, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, moving)
    assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
    assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)


@pytest.mark.parametrize("fusion", FUSIONS)
@pytest.mark.parametrize("d", [3, 7])
def test_three_frames_in_more_dimensions(fusion, d):
    X, F = make_demos(n_demos=4, n_steps=30, n_features=d, n_frames=3, random_state=2)
    times = np.linspace(0.0, 1.0, 30)
    model = TPGMR(n_components=4, fusion=fusion).fit(X, F)
    ref = R.fit_tpgmr(X, F, times, n_components=4, fusion=fusion)
    assert_allclose(model.means_, ref["means"], rtol=0, atol=ATOL)
    Fq = random_frames(np.random.default_rng(0), (3, 3), d)
    w = np.linspace(0.5, 1.5, 3 * 30).reshape(3, 30)
    for weights in (None, w):
        mean, cov = model.predict(Fq, return_cov=True, frame_weights=weights)
        ref_mean, ref_cov = R.predict(
            ref, Fq, None, None if weights is None else _summing_to_p(weights.T)
        )
        assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
        assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)


@pytest.mark.parametrize("fusion", FUSIONS)
def test_alpha_tpgmr_with_a_given_gamma(reaching, queries, fusion):
    X, F, times = reaching
    kw = {"fusion": fusion, "gamma": -0.8, "smoothing_window": 5}
    model = AlphaTPGMR(**kw).fit(X, F)
    ref = R.fit_alpha_tpgmr(X, F, times, **kw)
    assert_allclose(model.frame_weights_, ref["alpha"], rtol=0, atol=ATOL)
    mean, cov = model.predict(queries, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, queries, None, R.step_weights(ref))
    assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
    assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)
    # Other time stamps: the weights are interpolated.
    times = np.linspace(0.0, 1.0, 17)
    ref_mean = R.predict(ref, queries, times, R.step_weights(ref, times))[0]
    assert_allclose(model.predict(queries, times=times), ref_mean, rtol=0, atol=ATOL)


@pytest.mark.parametrize(
    "kw",
    [
        {"fusion": "product", "gamma_grid": 25},
        {
            "fusion": "gmr",
            "relevance": "norm",
            "cost_weighting": "precision",
            "smoothing_window": 1,
            "gamma_grid": 0,
        },
    ],
)
def test_alpha_tpgmr_auto_gamma_matches_the_reference(kw):
    # The search is scipy's bounded Brent method on both sides; where a minimum is flat its end
    # point moves by ~sqrt(round-off), so what must agree to 1e-10 is the cost at every γ the
    # search evaluated, and the reproduction with the γ it chose.
    data = make_reaching(n_demos=4, n_steps=40, random_state=5)
    model = AlphaTPGMR(xatol=1e-3, **kw).fit(data.X, data.frames)
    ref = R.fit_alpha_tpgmr(data.X, data.frames, data.times, gamma=model.gamma_, **kw)
    P = data.frames.shape[1]
    log_m = R.log_relevance(R.relevance_covariances(ref["local"]), kw.get("relevance", "det"))
    window = kw.get("smoothing_window", 11)
    for gamma, cost in zip(model.gamma_search_["gamma"], model.gamma_search_["cost"], strict=True):
        w = P * R.frame_weights(log_m, gamma, window).T
        mean, cov = R.predict(ref, data.frames, None, w)
        ref_cost = R.trajectory_cost(data.X, mean, cov, kw.get("cost_weighting", "covariance"))
        assert cost == pytest.approx(ref_cost, rel=ATOL, abs=0)
    mean, cov = model.predict(data.frames, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, data.frames, None, R.step_weights(ref))
    assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
    assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)
    # The reference's own search ends at the same γ up to its tolerance.
    ref_auto = R.fit_alpha_tpgmr(data.X, data.frames, data.times, xatol=1e-3, **kw)
    assert abs(ref_auto["gamma"] - model.gamma_) < 1e-3


def test_separate_initial_regulariser_matches_pbdlib_style_reference(data02):
    # PbDlib's time-slice initialisation adds 1e-4, its EM 1e-8 (the authors' αTP-GMR demo);
    # times as recorded (0.01 ... 2), where the two regularisers differ in effect.
    times = data02.times
    kw = {"reg_covar": 1e-8}
    model = TPGMR(times=times, reg_covar_init=1e-4, **kw).fit(data02.X, data02.frames)
    ref = R.fit_tpgmm(data02.X, data02.frames, times, reg_covar_init=1e-4, **kw)
    assert model.n_iter_ == ref["n_iter"]
    assert_allclose(model.weights_, ref["weights"], rtol=0, atol=ATOL)
    assert_allclose(model.means_, ref["means"], rtol=0, atol=ATOL)
    assert_allclose(model.covariances_, ref["covariances"], rtol=0, atol=ATOL)
    # One regulariser for both (the default) is another model: the test can tell them apart.
    same = TPGMR(times=times, **kw).fit(data02.X, data02.frames)
    assert np.abs(same.means_ - ref["means"]).max() > 1e-6
    explicit = TPGMR(times=times, reg_covar_init=1e-8, **kw).fit(data02.X, data02.frames)
    assert_allclose(explicit.means_, same.means_, rtol=0, atol=0)


def test_pbdlib_data02_matches_the_reference(data02):
    times = 1e-3 * np.arange(1, 201)
    queries = data02.frames
    for fusion in FUSIONS:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            model = TPGMR(fusion=fusion, times=times).fit(data02.X, data02.frames)
        ref = R.fit_tpgmr(data02.X, data02.frames, times, fusion=fusion)
        mean, cov = model.predict(queries, return_cov=True)
        ref_mean, ref_cov = R.predict(ref, queries)
        assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
        assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)


@pytest.mark.parametrize("fusion", FUSIONS)
@pytest.mark.parametrize("alpha", [False, True])
def test_chunks_and_jobs_do_not_change_the_numbers(reaching, fusion, alpha):
    X, F, _ = reaching
    rng = np.random.default_rng(11)
    queries = random_frames(rng, (23, F.shape[1]), X.shape[2])
    model = (AlphaTPGMR(gamma=-1.0, fusion=fusion) if alpha else TPGMR(fusion=fusion)).fit(X, F)
    mean, cov = model.predict(queries, return_cov=True)
    for params in ({"batch_size": 1}, {"batch_size": 5}, {"batch_size": 5, "n_jobs": 2}):
        model.set_params(**params)
        chunked_mean, chunked_cov = model.predict(queries, return_cov=True)
        assert chunked_mean.flags.c_contiguous and chunked_mean.shape == mean.shape
        assert_allclose(chunked_mean, mean, rtol=0, atol=1e-12)
        assert_allclose(chunked_cov, cov, rtol=0, atol=1e-12)
        assert_allclose(model.predict(queries), mean, rtol=0, atol=1e-12)


def test_frames_the_fast_check_refuses_get_check_frames_verdict(reaching):
    X, F, _ = reaching
    model = TPGMR().fit(X, F)
    expected = model.predict(F)
    # Not a float array: validated (and converted) by check_frames.
    assert_allclose(model.predict(F.tolist()), expected, rtol=0, atol=0)
    assert_allclose(model.predict(F.astype(np.float32)), model.predict(F.astype(np.float32)))
    # A well-conditioned but badly scaled frame passes check_frames, not the fast bound.
    scaled = F.copy()
    scaled[:, 0, 0, 0] *= 5e10
    assert model.predict(scaled).shape == expected.shape
    # Invalid frames fail with check_frames' messages.
    bad = F.copy()
    bad[0, 0, -1, 0] = 0.5
    with pytest.raises(ValueError, match="last row"):
        model.predict(bad)
    singular = F.copy()
    singular[1, 1, :2, :2] = 0.0
    with pytest.raises(ValueError, match="singular"):
        model.predict(singular)
    nan = F.copy()
    nan[0, 0, 0, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        model.predict(nan)
    with pytest.raises(ValueError, match="frames per situation"):
        model.predict(F[:, :1])


def test_mpgmm_chunks_and_jobs_do_not_change_the_numbers(reaching):
    X, F, _ = reaching
    queries = random_frames(np.random.default_rng(12), (9, F.shape[1]), X.shape[2])
    model = MPGMM().fit(X, F)
    mean, cov = model.predict(queries, return_cov=True)
    for params in ({"batch_size": 1}, {"batch_size": 4, "n_jobs": 2}):
        chunked_mean, chunked_cov = model.set_params(**params).predict(queries, return_cov=True)
        assert_allclose(chunked_mean, mean, rtol=0, atol=1e-12)
        assert_allclose(chunked_cov, cov, rtol=0, atol=1e-12)
    assert {"batch_size", "n_jobs"} <= set(MPGMM().get_params())


def test_n_jobs_none_stays_in_process_under_a_joblib_context(reaching, monkeypatch):
    # The chunks are too fine-grained for other workers: n_jobs=None ignores a joblib context
    # (e.g. predict inside tasks already running on a Dask cluster); an explicit n_jobs uses it.
    from joblib import parallel_config

    from sklearn_tpgmr import _base

    X, F, _ = reaching
    queries = random_frames(np.random.default_rng(13), (6, F.shape[1]), X.shape[2])
    model = TPGMR(batch_size=2).fit(X, F)
    expected = model.predict(queries)
    calls = []
    original = _base.Parallel

    def parallel(*args, **kwargs):
        calls.append(kwargs)
        return original(*args, **kwargs)

    monkeypatch.setattr(_base, "Parallel", parallel)
    with parallel_config(backend="threading", n_jobs=2):
        assert_allclose(model.predict(queries), expected, rtol=0, atol=0)
        assert calls == []
        model.set_params(n_jobs=2)
        assert_allclose(model.predict(queries), expected, rtol=0, atol=1e-12)
        assert len(calls) == 1
