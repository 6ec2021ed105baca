"""Today's outputs on PbDlib's Data02 against those frozen before the EM and predict rewrites.

``tests/data/data02_reference.npz`` was written by ``tests/data/make_data02_reference.py`` with
the code of commit 4b801e1 (see that script). Structural and performance work must leave every
fitted parameter, reproduction, covariance and leave-one-out trajectory within 1e-12 (relative
to each array's scale). MPGMM's outputs are held to twice the spread that merely reordering its
demonstrations gave the old code (stored beside them, ``spread_*``; up to ~3e-8, its ridge
regression amplifies round-off): closer than that, no rewrite of its sums can be. AlphaTPGMR's
searched γ is held to the search's ``xatol``, and what follows from γ is compared at the frozen γ.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "data"))
import make_data02_reference as M  # noqa: E402

from sklearn_tpgmr import AlphaTPGMR  # noqa: E402

TOL = 1e-12


@pytest.fixture(scope="module")
def frozen():
    with np.load(HERE / "data" / "data02_reference.npz") as f:
        return dict(f)


@pytest.fixture(scope="module")
def now(pbdlib_path, frozen):
    gammas = {k: v for k, v in frozen.items() if "gamma" in k}
    searched = M.compute(pbdlib_path)
    # What follows from γ, at the frozen γ; γ itself as searched (see compute's docstring).
    out = M.compute(pbdlib_path, gammas=gammas)
    out.update({k: searched[k] for k in gammas})
    return out


KEYS = sorted(k for k in np.load(HERE / "data" / "data02_reference.npz").files if "spread" not in k)


def test_the_same_outputs_are_computed(now):
    assert sorted(now) == KEYS


@pytest.mark.parametrize("key", KEYS)
def test_output_within_1e_12_of_the_frozen_one(now, frozen, key):
    got, ref = np.asarray(now[key]), frozen[key]
    assert got.shape == ref.shape
    # Relative to the array's scale: covariances and coefficients are not all of order 1.
    scale = max(1.0, float(np.abs(ref).max()))
    tol = max(TOL, 2.0 * float(frozen.get("spread_" + key, 0.0)))
    if "gamma" in key:  # the golden-section search resolves γ to its xatol (1e-4) only
        tol = AlphaTPGMR().xatol
    np.testing.assert_allclose(got, ref, rtol=0, atol=tol * scale)
