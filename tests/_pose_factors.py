"""Random pose Gaussians for the tests of the product over frames (not a test module)."""

import numpy as np
from scipy.spatial.transform import Rotation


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
