"""The command line: ``python -m sklearn_tpgmr reproduce``."""

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from sklearn_tpgmr.__main__ import TASKS, build_parser, main

DATA02 = Path(__file__).resolve().parents[2] / "shared/data/pbdlib/Data02.mat"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """One ``reproduce --quick --no-figures`` run, its output and folder."""
    out = tmp_path_factory.mktemp("quick")
    with contextlib.redirect_stdout(io.StringIO()) as stdout:
        code = main(["reproduce", "--quick", "--no-figures", "--out", str(out)])
    return code, stdout.getvalue(), out


def test_quick_run_prints_both_tables_beside_the_papers(quick_run):
    code, text, out = quick_run
    assert code == 0
    assert "Table I" in text and "Table II" in text
    for paper_figure in ("0.279 ± 0.146", "0.197 ± 0.112", "19.34 ± 2.59", "0.04 ± 0.00"):
        assert paper_figure in text
    assert "make_reaching" in text
    assert "differ from the paper" in text
    results = json.loads((out / "results.json").read_text())
    assert set(results["table_i"]) == {"pbdlib", "authors"}
    assert not list(out.glob("*.png"))  # --no-figures


def test_without_matplotlib_the_tables_still_print_and_say_how_to_get_figures(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # makes "import matplotlib" fail
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "Table II" in text
    assert "pip install" in text and "[plot]" in text
    assert (tmp_path / "results.json").is_file()
    assert not list(tmp_path.glob("*.png"))


def test_figures_are_written_and_listed(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) == 6
    for name in pngs:
        assert name in text


def test_missing_data_file_is_a_clear_error(tmp_path, capsys):
    assert main(["reproduce", "--data", str(tmp_path / "nope.mat"), "--out", str(tmp_path)]) == 2
    assert "nope.mat" in capsys.readouterr().err


def test_unknown_task_and_command_are_rejected():
    with pytest.raises(SystemExit):
        build_parser().parse_args(["reproduce", "horticulture-typo"])
    with pytest.raises(SystemExit):
        build_parser().parse_args(["fit"])
    assert "reaching" in TASKS
    assert build_parser().parse_args(["reproduce"]).task == "reaching"


def test_module_entry_point_runs():
    done = subprocess.run(
        [sys.executable, "-m", "sklearn_tpgmr", "reproduce", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "--quick" in done.stdout and "--data" in done.stdout


@pytest.mark.skipif(not DATA02.is_file(), reason=f"PbDlib's Data02.mat not found at {DATA02}")
def test_data02_run_reproduces_the_papers_tp_gmr_row(tmp_path, capsys):
    assert main(["reproduce", "--data", str(DATA02), "--no-figures", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    tp_line = next(li for li in text.splitlines() if li.startswith("TP-GMR") and "0.279" in li)
    # The paper's figure, then ours with PbDlib's settings, then ours with the authors' settings.
    assert tp_line.count("0.279 ± 0.146") == 2
    assert "reversed in time" in text
