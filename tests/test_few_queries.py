"""The few-query path of ``fusion="product"`` (``sklearn_tpgmr._few_queries``) and the planar
frame inverse of predict's frame check.

The few-query path moves and fuses the components in one matrix product and conditions them
on time with one batched Cholesky factorisation of an extended matrix (or runs the compiled
kernels, ``_compiled.few_queries``, where they run); these tests hold both twins to
the per-step reference of ``benchmarks/reference.py`` and to the many-query path (the same
model's ``move`` / ``fuse``), on shapes other than the reaching data's, and check that predict
takes it exactly when it should.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import make_demos, random_frames
from numpy.testing import assert_allclose

from sklearn_tpgmr import TPGMR, AlphaTPGMR, _compiled, _few_queries, _reproduction
from sklearn_tpgmr._fusion import checked_inverse, frame_maps

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks import reference as R  # noqa: E402

ATOL = 1e-10


def _fitted(d, P, K, n_steps=21, **kw):
    X, F = make_demos(n_demos=4, n_steps=n_steps, n_features=d, n_frames=P, random_state=d + P)
    times = np.linspace(0.0, 1.0, n_steps)
    model = TPGMR(n_components=K, **kw).fit(X, F)
    ref = R.fit_tpgmr(X, F, times, n_components=K, **kw)
    return model, ref, times


def _general(model, frames, times, weights, return_cov):
    """The many-query path on the same frames: the kernel's move and fuse."""
    kernel = model._kernel()
    state = model._reproduction_state(times)
    return kernel.fuse(state, kernel.move(state, *frame_maps(frames)), weights, return_cov)


@pytest.fixture(params=["compiled", "numpy"])
def path(request, monkeypatch):
    """Both twins of the few-query path: the compiled kernels and the NumPy one."""
    if request.param == "compiled":
        pytest.importorskip("numba", reason="numba (the speed extra) is not installed")
        monkeypatch.delenv(_compiled.ENV, raising=False)
    else:
        monkeypatch.setenv(_compiled.ENV, "0")
    return request.param


@pytest.mark.parametrize(("d", "P", "K"), [(2, 2, 3), (3, 3, 5), (2, 3, 1), (3, 2, 4)])
@pytest.mark.parametrize("n_queries", [1, 2, _reproduction._FEW_QUERIES])
def test_few_queries_match_the_reference_and_the_general_path(path, d, P, K, n_queries):
    model, ref, times = _fitted(d, P, K)
    rng = np.random.default_rng(10 * d + n_queries)
    queries = random_frames(rng, (n_queries, P), d)
    weights = rng.uniform(0.2, 2.0, P)
    for other in (None, times[2:17:3], np.linspace(-0.3, 1.2, 8)):
        t = times if other is None else other
        for w in (None, weights * P / weights.sum()):
            mean, cov = model.predict(queries, times=other, frame_weights=w, return_cov=True)
            ref_mean, ref_cov = R.predict(ref, queries, other, w)
            assert mean.shape == (n_queries, t.size, d)
            assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
            assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)
            assert_allclose(model.predict(queries, times=other, frame_weights=w), mean, atol=0)
            # Against the many-query path of the same model, to rounding.
            static = None if w is None else w[None, :]
            general = _general(model, queries, model.times_ if other is None else t, static, True)
            assert_allclose(mean, general[0], rtol=1e-12, atol=1e-13)
            assert_allclose(cov, general[1], rtol=1e-11, atol=1e-13)


def test_predict_takes_the_few_query_path_exactly_when_it_applies(monkeypatch):
    # The NumPy path (with the compiled kernels, tests/test_compiled_few_queries.py).
    monkeypatch.setenv(_compiled.ENV, "0")
    model, _, times = _fitted(2, 2, 3)
    alpha = AlphaTPGMR(n_components=3, gamma=-0.5, smoothing_window=3)
    X, F = make_demos(n_demos=4, n_steps=21, random_state=4)
    alpha.fit(X, F)
    gmr = TPGMR(n_components=3, fusion="gmr").fit(X, F)
    calls = []
    reproduce = _few_queries.reproduce

    def spy(*args):
        calls.append(args[1].shape[0])
        return reproduce(*args)

    monkeypatch.setattr(_few_queries, "reproduce", spy)
    rng = np.random.default_rng(0)
    few = random_frames(rng, (_reproduction._FEW_QUERIES, 2), 2)
    many = random_frames(rng, (_reproduction._FEW_QUERIES + 1, 2), 2)
    moving = np.repeat(few[:1, None], times.size, axis=1)
    model.predict(few[:1])
    model.predict(few, frame_weights=[1.0, 3.0])
    assert calls == [1, _reproduction._FEW_QUERIES]
    model.predict(many)  # too many queries
    model.predict(moving)  # frames that move
    model.predict(few, frame_weights=np.ones((2, times.size)))  # weights per step
    alpha.predict(few[:1])  # α per step
    gmr.predict(few[:1])  # the other fusion order
    assert calls == [1, _reproduction._FEW_QUERIES]


def test_a_failed_factorisation_falls_back_to_the_general_verdict(monkeypatch):
    monkeypatch.setenv(_compiled.ENV, "0")
    model, _, _ = _fitted(2, 2, 3)
    query = random_frames(np.random.default_rng(1), (1, 2), 2)
    # An indefinite fused precision: the extended factorisation fails, and the general path
    # reports it with its message.
    blocks = model._reproduction_["blocks"].copy()
    blocks[..., :3] *= -1.0
    model._reproduction_ = {**model._reproduction_, "blocks": blocks}
    fused = _few_queries._fused_blocks(
        blocks, _few_queries._moving_maps(*checked_inverse(query, 1e11)), None
    )
    assert _few_queries._conditioning(fused) is None
    with pytest.raises(ValueError, match="product precision matrix is not symmetric positive"):
        model.predict(query)


@pytest.mark.parametrize("shape", [(7, 2), (3, 5, 2)])
def test_planar_checked_inverse_matches_numpy(shape):
    rng = np.random.default_rng(2)
    frames = random_frames(rng, shape, 2, scale=(1e-3, 1e3))
    frames[..., 0, :2] *= -1.0  # reflections too
    frames[..., :2, 2] *= 1e5
    B, c = checked_inverse(frames, 1e11)
    inverse = np.linalg.inv(frames)
    assert B.shape == shape + (2, 2) and c.shape == shape + (2,)
    assert_allclose(B, inverse[..., :2, :2], rtol=1e-13, atol=0)
    assert_allclose(c, -inverse[..., :2, 2], rtol=1e-12, atol=1e-9)


def test_planar_checked_inverse_refuses_what_the_bound_does_not_clear():
    frames = random_frames(np.random.default_rng(3), (4, 2), 2)
    assert checked_inverse(frames, 1e11) is not None
    # Singular, ill-conditioned (||A||_F ||A^-1||_F = 4e12), NaN.
    for block in (
        [[1.0, 1.0], [1.0, 1.0]],
        [[1.0, 1.0], [1.0, 1.0 + 1e-12]],
        [[1.0, np.nan], [0, 1]],
    ):
        bad = frames.copy()
        bad[2, 1, :2, :2] = block
        assert checked_inverse(bad, 1e11) is None
    # ||A||_F ||A^-1||_F = s^2 + 1 / s^2 for diag(s, 1 / s): below and above the limit.
    for s, accepted in ((3e5, True), (4e5, False)):
        bad = frames.copy()
        bad[0, 0, :2, :2] = np.diag([s, 1 / s])
        assert (checked_inverse(bad, 1e11) is not None) is accepted
