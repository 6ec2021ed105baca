"""Loaders fed broken files: truncated, empty, of the wrong type, with huge values.

Every case must fail with an error that names the file and says what is wrong, raised by the
package itself (the last frame of the traceback is in ``sklearn_tpgmr``, not deep inside NumPy,
SciPy, the csv module or rosbags), and the command line must turn it into one line on stderr and
exit code 2.
"""

import json
import shutil
import traceback
from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat

import sklearn_tpgmr
from sklearn_tpgmr import SawyerTrajectoryAdapter
from sklearn_tpgmr.__main__ import main
from sklearn_tpgmr.adapters import read_recording, write_recording
from sklearn_tpgmr.datasets import load_pbdlib, make_horticulture

PACKAGE = str(Path(sklearn_tpgmr.__file__).parent)


def raised_by_the_package(excinfo):
    """The innermost frame of the traceback is in the package, and no library error is chained."""
    last = traceback.extract_tb(excinfo.value.__traceback__)[-1]
    assert last.filename.startswith(PACKAGE), f"raised in {last.filename}:{last.lineno}"
    assert excinfo.value.__suppress_context__ or excinfo.value.__context__ is None


# -- PbDlib .mat files ---------------------------------------------------------------------------
def _frames_struct(d, n_frames=2, A=None):
    A = np.eye(d + 1) if A is None else A
    return np.array([{"A": A, "b": np.zeros(d + 1)} for _ in range(n_frames)], dtype=object)


def _write_mat(path, data0s, A=None):
    """A PbDlib-layout file: struct array ``s`` with ``Data0`` (rows t, x...) and frames ``p``."""
    s = np.empty(len(data0s), dtype=object)
    for m, data0 in enumerate(data0s):
        d = np.shape(data0)[0] - 1 if np.ndim(data0) == 2 else 2
        s[m] = {"Data0": data0, "p": _frames_struct(d, A=A)}
    savemat(path, {"s": s})
    return path


def _data0(n_steps=30, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.01, 2.0, n_steps)
    return np.vstack([t, rng.standard_normal((2, n_steps)).cumsum(axis=1)])


@pytest.fixture
def good_mat(tmp_path):
    path = _write_mat(tmp_path / "good.mat", [_data0(seed=m) for m in range(3)])
    data = load_pbdlib(path)
    assert data.X.shape == (3, 30, 2) and data.frames.shape == (3, 2, 3, 3)
    return path


def _broken_mats(tmp_path, good):
    raw = good.read_bytes()
    huge = [_data0(), _data0(seed=1)]
    huge[1][1, 4] = 1e300
    cases = {
        "truncated": (raw[: len(raw) // 2], "could not be read as a MATLAB .mat file"),
        "truncated header": (raw[:60], "could not be read as a MATLAB .mat file"),
        "empty": (b"", "could not be read as a MATLAB .mat file"),
        "text": (b"time,x,y\n0,1,2\n", "could not be read as a MATLAB .mat file"),
        "png": (b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 8, "could not be read as a MATLAB"),
        "zeros": (bytes(4096), "could not be read as a MATLAB .mat file"),
    }
    files = {
        name: (tmp_path / f"{name.replace(' ', '_')}.mat", m) for name, (_, m) in cases.items()
    }
    for name, (content, _) in cases.items():
        files[name][0].write_bytes(content)
    made = {
        "no s": (
            lambda p: savemat(p, {"demos": np.ones(3)}),
            r"not a PbDlib demonstration file \(no variable 's'; found \['demos'\]\)",
        ),
        "s of numbers": (lambda p: savemat(p, {"s": np.ones(3)}), "lacks 'Data0' or 'p'"),
        "string Data0": (
            lambda p: _write_mat(p, ["not numbers"]),
            r"Data0 of demonstration 0 is not numeric \(found str 'not numbers'\)",
        ),
        "string A": (
            lambda p: savemat(p, {"s": np.array([{"Data0": _data0(), "p": [{"A": "x", "b": 0}]}])}),
            "A of frame 0 is not numeric",
        ),
        "huge value": (lambda p: _write_mat(p, huge), r"too large for float64.*1e\+300"),
        "inf value": (
            lambda p: _write_mat(p, [np.where(_data0() > 1, np.inf, _data0())]),
            "holds NaN or inf values",
        ),
        "singular frame": (
            lambda p: _write_mat(p, [_data0()], A=np.zeros((3, 3))),
            "singular orientation block A",
        ),
        "time row not increasing": (
            lambda p: _write_mat(p, [np.vstack([np.ones(30), _data0()[1:]])]),
            "time row of Data0 must be strictly increasing",
        ),
        "ragged demos": (
            lambda p: _write_mat(p, [_data0(30), _data0(20)]),
            "demonstrations have different numbers of steps",
        ),
    }
    for name, (write, match) in made.items():
        path = tmp_path / f"{name.replace(' ', '_')}.mat"
        write(path)
        files[name] = (path, match)
    return files


MAT_CASES = [
    "truncated",
    "truncated header",
    "empty",
    "text",
    "png",
    "zeros",
    "no s",
    "s of numbers",
    "string Data0",
    "string A",
    "huge value",
    "inf value",
    "singular frame",
    "time row not increasing",
    "ragged demos",
]


@pytest.mark.parametrize("case", MAT_CASES)
def test_load_pbdlib_names_the_file_and_the_problem(case, tmp_path, good_mat):
    path, match = _broken_mats(tmp_path, good_mat)[case]
    with pytest.raises(ValueError, match=match) as excinfo:
        load_pbdlib(path)
    assert str(path) in str(excinfo.value)
    raised_by_the_package(excinfo)


def test_load_pbdlib_missing_file_and_directory(tmp_path):
    for path in (tmp_path / "missing.mat", tmp_path):
        with pytest.raises(FileNotFoundError, match="no such file") as excinfo:
            load_pbdlib(path)
        assert str(path) in str(excinfo.value)


@pytest.mark.parametrize("case", ["truncated", "png", "string Data0", "huge value"])
def test_cli_reaching_turns_a_bad_data_file_into_exit_code_2(case, tmp_path, good_mat, capsys):
    path, match = _broken_mats(tmp_path, good_mat)[case]
    code = main(["reproduce", "--data", str(path), "--out", str(tmp_path / "out"), "--quick"])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err.startswith("error: --data: ") and str(path) in captured.err
    assert "Traceback" not in captured.err and captured.out == ""


def test_cli_rejects_an_output_folder_that_is_a_file(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("a file, not a folder")
    assert main(["reproduce", "--out", str(out), "--quick"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out: ") and str(out) in err


# -- Sawyer CSV files and bags -------------------------------------------------------------------
PLAIN_HEADER = "time,x,y,z,qx,qy,qz,qw,hand\n"


def _plain_rows(n=12):
    return "".join(f"{0.1 * k:.1f},{0.5 + 0.01 * k},0.1,0.2,0,0,0,1,0\n" for k in range(n))


def _broken_csvs(tmp_path):
    good = PLAIN_HEADER + _plain_rows()
    text = {
        "truncated mid-line": (
            good[: len(good) - 9],
            r"line 13 has \d fields, but the header has 9",
        ),
        "truncated mid-number": (
            good[: good.index("\n", len(good) // 2) - 12],
            "fields, but the header has 9",
        ),
        "empty": ("", "the file is empty"),
        "blank lines only": ("\n\n  \n", "the file is empty"),
        "header only": (PLAIN_HEADER, "header but no data rows"),
        "one row": (PLAIN_HEADER + _plain_rows(1), "needs at least 2 samples; found 1"),
        "wrong columns": ("a,b,c\n1,2,3\n", "missing column.*time, x, y, z"),
        "text in a number": (good.replace("0.5,", "abc,", 1), "line 2, column 'x': 'abc'"),
        "huge value": (good.replace("0.1,0.2", "1e300,0.2", 1), r"beyond \+-1e\+100 at line 2"),
        "overflowing value": (good.replace("0.1,0.2", "1e999,0.2", 1), "infinite.*line 2 \\(y\\)"),
        "huge time": (PLAIN_HEADER + "1e300,0,0,0,0,0,0,1,0\n" + _plain_rows(3)[1:], "beyond"),
        "NUL bytes": (good.replace("0.2", "\x00.2", 1), r"line 2, column 'z'"),
        "time going back": (
            PLAIN_HEADER + _plain_rows(3) + "0.1,0,0,0,0,0,0,1,0\n",
            "not strictly increasing: line 5 goes back in time",
        ),
        "zero quaternion": (good.replace("0,0,0,1,0", "0,0,0,0,0", 1), "zero quaternion"),
        "field too long": (PLAIN_HEADER + "1" * 200_000 + ",0,0,0,0,0,0,1,0\n", "not valid CSV"),
    }
    files = {}
    for name, (content, match) in text.items():
        path = tmp_path / f"{name.replace(' ', '_')}.csv"
        path.write_text(content)
        files[name] = (path, match)
    binary = {
        "png": b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4,
        "gzip": b"\x1f\x8b\x08\x00" + bytes(200),
    }
    for name, content in binary.items():
        path = tmp_path / f"{name}.csv"
        path.write_bytes(content)
        files[name] = (path, "not a text CSV file: byte 0x")
    # Latin-1 text is text (issue 20): the reader names the value it cannot read, not "binary".
    path = tmp_path / "latin-1.csv"
    path.write_bytes((PLAIN_HEADER + "0.0,1,2,3,0,0,0,1,é\n").encode("latin-1"))
    files["latin-1"] = (path, "line 2, column 'hand': 'é' is not a number")
    return files


CSV_CASES = [
    "truncated mid-line",
    "truncated mid-number",
    "empty",
    "blank lines only",
    "header only",
    "one row",
    "wrong columns",
    "text in a number",
    "huge value",
    "overflowing value",
    "huge time",
    "NUL bytes",
    "time going back",
    "zero quaternion",
    "field too long",
    "png",
    "latin-1",
    "gzip",
]


@pytest.mark.parametrize("case", CSV_CASES)
def test_sawyer_csv_reader_names_the_file_and_the_problem(case, tmp_path):
    path, match = _broken_csvs(tmp_path)[case]
    with pytest.raises(ValueError, match=match) as excinfo:
        read_recording(path)
    assert str(excinfo.value).startswith(f"{path}: ")
    raised_by_the_package(excinfo)
    # The adapter (and so every pipeline built on it) reports the same error.
    with pytest.raises(ValueError, match=match):
        SawyerTrajectoryAdapter(n_steps=10).fit([path])


def test_sawyer_hand_log_and_missing_paths(tmp_path):
    endpoint = tmp_path / "endpoint.csv"
    endpoint.write_text(
        "time,x,y,z,qx,qy,qz,qw\n" + "".join(r[:-3] + "\n" for r in _plain_rows(5).splitlines(True))
    )
    hand = tmp_path / "hand.bin"
    hand.write_bytes(b"\xff\xfe" + bytes(64))
    with pytest.raises(ValueError, match="not a text CSV file") as excinfo:
        read_recording(endpoint, hand_source=hand)
    assert str(hand) in str(excinfo.value)
    with pytest.raises(FileNotFoundError, match="no such file") as excinfo:
        read_recording(tmp_path / "missing.csv")
    assert "missing.csv" in str(excinfo.value)
    with pytest.raises(ValueError, match="a directory, but not a ROS 2 bag") as excinfo:
        read_recording(tmp_path)
    assert str(tmp_path) in str(excinfo.value)


@pytest.fixture
def good_bag(tmp_path):
    from test_sawyer_adapter import _recording, _write_bag

    rec = _recording(np.random.default_rng(0), n=40)
    path = _write_bag(tmp_path / "good.bag", rec, ros1=True)
    assert read_recording(path, hand_topic="/hand").shape == (40, 9)
    return path


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.5, 0.95])
def test_truncated_bag(fraction, good_bag, tmp_path):
    raw = good_bag.read_bytes()
    path = tmp_path / "truncated.bag"
    path.write_bytes(raw[: int(len(raw) * fraction)])
    with pytest.raises(ValueError, match="could not be read as a ROS bag") as excinfo:
        read_recording(path, hand_topic="/hand")
    assert str(excinfo.value).startswith(f"{path}: ")
    raised_by_the_package(excinfo)


def test_damaged_bags_fail_with_their_name_or_read(good_bag, tmp_path):
    # Bytes overwritten anywhere: the bag either still reads (the damage hit values, which the
    # reader then checks) or fails with an error from the package naming it, never from rosbags.
    raw = good_bag.read_bytes()
    rng = np.random.default_rng(1)
    failures = 0
    for trial in range(40):
        damaged = bytearray(raw)
        start = int(rng.integers(0, len(raw) - 32))
        damaged[start : start + 32] = rng.integers(0, 256, 32, dtype=np.uint8).tobytes()
        path = tmp_path / f"damaged_{trial}.bag"
        path.write_bytes(bytes(damaged))
        try:
            rec = read_recording(path, hand_topic="/hand")
        except ValueError as exc:
            failures += 1
            assert str(exc).startswith(f"{path}: ")
            last = traceback.extract_tb(exc.__traceback__)[-1]
            assert last.filename.startswith(PACKAGE)
        else:
            assert rec.shape[1] == 9 and np.all(np.isfinite(rec))
    assert failures > 0  # the damage did reach the parts rosbags parses


def test_damaged_ros2_bag(good_bag, tmp_path):
    from test_sawyer_adapter import _recording, _write_bag

    folder = _write_bag(tmp_path / "ros2", _recording(np.random.default_rng(0), n=40), ros1=False)
    db = next(folder.glob("*.db3"))
    db.write_bytes(db.read_bytes()[: db.stat().st_size // 3])
    with pytest.raises(ValueError, match="could not be read as a ROS bag") as excinfo:
        read_recording(folder, hand_topic="/hand")
    assert str(folder) in str(excinfo.value)
    shutil.rmtree(folder)


# -- the horticulture study on disk and the command line ----------------------------------------
@pytest.fixture
def study_dir(tmp_path):
    folder = tmp_path / "study"
    make_horticulture(n_participants=2, n_repeats=2, random_state=0, directory=folder)
    return folder


@pytest.mark.parametrize("case", ["truncated mid-line", "png", "huge value", "empty"])
def test_cli_horticulture_names_a_bad_recording_before_any_work(case, study_dir, tmp_path, capsys):
    broken, match = _broken_csvs(tmp_path)[case]
    target = study_dir / "participant_01" / "demo_1.csv"
    shutil.copy(broken, target)
    out = tmp_path / "out"
    code = main(["reproduce", "horticulture", "--data", str(study_dir), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err.startswith(f"error: --data: {target}: ")
    assert "Traceback" not in captured.err
    assert not (out / "horticulture.json").exists()


@pytest.mark.parametrize(
    "manifest, match",
    [
        ("", "not a study manifest"),
        ("{not json", "not a study manifest"),
        ("[1, 2]", "not a study manifest"),
        (
            json.dumps({"tray": [], "bucket": [], "home": [], "demos": [{"file": "x.csv"}]}),
            "'participant'",
        ),
    ],
)
def test_cli_horticulture_bad_manifest(manifest, match, study_dir, tmp_path, capsys):
    (study_dir / "study.json").write_text(manifest)
    code = main(["reproduce", "horticulture", "--data", str(study_dir), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: --data: ") and "study.json" in err and match in err
    assert "Traceback" not in err


def test_a_study_that_reads_runs_past_the_check(study_dir):
    # The up-front check reads every recording as the experiment will; a sound study passes it.
    from sklearn_tpgmr.__main__ import _unreadable_recording
    from sklearn_tpgmr.datasets import load_horticulture

    assert _unreadable_recording(load_horticulture(study_dir).recordings) is None
    rec = read_recording(study_dir / "participant_00" / "demo_0.csv")
    write_recording(study_dir / "copy.csv", rec)
    np.testing.assert_array_equal(read_recording(study_dir / "copy.csv"), rec)
