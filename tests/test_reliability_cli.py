"""The command line and the study writer lose nothing and fail early: earlier outputs are kept
unless --force / overwrite=True, an interrupted run leaves the old outputs whole, and bad inputs
or output folders stop the command before any work with one line naming the problem (rc 2)."""

import json
import re
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

import sklearn_tpgmr.datasets
import sklearn_tpgmr.plotting
from sklearn_tpgmr.__main__ import main
from sklearn_tpgmr.datasets import load_horticulture, make_horticulture, make_reaching


def _write_mat(path, n_demos, d=2, n_steps=40):
    """A PbDlib-layout file (Data01: spatial A and b) with ``n_demos`` demonstrations."""
    t = np.linspace(0.01, 2.0, n_steps)
    rng = np.random.default_rng(0)
    s = np.empty(n_demos, dtype=object)
    for m in range(n_demos):
        frames = [{"A": np.eye(d), "b": rng.normal(size=d)} for _ in range(2)]
        s[m] = {"Data0": np.vstack([t] + [np.cos(t * (k + 1)) + m for k in range(d)]), "p": frames}
    savemat(path, {"s": s})
    return path


@pytest.fixture
def small_data(monkeypatch, tmp_path):
    """``--data`` that loads three short generated demonstrations (a run of a few seconds)."""
    data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    monkeypatch.setattr(sklearn_tpgmr.datasets, "load_pbdlib", lambda path: data)
    path = tmp_path / "small.mat"
    path.write_bytes(b"")
    return str(path)


def _error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("error: "), err
    return err[-1]


def test_an_earlier_run_is_kept_unless_force(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text("earlier")
    assert main(["reproduce", "--quick", "--no-figures", "--out", str(out)]) == 2
    line = _error(capsys)
    assert "results.json" in line and "--force" in line
    assert (out / "results.json").read_text() == "earlier"
    (tmp_path / "hort").mkdir()
    (tmp_path / "hort" / "grasp_errors.png").write_text("earlier")
    assert main(["reproduce", "horticulture", "--out", str(tmp_path / "hort")]) == 2
    assert "grasp_errors.png" in _error(capsys)


def test_force_replaces_and_an_interrupted_run_leaves_the_old_outputs(
    small_data, tmp_path, monkeypatch, capsys
):
    pytest.importorskip("matplotlib")
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text("earlier")
    (out / "demonstrations.png").write_text("earlier")
    (out / "notes.txt").write_text("the user's own file")

    def interrupted(results, out_dir, **kwargs):
        Path(out_dir, "demonstrations.png").write_text("new, half drawn")
        raise KeyboardInterrupt  # Ctrl-C while drawing

    monkeypatch.setattr(sklearn_tpgmr.plotting, "save_reaching_figures", interrupted)
    argv = ["reproduce", "--data", small_data, "--quick", "--out", str(out), "--force"]
    with pytest.raises(KeyboardInterrupt):
        main(argv)
    assert (out / "results.json").read_text() == "earlier"
    assert (out / "demonstrations.png").read_text() == "earlier"
    assert sorted(p.name for p in out.iterdir()) == [
        "demonstrations.png",
        "notes.txt",
        "results.json",
    ]
    capsys.readouterr()
    assert main(argv[:-1] + ["--no-figures", "--force"]) == 0
    assert json.loads((out / "results.json").read_text())["data"]["n_demos"] == 3
    assert f"Results: {out / 'results.json'}" in capsys.readouterr().out
    assert (out / "notes.txt").read_text() == "the user's own file"
    assert not list(out.glob(".incomplete-*"))


@pytest.mark.parametrize("argv_out", ["", "   "])
def test_an_empty_out_is_refused(argv_out, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["reproduce", "--quick", "--out", argv_out]) == 2
    assert "empty path would write into the current folder" in _error(capsys)
    assert not list(tmp_path.iterdir())


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs a folder nobody can write")
def test_an_unwritable_out_is_refused_before_the_run(capsys):
    # /proc exists and is a folder, but not even root can create files there.
    assert main(["reproduce", "--quick", "--out", "/proc"]) == 2
    assert "/proc cannot be used as the output folder" in _error(capsys)


@pytest.mark.parametrize("value, match", [("0", "0 workers"), ("two", "expected an int")])
def test_n_jobs_zero_or_not_a_number_is_an_argument_error(value, match, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["reproduce", "--quick", "--n-jobs", value])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "argument --n-jobs" in err and match in err


@pytest.mark.parametrize(
    "n_demos, d, match",
    [
        (1, 2, "at least 3 demonstrations .* found 1"),
        (2, 2, "at least 3 demonstrations .* found 2"),
        (4, 3, "planar .* found 3-D demonstrations"),
    ],
)
def test_reaching_data_the_experiments_cannot_use_is_refused_on_loading(
    n_demos, d, match, tmp_path, capsys
):
    path = _write_mat(tmp_path / "few.mat", n_demos, d)
    assert main(["reproduce", "--data", str(path), "--out", str(tmp_path / "out")]) == 2
    line = _error(capsys)
    assert str(path) in line
    assert re.search(match, line), line
    assert not (tmp_path / "out" / "results.json").exists()


def test_a_directory_as_reaching_data_is_named(tmp_path, capsys):
    assert main(["reproduce", "--data", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert f"{tmp_path} is a directory; the reaching task reads a PbDlib .mat" in _error(capsys)


def test_make_horticulture_keeps_an_existing_study_unless_overwrite(tmp_path):
    first = make_horticulture(n_participants=1, n_repeats=2, random_state=0, directory=tmp_path)
    manifest = (tmp_path / "study.json").read_text()
    recording = Path(first.files[0][0]).read_text()
    with pytest.raises(FileExistsError, match=r"study\.json exists: .* overwrite=True"):
        make_horticulture(n_participants=1, n_repeats=2, random_state=1, directory=tmp_path)
    assert (tmp_path / "study.json").read_text() == manifest
    assert Path(first.files[0][0]).read_text() == recording
    second = make_horticulture(
        n_participants=1, n_repeats=2, random_state=1, directory=tmp_path, overwrite=True
    )
    assert Path(second.files[0][0]).read_text() != recording
    np.testing.assert_array_equal(load_horticulture(tmp_path).targets, second.targets)


def test_a_manifest_asking_for_300_million_participants_is_refused_at_once(tmp_path, capsys):
    make_horticulture(n_participants=1, n_repeats=2, random_state=0, directory=tmp_path)
    manifest = json.loads((tmp_path / "study.json").read_text())
    manifest["demos"][1]["participant"] = 300_000_000
    (tmp_path / "study.json").write_text(json.dumps(manifest))
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=r"a 300000001 x 2 study, but list only 2"):
            load_horticulture(tmp_path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2**20, peak  # before: 300,000,000 lists and a (3e8, 2, 3) array
    out = tmp_path / "out"
    assert main(["reproduce", "horticulture", "--data", str(tmp_path), "--out", str(out)]) == 2
    assert "study.json: the entries name participants up to 300000000" in _error(capsys)
    manifest["demos"][1]["participant"] = -1
    (tmp_path / "study.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="indices must be >= 0; found -1"):
        load_horticulture(tmp_path)
