"""The compiled product of pose Gaussians (``sklearn_tpgmr._compiled.pose_product``) against its
NumPy twin (``_manifold_product.product_soa`` with ``SKLEARN_TPGMR_NUMBA=0``) and against the
per-cell Gauss-Newton of ``benchmarks/reference_pose.pose_product``."""

import math

import numpy as np
import pytest
from _pose_factors import assert_matches_the_reference, pose_factors
from _pose_models import pose_models
from scipy.spatial.transform import Rotation

from benchmarks.reference_pose import pose_product
from sklearn_tpgmr import _compiled
from sklearn_tpgmr._manifold_product import manifold_product, product_soa
from sklearn_tpgmr.datasets import make_pick
from sklearn_tpgmr.manifold import geodesic_angle

pytest.importorskip("numba", reason="numba (the speed extra) is not installed")


@pytest.fixture(autouse=True)
def kernel_calls(monkeypatch):
    """Kernels on, and the cells each call of the compiled product received."""
    monkeypatch.delenv(_compiled.ENV, raising=False)
    kernels, calls = _compiled.load("pose_product"), []
    compiled = kernels.product_cells

    def counted(*args):
        calls.append(args[5].shape[1])  # index: (inputs, cells)
        return compiled(*args)

    monkeypatch.setattr(kernels, "product_cells", counted)
    return calls


def _numpy(monkeypatch, function, *args, **kwargs):
    """``function`` on the NumPy paths."""
    with monkeypatch.context() as m:
        m.setenv(_compiled.ENV, "0")
        return function(*args, **kwargs)


@pytest.mark.parametrize("n_cells", [1, 37])
@pytest.mark.parametrize("n_frames", [2, 3])
@pytest.mark.parametrize("a", [1, 3, 4])
def test_kernel_equals_the_numpy_twin_and_the_per_cell_reference(
    monkeypatch, kernel_calls, a, n_frames, n_cells
):
    rng = np.random.default_rng(100 * a + 10 * n_frames + n_cells)
    factors = pose_factors(rng, n_cells, n_frames, a)
    mu_e, mu_q, cov = assert_matches_the_reference(manifold_product, factors)
    np_e, np_q, np_cov = _numpy(monkeypatch, manifold_product, *factors)
    # The kernel ran (with and without covariances); the twin did not reach it.
    assert kernel_calls == [n_cells, n_cells]
    # The same iteration (every cell until the batch's largest step is small): rounding apart
    # (measured: 1.4e-15).
    assert np.abs(mu_e - np_e).max() < 1e-12 * max(1.0, np.abs(np_e).max())
    assert np.abs(mu_q - np_q).max() < 1e-12
    assert np.abs(cov - np_cov).max() < 1e-12 * np.abs(np_cov).max()
    np.testing.assert_allclose(np.linalg.norm(mu_q, axis=-1), 1.0, rtol=0, atol=1e-14)


def _block():
    from sklearn_tpgmr._compiled.pose_product import BLOCK

    return BLOCK


@pytest.mark.parametrize("n_frames", [1, 2, 3, 4])
@pytest.mark.parametrize("a", [1, 2, 3, 4, 5])
def test_blocks_of_cells_equal_the_numpy_twin(monkeypatch, kernel_calls, a, n_frames):
    """The kernel works in blocks of cells: two full blocks and a part-filled one (a cell count
    no multiple of the block), every ``a`` and ``P`` the pose model can pass."""
    n_cells = 2 * _block() + 5
    rng = np.random.default_rng(10 * a + n_frames)
    means_e, quats, prec, weights = pose_factors(rng, n_cells, n_frames, a, n_frames > 1)
    mu_e, mu_q, cov = manifold_product(means_e, quats, prec, weights)
    np_e, np_q, np_cov = _numpy(monkeypatch, manifold_product, means_e, quats, prec, weights)
    assert kernel_calls == [n_cells]
    assert np.abs(mu_e - np_e).max() < 1e-12 * max(1.0, np.abs(np_e).max())
    assert np.abs(mu_q - np_q).max() < 1e-12
    assert np.abs(cov - np_cov).max() < 1e-12 * np.abs(np_cov).max()
    # The per-cell reference on the last, part-filled block.
    last = slice(2 * _block(), n_cells)
    ref_e, ref_q, ref_cov = pose_product(means_e[last], quats[last], prec[last], weights[last])
    assert np.abs(mu_e[last] - ref_e).max() < 1e-10
    assert geodesic_angle(mu_q[last], ref_q).max() < 1e-10
    assert np.abs(cov[last] - ref_cov).max() < 1e-10 * np.abs(ref_cov).max()


@pytest.mark.parametrize("n_cells", [_block() - 1, _block(), _block() + 1])
def test_a_cell_count_at_the_block_size(monkeypatch, n_cells):
    rng = np.random.default_rng(n_cells)
    factors = pose_factors(rng, n_cells, 2, 4)
    out = manifold_product(*factors)
    twin = _numpy(monkeypatch, manifold_product, *factors)
    assert np.abs(out[0] - twin[0]).max() < 1e-12 * max(1.0, np.abs(twin[0]).max())
    assert np.abs(out[1] - twin[1]).max() < 1e-12
    assert np.abs(out[2] - twin[2]).max() < 1e-12 * np.abs(twin[2]).max()


def test_a_singular_cell_in_a_later_block_raises_as_in_the_twin(monkeypatch):
    rng = np.random.default_rng(8)
    means_e, quats, prec, weights = pose_factors(rng, 2 * _block() + 3, 3, 4)
    weights[_block() + 7] = 0.0  # a cell of the second block: no precision at all
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        manifold_product(means_e, quats, prec, weights)
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        _numpy(monkeypatch, manifold_product, means_e, quats, prec, weights)
    prec[_block() + 9, 1, 0, 0] = np.nan  # a NaN Euclidean precision fails the same way
    weights[_block() + 7] = 1.0
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        manifold_product(means_e, quats, prec, weights)
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        _numpy(monkeypatch, manifold_product, means_e, quats, prec, weights)


def test_a_nan_orientation_precision_in_one_cell_gives_the_twins_nans(monkeypatch):
    """A NaN orientation block makes that cell's step NaN, which stops the batch (NumPy's max
    keeps a NaN): the kernel stops where the twin does, with NaN where the twin has NaN."""
    rng = np.random.default_rng(9)
    means_e, quats, prec, weights = pose_factors(rng, _block() + 10, 2, 3)
    prec[_block() + 2, 0, 4, 4] = np.nan
    out = manifold_product(means_e, quats, prec, weights)
    twin = _numpy(monkeypatch, manifold_product, means_e, quats, prec, weights)
    for x, y in zip(out, twin, strict=True):
        assert np.array_equal(np.isnan(x), np.isnan(y)) and np.isnan(y).any()
        ok = ~np.isnan(y)
        assert np.abs(x[ok] - y[ok]).max() < 1e-12 * max(1.0, np.abs(y[ok]).max())


def test_the_vectorised_half_angle_is_arctan2_to_an_ulp():
    """The kernel's branch-free ``arctan2(s, w)`` for ``s, w >= 0`` (half-angles of rotations)
    against the C library's, on every branch of its range reduction and at both ends."""
    from sklearn_tpgmr._compiled.branch_free import half_angle as _half_angle

    rng = np.random.default_rng(11)
    angle = np.r_[
        np.linspace(0.0, np.pi / 2, 2001),
        rng.uniform(0.0, np.pi / 2, 2000),
        10.0 ** -rng.uniform(0, 300, 300),
        np.pi / 2 - 10.0 ** -rng.uniform(0, 17, 300),
        np.arctan([0.66, 2.41421356237309504880]),  # the reduction's thresholds
    ]
    scale = rng.uniform(0.5, 2.0, angle.size)
    s, w = scale * np.sin(angle), scale * np.cos(angle)
    ours = np.array([_half_angle(x, y) for x, y in zip(s, w, strict=True)])
    libm = np.array([math.atan2(x, y) for x, y in zip(s, w, strict=True)])
    assert (np.abs(ours - libm) <= np.spacing(libm)).all()  # measured: at most 1 ulp
    assert _half_angle(0.0, 0.0) == 0.0 and _half_angle(0.0, 1.0) == 0.0
    assert _half_angle(1.0, 0.0) == np.pi / 2
    assert np.isnan(_half_angle(np.nan, 1.0)) and np.isnan(_half_angle(1.0, np.nan))


def test_the_vectorised_sine_and_cosine_are_the_c_librarys_to_two_ulps():
    """The kernel's branch-free ``(sin x, cos x)`` of half step lengths, on every octant of its
    reduction: within 2 ulps of the C library's, 2.3e-16 absolute where the value crosses zero;
    beyond its range or NaN the kernel takes the C library's (tested end to end above)."""
    from sklearn_tpgmr._compiled.branch_free import sin_cos as _sin_cos

    rng = np.random.default_rng(12)
    x = np.r_[
        np.linspace(0.0, 8.0, 4001),
        rng.uniform(0.0, 1e5, 2000),
        10.0 ** -rng.uniform(0, 300, 300),
        np.arange(64) * np.pi / 4,  # the octants' edges
    ]
    ours = np.array([_sin_cos(v) for v in x])
    libm = np.array([(math.sin(v), math.cos(v)) for v in x])
    err = np.abs(ours - libm)
    assert (err <= np.maximum(2 * np.spacing(np.abs(libm)), 2.3e-16)).all()
    near = x < 1.5  # half of most steps, away from cos x = 0
    assert (err[near] <= 2 * np.spacing(np.abs(libm[near]))).all()
    assert _sin_cos(0.0) == (0.0, 1.0)


def test_the_kernels_step_is_the_exponential_map_at_any_length():
    """``μ ⊗ exp(step)`` of the kernel (its own sine and cosine up to 1e5 rad, the C library's
    beyond, a NaN kept) against SciPy's rotation vectors."""
    from sklearn_tpgmr._compiled.pose_product import BLOCK, _times_exp

    rng = np.random.default_rng(13)
    mu = Rotation.random(BLOCK, random_state=rng).as_quat().T.copy()
    step = rng.normal(size=(3, BLOCK))
    step *= np.r_[0.0, 1e-9, np.linspace(1e-3, 3.0, BLOCK - 5), 9e4, 2e5, np.nan] / np.linalg.norm(
        step, axis=0
    )
    expected = (Rotation.from_quat(mu.T) * Rotation.from_rotvec(np.nan_to_num(step.T))).as_quat()
    out = mu.copy()
    _times_exp(out, step, *np.empty((3, BLOCK)))
    assert np.isnan(out[:, -1]).all() and not np.isnan(out[:, :-1]).any()
    dots = np.abs(np.sum(out[:, :-1] * expected[:-1].T, axis=0))
    np.testing.assert_allclose(dots, 1.0, rtol=0, atol=1e-12)  # the same rotation, either sign
    assert np.abs(out[:, 0] - mu[:, 0]).max() == 0.0  # a zero step changes nothing


def test_the_sign_of_a_factor_changes_nothing():
    rng = np.random.default_rng(5)
    means_e, quats, prec, weights = pose_factors(rng, 20, 3, 4)
    signs = rng.choice([-1.0, 1.0], size=quats.shape[:2] + (1,))
    mu_e, mu_q, cov = manifold_product(means_e, quats, prec, weights)
    e2, q2, cov2 = manifold_product(means_e, signs * quats, prec, weights)
    assert np.abs(e2 - mu_e).max() < 1e-13 and np.abs(cov2 - cov).max() < 1e-12
    assert geodesic_angle(q2, mu_q).max() < 1e-13


def test_broadcast_entries_first_inputs_as_the_fusions_pass_them(monkeypatch):
    """Static orientation precisions ``(3, 3, P, 1, T)`` (the "gmr" fusion's), a mean broadcast
    with stride 0 over the queries and precision blocks sliced from one array: the kernel reads
    them in place, with the twin's results."""
    rng = np.random.default_rng(6)
    a, P, Q, T = 4, 2, 3, 5
    means_e, quats, prec, _ = pose_factors(rng, Q * T, P, a)
    prec_T = prec[:T]  # per step, shared by the queries
    L = np.moveaxis(np.broadcast_to(prec_T, (Q, T, P, a + 3, a + 3)), (0, 1, 2), (-2, -1, -3))
    L = np.ascontiguousarray(L) * rng.uniform(0.5, 1.5, size=(P, Q, T))
    L_oo = np.ascontiguousarray(np.moveaxis(prec_T[..., a:, a:], (0, 1), (-1, -2)))[..., None, :]
    me = np.broadcast_to(np.moveaxis(means_e[:T], (0, 1), (-1, -2))[:, :, None], (a, P, Q, T))
    mq = np.ascontiguousarray(np.moveaxis(quats.reshape(Q, T, P, 4), (0, 1, 2), (2, 3, 1)))
    args = (me, mq, L[:a, :a], L[:a, a:], L_oo)
    assert me.strides[2] == 0 and L_oo.shape == (3, 3, P, 1, T)
    for return_cov in (True, False):
        out = product_soa(*args, return_cov=return_cov)
        twin = _numpy(monkeypatch, product_soa, *args, return_cov=return_cov)
        assert out[0].shape == (a, Q, T) and out[1].shape == (4, Q, T)
        assert np.abs(out[0] - twin[0]).max() < 1e-12 and np.abs(out[1] - twin[1]).max() < 1e-12
        if return_cov:
            assert out[2].shape == (a + 3, a + 3, Q, T)
            assert np.abs(out[2] - twin[2]).max() < 1e-12 * np.abs(twin[2]).max()
        else:
            assert out[2] is None and twin[2] is None


def test_a_singular_euclidean_precision_raises_as_in_the_twin(monkeypatch):
    rng = np.random.default_rng(7)
    means_e, quats, prec, weights = pose_factors(rng, 6, 2, 3)
    weights[4] = 0.0  # cell 4: no precision at all
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        manifold_product(means_e, quats, prec, weights)
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        _numpy(monkeypatch, manifold_product, means_e, quats, prec, weights)


@pytest.fixture(scope="module")
def pick():
    return make_pick(n_demos=6, n_steps=40, random_state=0)


@pytest.mark.parametrize("model", pose_models())
@pytest.mark.parametrize("n_queries", [1, 9])
def test_pose_predictions_with_kernels_equal_the_numpy_ones(
    monkeypatch, kernel_calls, pick, model, n_queries
):
    queries = make_pick(n_demos=n_queries, random_state=4).frames
    model.fit(pick.X, pick.frames)
    del kernel_calls[:]
    y, cov = model.predict(queries, return_cov=True)
    assert kernel_calls  # both orders end in the compiled product
    del kernel_calls[:]
    y0, cov0 = _numpy(monkeypatch, model.predict, queries, return_cov=True)
    assert not kernel_calls
    assert np.abs(y - y0).max() < 1e-12 * max(1.0, np.abs(y0).max())
    assert np.abs(cov - cov0).max() < 1e-12 * np.abs(cov0).max()
