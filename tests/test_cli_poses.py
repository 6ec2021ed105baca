"""``fit --state quaternion`` and ``predict``: a pick task's full poses, from logs to replays."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr.__main__ import main
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter, read_recording
from sklearn_tpgmr.compose import TransformedTrajectoryRegressor
from sklearn_tpgmr.datasets import make_pick
from sklearn_tpgmr.metrics import critical_points
from sklearn_tpgmr.persistence import load

pytest.importorskip("skops")

N_STEPS = 100
OBJECTS = ("start", "object")


def _object_poses(data):
    """Positions ``(n, 2, 3)`` and quaternions ``(n, 2, 4)`` of make_pick's two frames."""
    frames = data.frames[..., [0, 1, 2, 8]][..., [0, 1, 2], :]  # position rows, [R | b]
    quat = Rotation.from_matrix(frames[..., :3].reshape(-1, 3, 3)).as_quat()
    return frames[..., 3], quat.reshape(frames.shape[:2] + (4,))


def _write_objects(path, names, data, oriented=True):
    positions, quats = _object_poses(data)
    rows = ["recording,object,x,y,z" + (",qx,qy,qz,qw" if oriented else "")]
    for name, p, q in zip(names, positions, quats, strict=True):
        for obj, pj, qj in zip(OBJECTS, p, q, strict=True):
            values = list(pj) + (list(qj) if oriented else [])
            rows.append(f"{name},{obj}," + ",".join(repr(float(v)) for v in values))
    path.write_text("\n".join(rows) + "\n")


def _write_logs(folder, data):
    """Plain CSV recordings (time in seconds, over 4 s) of make_pick's demonstrations."""
    folder.mkdir()
    t = 4.0 * data.times[:, None]
    for k, x in enumerate(data.X):
        table = np.hstack([t, x])
        np.savetxt(folder / f"demo{k}.csv", table, delimiter=",", comments="",
                   header="time,x,y,z,qx,qy,qz,qw,hand", fmt="%.12g")  # fmt: skip


@pytest.fixture(scope="module")
def pick():
    return make_pick(n_demos=8, n_steps=N_STEPS, random_state=0)


@pytest.fixture
def fit_args(tmp_path, pick):
    _write_logs(tmp_path / "logs", pick)
    names = [f"demo{k}" for k in range(len(pick.X))]
    _write_objects(tmp_path / "objects.csv", names, pick)
    model = tmp_path / "pose.skops"
    args = ["fit", str(tmp_path / "logs"), "--objects", str(tmp_path / "objects.csv")]
    args += ["--out", str(model), "--method", "tpgmr", "--n-components", "5", "--units", "m"]
    args += ["--n-steps", str(N_STEPS), "--state", "quaternion"]
    return args, model


@pytest.mark.parametrize(
    "method, fusion, estimator",
    [("tpgmr", "gmr", TPGMR), ("alpha", "product", AlphaTPGMR)],
)
def test_quaternion_state_fits_a_pose_model_and_replays_the_grasp(
    tmp_path, pick, fit_args, capsys, method, fusion, estimator
):
    args, model = fit_args
    args[args.index("tpgmr")] = method
    loo = ["--loo"] if method == "tpgmr" else []
    assert main(args + loo + ["--fusion", fusion]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "orientations as quaternions" in out
    if loo:
        assert "Leave-one-out position RMSE (m)" in out
        assert "Leave-one-out orientation error (°)" in out
    loaded = load(model)
    assert loaded.transformer_.state == "quaternion" and loaded.regressor_.orientation == 3
    assert loaded.frame_names_ == list(OBJECTS) and loaded.frames_oriented_ is True

    # New objects inside (30°) and outside (90°) the demonstrated yaws of 10-40°.
    new = make_pick(yaws=[30.0, 90.0], n_steps=N_STEPS, noise=0.0, random_state=5)
    _write_objects(tmp_path / "new.csv", ["inside", "outside"], new)
    replay = tmp_path / "replay"
    cmd = ["predict", str(model), "--objects", str(tmp_path / "new.csv"), "--out", str(replay)]
    assert main(cmd) == 0, capsys.readouterr().err
    poses = np.stack([read_recording(replay / f"{n}.csv") for n in ("inside", "outside")])
    assert poses.shape == (2, N_STEPS, 9)
    # Replayable: unit quaternions (written to 1e-9), continuous in sign along the path.
    np.testing.assert_allclose(np.linalg.norm(poses[..., 4:8], axis=-1), 1.0, atol=1e-8)
    assert np.all(np.einsum("nti,nti->nt", poses[:, 1:, 4:8], poses[:, :-1, 4:8]) > 0)
    # The gripper's orientation at the grasp: the object's, composed with the demonstrated offset.
    grab = Rotation.from_quat(critical_points(poses).orientation[:, 1])
    error = np.degrees((grab.inv() * Rotation.from_quat(new.grasp_quat)).magnitude())
    assert error.max() < 2.0, error  # measured: 0.15° and 1.63° (TP-GMR), 0.08° and 0.80° (α)
    # The same as the Python API gives: the command line adds nothing of its own.
    adapter = SawyerTrajectoryAdapter(n_steps=N_STEPS, state="quaternion")
    regressor = estimator(n_components=5, fusion=fusion, orientation=3)
    api = TransformedTrajectoryRegressor(regressor, adapter)
    recordings = [read_recording(tmp_path / "logs" / f"demo{k}.csv") for k in range(8)]
    api.fit(recordings, adapter.frames_from_pose(*_object_poses(pick)))
    expected = api.predict(adapter.frames_from_pose(*_object_poses(new)))
    np.testing.assert_allclose(poses[..., 1:4], expected[..., 1:4], atol=2e-6)
    same = np.abs(np.einsum("nti,nti->nt", poses[..., 4:8], expected[..., 4:8]))
    np.testing.assert_allclose(same, 1.0, atol=1e-8)


def test_the_rotation_vector_state_misses_the_grasp_outside_the_demonstrated_yaws(
    tmp_path, pick, fit_args, capsys
):
    # The comparison that motivates --state quaternion: the paper's state on the same task.
    args, model = fit_args
    args[args.index("quaternion")] = "rotvec"
    assert main(args) == 0, capsys.readouterr().err
    new = make_pick(yaws=[90.0], n_steps=N_STEPS, noise=0.0, random_state=5)
    _write_objects(tmp_path / "new.csv", ["outside"], new)
    replay = tmp_path / "replay"
    cmd = ["predict", str(model), "--objects", str(tmp_path / "new.csv"), "--out", str(replay)]
    assert main(cmd + ["--no-preview"]) == 0, capsys.readouterr().err
    poses = read_recording(replay / "outside.csv")[None]
    grab = Rotation.from_quat(critical_points(poses).orientation[:, 1])
    error = np.degrees((grab.inv() * Rotation.from_quat(new.grasp_quat)).magnitude())
    assert error.min() > 10.0, error


@pytest.mark.parametrize(
    "change, message",
    [
        (["--method", "mpgmm"], "--state quaternion needs a pose model: mPGMM is Euclidean only"),
        (["--state", "euler"], "argument --state: invalid choice: 'euler'"),
    ],
)
def test_bad_combinations_are_one_line_and_exit_2(fit_args, change, message, capsys):
    args, model = fit_args
    args = args[:]
    args[args.index(change[0]) + 1] = change[1]
    if message.startswith("argument"):
        with pytest.raises(SystemExit) as info:
            main(args)
        rc = info.value.code
    else:
        rc = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and message in err[0], err
    assert not model.exists()


def test_predict_needs_the_orientations_the_model_was_fitted_on(tmp_path, pick, fit_args, capsys):
    args, model = fit_args
    assert main(args) == 0
    new = make_pick(yaws=[30.0], n_steps=N_STEPS, random_state=5)
    _write_objects(tmp_path / "new.csv", ["p"], new, oriented=False)
    out = tmp_path / "replay"
    capsys.readouterr()
    assert main(["predict", str(model), "--objects", str(tmp_path / "new.csv"), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no qx,qy,qz,qw columns, but the model was fitted on" in err[0], err
    assert not out.exists()


def test_fit_without_object_orientations_says_the_frames_do_not_turn_it(
    tmp_path, pick, fit_args, capsys
):
    args, model = fit_args
    names = [f"demo{k}" for k in range(len(pick.X))]
    _write_objects(tmp_path / "objects.csv", names, pick, oriented=False)
    assert main(args) == 0
    assert "the frames do not turn the orientation" in capsys.readouterr().err
    assert load(model).frames_oriented_ is False


def test_predict_from_the_current_pose_blends_the_orientation_too(tmp_path, fit_args, capsys):
    args, model = fit_args
    assert main(args) == 0
    new = make_pick(yaws=[20.0], n_steps=N_STEPS, random_state=6)
    _write_objects(tmp_path / "new.csv", ["here"], new)
    here = Rotation.from_euler("xz", [170.0, 40.0], degrees=True)
    start = [0.05, 0.4, 0.35, *here.as_quat().tolist()]
    out = tmp_path / "replay"
    cmd = ["predict", str(model), "--objects", str(tmp_path / "new.csv"), "--out", str(out)]
    cmd += ["--start", ",".join(map(repr, start)), "--no-preview"]
    assert main(cmd) == 0, capsys.readouterr().err
    pose = read_recording(out / "here.csv")
    np.testing.assert_allclose(pose[0, 1:4], start[:3], atol=1e-6)
    assert (here.inv() * Rotation.from_quat(pose[0, 4:8])).magnitude() < 1e-7
    np.testing.assert_allclose(np.linalg.norm(pose[:, 4:8], axis=-1), 1.0, atol=1e-8)
