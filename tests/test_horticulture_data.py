"""make_horticulture: the simulated Sawyer study's layout, task structure and novice behaviour."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sklearn_tpgmr import SawyerTrajectoryAdapter
from sklearn_tpgmr.datasets import load_horticulture, make_horticulture


@pytest.fixture(scope="module")
def study():
    return make_horticulture(random_state=0)


def test_shapes_and_layout(study):
    assert len(study.recordings) == 36 and all(len(p) == 3 for p in study.recordings)
    assert study.targets.shape == (36, 3, 3) and study.target_index.shape == (36, 3)
    assert study.tray.shape == (100, 3) and study.bucket.shape == (3,) and study.home.shape == (3,)
    np.testing.assert_array_equal(study.targets, study.tray[study.target_index])
    assert study.columns == ("time", "x", "y", "z", "qx", "qy", "qz", "qw", "hand")
    pitch = np.diff(study.tray.reshape(10, 10, 3), axis=1)[..., 1]
    np.testing.assert_allclose(pitch, 0.045)
    assert set(study.style) <= {"clustered", "two-groups", "spread"}
    assert len(set(study.style)) == 3
    assert study.files is None and "36 participants" in study.DESCR
    lengths = [len(r) for p in study.recordings for r in p]
    assert len(set(lengths)) > 80 and np.ptp(lengths) > 500  # uneven speed


def test_deterministic_given_random_state():
    a = make_horticulture(n_participants=3, random_state=5)
    b = make_horticulture(n_participants=3, random_state=5)
    for pa, pb in zip(a.recordings, b.recordings, strict=True):
        for ra, rb in zip(pa, pb, strict=True):
            np.testing.assert_array_equal(ra, rb)
    c = make_horticulture(n_participants=3, random_state=6)
    assert not np.array_equal(a.target_index, c.target_index)


def test_recordings_are_valid_sawyer_logs(study):
    for rec in (r for p in study.recordings for r in p):
        assert rec.shape[1] == 9 and 400 < len(rec) < 4000
        assert rec[0, 0] == 0 and np.all(np.diff(rec[:, 0]) > 0)
        dt = np.diff(rec[:, 0])
        assert 0.005 < dt.min() and dt.max() < 0.015  # 100 Hz, jittered
        np.testing.assert_allclose(np.linalg.norm(rec[:, 4:8], axis=1), 1.0, atol=1e-12)
        assert np.all(rec[:, 7] >= 0)  # w >= 0 as a controller reports it
        assert set(np.unique(rec[:, 8])) == {0.0, 1.0}
    flips = [
        np.count_nonzero(np.sum(r[1:, 4:8] * r[:-1, 4:8], axis=1) < 0)
        for p in study.recordings
        for r in p
    ]
    assert np.mean(np.array(flips) > 0) > 0.5  # pointing down: the sign flips in most logs


def test_task_structure(study):
    adapter = SawyerTrajectoryAdapter(n_steps=200)
    for i in (0, 7, 20):
        recs = study.recordings[i]
        for rec, plant in zip(recs, study.targets[i], strict=True):
            h = rec[:, 8]
            # open, closed once, open again: exactly one grab and one place
            assert h[0] == 0 and h[-1] == 0 and np.count_nonzero(np.diff(h) != 0) == 2
            start = rec[0, 1:4]
            assert np.linalg.norm(start - study.home) < 0.01
            grab = rec[np.argmax(h > 0.5), 1:4]
            assert np.linalg.norm(grab[:2] - plant[:2]) < 0.03  # at the plant, from above
            assert 0.0 < grab[2] - plant[2] < 0.06
            place = rec[np.flatnonzero(h > 0.5)[-1] + 1, 1:4]
            assert np.linalg.norm(place[:2] - study.bucket[:2]) < 0.15
            assert place[2] > study.bucket[2]
            # higher than the grasp in between (approach from above, lift)
            k = np.argmax(h > 0.5)
            assert rec[: k // 2, 3].max() > grab[2] + 0.04
            # gripper pointing down throughout (tool z axis within 30 degrees of -z), exactly
            # the home orientation at the start (up to sensor noise)
            z_axis = Rotation.from_quat(rec[:, 4:8]).apply([0, 0, 1])
            assert np.all(z_axis[:, 2] < -np.cos(np.radians(30)))
            home = Rotation.from_quat(study.home_orientation)
            assert (Rotation.from_quat(rec[0, 4:8]) * home.inv()).magnitude() < np.radians(1)
        points = adapter.critical_points(adapter.fit_transform(recs))
        assert np.all(points.found)


def test_novice_coverage_clustered_sets_are_poor(study):
    idx = study.target_index
    rows, cols = idx // 10, idx % 10
    for i, style in enumerate(study.style):
        assert len(set(idx[i])) == 3  # three different plants
        span = max(np.ptp(rows[i]), np.ptp(cols[i]))
        if style == "clustered":
            assert span <= 2
        if style == "two-groups":
            assert span >= 5
    # across participants the demonstrated plants vary a lot: some sets cover little
    spans = np.maximum(np.ptp(rows, axis=1), np.ptp(cols, axis=1))
    assert spans.min() <= 2 and spans.max() >= 6


def test_participants_differ_in_style(study):
    # grasp offsets relative to the plant are personal: consistent within, different between
    offsets = []
    for recs, plants in zip(study.recordings, study.targets, strict=True):
        offsets.append(
            [
                rec[np.argmax(rec[:, 8] > 0.5), 1:3] - p[:2]
                for rec, p in zip(recs, plants, strict=True)
            ]
        )
    offsets = np.array(offsets)  # (36, 3, 2)
    within = offsets.std(axis=1).mean()
    between = offsets.mean(axis=1).std(axis=0).mean()
    assert between > within


def test_write_and_load_directory(tmp_path):
    study = make_horticulture(n_participants=2, n_repeats=2, random_state=3, directory=tmp_path)
    assert (tmp_path / "study.json").is_file()
    manifest = json.loads((tmp_path / "study.json").read_text())
    assert (
        len(manifest["demos"]) == 4 and manifest["demos"][0]["file"] == "participant_00/demo_0.csv"
    )
    assert study.files[1][1] == tmp_path / "participant_01" / "demo_1.csv"
    loaded = load_horticulture(tmp_path)
    np.testing.assert_array_equal(loaded.targets, study.targets)
    np.testing.assert_array_equal(loaded.target_index, study.target_index)
    np.testing.assert_array_equal(loaded.tray, study.tray)
    assert loaded.style == study.style
    adapter = SawyerTrajectoryAdapter(n_steps=80)
    from_files = adapter.fit_transform(loaded.recordings[1])
    in_memory = adapter.fit_transform(study.recordings[1])
    np.testing.assert_array_equal(from_files, in_memory)  # 17 significant digits: exact


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="study.json"):
        load_horticulture(tmp_path)
    (tmp_path / "study.json").write_text("{}")
    with pytest.raises(ValueError, match="not a study manifest"):
        load_horticulture(tmp_path)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_participants": 0}, "n_participants"),
        ({"n_repeats": 10}, "at most 9"),
        ({"rate": 1.0}, "rate"),
        ({"sensor_noise": -1.0}, "sensor_noise"),
        ({"orientation_noise": float("nan")}, "orientation_noise"),
    ],
)
def test_parameter_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_horticulture(**kwargs)


def test_noise_free_option():
    def still_spread(**noise):
        """Largest spread of the positions over the six samples around the grasp."""
        rec = make_horticulture(n_participants=1, random_state=2, **noise).recordings[0][0]
        k = np.argmax(rec[:, 8] > 0.5)
        return np.ptp(rec[k - 3 : k + 3, 1:4], axis=0).max()

    quiet = still_spread(sensor_noise=0.0, orientation_noise=0.0)
    assert quiet < 2e-4  # holding still at the grasp: only the slow approach is left
    assert still_spread() > 5 * quiet  # the default sensor noise (0.5 mm) is what it removes


def test_load_horticulture_names_a_malformed_manifest(tmp_path):
    make_horticulture(n_participants=1, random_state=0, directory=tmp_path)
    manifest = json.loads((tmp_path / "study.json").read_text())
    del manifest["demos"][0]["target"]
    (tmp_path / "study.json").write_text(json.dumps(manifest))
    with pytest.raises(
        ValueError,
        match="study.json: a demonstration entry lacks the key 'target'",
    ):
        load_horticulture(tmp_path)
