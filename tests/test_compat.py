"""The shims for the oldest supported SciPy give what recent SciPy gives."""

import inspect
import warnings

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from sklearn_tpgmr._compat import _interpolated_pvalue, anderson_normal, canonical_quaternions


def test_canonical_quaternions_have_the_first_nonzero_of_w_x_y_z_positive():
    rng = np.random.default_rng(0)
    q = Rotation.random(500, random_state=rng).as_quat()
    # the ties: w = 0 (half turns), then x = 0, then x = y = 0
    ties = np.array([[-0.6, 0.8, 0, 0], [0, -0.6, 0.8, 0], [0, 0, -1.0, 0], [0.6, -0.8, 0, 0]])
    q = np.concatenate([q, ties, -ties])
    rotations = Rotation.from_quat(q)
    got, plain = canonical_quaternions(rotations), rotations.as_quat()
    order = got[:, [3, 0, 1, 2]]
    first = order[np.arange(len(order)), np.argmax(order != 0, axis=1)]
    assert np.all(first > 0)
    assert np.all((got == plain) | (got == -plain))  # the same rotation, sign only
    assert np.any(got != plain)
    try:
        recent = rotations.as_quat(canonical=True)
    except TypeError:  # SciPy < 1.11
        return
    np.testing.assert_array_equal(got, recent)


def test_anderson_pvalue_is_scipys_interpolation():
    x = np.random.default_rng(1).standard_normal(40) ** 3  # heavy tails: a small p-value
    statistic, pvalue = anderson_normal(x)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # SciPy >= 1.17 asks for a method
        table = stats.anderson(x, dist="norm")
    # the fallback, by hand: the table's significance levels (percent) interpolated
    by_hand = np.interp(table.statistic, table.critical_values, table.significance_level / 100)
    assert _interpolated_pvalue(table) == (statistic, pytest.approx(by_hand, abs=0))
    assert 0.01 <= pvalue < 0.05
    if "method" in inspect.signature(stats.anderson).parameters:  # SciPy >= 1.17
        recent = stats.anderson(x, dist="norm", method="interpolate")
        assert (statistic, pvalue) == (recent.statistic, recent.pvalue)
