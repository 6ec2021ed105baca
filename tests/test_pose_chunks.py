"""The pose model's many-query predict: frames laid out once, chunks that only slice them, the
gmr order's static move written entries first, and the product's per-cell index kept per layout."""

import numpy as np
import pytest

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr import _manifold_product as MP
from sklearn_tpgmr._fusion import frame_maps
from sklearn_tpgmr.datasets import make_pick


def _without_hand(X, frames):
    """The pick task without its hand column: 7 features (3 Euclidean), 8 x 8 frames."""
    keep = np.r_[0:7, 8]
    return X[..., :7], frames[..., keep[:, None], keep]


@pytest.fixture(scope="module", params=["with hand", "without hand"])
def gmr_model(request):
    demos = make_pick(n_demos=5, n_steps=23, random_state=4)
    queries = make_pick(n_demos=5, n_steps=23, random_state=6).frames
    X, frames = demos.X, demos.frames
    if request.param == "without hand":
        X, frames = _without_hand(X, frames)
        queries = _without_hand(queries, queries)[1]
    model = TPGMR(n_components=3, orientation=3, fusion="gmr").fit(X, frames)
    return model, queries


def test_static_move_is_the_per_step_move_entries_first(gmr_model):
    """The static frames' move (Kronecker products of B, written into the kernel's layout)
    against the per-step one (``Mᵀ Λ M`` for every step) on the same frames held still; its
    arrays are C-contiguous, as the compiled product takes them (no copies)."""
    model, queries = gmr_model
    kernel, state = model._kernel(), model._reproduction_
    T = model.times_.shape[0]
    static = kernel.move(state, *kernel.frame_terms(*frame_maps(queries)))
    held = np.repeat(queries[:, None], T, axis=1)
    per_step = kernel.move(state, *kernel.frame_terms(*frame_maps(held)))
    for a, b in zip(static[:4], per_step[:4], strict=True):
        assert a.flags.c_contiguous and a.shape == b.shape
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
    P, Q = queries.shape[1], queries.shape[0]
    assert static[0].shape == (model.means_.shape[2] - 5, P, Q, T)  # a: the Euclidean features
    assert np.array_equal(np.broadcast_to(static[4], per_step[4].shape), per_step[4])


@pytest.mark.parametrize("fusion", ["gmr", "product"])
def test_chunks_of_any_size_and_two_threads_give_one_call_s_predictions(fusion):
    """1 query, a count that is not a multiple of the chunk (batch_size=4 on 11), two threads,
    with and without covariances: every query as when it is predicted alone (the
    iterations' 1e-12 tolerance), and the two threads bit for bit the serial chunks."""
    demos = make_pick(n_demos=5, n_steps=21, random_state=8)
    queries = make_pick(n_demos=11, n_steps=21, random_state=9).frames
    model = TPGMR(n_components=3, orientation=3, fusion=fusion, batch_size=4)
    model.fit(demos.X, demos.frames)
    y, cov = model.predict(queries, return_cov=True)
    assert np.array_equal(model.predict(queries), y)
    model.set_params(n_jobs=2)
    y2, cov2 = model.predict(queries, return_cov=True)
    assert np.array_equal(y2, y) and np.array_equal(cov2, cov)
    model.set_params(n_jobs=None)
    for i in (0, 3, 4, 10):  # first, last of a chunk, first of the next, alone in the last
        y1, cov1 = model.predict(queries[i : i + 1], return_cov=True)
        assert np.abs(y1[0] - y[i]).max() < 1e-10
        assert np.abs(cov1[0] - cov[i]).max() < 1e-10 * np.abs(cov1).max()


@pytest.mark.parametrize(
    "batch, shapes",
    [
        ((3, 5), ((3, 5), (3, 5), (1, 5), (3, 1), (1, 1))),
        ((2, 4, 3), ((2, 4, 3), (1, 4, 3), (2, 4, 1), (1, 1, 3), (1, 4, 1))),
        ((7,), ((7,), (7,), (1,), (7,), (1,))),
    ],
)
def test_cell_index_points_each_cell_at_its_broadcast_input(batch, shapes):
    """Row ``i`` of the index is the flat position of each cell's entry in input ``i``
    (broadcast to the batch), what ``np.broadcast_to`` of the inputs' positions gives; the
    kept index is that same array, built once per layout."""
    MP._cached_cell_index.cache_clear()
    index = MP._cached_cell_index(batch, shapes)
    expected = [np.broadcast_to(np.arange(np.prod(s)).reshape(s), batch).ravel() for s in shapes]
    assert index.dtype == np.int64 and np.array_equal(index, np.stack(expected))
    assert MP._cached_cell_index(batch, shapes) is index
    assert np.array_equal(MP._cell_index(batch, shapes), index)


def test_products_reusing_a_kept_index_repeat_the_first_one(monkeypatch):
    """Two products on one layout (the second with the kept index) and a layout above the
    kept size (its index built per call) give the NumPy twin's answer."""
    pytest.importorskip("numba", reason="numba (the speed extra) is not installed")
    from _pose_factors import pose_factors

    from sklearn_tpgmr import _compiled

    monkeypatch.delenv(_compiled.ENV, raising=False)  # kernels on
    mean_e, mean_q, prec, _ = pose_factors(np.random.default_rng(3), 30, 3, 4)
    MP._cached_cell_index.cache_clear()
    first = MP.manifold_product(mean_e, mean_q, prec)
    second = MP.manifold_product(mean_e, mean_q, prec)
    assert MP._cached_cell_index.cache_info().hits >= 1
    monkeypatch.setattr(MP, "_CACHED_CELLS", 4)
    uncached = MP.manifold_product(mean_e, mean_q, prec)
    monkeypatch.setenv(_compiled.ENV, "0")
    twin = MP.manifold_product(mean_e, mean_q, prec)
    for a, b, c, d in zip(first, second, uncached, twin, strict=True):
        assert np.array_equal(a, b) and np.array_equal(a, c)
        assert np.abs(a - d).max() < 1e-10 * max(1.0, np.abs(d).max())


@pytest.mark.parametrize("start", [0, 3, 5])
def test_join_state_puts_each_column_where_the_layout_says(start):
    """The quaternion columns first, inside or last: ``join_state`` is ``split_state``'s
    inverse and places the Euclidean features in column order around the quaternion."""
    from sklearn_tpgmr._pose_em import PoseLayout

    layout = PoseLayout(start, 9)
    X = np.random.default_rng(start).normal(size=(2, 6, 9))
    e, q = layout.split_state(X)
    assert np.array_equal(layout.join_state(e, q), X)
    assert np.array_equal(e, X[..., np.setdiff1d(np.arange(9), start + np.arange(4))])
