"""The compiled few-query kernels (``sklearn_tpgmr._compiled.few_queries`` and ``.frame_check``).

Held to the per-step reference of ``benchmarks/reference.py`` (an independent computation, in
covariance form, step by step) on shapes other than the reaching data's, to their NumPy twins
(the same predict with ``SKLEARN_TPGMR_NUMBA=0``) end to end, and checked to fail where the
NumPy path fails, with its error.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import make_demos, random_frames
from numpy.testing import assert_allclose, assert_array_equal

from sklearn_tpgmr import TPGMR, AlphaTPGMR, _compiled, _few_queries, _reproduction
from sklearn_tpgmr._fusion import _planar_checked_inverse
from sklearn_tpgmr._validation import MAX_ABS_VALUE, MAX_FRAME_CONDITION

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks import reference as R  # noqa: E402

pytest.importorskip("numba", reason="numba (the speed extra) is not installed")

ATOL = 1e-10  # against the per-step reference
RTOL = 1e-12  # against the NumPy twin


@pytest.fixture(autouse=True)
def _kernels_on(monkeypatch):
    monkeypatch.delenv(_compiled.ENV, raising=False)


def _numpy_twin(monkeypatch, predict, *args, **kwargs):
    """``predict(*args, **kwargs)`` with the compiled kernels switched off."""
    with monkeypatch.context() as m:
        m.setenv(_compiled.ENV, "0")
        return predict(*args, **kwargs)


def _close_to_twin(got, twin):
    """Within RTOL of the twin, relative to each array's scale."""
    for a, b in zip(got, twin, strict=True):
        assert_allclose(a, b, rtol=0, atol=RTOL * np.abs(b).max())


def _demos(d, P, n_steps=21):
    X, F = make_demos(n_demos=4, n_steps=n_steps, n_features=d, n_frames=P, random_state=d + P)
    return X, F, np.linspace(0.0, 1.0, n_steps)


FUSIONS = ["product", "gmr"]


@pytest.mark.parametrize(("d", "P", "K"), [(2, 2, 3), (3, 3, 5), (2, 3, 1), (3, 2, 4)])
@pytest.mark.parametrize("n_queries", [1, 3])
@pytest.mark.parametrize("fusion", FUSIONS)
def test_alpha_tpgmr_few_queries_match_the_reference(monkeypatch, d, P, K, n_queries, fusion):
    # Weights per step (relevance α): the per-step kernels.
    X, F, times = _demos(d, P)
    kw = {"gamma": -0.6, "smoothing_window": 3, "fusion": fusion}
    model = AlphaTPGMR(n_components=K, **kw).fit(X, F)
    ref = R.fit_alpha_tpgmr(X, F, times, n_components=K, **kw)
    queries = random_frames(np.random.default_rng(d * P + n_queries), (n_queries, P), d)
    for other in (None, np.linspace(-0.2, 1.1, 9)):
        mean, cov = model.predict(queries, times=other, return_cov=True)
        ref_mean, ref_cov = R.predict(ref, queries, other, R.step_weights(ref, other))
        assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
        assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)
        assert_array_equal(model.predict(queries, times=other), mean)
        _close_to_twin(
            (mean, cov),
            _numpy_twin(monkeypatch, model.predict, queries, times=other, return_cov=True),
        )


@pytest.mark.parametrize(("d", "P", "K"), [(2, 3, 3), (3, 2, 5)])
@pytest.mark.parametrize("fusion", FUSIONS)
def test_moving_frames_and_weights_match_the_reference(monkeypatch, d, P, K, fusion):
    X, F, times = _demos(d, P)
    model = TPGMR(n_components=K, fusion=fusion).fit(X, F)
    ref = R.fit_tpgmr(X, F, times, n_components=K, fusion=fusion)
    rng = np.random.default_rng(7)
    moving = random_frames(rng, (2, times.size, P), d)
    weights = rng.uniform(0.0, 2.0, (P, times.size))
    weights[0, :5] = 0.0  # a frame that does not count at some steps
    step_weights = (P * weights / weights.sum(axis=0)).T
    for frames, w, ref_w in (
        (moving, None, None),
        (moving[:, :1], weights, step_weights),  # moving frames of one step, weights per step
        (moving[:, 0], weights, step_weights),  # static frames, weights per step
        (moving, weights, step_weights),
        (moving[:, 0], weights[:, 0], step_weights[0]),  # static frames and weights
        (moving[:1, 0], [1.0] + [0.0] * (P - 1), [P] + [0.0] * (P - 1)),  # one frame alone
    ):
        mean, cov = model.predict(frames, frame_weights=w, return_cov=True)
        ref_frames = frames[:, 0] if frames.ndim == 5 and frames.shape[1] == 1 else frames
        ref_mean, ref_cov = R.predict(ref, ref_frames, None, ref_w)
        assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
        assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)
        twin = _numpy_twin(monkeypatch, model.predict, frames, frame_weights=w, return_cov=True)
        _close_to_twin((mean, cov), twin)


@pytest.mark.parametrize("fusion", FUSIONS)
def test_kernels_on_and_off_agree_on_data02(monkeypatch, data02, fusion):
    X, F = data02.X, data02.frames
    queries = random_frames(np.random.default_rng(3), (_reproduction._FEW_QUERIES, F.shape[1]), 2)
    for model in (
        TPGMR(fusion=fusion).fit(X, F),
        AlphaTPGMR(gamma=-0.5, fusion=fusion).fit(X, F),
    ):
        for frames in (F[:1], queries[:2], queries, F[:1].tolist()):
            for kw in ({}, {"frame_weights": [0.3, 1.7]}, {"times": model.times_[::7]}):
                got = model.predict(frames, return_cov=True, **kw)
                twin = _numpy_twin(monkeypatch, model.predict, frames, return_cov=True, **kw)
                _close_to_twin(got, twin)
                assert_array_equal(model.predict(frames, **kw), got[0])


def test_predict_takes_the_compiled_path_exactly_when_it_applies(monkeypatch):
    X, F, times = _demos(2, 2)
    model = TPGMR(n_components=3).fit(X, F)
    alpha = AlphaTPGMR(n_components=3, gamma=-0.5, smoothing_window=3).fit(X, F)
    gmr = TPGMR(n_components=3, fusion="gmr").fit(X, F)
    calls = []
    reproduce = _few_queries.reproduce_compiled

    def spy(kernels, fusion, state, B, b, weights, return_cov):
        calls.append(b.shape[:-1])
        return reproduce(kernels, fusion, state, B, b, weights, return_cov)

    monkeypatch.setattr(_few_queries, "reproduce_compiled", spy)
    rng = np.random.default_rng(0)
    few = random_frames(rng, (_reproduction._FEW_QUERIES, 2), 2)
    moving = np.repeat(few[:1, None], times.size, axis=1)
    model.predict(few[:1])
    model.predict(few, frame_weights=[1.0, 3.0])
    model.predict(moving)
    alpha.predict(few[:2])
    gmr.predict(few[:3])
    assert calls == [(1, 2), (4, 2), (1, times.size, 2), (2, 2), (3, 2)]
    model.predict(random_frames(rng, (_reproduction._FEW_QUERIES + 1, 2), 2))  # too many
    monkeypatch.setenv(_compiled.ENV, "0")
    model.predict(few[:1])  # switched off
    assert len(calls) == 5


def test_one_compiled_signature_serves_every_call():
    kernels = _compiled.load("few_queries")
    for d, P in ((2, 2), (3, 3)):
        X, F, _ = _demos(d, P)
        query = random_frames(np.random.default_rng(d), (1, P), d)
        for fusion in FUSIONS:
            model = TPGMR(n_components=3, fusion=fusion).fit(X, F)
            alpha = AlphaTPGMR(n_components=3, gamma=-0.5, fusion=fusion).fit(X, F)
            for return_cov in (False, True):
                model.predict(query, return_cov=return_cov)
                model.predict(query, frame_weights=np.arange(1.0, P + 1), return_cov=return_cov)
                model.predict(np.asfortranarray(query), return_cov=return_cov)
                model.predict(query.tolist(), return_cov=return_cov)
                alpha.predict(query, return_cov=return_cov)
    assert len(kernels.static_product.signatures) == 1
    assert len(kernels.per_step_product.signatures) == 1
    assert len(kernels.gmr_product.signatures) == 1
    assert len(_compiled.load("frame_check").planar_checked_inverse.signatures) == 1


@pytest.mark.parametrize("cls", [TPGMR, AlphaTPGMR])
def test_a_product_precision_not_positive_definite_gives_the_numpy_verdict(cls):
    X, F, _ = _demos(2, 2)
    model = cls(n_components=3, **({"gamma": -0.5} if cls is AlphaTPGMR else {})).fit(X, F)
    query = random_frames(np.random.default_rng(1), (1, 2), 2)
    blocks = model._reproduction_["blocks"].copy()
    blocks[..., :3] *= -1.0  # indefinite precisions
    model._reproduction_ = {**model._reproduction_, "blocks": blocks}
    kernels = _compiled.load("few_queries")
    B = np.linalg.inv(query[..., :2, :2])[:, None]
    b = np.ascontiguousarray(query[:, None, :, :2, 2])
    weights = np.ones((1 if cls is TPGMR else 21, 2))
    kernel = kernels.static_product if cls is TPGMR else kernels.per_step_product
    mean = np.full((1, 21, 2), 7.0)
    state = model._reproduction_
    assert not kernel(
        blocks, B, b, weights, state["log_weights"], state["basis"], mean, np.empty((0, 0, 0, 0))
    )
    with pytest.raises(ValueError, match="product precision matrix is not symmetric positive"):
        model.predict(query)


def test_a_gmr_precision_not_positive_definite_gives_the_numpy_verdict():
    X, F, _ = _demos(2, 2)
    model = TPGMR(n_components=3, fusion="gmr").fit(X, F)
    query = random_frames(np.random.default_rng(1), (1, 2), 2)
    table = model._reproduction_["table"].copy()
    table[:, :4] *= -1.0  # the frames' GMR precisions negated
    model._reproduction_ = {**model._reproduction_, "table": table}
    B = np.linalg.inv(query[..., :2, :2])[:, None]
    b = np.ascontiguousarray(query[:, None, :, :2, 2])
    kernel = _compiled.load("few_queries").gmr_product
    assert not kernel(table, B, b, np.ones((1, 2)), np.empty((1, 21, 2)), np.empty((0, 0, 0, 0)))
    with pytest.raises(ValueError, match="product precision matrix is not symmetric positive"):
        model.predict(query)


def test_planar_frame_check_matches_its_numpy_twin():
    kernels = _compiled.load("frame_check")
    rng = np.random.default_rng(5)
    frames = random_frames(rng, (6, 3), 2, scale=(1e-3, 1e3)).reshape(-1, 3, 3)
    frames[::2, 0, :2] *= -1.0  # reflections
    frames[1, :2, 2] = [1e9, -3e-7]
    limit = 1e-1 * MAX_FRAME_CONDITION

    def check(f):
        B, c = np.empty((len(f), 2, 2)), np.empty((len(f), 2))
        return kernels.planar_checked_inverse(f, MAX_ABS_VALUE, limit, B, c), B, c

    ok, B, c = check(frames)
    twin_B, twin_c = _planar_checked_inverse(frames, limit)
    assert ok
    assert_array_equal(B, twin_B)  # the same quadratic forms: bit-identical
    assert_array_equal(c, twin_c)
    assert_allclose(B, np.linalg.inv(frames)[:, :2, :2], rtol=1e-12)
    # What the fast check refuses (check_frames then gives the verdict): the same frames.
    for i, j, value in (
        (0, 0, np.nan),
        (1, 2, np.inf),
        (0, 2, 2 * MAX_ABS_VALUE),
        (2, 0, 1e-300),  # last row not exactly [0, 0, 1]
        (2, 2, 1.0 + 1e-16 * 4),
    ):
        bad = frames.copy()
        bad[3, i, j] = value
        assert not check(bad)[0]
    for block, accepted in (
        ([[1.0, 1.0], [1.0, 1.0]], False),  # singular
        ([[1.0, 1.0], [1.0, 1.0 + 1e-12]], False),  # ill-conditioned
        ([[3e5, 0.0], [0.0, 1 / 3e5]], True),  # ||A||_F ||A^-1||_F = 9e10, below the limit
        ([[4e5, 0.0], [0.0, 1 / 4e5]], False),
    ):
        bad = frames.copy()
        bad[4, :2, :2] = block
        assert check(bad)[0] is accepted
        assert (_planar_checked_inverse(bad, limit) is not None) is accepted


def test_far_from_the_origin_the_compiled_path_keeps_its_digits():
    # A situation moved 1e4 away (the same model): the reproduction moves with it, exactly in
    # exact arithmetic. The kernels move the components about the frames' mean origin, so the
    # conditional means stay small numbers: ~1e-12 of the covariances' scale, where the NumPy
    # twin (and the kernels without the centring) lose ~2e-10 to the offset.
    X, F, _ = _demos(2, 2, n_steps=30)
    offset = np.array([1e4, -2e4])
    query = F[:1].copy()
    query[..., :2, 2] += 0.3
    far = query.copy()
    far[..., :2, 2] += offset
    for model in (
        TPGMR(n_components=3).fit(X, F),
        AlphaTPGMR(n_components=3, gamma=-0.5).fit(X, F),
        TPGMR(n_components=3, fusion="gmr").fit(X, F),
    ):
        mean, cov = model.predict(query, return_cov=True)
        far_mean, far_cov = model.predict(far, return_cov=True)
        assert_allclose(far_mean - offset, mean, rtol=0, atol=2e-11)
        assert_allclose(far_cov, cov, rtol=0, atol=1e-11 * np.abs(cov).max())
