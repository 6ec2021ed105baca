"""``fusion="gmr"`` on poses against a per-cell computation written out here.

The kernel moves each frame's per-step GMR output with the query frames (matrix products over
all steps at once, entries-first views) and multiplies over frames with the Euclidean block
eliminated (:mod:`sklearn_tpgmr._manifold_product`). Here each step's Gaussian is moved by the
textbook formulas and multiplied by ``benchmarks/reference_pose.pose_product`` (Gauss-Newton one
cell at a time), on three frames, an odd number of components, one and several queries,
orientations near half a turn and random quaternion signs.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from benchmarks.reference_pose import pose_product
from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.datasets import make_pick
from sklearn_tpgmr.frames import from_pose
from sklearn_tpgmr.manifold import geodesic_angle

EUCL, QUAT = [0, 1, 2, 7], [3, 4, 5, 6]


def _third_frame(frames, rng, near_half_turn=False):
    """The pick task's two frames and a third rigid one (random, or ~179° about a random axis)."""
    n = frames.shape[0]
    if near_half_turn:
        axis = rng.normal(size=(n, 3))
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        rot = Rotation.from_rotvec((np.pi - 0.02) * axis)
    else:
        rot = Rotation.random(n, random_state=rng.integers(1 << 30))
    third = from_pose(rng.normal(scale=0.2, size=(n, 3)), rot, n_extra_dims=5)
    return np.concatenate([frames, third[:, None]], axis=1)


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(3)
    demos = make_pick(n_demos=6, n_steps=30, random_state=1)
    X = demos.X.copy()
    X[..., QUAT] *= rng.choice([-1.0, 1.0], size=X.shape[:2] + (1,))  # random signs
    return TPGMR(n_components=3, orientation=3, fusion="gmr").fit(
        X, _third_frame(demos.frames, rng)
    )


def _reference(model, frames, weights=None):
    """Per step: each frame's table moved by (A, b, q_A), the product one cell at a time."""
    state = model._reproduction_
    m_e, m_q, prec = state["means_e"], state["means_q"], state["precisions"]  # (P, T, ...)
    P, T, a = m_e.shape
    A = frames[..., EUCL][..., EUCL, :]  # (Q, P, a, a)
    b = frames[..., EUCL, -1]
    means_e, quats, precs = [], [], []
    for Aq, bq in zip(A, b, strict=True):
        for t in range(T):
            cell_e, cell_q, cell_p = [], [], []
            for p in range(P):
                R = Rotation.from_matrix(Aq[p, :3, :3])
                G = np.eye(a + 3)
                G[:a, :a] = np.linalg.inv(Aq[p])
                cell_e.append(Aq[p] @ m_e[p, t] + bq[p])
                cell_q.append((R * Rotation.from_quat(m_q[p, t])).as_quat())
                cell_p.append(G.T @ prec[p, t] @ G)
            means_e.append(cell_e)
            quats.append(cell_q)
            precs.append(cell_p)
    w = None if weights is None else np.tile(weights, (len(A), 1))
    e, q, cov = pose_product(np.array(means_e), np.array(quats), np.array(precs), w)
    return e.reshape(len(A), T, a), q.reshape(len(A), T, 4), cov.reshape(len(A), T, a + 3, a + 3)


@pytest.mark.parametrize("n_queries", [1, 4])
@pytest.mark.parametrize("near_half_turn", [False, True])
def test_gmr_fusion_is_the_per_cell_product_of_the_moved_tables(model, n_queries, near_half_turn):
    rng = np.random.default_rng(10 + n_queries + 2 * near_half_turn)
    queries = make_pick(n_demos=n_queries, n_steps=30, random_state=7 + n_queries).frames
    queries = _third_frame(queries, rng, near_half_turn)
    y, cov = model.predict(queries, return_cov=True)
    ref_e, ref_q, ref_cov = _reference(model, queries)
    assert np.abs(y[..., EUCL] - ref_e).max() < 1e-10
    assert geodesic_angle(y[..., QUAT], ref_q).max() < 1e-10
    # Tangent order: the user's [p, ω, h] against the reference's canonical [p, h, ω].
    perm = [0, 1, 2, 4, 5, 6, 3]
    assert np.abs(cov - ref_cov[..., perm, :][..., perm]).max() < 1e-10 * np.abs(ref_cov).max()
    # Unit quaternions whose sign is continuous over time.
    assert np.abs(np.linalg.norm(y[..., QUAT], axis=-1) - 1.0).max() < 1e-12
    assert np.all(np.sum(y[:, 1:, QUAT] * y[:, :-1, QUAT], axis=-1) > 0)


def test_gmr_fusion_with_per_step_weights_is_the_weighted_per_cell_product(model):
    """The kernel's fuse with per-step frame scales (what AlphaTPGMR passes) against the
    reference's weighted product."""
    from sklearn_tpgmr._fusion import frame_maps

    rng = np.random.default_rng(5)
    queries = _third_frame(make_pick(n_demos=2, n_steps=30, random_state=4).frames, rng)
    kernel = model._kernel()
    state = model._reproduction_
    T = state["means_e"].shape[1]
    weights = rng.uniform(0.2, 3.0, size=(T, 3))
    y, cov = kernel.fuse(
        state, kernel.move(state, *kernel.frame_terms(*frame_maps(queries))), weights, True
    )
    ref_e, ref_q, ref_cov = _reference(model, queries, weights)
    assert np.abs(y[..., EUCL] - ref_e).max() < 1e-10
    assert geodesic_angle(y[..., QUAT], ref_q).max() < 1e-10
    perm = [0, 1, 2, 4, 5, 6, 3]
    assert np.abs(cov - ref_cov[..., perm, :][..., perm]).max() < 1e-10 * np.abs(ref_cov).max()


@pytest.mark.parametrize("fusion", ["gmr", "product"])
def test_chunks_on_two_threads_give_the_serial_predictions(fusion):
    """``n_jobs=2`` (the benchmark's P3 row) runs the chunks of queries on threads: the same
    means and covariances as one thread, bit for bit (each chunk is the same computation)."""
    demos = make_pick(n_demos=6, n_steps=30, random_state=2)
    queries = make_pick(n_demos=9, n_steps=30, random_state=3).frames
    model = TPGMR(n_components=3, orientation=3, fusion=fusion, batch_size=2)
    model.fit(demos.X, demos.frames)
    y1, cov1 = model.predict(queries, return_cov=True)
    y2, cov2 = model.set_params(n_jobs=2).predict(queries, return_cov=True)
    assert np.array_equal(y1, y2) and np.array_equal(cov1, cov2)
