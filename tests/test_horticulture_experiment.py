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


def test_command_line_writes_results_and_figure(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from matplotlib.image import imread

    from sklearn_tpgmr.__main__ import main

    assert main(["reproduce", "horticulture", "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "Wilcoxon" in out and "median grab" in out
    assert (tmp_path / "horticulture.json").stat().st_size > 0
    image = imread(tmp_path / "grasp_errors.png")
    assert image.std() > 0.05  # not blank


def test_command_line_reads_a_study_directory(tmp_path, capsys):
    make_horticulture(n_participants=2, random_state=3, directory=tmp_path / "study")
    from sklearn_tpgmr.__main__ import main

    code = main(
        [
            "reproduce",
            "horticulture",
            "--data",
            str(tmp_path / "study"),
            "--out",
            str(tmp_path / "out"),
            "--no-figures",
        ]
    )
    assert code == 0
    assert "2 participants" in capsys.readouterr().out
    assert (
        main(["reproduce", "horticulture", "--data", str(tmp_path / "nowhere"), "--no-figures"])
        == 2
    )
