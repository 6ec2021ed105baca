"""What the oldest supported NumPy and SciPy lack, written once (the floors in pyproject.toml).

``.ci/run`` runs the test suite at those floors; each helper gives the same numbers on every
supported version.
"""

import numpy as np
from scipy import stats


def canonical_quaternions(rotation):
    """Quaternions ``(x, y, z, w)`` of a :class:`~scipy.spatial.transform.Rotation`, ``w >= 0``.

    SciPy's ``as_quat(canonical=True)`` (SciPy >= 1.11): of ``q`` and ``-q``, the one whose first
    non-zero component in the order ``w, x, y, z`` is positive.
    """
    q = rotation.as_quat()
    order = q[..., [3, 0, 1, 2]]
    first = np.take_along_axis(order, np.argmax(order != 0, axis=-1)[..., None], axis=-1)
    return np.where(first < 0, -q, q)


def anderson_normal(x):
    """Anderson-Darling test of normality: ``(statistic, p-value)``.

    The p-value is interpolated in the table of critical values, as SciPy >= 1.17 does with
    ``method="interpolate"``; older SciPy gives the table, and the interpolation is done here.
    """
    try:
        result = stats.anderson(x, dist="norm", method="interpolate")
    except TypeError:  # SciPy < 1.17: no method argument
        return _interpolated_pvalue(stats.anderson(x, dist="norm"))
    return float(result.statistic), float(result.pvalue)


def _interpolated_pvalue(result):
    """``(statistic, p-value)`` from an ``AndersonResult``'s table (significance in percent)."""
    p = np.interp(result.statistic, result.critical_values, result.significance_level / 100)
    return float(result.statistic), float(p)
