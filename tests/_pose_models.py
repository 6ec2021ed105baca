"""The pose estimators the end-to-end pose tests run (not a test module)."""

import pytest

from sklearn_tpgmr import TPGMR, AlphaTPGMR


def pose_models():
    """TP-GMR and αTP-GMR on poses in both fusion orders, as fresh ``pytest.param`` instances
    (αTP-GMR's ``"gmr"`` one with the default ``gamma="auto"``)."""
    return [
        pytest.param(TPGMR(n_components=3, orientation=3), id="tpgmr-product"),
        pytest.param(TPGMR(n_components=3, orientation=3, fusion="gmr"), id="tpgmr-gmr"),
        pytest.param(
            AlphaTPGMR(n_components=3, orientation=3, gamma=-3.0, smoothing_window=5),
            id="alpha-product",
        ),
        pytest.param(
            AlphaTPGMR(n_components=3, orientation=3, fusion="gmr", smoothing_window=5),
            id="alpha-gmr-auto",
        ),
    ]
