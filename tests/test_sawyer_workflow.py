"""The Sawyer workflow's silent errors and the inputs labs have (issues 16, 20 and 21).

Each test reproduces a failure of the first version (a wrong reading without a warning, a crash,
a lost file) and checks the behaviour that replaced it.
"""

import tracemalloc
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_sawyer_adapter import (
    _recording,
    _stamps_ns,
    _write_bag,
    _write_hand_csv,
    _write_rostopic_csv,
)

from sklearn_tpgmr import MPGMM, TPGMR
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter, read_recording
from sklearn_tpgmr.adapters._align import dtw_grids
from sklearn_tpgmr.frames import from_pose
from sklearn_tpgmr.metrics import critical_points

PLAIN = "time,x,y,z,qx,qy,qz,qw,hand\n"


@pytest.fixture
def rec():
    return _recording(np.random.default_rng(0))


def _line(t, x, hand=0.0, y=0.0, z=0.2):
    return f"{t},{x},{y},{z},0,1,0,0,{hand}\n"


def _still_then_moving(n=101, wait=0.0, duration=5.0):
    """A plain recording moving 0.5 -> 0.8 m in x, the hand closed in the middle third."""
    t = np.linspace(0.0, duration, n)
    s = t / duration
    x = 0.5 + 0.3 * (10 * s**3 - 15 * s**4 + 6 * s**5)
    hand = ((s > 1 / 3) & (s < 2 / 3)).astype(float)
    rec = np.column_stack([t, x, 0 * t, 0.2 + 0 * t, 0 * t, 1 + 0 * t, 0 * t, 0 * t, hand])
    if wait:
        k = int(round(wait / (t[1] - t[0])))
        idle = np.repeat(rec[:1], k, axis=0)
        idle[:, 0] = np.arange(k) * (t[1] - t[0])
        rec[:, 0] += k * (t[1] - t[0])
        rec = np.vstack([idle, rec])
    return rec


# -- hand logs ------------------------------------------------------------------------------------
def test_hand_log_publishing_only_on_change(tmp_path):
    """'close at 3.5 s, open at 8.5 s': the hand is open before 3.5 s, so the grab is found."""
    t = np.linspace(0.0, 10.0, 201)
    rec = np.column_stack([t, 0.5 + 0.02 * t, 0 * t, 0.2 + 0 * t, 0 * t, 1 + 0 * t, 0 * t, 0 * t])
    endpoint = _write_rostopic_csv(tmp_path / "e.csv", np.column_stack([rec, 0 * t]))
    t0 = _stamps_ns(rec)[0]
    hand = tmp_path / "gripper.csv"
    hand.write_text(f"%time,field.data\n{t0 + 3_500_000_000},1\n{t0 + 8_500_000_000},0\n")
    got = read_recording(endpoint, hand_source=hand)
    np.testing.assert_array_equal(got[:, 8], ((t >= 3.5) & (t < 8.5)).astype(float))
    grab = critical_points(got).position[1]
    assert grab[0] == pytest.approx(0.5 + 0.02 * 3.475, abs=1e-9)  # between 3.45 s and 3.5 s
    # the documented alternatives: the first message's value held back, or a given value
    first = read_recording(endpoint, hand_source=hand, hand_initial="first")[:, 8]
    assert first[0] == 1.0
    given = read_recording(endpoint, hand_source=hand, hand_initial=0.25)[:, 8]
    assert given[0] == 0.25 and given[100] == 1.0


def test_a_hand_that_never_changes_warns(tmp_path):
    t = np.linspace(0.0, 2.0, 41)
    rows = "".join(_line(v, 0.5 + 0.1 * v) for v in t)
    path = tmp_path / "still_hand.csv"
    path.write_text(PLAIN + rows)
    with pytest.warns(UserWarning, match=r"still_hand\.csv: the hand signal never changes"):
        SawyerTrajectoryAdapter(n_steps=10).fit([path])


def test_std_msgs_bool_gripper_csv_and_bag(tmp_path, rec):
    endpoint = _write_rostopic_csv(tmp_path / "e.csv", rec)
    stamps = _stamps_ns(rec)
    change = np.flatnonzero(np.diff(rec[:, 8]) != 0) + 1
    idx = np.concatenate([[0], change])
    lines = [f"{stamps[k]},{'True' if rec[k, 8] else 'False'}" for k in idx]
    hand = tmp_path / "gripper.csv"
    hand.write_text("%time,field.data\n" + "\n".join(lines) + "\n")
    np.testing.assert_array_equal(read_recording(endpoint, hand_source=hand)[:, 8], rec[:, 8])
    pytest.importorskip("rosbags")
    bag = _write_bag(tmp_path / "bool.bag", rec, ros1=True, hand_bool=True)
    np.testing.assert_array_equal(read_recording(bag, hand_topic="/hand")[:, 8], rec[:, 8])


def test_recordings_without_a_gripper(tmp_path, rec):
    endpoint = _write_rostopic_csv(tmp_path / "endpoint.csv", rec)  # no hand column, no log
    adapter = SawyerTrajectoryAdapter(n_steps=30, hand=None)
    states = adapter.fit_transform([endpoint, rec[:, :8]])
    with_hand = SawyerTrajectoryAdapter(n_steps=30).fit_transform([rec])
    assert states.shape == (2, 30, 6)
    np.testing.assert_allclose(states[0], with_hand[0, :, :6], atol=1e-12)
    assert adapter.get_feature_names_out().tolist() == ["x", "y", "z", "rx", "ry", "rz"]
    assert adapter.frames_for(rec[:2, 1:4]).shape == (2, 1, 7, 7)
    assert adapter.inverse_transform(states).shape == (2, 30, 8)
    assert read_recording(endpoint, hand=None).shape == (len(rec), 8)
    with pytest.raises(ValueError, match="hand=None"):
        adapter.critical_points(states)
    with pytest.raises(ValueError, match="missing hand signal.*hand=None"):
        SawyerTrajectoryAdapter().fit([endpoint])


# -- inputs ---------------------------------------------------------------------------------------
def test_dataframes_are_read_by_column_name(tmp_path, rec):
    pd = pytest.importorskip("pandas")
    plain = pd.DataFrame(rec, columns=["time", "x", "y", "z", "qx", "qy", "qz", "qw", "hand"])
    shuffled = plain[["qx", "qw", "hand", "time", "z", "y", "x", "qy", "qz"]]
    rostopic = pd.read_csv(_write_rostopic_csv(tmp_path / "e.csv", rec, hand_column="hand"))
    adapter = SawyerTrajectoryAdapter(n_steps=40)
    expected = adapter.fit_transform([rec])
    states = adapter.transform([plain, shuffled, rostopic])
    for k in range(3):
        np.testing.assert_allclose(states[k], expected[0], atol=1e-9, err_msg=str(k))
    hand = pd.read_csv(_write_hand_csv(tmp_path / "h.csv", rec))
    endpoint = pd.read_csv(_write_rostopic_csv(tmp_path / "n.csv", rec))
    np.testing.assert_allclose(adapter.transform([(endpoint, hand)]), expected, atol=1e-9)
    with pytest.raises(ValueError, match=r"recording 0: missing column\(s\) qw"):
        adapter.transform([plain.drop(columns="qw")])
    bad = plain.astype(object)
    bad.loc[3, "y"] = "1_0"
    with pytest.raises(ValueError, match=r"recording 0: row 3, column 'y': '1_0' is not"):
        adapter.transform([bad])
    with pytest.raises(ValueError, match="wrap it in a list"):
        adapter.transform(plain)


def test_set_output_pandas_is_refused_clearly(rec):
    import sklearn

    adapter = SawyerTrajectoryAdapter(n_steps=20)
    with pytest.raises(ValueError, match="3-D state trajectories"):
        adapter.set_output(transform="pandas")
    assert adapter.set_output(transform="default") is adapter
    with sklearn.config_context(transform_output="pandas"):  # the global setting is no crash
        assert isinstance(adapter.fit_transform([rec]), np.ndarray)


def test_a_single_pair_not_in_a_list_says_how_to_pass_it(tmp_path, rec):
    endpoint = _write_rostopic_csv(tmp_path / "e.csv", rec)
    hand = _write_hand_csv(tmp_path / "h.csv", rec)
    with pytest.raises(ValueError, match=r"single \(endpoint log, hand log\) pair.*\[\("):
        SawyerTrajectoryAdapter().fit((endpoint, hand))
    # two endpoint logs in a tuple are two recordings, as before
    both = _write_rostopic_csv(tmp_path / "both.csv", rec, hand_column="hand")
    assert SawyerTrajectoryAdapter(n_steps=5).fit_transform((both, both)).shape == (2, 5, 7)


def test_arrays_and_series_of_paths(tmp_path, rec):
    pd = pytest.importorskip("pandas")
    a = _write_rostopic_csv(tmp_path / "a.csv", rec, hand_column="hand")
    b = _write_rostopic_csv(tmp_path / "b.csv", rec[::2], hand_column="hand")
    adapter = SawyerTrajectoryAdapter(n_steps=25)
    expected = adapter.fit_transform([a, b])
    np.testing.assert_array_equal(adapter.transform(np.array([str(a), str(b)])), expected)
    series = pd.Series([str(a), str(b)], index=[7, 3])
    np.testing.assert_array_equal(adapter.transform(series), expected)


def test_text_encodings_and_a_byte_order_mark(tmp_path):
    rows = "".join(_line(0.1 * k, 0.5 + 0.01 * k, hand=float(k > 5)) for k in range(12))
    expected = read_recording(_write(tmp_path / "utf8.csv", (PLAIN + rows).encode()))
    for name, data in {
        "bom": b"\xef\xbb\xbf" + (PLAIN + rows).encode(),
        "utf16": (PLAIN + rows).encode("utf-16"),
        "utf16le": (PLAIN + rows).encode("utf-16-le"),
        "latin1": ("time,x,y,z,qx,qy,qz,qw,hand,note\n" + rows.replace("\n", ",é\n")).encode(
            "latin-1"
        ),
    }.items():
        np.testing.assert_array_equal(
            read_recording(_write(tmp_path / f"{name}.csv", data)), expected
        )


def _write(path, data):
    path.write_bytes(data)
    return path


def test_underscores_are_not_digit_separators_in_csvs(tmp_path):
    rows = "".join(_line(0.1 * k, 0.5, hand=float(k > 5)) for k in range(12))
    rows = rows.replace("0.5,", "1_0,", 1)
    with pytest.raises(ValueError, match=r"line 2, column 'x': '1_0' is not a number"):
        read_recording(_write(tmp_path / "u.csv", (PLAIN + rows).encode()))
    times = PLAIN + "1_0,0,0,0,0,0,0,1,0\n" + "20,0,0,0,0,0,0,1,1\n"
    with pytest.raises(ValueError, match=r"line 2, column 'time': '1_0'"):
        read_recording(_write(tmp_path / "t.csv", times.encode()))


def test_vectorised_reader_bounded_memory(tmp_path, rec):
    """A 40,000-row rostopic log (~14 MB): the first version peaked at ~17x the file's size."""
    n = 40_000
    t = np.arange(n) / 100.0
    big = np.column_stack(
        [t, np.tile(rec[:, 1:8], (n // len(rec) + 1, 1))[:n], (t % 10 > 5).astype(float)]
    )
    path = _write_rostopic_csv(tmp_path / "big.csv", big, hand_column="hand")
    size = path.stat().st_size
    tracemalloc.start()
    got = read_recording(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    np.testing.assert_allclose(got[:, 0], t, atol=1e-9)
    np.testing.assert_array_equal(got[:, 1:], big[:, 1:])
    assert peak < 1.5 * size, (peak, size)  # the first version: ~17 times the size


def test_ros2_mcap_and_db3_bags(tmp_path, rec):
    pytest.importorskip("rosbags")
    expected = read_recording(rec)
    for name, mcap in (("sqlite", False), ("mcap", True)):
        bag = _write_bag(tmp_path / name, rec, ros1=False, mcap=mcap)
        files = sorted(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))
        assert files and files[0].suffix == (".mcap" if mcap else ".db3")
        sources = [bag, files[0]]
        if mcap:  # an .mcap file on its own, without its bag folder's metadata.yaml
            sources.append(tmp_path / "lone.mcap")
            sources[-1].write_bytes(files[0].read_bytes())
        for source in sources:
            got = read_recording(source, hand_topic="/hand")
            np.testing.assert_allclose(got, expected, atol=1e-9, err_msg=str(source))


# -- time -----------------------------------------------------------------------------------------
def test_hand_log_on_another_clock_is_an_error(tmp_path, rec):
    endpoint = _write_rostopic_csv(tmp_path / "e.csv", rec)  # epoch nanoseconds
    hand = tmp_path / "h.csv"  # seconds from the start of the recording
    hand.write_text("time,hand\n0.0,0\n2.5,1\n5.0,0\n")
    with pytest.raises(ValueError, match=r"h\.csv.*do not overlap|h\.csv.*same clock"):
        read_recording(endpoint, hand_source=hand)


def test_implausible_time_units_warn_naming_the_column(tmp_path, rec):
    seconds = rec.copy()  # float seconds under %time, read as nanoseconds
    text = _write_rostopic_csv(tmp_path / "s.csv", seconds, hand_column="hand").read_text()
    lines = text.splitlines()
    fixed = [lines[0]] + [
        f"{rec[k, 0]:.9f}" + ln[ln.index(",") :] for k, ln in enumerate(lines[1:])
    ]
    (tmp_path / "s.csv").write_text("\n".join(fixed) + "\n")
    with pytest.warns(UserWarning, match=r"column '%time', read as nanoseconds, gives a duration"):
        read_recording(tmp_path / "s.csv")
    ms = rec.copy()
    ms[:, 0] *= 1000.0  # milliseconds under 'time'
    with pytest.warns(UserWarning, match=r"column 'time', read as seconds, gives a median sample"):
        read_recording(ms)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_recording(rec)  # a plausible log: no warning


# -- idle time and timing -------------------------------------------------------------------------
def test_trimming_a_wait_before_moving():
    moving = _still_then_moving()
    waiting = _still_then_moving(wait=3.0)
    plain = SawyerTrajectoryAdapter(n_steps=50)
    trimmed = SawyerTrajectoryAdapter(n_steps=50, trim=True)
    # untrimmed, the 3 s wait shifts the normalised time of that demo alone: at the same step
    # the two demonstrations are centimetres apart (and the hand closes 10 steps later)
    shifted = plain.fit_transform([moving, waiting])
    assert np.abs(shifted[1, :, 0] - shifted[0, :, 0]).max() > 0.05
    assert np.diff(critical_points(shifted).index[:, 1]) >= 10
    states = trimmed.fit_transform([moving, waiting])
    np.testing.assert_allclose(states[1], states[0], atol=2e-3)
    assert trimmed.durations_[1] == pytest.approx(trimmed.durations_[0], abs=0.2)


def _dtw_reference(a, b):
    """Textbook DTW: the cell-by-cell recursion and backtracking, mean matched j per i."""
    n, m = len(a), len(b)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = np.linalg.norm(a[i - 1] - b[j - 1])
            D[i, j] = c + min(D[i - 1, j - 1], D[i - 1, j], D[i, j - 1])
    i, j, matched = n, m, [[] for _ in range(n)]
    while i > 0 and j > 0:
        matched[i - 1].append(j - 1)
        steps = [D[i - 1, j - 1], D[i - 1, j], D[i, j - 1]]
        k = int(np.argmin(steps))
        i, j = (i - 1, j - 1) if k == 0 else (i - 1, j) if k == 1 else (i, j - 1)
    return np.array([np.mean(v) for v in matched]) / (m - 1), D[n, m]


def test_dtw_matches_the_textbook_recursion():
    rng = np.random.default_rng(3)
    reference = np.cumsum(rng.normal(size=(30, 3)), axis=0)
    sequences = np.cumsum(rng.normal(size=(4, 30, 3)), axis=1)
    grids, cost = dtw_grids(reference, sequences)
    for m in range(4):
        expected_grid, expected_cost = _dtw_reference(reference, sequences[m])
        np.testing.assert_allclose(grids[m], expected_grid, atol=1e-12)
        assert cost[m] == pytest.approx(expected_cost, rel=1e-12)


def test_dtw_alignment_of_demonstrations_with_different_timing():
    early = _still_then_moving(n=201)
    late = early.copy()
    late[:, 0] = 5.0 * (late[:, 0] / 5.0) ** 1.6  # the same path, slow start, fast end
    plain = SawyerTrajectoryAdapter(n_steps=60).fit_transform([early, late])
    aligned_adapter = SawyerTrajectoryAdapter(n_steps=60, align="dtw")
    aligned = aligned_adapter.fit_transform([early, late])
    before = np.abs(plain[1, :, 0] - plain[0, :, 0]).max()
    after = np.abs(aligned[1, :, 0] - aligned[0, :, 0]).max()
    assert after < 0.2 * before, (before, after)
    # the hand follows the positions' alignment: both grab at the same step
    grabs = critical_points(aligned).index[:, 1]
    assert abs(int(grabs[0]) - int(grabs[1])) <= 1
    assert aligned_adapter.alignment_reference_.shape == (60, 3)


# -- frames and units ------------------------------------------------------------------------------
def test_every_frame_builder_honours_position_scale():
    adapter = SawyerTrajectoryAdapter(position_scale=100.0)
    plants = np.array([[0.6, 0.1, 0.0], [0.7, -0.1, 0.05]])
    quats = Rotation.from_euler("z", [[30], [-45]], degrees=True).as_quat()
    F = adapter.frames_from_pose(plants, quats)
    np.testing.assert_allclose(F[:, :3, 7], 100 * plants)
    np.testing.assert_allclose(F[:, :3, :3], Rotation.from_quat(quats).as_matrix(), atol=1e-15)
    np.testing.assert_allclose(adapter.frames_for(plants)[:, 0], adapter.frames_from_pose(plants))


def test_frames_in_other_units_than_the_states_warn():
    rng = np.random.default_rng(0)
    demos = [_still_then_moving() for _ in range(3)]
    for k, d in enumerate(demos):
        d[:, 2] += 0.05 * k
    adapter = SawyerTrajectoryAdapter(n_steps=40, position_scale=100.0)
    states = adapter.fit_transform(demos)  # centimetres
    starts = np.array([d[0, 1:4] for d in demos]) + rng.normal(0, 1e-3, (3, 3))
    metres = from_pose(np.stack([starts, starts + [0.3, 0, 0]], axis=1), n_extra_dims=4)
    with pytest.warns(UserWarning, match=r"frame origins.*100 times"):
        TPGMR(n_components=2).fit(states, metres)
    with pytest.warns(UserWarning, match=r"frame origins.*100 times"):
        MPGMM(n_components=2, random_state=0).fit(states, metres)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        frames = adapter.frames_from_pose(np.stack([starts, starts + [0.3, 0, 0]], axis=1))
        TPGMR(n_components=2).fit(states, frames)


# -- back to the robot ----------------------------------------------------------------------------
def _fitted(**params):
    demos = [_still_then_moving(), _still_then_moving(n=151)]
    adapter = SawyerTrajectoryAdapter(n_steps=50, **params)
    return adapter, adapter.fit_transform(demos)


def test_inverse_transform_clips_or_thresholds_the_hand(tmp_path):
    adapter, states = _fitted()
    states = states.copy()
    states[0, :, 6] = np.linspace(-0.09, 1.14, 50)
    hand = adapter.inverse_transform(states)[0, :, 8]
    np.testing.assert_array_equal(hand, np.clip(np.linspace(-0.09, 1.14, 50), 0.0, 1.0))
    command = adapter.set_params(hand_output="threshold").inverse_transform(
        states, path=tmp_path / "out"
    )[0, :, 8]
    np.testing.assert_array_equal(command, (np.linspace(-0.09, 1.14, 50) > 0.5).astype(float))
    text = (tmp_path / "out" / "demo_000.csv").read_text().splitlines()
    assert {row.split(",")[-1] for row in text[1:]} == {"0", "1"}
    raw = adapter.set_params(hand_output="raw").inverse_transform(states)[0, :, 8]
    assert raw.min() == pytest.approx(-0.09)


def test_replay_csv_precision(tmp_path):
    adapter, states = _fitted()
    adapter.inverse_transform(states[:1], path=tmp_path / "r.csv")
    header, first = (tmp_path / "r.csv").read_text().splitlines()[:2]
    fields = dict(zip(header.split(","), first.split(","), strict=True))
    decimals = {k: len(v.split(".")[1]) for k, v in fields.items()}
    assert decimals == {
        "time": 9,
        "x": 6,
        "y": 6,
        "z": 6,
        "qx": 9,
        "qy": 9,
        "qz": 9,
        "qw": 9,
        "hand": 6,
    }


def test_workspace_check_names_the_step_and_the_excursion():
    adapter, states = _fitted(position_scale=100.0, table_height=0.19)
    low = states[:1].copy()
    low[0, 30:35, 2] = 100 * (0.2 - 0.08)  # 8 cm below the demonstrated height, into the table
    with pytest.warns(UserWarning, match=r"trajectory 0: from step 30, 0\.07 beyond the table"):
        adapter.inverse_transform(low)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        adapter.inverse_transform(states)  # what was demonstrated is inside
    strict = adapter.set_params(workspace="raise", table_height=None)
    with pytest.raises(ValueError, match=r"step 30, 0\.03 beyond the box in z"):
        strict.inverse_transform(low)
    poses = strict.set_params(workspace="ignore").inverse_transform(low)
    with pytest.warns(UserWarning, match="leave the workspace"):
        report = strict.check_workspace(poses[..., 1:4])
    assert report.outside.tolist() == [True] and report.step.tolist() == [30]


def test_replay_starts_from_the_current_pose():
    adapter, states = _fitted(workspace="ignore")
    poses = adapter.inverse_transform(states)
    here = poses[0, 0, 1:8].copy()
    here[:3] += [0.027, -0.01, 0.005]
    here[3:] = (Rotation.from_euler("x", 10, degrees=True) * Rotation.from_quat(here[3:])).as_quat()
    moved = adapter.inverse_transform(states, start=here, blend_steps=10)
    np.testing.assert_allclose(moved[:, 0, 1:4], np.tile(here[:3], (2, 1)), atol=1e-12)
    np.testing.assert_allclose(np.abs(moved[0, 0, 4:8] @ here[3:]), 1.0, atol=1e-12)
    np.testing.assert_allclose(moved[:, 10:], poses[:, 10:], atol=1e-12)
    gap = np.linalg.norm(np.diff(moved[0, :11, 1:4], axis=0), axis=1)
    assert gap.max() < 0.02  # no jump: the 2.9 cm offset spread over ten steps


def test_replay_files_are_never_silently_overwritten(tmp_path):
    demo = tmp_path / "demo.csv"
    demo.write_text(
        PLAIN + "".join(_line(0.1 * k, 0.5 + 0.01 * k, float(k > 5)) for k in range(12))
    )
    adapter = SawyerTrajectoryAdapter(n_steps=12, workspace="ignore")
    states = adapter.fit_transform([demo, demo])
    out = tmp_path / "out"
    adapter.inverse_transform(states, path=out)
    before = (out / "demo_000.csv").read_text()
    with pytest.raises(ValueError, match=r"demo_000\.csv exists; pass overwrite=True"):
        adapter.inverse_transform(states + 1, path=out)
    assert (out / "demo_000.csv").read_text() == before
    adapter.inverse_transform(states + 1, path=out, overwrite=True)
    assert (out / "demo_000.csv").read_text() != before
    with pytest.raises(ValueError, match="more than once"):
        adapter.inverse_transform(states, path=[tmp_path / "a.csv", tmp_path / "a.csv"])
    with pytest.raises(ValueError, match="fitted recordings"):
        adapter.inverse_transform(states[:1], path=demo, overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == ["demo_000.csv", "demo_001.csv"]


def test_composite_score_compares_positions_and_hand_not_radians():
    from sklearn_tpgmr.compose import TransformedTrajectoryRegressor
    from sklearn_tpgmr.datasets import make_horticulture

    study = make_horticulture(n_participants=1, random_state=0)
    adapter = SawyerTrajectoryAdapter(n_steps=60, position_scale=100.0)
    frames = adapter.frames_for(study.targets[0], study.bucket, study.home)
    model = TransformedTrajectoryRegressor(TPGMR(n_components=4), adapter)
    model.fit(study.recordings[0], frames)
    states = model.transform(study.recordings[0])
    predicted = model.predict_states(frames)
    assert model.transformer_.score_features().tolist() == [0, 1, 2, 6]
    keep = [0, 1, 2, 6]  # x, y, z (cm) and the hand; never the rotation vectors (radians)
    expected = -np.sqrt(np.mean(np.sum((states[..., keep] - predicted[..., keep]) ** 2, -1), -1))
    assert model.score(study.recordings[0], frames) == pytest.approx(expected.mean(), rel=1e-12)
    no_hand = SawyerTrajectoryAdapter(hand=None)
    assert no_hand.score_features().tolist() == [0, 1, 2]


def test_trajectory_scorers_say_which_features_they_compare():
    from sklearn_tpgmr.datasets import make_horticulture
    from sklearn_tpgmr.metrics import trajectory_rmse
    from sklearn_tpgmr.model_selection import make_trajectory_scorer, neg_trajectory_rmse_scorer

    study = make_horticulture(n_participants=1, random_state=0)
    adapter = SawyerTrajectoryAdapter(n_steps=40, position_scale=100.0)
    states = adapter.fit_transform(study.recordings[0])
    frames = adapter.frames_for(study.targets[0], study.bucket, study.home)
    model = TPGMR(n_components=3).fit(states, frames)
    scorer = make_trajectory_scorer(trajectory_rmse, features=adapter.score_features())
    assert repr(scorer) == (
        "make_trajectory_scorer(trajectory_rmse, greater_is_better=False, features=[0, 1, 2, 6])"
    )
    keep = [0, 1, 2, 6]
    predicted = model.predict(frames)
    per_demo = np.sqrt(np.mean(np.sum((states[..., keep] - predicted[..., keep]) ** 2, -1), -1))
    assert scorer(model, states, frames) == pytest.approx(-per_demo.mean(), rel=1e-12)
    assert scorer(model, states, frames) != neg_trajectory_rmse_scorer(model, states, frames)
    with pytest.raises(ValueError, match="features must be"):
        make_trajectory_scorer(trajectory_rmse, features=[0.5])


def test_critical_points_of_quaternion_states_equal_those_of_poses_and_rotvec_states():
    from sklearn_tpgmr.datasets import make_horticulture
    from sklearn_tpgmr.manifold import geodesic_angle

    recordings = make_horticulture(n_participants=1, random_state=1).recordings[0]
    quaternion = SawyerTrajectoryAdapter(n_steps=120, state="quaternion")
    states = quaternion.fit_transform(recordings)  # (3, 120, 8)
    a = quaternion.critical_points(states)
    b = quaternion.critical_points(quaternion.inverse_transform(states))
    rotvec = SawyerTrajectoryAdapter(n_steps=120)
    c = rotvec.critical_points(rotvec.fit_transform(recordings))
    assert states.shape[-1] == 8 and np.all(a.found)
    for other in (b, c):
        np.testing.assert_allclose(other.position, a.position, atol=1e-9)
        np.testing.assert_array_equal(other.index, a.index)
        assert geodesic_angle(other.orientation, a.orientation).max() < 1e-7
    # the orientation at the grab lies on the geodesic between the steps around it
    rows = np.arange(3)
    before = Rotation.from_quat(states[rows, a.index[:, 1] - 1, 3:7])
    after = Rotation.from_quat(states[rows, a.index[:, 1], 3:7])
    grab = Rotation.from_quat(a.orientation[:, 1])
    np.testing.assert_allclose(
        (before.inv() * grab).magnitude() + (grab.inv() * after).magnitude(),
        (before.inv() * after).magnitude(),
        atol=1e-9,
    )
