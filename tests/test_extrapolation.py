"""extrapolation_score: its definition written out, its invariances, and what it tells about
TP-GMR's errors on the paper's extrapolation grid."""

import numpy as np
import pytest
from scipy.stats import spearmanr
from sklearn.covariance import ledoit_wolf

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.experiments import extrapolation_grid
from sklearn_tpgmr.extrapolation import extrapolation_score, relative_poses
from sklearn_tpgmr.frames import from_pose


@pytest.fixture(scope="module")
def data():
    return make_reaching(n_demos=6, n_steps=50, random_state=4)


def _queries(data, rng):
    queries = np.repeat(data.frames[:1], 20, axis=0)
    queries[:, 0, :2, 2] += rng.normal(size=(20, 2)) * 2.0
    return queries


def test_score_is_the_written_out_definition(data):
    queries = _queries(data, np.random.default_rng(0))

    def features(frames):  # goal frame seen from the start frame: origin, then A row by row
        rel = [np.linalg.inv(f[0]) @ f[1] for f in frames]
        return np.array([np.r_[r[:2, 2], r[:2, :2].ravel()] for r in rel])

    train = features(data.frames)
    mean, std = train.mean(axis=0), train.std(axis=0)
    shrunk, _ = ledoit_wolf((train - mean) / std, assume_centered=True)
    z = (features(queries) - mean) / std
    expected = np.sqrt(np.einsum("ni,ij,nj->n", z, np.linalg.inv(shrunk), z))
    np.testing.assert_allclose(extrapolation_score(data.frames, queries), expected, rtol=1e-9)
    np.testing.assert_allclose(relative_poses(queries), features(queries), atol=1e-12)


def test_score_ignores_a_rigid_motion_and_units_of_all_frames(data):
    queries = _queries(data, np.random.default_rng(1))
    score = extrapolation_score(data.frames, queries)
    motion = from_pose([3.0, -7.0], 0.8)

    def moved(frames):  # the same rigid motion for every frame, then positions in centimetres
        out = motion @ frames
        out[..., :2, 2] *= 100.0  # (an orientation block is dimensionless)
        return out

    moved, moved_queries = moved(data.frames), moved(queries)
    np.testing.assert_allclose(extrapolation_score(moved, moved_queries), score, rtol=1e-8)


def test_score_grows_away_from_the_demonstrations(data):
    ray = np.repeat(data.frames[:1], 6, axis=0)
    ray[:, 0, :2, 2] += np.linspace(0.0, 10.0, 6)[:, None] * [1.0, 0.5]
    score = extrapolation_score(data.frames, ray)
    assert np.all(np.diff(score) > 0)
    # far out, linear in the distance
    np.testing.assert_allclose(np.diff(score)[-2:], np.diff(score)[-1], rtol=0.05)
    with pytest.raises(ValueError, match="at least 2 frames"):
        extrapolation_score(data.frames[:, :1], ray[:, :1])
    with pytest.raises(ValueError, match="at least 2 situations"):
        extrapolation_score(data.frames[:1], ray)


def test_score_ranks_tp_gmr_end_point_errors_on_the_grid():
    data = make_reaching(random_state=0)
    grid = extrapolation_grid(data.X, data.frames, {"TP-GMR": TPGMR()}, extent=10.0, n_points=9)
    score = extrapolation_score(data.frames, grid["frames"])
    error = grid["methods"]["TP-GMR"]["end_point_error"].ravel()
    assert spearmanr(score, error)[0] > 0.7
