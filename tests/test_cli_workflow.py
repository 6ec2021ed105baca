"""``python -m sklearn_tpgmr fit`` and ``predict``: logs and object poses -> model -> replays."""

import subprocess
import sys

import numpy as np
import pytest

from sklearn_tpgmr.__main__ import main
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter, read_recording
from sklearn_tpgmr.datasets import make_horticulture
from sklearn_tpgmr.persistence import load

pytest.importorskip("skops")


def _write_logs(folder, study):
    """Raw logs as a lab has them: rostopic endpoint CSVs and hand logs published on change."""
    folder.mkdir()
    pose = [f"field.pose.position.{a}" for a in "xyz"]
    pose += [f"field.pose.orientation.{a}" for a in "xyzw"]
    for k, rec in enumerate(study.recordings[0]):
        stamps = 1_700_000_000_000_000_000 + np.round(rec[:, 0] * 1e9).astype(np.int64)
        lines = [",".join(["%time", *pose])]
        lines += [
            f"{s}," + ",".join(repr(float(v)) for v in row[1:8])
            for s, row in zip(stamps, rec, strict=True)
        ]
        (folder / f"demo{k}.csv").write_text("\n".join(lines) + "\n")
        change = np.flatnonzero(np.diff(rec[:, 8]) != 0) + 1  # changes only: close, open
        hand = [f"{stamps[j]},{'True' if rec[j, 8] else 'False'}" for j in change]
        (folder / f"demo{k}.hand.csv").write_text("%time,field.data\n" + "\n".join(hand) + "\n")


def _write_objects(path, names, targets, bucket, home):
    rows = ["recording,object,x,y,z,qx,qy,qz,qw"]
    for name, plant in zip(names, targets, strict=True):
        for obj, p in (("plant", plant), ("bucket", bucket), ("home", home)):
            rows.append(f"{name},{obj}," + ",".join(map(str, p)) + ",0,0,0,1")
    path.write_text("\n".join(rows) + "\n")


@pytest.fixture(scope="module")
def study():
    return make_horticulture(n_participants=1, random_state=0)


@pytest.fixture
def fitted(tmp_path, study):
    logs = tmp_path / "logs"
    _write_logs(logs, study)
    _write_objects(
        tmp_path / "objects.csv",
        ["demo0", "demo1", "demo2"],
        study.targets[0],
        study.bucket,
        study.home,
    )
    model = tmp_path / "model.skops"
    args = [
        "fit",
        str(logs),
        "--objects",
        str(tmp_path / "objects.csv"),
        "--out",
        str(model),
        "--method",
        "tpgmr",
        "--n-components",
        "5",
        "--n-steps",
        "80",
    ]
    return args, model


def test_fit_then_predict_writes_replays_and_a_preview(tmp_path, study, fitted, capsys):
    args, model = fitted
    assert main(args + ["--loo"]) == 0
    out = capsys.readouterr()
    assert "Leave-one-out position RMSE (cm)" in out.out and "[fit] fitting TP-GMR" in out.err
    loaded = load(model)
    assert loaded.frame_names_ == ["plant", "bucket", "home"]
    assert loaded.transformer_.position_scale == 100.0
    # the same model through the Python API: the CLI adds nothing of its own
    adapter = SawyerTrajectoryAdapter(n_steps=80, position_scale=100.0)
    frames = adapter.frames_for(study.targets[0], study.bucket, study.home)
    np.testing.assert_allclose(
        loaded.transformer_.transform(study.recordings[0]),
        adapter.fit_transform(study.recordings[0]),
        atol=1e-9,
    )
    new = tmp_path / "new.csv"
    _write_objects(new, ["plant_a", "plant_b"], study.tray[[44, 45]], study.bucket, study.home)
    replay = tmp_path / "replay"
    assert main(["predict", str(model), "--objects", str(new), "--out", str(replay)]) == 0
    assert sorted(p.name for p in replay.iterdir()) == ["plant_a.csv", "plant_b.csv", "preview.png"]
    poses = read_recording(replay / "plant_a.csv")
    assert set(np.unique(poses[:, 8])) <= {0.0, 1.0}  # the hand as a command
    expected = loaded.predict(adapter.frames_for(study.tray[[44]], study.bucket, study.home))
    np.testing.assert_allclose(poses[:, 1:4], expected[0, :, 1:4], atol=1e-6)
    assert frames.shape == (3, 3, 8, 8)


def test_predict_from_the_current_pose_and_strict_workspace(tmp_path, study, fitted, capsys):
    args, model = fitted
    assert main(args) == 0
    new = tmp_path / "new.csv"
    _write_objects(new, ["far"], [study.tray[0] + [0.0, 0.0, -0.3]], study.bucket, study.home)
    out = tmp_path / "strict"
    capsys.readouterr()
    assert main(["predict", str(model), "--objects", str(new), "--out", str(out), "--strict"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and err[-1].startswith("error: inverse_transform:"), err
    assert "leave the workspace" in err[-1] and "step" in err[-1]
    assert not out.exists() and not list(tmp_path.glob(".strict*"))  # nothing left behind
    here = "0.45,0.2,0.33"
    assert (
        main(
            [
                "predict",
                str(model),
                "--objects",
                str(new),
                "--out",
                str(out),
                "--start",
                here,
                "--no-preview",
            ]
        )
        == 0
    )
    assert "warning: inverse_transform:" in capsys.readouterr().err
    first = read_recording(out / "far.csv")[0, 1:4]
    np.testing.assert_allclose(first, [0.45, 0.2, 0.33], atol=1e-6)


@pytest.mark.parametrize(
    "change, message",
    [
        (["--n-components", "0"], "argument --n-components: must be >= 1"),
        (["--objects", "missing.csv"], "missing.csv: no such file"),
        (["--units", "inch"], "argument --units: invalid choice"),
        (["--gamma", "abc"], "--gamma: 'abc' is not a number"),
    ],
)
def test_fit_bad_input_is_one_line_and_exit_2(tmp_path, fitted, change, message, capsys):
    args, model = fitted
    args = args[:]
    for k in range(0, len(change), 2):
        if change[k] in args:
            args[args.index(change[k]) + 1] = change[k + 1]
        else:
            args += change[k : k + 2]
    if change[0] == "--gamma":
        args[args.index("tpgmr")] = "alpha"
    with pytest.raises(SystemExit) if message.startswith("argument") else _nothing() as info:
        rc = main(args)
    rc = info.value.code if message.startswith("argument") else rc
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and message in err[0], err
    assert not model.exists()


class _nothing:
    value = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_no_model_or_folder_left_when_a_run_fails(tmp_path, fitted, capsys):
    args, model = fitted
    objects = tmp_path / "objects.csv"
    objects.write_text(objects.read_text().replace("demo2,home", "demo2,stool"))
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "'demo0' lacks the pose of stool" in err and "'demo2' lacks the pose of home" in err
    assert not model.exists() and not list(tmp_path.glob(".model*"))
    model.write_text("x")
    assert main(args) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert (
        main(["predict", str(model), "--objects", str(objects), "--out", str(tmp_path / "o")]) == 2
    )
    assert "not a model file" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_help_shows_every_default():
    for command, defaults in {
        "fit": [
            "default: alpha",
            "default: 5",
            "default: auto",
            "default: cm",
            "default: 200",
            "default: rotvec",
        ],
        "predict": ["default: threshold", "default: None"],
    }.items():
        text = subprocess.run(
            [sys.executable, "-m", "sklearn_tpgmr", command, "--help"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for d in defaults:
            assert d in text, (command, d)


def test_horticulture_reports_progress_per_participant():
    from sklearn_tpgmr.experiments.horticulture import run_horticulture

    said = []
    study = make_horticulture(n_participants=2, random_state=0)
    run_horticulture(study, n_steps=40, progress=said.append)
    assert said[0].startswith("fitting TP-GMR, αTP-GMR for 2 participants")
    assert [s.split(":")[0] for s in said[1:]] == ["[1/2] participant 0", "[2/2] participant 1"]


def test_fit_reads_a_folder_of_bags(tmp_path, study, capsys):
    pytest.importorskip("rosbags")
    from test_sawyer_adapter import _write_bag

    logs = tmp_path / "bags"
    logs.mkdir()
    for k, rec in enumerate(study.recordings[0]):
        _write_bag(logs / f"demo{k}.bag", rec, ros1=True)  # ROS 1 bags, hand on /hand
    _write_bag(logs / "demo3", study.recordings[0][0], ros1=False, mcap=True)  # a ROS 2 bag
    names = ["demo0", "demo1", "demo2", "demo3"]
    targets = np.vstack([study.targets[0], study.targets[0][:1]])
    _write_objects(tmp_path / "objects.csv", names, targets, study.bucket, study.home)
    model = tmp_path / "bags.skops"
    args = [
        "fit",
        str(logs),
        "--objects",
        str(tmp_path / "objects.csv"),
        "--out",
        str(model),
        "--method",
        "tpgmr",
        "--n-steps",
        "40",
        "--hand-topic",
        "/hand",
    ]
    assert main(args) == 0, capsys.readouterr().err
    assert "4 recordings" in capsys.readouterr().err
    fitted = load(model)
    assert fitted.transformer_.durations_.shape == (4,)


def test_object_pose_csv_problems_name_the_line(tmp_path):
    from sklearn_tpgmr._workflow import UsageError, read_object_poses

    path = tmp_path / "o.csv"
    for text, message in {
        "recording,object,x,y\nd,p,1,2\n": "needs the columns recording,object,x,y,z",
        "recording,object,x,y,z\nd,p,1,2\n": r"line 2, column 'z': the value is missing",
        "recording,object,x,y,z\nd,p,1,2,abc\n": r"line 2, column 'z': 'abc' is not a number",
        "recording,object,x,y,z\nd,p,1,2,3\nd,p,1,2,3\n": "line 3: object 'p' of 'd' given twice",
        "recording,object,x,y,z,qx,qy,qz,qw\nd,p,1,2,3,0,0,0,0\n": "line 2: the quaternion is zero",
    }.items():
        path.write_text(text)
        with pytest.raises(UsageError, match=message):
            read_object_poses(path)
    path.write_text("\ufeffrecording,object,x,y,z\nd,p,1,2,3\n")  # a byte-order mark
    poses, objects = read_object_poses(path)
    assert objects == ["p"] and poses["d"]["p"][0].tolist() == [1.0, 2.0, 3.0]
