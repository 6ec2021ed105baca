"""The horticultural sorting experiment on the simulated study (paper section V-C)."""

import numpy as np
import pytest

from sklearn_tpgmr.datasets import make_horticulture
from sklearn_tpgmr.experiments.horticulture import horticulture_text, run_horticulture


@pytest.fixture(scope="module")
def results():
    return run_horticulture(make_horticulture(n_participants=8, random_state=0))


def test_alpha_tpgmr_grabs_closer_than_tpgmr(results):
    assert results["errors"]["TP-GMR"].shape == (8, 100, 3)
    assert results["median"]["αTP-GMR"]["grab"] < results["median"]["TP-GMR"]["grab"]
    w = results["wilcoxon"]
    assert 0.0 <= w["pvalue"] < 0.01 and w["z"] > 0  # TP-GMR's errors are the larger
    assert w["n_pairs"] <= 800


def test_errors_are_finite_or_counted_missing(results):
    for name, errors in results["errors"].items():
        n_missing = sum(results["missing"][name].values())
        assert np.count_nonzero(np.isnan(errors)) == n_missing
        assert np.all(errors[np.isfinite(errors)] >= 0)


def test_text_reports_the_tests_beside_the_paper(results):
    text = horticulture_text(results)
    assert "Wilcoxon" in text and "Anderson" in text and "5.0541" in text
    assert f"{results['median']['αTP-GMR']['grab']:.3f}" in text


def test_two_methods_are_required():
    from sklearn_tpgmr import TPGMR

    with pytest.raises(ValueError, match="two methods"):
        run_horticulture(make_horticulture(n_participants=1, random_state=0), models={"a": TPGMR()})
