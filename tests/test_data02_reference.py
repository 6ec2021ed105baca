"""Today's outputs on PbDlib's Data02 against those frozen before the EM and predict rewrites.

``tests/data/data02_reference.npz`` was written by ``tests/data/make_data02_reference.py`` with
the code of commit 4b801e1 (see that script). Structural and performance work must leave every
fitted parameter, reproduction, covariance and leave-one-out trajectory within 1e-12.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "data"))
import make_data02_reference as M  # noqa: E402

TOL = 1e-12


@pytest.fixture(scope="module")
def now(pbdlib_path):
    return M.compute(pbdlib_path)


@pytest.fixture(scope="module")
def frozen():
    with np.load(HERE / "data" / "data02_reference.npz") as f:
        return dict(f)


def test_the_same_outputs_are_computed(now, frozen):
    assert sorted(now) == sorted(frozen)


@pytest.mark.parametrize("key", sorted(np.load(HERE / "data" / "data02_reference.npz").files))
def test_output_within_1e_12_of_the_frozen_one(now, frozen, key):
    got, ref = np.asarray(now[key]), frozen[key]
    assert got.shape == ref.shape
    # Relative to the array's scale: covariances and coefficients are not all of order 1.
    scale = max(1.0, float(np.abs(ref).max()))
    np.testing.assert_allclose(got, ref, rtol=0, atol=TOL * scale)
