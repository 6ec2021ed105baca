"""make_reaching: shape, determinism, and the local structure the paper's task relies on."""

import numpy as np
import pytest

from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.frames import split, to_local


def test_shapes_and_times():
    data = make_reaching(n_demos=5, n_steps=120, random_state=0)
    assert data.X.shape == (5, 120, 2)
    assert data.frames.shape == (5, 2, 3, 3)
    np.testing.assert_array_equal(data.times, np.linspace(0, 1, 120))
    assert "make_reaching" in data.DESCR
    assert np.all(np.isfinite(data.X))


def test_deterministic_given_random_state():
    a, b = make_reaching(random_state=3), make_reaching(random_state=3)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.frames, b.frames)
    c = make_reaching(random_state=4)
    assert not np.allclose(a.X, c.X)


def test_frames_are_rigid_start_varies_goal_fixed():
    data = make_reaching(n_demos=6, random_state=1)
    A, b = split(data.frames)
    np.testing.assert_allclose(
        A @ np.swapaxes(A, -1, -2), np.broadcast_to(np.eye(2), A.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(A), 1.0)
    np.testing.assert_allclose(b[:, 1], np.broadcast_to([-0.8, -0.8], (6, 2)))
    assert np.ptp(b[:, 0], axis=0).min() > 0.2  # start positions differ
    heading = np.arctan2(A[:, 0, 1, 0], A[:, 0, 0, 0])
    assert np.ptp(heading) > np.radians(10)  # so do start orientations


def test_starts_at_start_frame_and_ends_in_goal_frame():
    data = make_reaching(noise=0.0, random_state=2)
    _, b = split(data.frames)
    np.testing.assert_allclose(data.X[:, 0], b[:, 0], atol=1e-12)
    np.testing.assert_allclose(data.X[:, -1], b[:, 1], atol=1e-12)


def test_local_structure_leave_along_x_enter_from_top():
    data = make_reaching(n_demos=8, noise=0.0, random_state=5)
    local = to_local(data.X, data.frames)
    # First 10 steps: along the start frame's +x axis, no sideways motion.
    first = local[:, :10, 0]
    assert np.all(np.diff(first[..., 0], axis=1) > 0)
    np.testing.assert_allclose(first[..., 1], 0.0, atol=1e-9)
    # Last 10 steps: straight down the goal frame's y axis, from above.
    last = local[:, -10:, 1]
    assert np.all(np.diff(last[..., 1], axis=1) < 0)
    np.testing.assert_allclose(last[..., 0], 0.0, atol=1e-9)
    # Globally the ends differ between demos: the structure is local, not global.
    assert np.ptp(data.X[:, 5], axis=0).max() > 0.3


def test_noise_is_smooth_and_has_the_requested_size():
    clean = make_reaching(noise=0.0, random_state=7).X
    noisy = make_reaching(noise=0.01, random_state=7).X
    deviation = noisy - clean
    np.testing.assert_allclose(deviation.std(axis=1), 0.01, rtol=1e-6)
    # Smooth: step-to-step changes much smaller than the deviation itself.
    assert np.abs(np.diff(deviation, axis=1)).max() < 0.3 * np.abs(deviation).max()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_demos": 0}, "n_demos"),
        ({"n_demos": 2.5}, "n_demos"),
        ({"n_steps": 10}, "n_steps"),
        ({"noise": -1.0}, "noise"),
        ({"noise": float("nan")}, "noise"),
        ({"noise": "high"}, "noise"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_reaching(**kwargs)
