"""Shared fixtures: small generated demonstrations and PbDlib's reaching data when present."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sklearn_tpgmr.frames import from_pose, planar_rotation

# PbDlib's files live beside the repository, never inside it (see ../shared/data/pbdlib/README.md).
PBDLIB_DIR = Path(__file__).resolve().parents[2] / "shared" / "data" / "pbdlib"


def random_frames(rng, shape, d, *, scale=(0.5, 1.5)):
    """Random rotations times random scales, and origins in [-1, 1]^d: ``shape + (d+1, d+1)``."""
    n = int(np.prod(shape))
    if d == 2:
        R = planar_rotation(rng.uniform(-np.pi, np.pi, n))
    elif d == 3:
        R = Rotation.random(n, random_state=rng).as_matrix()
    else:
        R = np.linalg.qr(rng.standard_normal((n, d, d)))[0]
    A = R * rng.uniform(*scale, (n, 1, 1))
    frames = from_pose(rng.uniform(-1.0, 1.0, (n, d)), A)
    return frames.reshape(tuple(shape) + (d + 1, d + 1))


def make_demos(n_demos=5, n_steps=40, n_features=2, n_frames=2, *, noise=0.02, random_state=0):
    """Demonstrations that start in frame 0 and end in frame ``n_frames - 1``.

    Each frame carries a smooth local curve; a demonstration blends the curves seen from the
    first and the last frame along time, plus white noise, so its beginning is consistent in the
    first frame and its end in the last: the structure TP-GMR is built for.

    Returns
    -------
    X : ndarray of shape (n_demos, n_steps, n_features)
    frames : ndarray of shape (n_demos, n_frames, n_features + 1, n_features + 1)
    """
    rng = np.random.default_rng(random_state)
    frames = random_frames(rng, (n_demos, n_frames), n_features)
    t = np.linspace(0.0, 1.0, n_steps)
    k = np.arange(1, n_features + 1)
    curve = 0.3 * np.sin(np.pi * np.outer(t, k)) + 0.2 * t[:, None]  # (n_steps, d)
    A, b = frames[..., :-1, :-1], frames[..., :-1, -1]
    seen = np.einsum("mjab,tb->mtja", A, curve) + b[:, None]  # the curve moved by every frame
    s = (3 * t**2 - 2 * t**3)[None, :, None]
    X = (1 - s) * seen[:, :, 0] + s * seen[:, :, -1]
    X = X + noise * rng.standard_normal(X.shape)
    return X, frames


@pytest.fixture
def demos():
    """Five planar demonstrations of 40 steps with two frames."""
    return make_demos()


@pytest.fixture(scope="session")
def pbdlib_path():
    path = PBDLIB_DIR / "Data02.mat"
    if not path.is_file():
        pytest.skip(
            f"PbDlib's reaching data is not available at {path} (it lives in ../shared/data/pbdlib "
            "beside the repository and is never copied into it)."
        )
    return path


@pytest.fixture(scope="session")
def data02(pbdlib_path):
    from sklearn_tpgmr.datasets import load_pbdlib

    return load_pbdlib(pbdlib_path)
