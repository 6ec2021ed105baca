"""Few-query reproductions against the per-step reference of ``benchmarks/reference.py``.

The one-query path is the latency case of the benchmark (case 3): with static frames and
weights the product kernel takes every moment as the responsibilities times a polynomial in
time, the covariance in its pairwise form (``r_k r_l (m_k - m_l)(m_k - m_l)^T``). These tests
hold that path to the textbook loops on shapes other than the reaching data's: one query and a
few, d = 3, P = 3, an odd number of components, other time stamps, αTP-GMR's per-step weights.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import make_demos, random_frames
from numpy.testing import assert_allclose

from sklearn_tpgmr import TPGMR, AlphaTPGMR

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks import reference as R  # noqa: E402

ATOL = 1e-10
FUSIONS = ["product", "gmr"]


@pytest.fixture(scope="module")
def three_d():
    """d = 3, P = 3 demonstrations, 25 steps."""
    X, F = make_demos(n_demos=4, n_steps=25, n_features=3, n_frames=3, random_state=4)
    return X, F, np.linspace(0.0, 1.0, 25)


@pytest.mark.parametrize("fusion", FUSIONS)
@pytest.mark.parametrize("n_queries", [1, 2])
def test_few_queries_in_three_dimensions_match_the_reference(three_d, fusion, n_queries):
    X, F, times = three_d
    model = TPGMR(n_components=5, fusion=fusion).fit(X, F)
    ref = R.fit_tpgmr(X, F, times, n_components=5, fusion=fusion)
    queries = random_frames(np.random.default_rng(n_queries), (n_queries, 3), 3)
    mean, cov = model.predict(queries, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, queries)
    assert mean.shape == (n_queries, 25, 3) and cov.shape == (n_queries, 25, 3, 3)
    assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
    assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)
    assert_allclose(model.predict(queries), ref_mean, rtol=0, atol=ATOL)
    # Time stamps other than the fitted ones: a subset, and some beyond the fitted range.
    for other in (times[::4], np.linspace(-0.2, 1.3, 9)):
        mean, cov = model.predict(queries, times=other, return_cov=True)
        ref_mean, ref_cov = R.predict(ref, queries, other)
        assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
        assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)


@pytest.mark.parametrize("fusion", FUSIONS)
def test_one_query_of_alpha_tpgmr_matches_the_reference(three_d, fusion):
    X, F, times = three_d
    kw = {"fusion": fusion, "gamma": -0.5, "smoothing_window": 3}
    model = AlphaTPGMR(n_components=3, **kw).fit(X, F)
    ref = R.fit_alpha_tpgmr(X, F, times, n_components=3, **kw)
    query = random_frames(np.random.default_rng(9), (1, 3), 3)
    mean, cov = model.predict(query, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, query, None, R.step_weights(ref))
    assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
    assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)
    other = times[3:20:2]
    mean, cov = model.predict(query, times=other, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, query, other, R.step_weights(ref, other))
    assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
    assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)


@pytest.mark.parametrize("fusion", FUSIONS)
def test_static_weights_on_one_query_match_the_reference(three_d, fusion):
    # One weight per frame: static, so the product's moments take the polynomial route.
    X, F, times = three_d
    model = TPGMR(n_components=4, fusion=fusion).fit(X, F)
    ref = R.fit_tpgmr(X, F, times, n_components=4, fusion=fusion)
    query = random_frames(np.random.default_rng(3), (1, 3), 3)
    w = np.array([0.2, 1.0, 1.8])
    mean, cov = model.predict(query, frame_weights=w, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, query, None, w * 3 / w.sum())
    assert_allclose(mean, ref_mean, rtol=0, atol=ATOL)
    assert_allclose(cov, ref_cov, rtol=0, atol=ATOL)


def test_covariance_far_from_the_origin_keeps_its_digits():
    # Positions 1e4 away from the origin with a spread of ~1e-2: a second moment minus the
    # squared mean would lose ~(1e4 / 1e-2)^2 * 1e-16 = 1e-4 of the covariance; the pairwise
    # form loses nothing to the offset.
    X, F = make_demos(n_demos=4, n_steps=30, random_state=6)
    offset = np.array([1e4, -2e4])
    F_far = F.copy()
    F_far[..., :2, 2] += offset
    X_far = X + offset
    times = np.linspace(0.0, 1.0, 30)
    model = TPGMR(n_components=3).fit(X_far, F_far)
    ref = R.fit_tpgmr(X_far, F_far, times, n_components=3)
    query = F_far[:1].copy()
    query[..., :2, 2] += 0.3
    mean, cov = model.predict(query, return_cov=True)
    ref_mean, ref_cov = R.predict(ref, query)
    assert_allclose(mean, ref_mean, rtol=1e-12, atol=0)
    assert_allclose(cov, ref_cov, rtol=1e-7, atol=0)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
