"""resample_demos: ragged demonstrations to one number of steps."""

import numpy as np
import pytest

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr._validation import check_demos
from sklearn_tpgmr.preprocessing import resample_demos


def test_ragged_to_fixed_length_matches_np_interp():
    rng = np.random.default_rng(0)
    demos = [rng.normal(size=(n, 3)).cumsum(0) for n in (17, 40, 101)]
    X = resample_demos(demos, 50)
    assert X.shape == (3, 50, 3)
    for m, demo in enumerate(demos):
        u = np.linspace(0, 1, len(demo))
        expected = np.column_stack(
            [np.interp(np.linspace(0, 1, 50), u, demo[:, k]) for k in range(3)]
        )
        np.testing.assert_allclose(X[m], expected, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(X[m, [0, -1]], demo[[0, -1]])  # ends kept exactly


def test_time_stamps_are_normalised():
    demo = np.array([[0.0], [1.0], [4.0]])
    # samples at t = 10, 11, 14 s: halfway in time is t = 12, value 2
    X = resample_demos([demo], 3, times=[[10.0, 11.0, 14.0]])
    np.testing.assert_allclose(X[0, :, 0], [0.0, 2.0, 4.0])
    # the same length as n_steps and uniform time: unchanged
    np.testing.assert_array_equal(resample_demos([demo], 3)[0], demo)
    # a 3-D array is accepted as n_demos equal-length demos
    np.testing.assert_array_equal(resample_demos(np.stack([demo, demo]), 3)[1], demo)


def test_validation_message_points_here_and_output_fits():
    rng = np.random.default_rng(1)
    demos = [rng.normal(size=(n, 2)).cumsum(0) for n in (30, 45, 60)]
    with pytest.raises(ValueError, match=r"resample_demos\(demos, n_steps\)"):
        check_demos(demos)
    X = resample_demos(demos, 40)
    frames = np.broadcast_to(np.eye(3), (3, 1, 3, 3))
    assert TPGMR(n_components=2).fit(X, frames).predict(frames).shape == (3, 40, 2)


@pytest.mark.parametrize(
    ("demos", "kwargs", "match"),
    [
        ([], {}, "non-empty sequence"),
        ([np.zeros((3, 2)), np.zeros((4, 3))], {}, r"demos\[1\] has 3 features"),
        ([np.zeros(5)], {}, r"demos\[0\] must have shape \(n_samples, n_features\)"),
        ([np.array([[0.0], [np.nan]])], {}, r"demos\[0\] must be finite.*row 1"),
        ([np.zeros((3, 1))], {"times": [[0.0, 2.0, 1.0]]}, r"times\[0\] must be strictly"),
        ([np.zeros((3, 1))], {"times": [[0.0, 1.0]]}, r"times\[0\] has 2 stamps, but demos\[0\]"),
        ([np.zeros((3, 1))], {"times": []}, "times has 0 entries"),
    ],
)
def test_errors(demos, kwargs, match):
    with pytest.raises(ValueError, match=match):
        resample_demos(demos, 5, **kwargs)


def test_n_steps_checked():
    with pytest.raises(ValueError, match="n_steps"):
        resample_demos([np.zeros((3, 1))], 1)
