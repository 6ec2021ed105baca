"""Random pose Gaussians for the tests of the product over frames, and the check of a product
against the per-cell reference (not a test module)."""

import numpy as np
from scipy.spatial.transform import Rotation

from benchmarks.reference_pose import pose_product
from sklearn_tpgmr.manifold import geodesic_angle


def pose_factors(rng, n_cells, n_frames, a, zero_weights=True):
    """Factors around half a turn (half the cells) or anywhere, either sign, position-orientation
    coupling; with ``zero_weights``, a frame with no say in every third cell."""
    half = (n_cells + 1) // 2
    centre = Rotation.from_rotvec(
        np.r_[np.tile([0.0, np.pi - 1e-3, 0.0], (half, 1)), rng.normal(size=(n_cells - half, 3))]
    )
    quats = np.stack(
        [
            (centre * Rotation.from_rotvec(0.3 * rng.normal(size=(n_cells, 3)))).as_quat()
            for _ in range(n_frames)
        ],
        axis=1,
    ) * rng.choice([-1.0, 1.0], size=(n_cells, n_frames, 1))
    means_e = rng.normal(size=(n_cells, n_frames, a))
    X = rng.normal(scale=0.4, size=(n_cells, n_frames, a + 3, a + 3))
    prec = np.linalg.inv(X @ np.swapaxes(X, -1, -2) + 0.05 * np.eye(a + 3))
    weights = rng.uniform(0.3, 2.0, size=(n_cells, n_frames))
    if zero_weights:
        weights[::3, rng.integers(n_frames)] = 0.0
    return means_e, quats, prec, weights


def assert_matches_the_reference(manifold_product, factors):
    """``manifold_product(*factors)`` against ``benchmarks/reference_pose.py``'s per-cell
    Gauss-Newton, and the same means without covariances; returns the product."""
    mu_e, mu_q, cov = manifold_product(*factors)
    ref_e, ref_q, ref_cov = pose_product(*factors)
    # Both stop once the largest step of their batch is below 1e-12 rad (the reference's batch:
    # one cell); the slowest cells (a rate near one) are then up to ~1e-11 from the fixed point.
    assert np.abs(mu_e - ref_e).max() < 1e-10
    assert geodesic_angle(mu_q, ref_q).max() < 1e-10
    assert np.abs(cov - ref_cov).max() < 1e-10 * np.abs(ref_cov).max()
    e2, q2, none = manifold_product(*factors, return_cov=False)
    assert none is None and np.array_equal(e2, mu_e) and np.array_equal(q2, mu_q)
    return mu_e, mu_q, cov
