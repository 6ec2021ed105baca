"""SawyerTrajectoryAdapter: reading Sawyer logs, resampling, rotation vectors, errors."""

import pickle

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp
from sklearn.base import clone

from sklearn_tpgmr import SawyerTrajectoryAdapter
from sklearn_tpgmr.adapters.recordings import (
    ENDPOINT_STATE_DEFINITION,
    ENDPOINT_STATE_TYPE,
    ENDPOINT_TOPIC,
    read_recording,
    write_recording,
)
from sklearn_tpgmr.adapters.rotations import continuous_rotvec, quaternions_from_rotvec
from sklearn_tpgmr.frames import split
from sklearn_tpgmr.metrics import critical_points

T0_NS = 1_700_000_000_123_456_789  # a realistic ROS time stamp (ns)


def _same_rotation(q1, q2):
    """Largest distance between two quaternion arrays, up to each row's sign."""
    q1, q2 = np.asarray(q1), np.asarray(q2)
    return np.max(np.minimum(np.abs(q1 - q2).max(-1), np.abs(q1 + q2).max(-1)))


def _recording(rng, n=173, flip_every_other=True, through_pi=True, duration=7.3):
    """A recording ``(n, 9)``: uneven times, a rotation through π, quaternion signs flipping."""
    dt = rng.uniform(0.5, 1.5, n - 1)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    t = np.round(t * (duration / t[-1]) * 1e9) / 1e9  # whole nanoseconds, as ROS stamps
    s = t / t[-1]
    pos = np.column_stack([0.5 + 0.2 * s, 0.1 * np.sin(3 * s), 0.3 - 0.2 * s**2])
    axis = np.array([0.2, 1.0, 0.1])
    axis /= np.linalg.norm(axis)
    angle = (0.6 + 0.8 * s) * np.pi if through_pi else 0.5 + 0.3 * s  # 0.6π .. 1.4π
    wobble = 0.05 * np.column_stack([np.sin(5 * s), np.cos(4 * s), np.sin(7 * s)])
    rot = Rotation.from_rotvec(wobble) * Rotation.from_rotvec(angle[:, None] * axis)
    quat = rot.as_quat()
    if flip_every_other:
        quat[1::2] *= -1
    hand = ((s > 0.35) & (s < 0.8)).astype(float)
    return np.column_stack([t, pos, quat, hand])


def _slerp_reference(rec, n_steps):
    """Independent resampling: np.interp for positions and hand, scipy Slerp for orientations."""
    u = (rec[:, 0] - rec[0, 0]) / (rec[-1, 0] - rec[0, 0])
    grid = np.linspace(0, 1, n_steps)
    pos = np.column_stack([np.interp(grid, u, rec[:, k]) for k in (1, 2, 3)])
    quat = Slerp(u, Rotation.from_quat(rec[:, 4:8]))(grid).as_quat()
    hand = np.interp(grid, u, rec[:, 8])
    return pos, quat, hand


# -- writers of real-format logs (what the robot and ROS tools produce) ---------------------------
_ROSTOPIC_HEADER = (
    ["%time", "field.header.seq", "field.header.stamp", "field.header.frame_id"]
    + [f"field.pose.position.{a}" for a in "xyz"]
    + [f"field.pose.orientation.{a}" for a in "xyzw"]
    + [f"field.twist.{k}.{a}" for k in ("linear", "angular") for a in "xyz"]
    + [f"field.wrench.{k}.{a}" for k in ("force", "torque") for a in "xyz"]
    + ["field.valid"]
)


def _stamps_ns(rec):
    return T0_NS + np.round(rec[:, 0] * 1e9).astype(np.int64)


def _write_rostopic_csv(path, rec, valid=None, hand_column=None):
    """A ``rostopic echo -p /robot/limb/right/endpoint_state`` CSV of the recording."""
    stamps = _stamps_ns(rec)
    valid = np.ones(len(rec), bool) if valid is None else valid
    header = _ROSTOPIC_HEADER + ([hand_column] if hand_column else [])
    lines = [",".join(header)]
    for k, row in enumerate(rec):
        fields = [str(stamps[k]), str(k), str(stamps[k] - 3000), "base"]
        fields += [repr(float(v)) for v in row[1:8]]
        fields += ["0.0"] * 12
        fields += ["True" if valid[k] else "False"]
        if hand_column:
            fields += [repr(float(row[8]))]
        lines.append(",".join(fields))
    path.write_text("\n".join(lines) + "\n")
    return path


def _hand_events(rec):
    """The hand signal as a command topic: one message at the start and at every change."""
    change = np.flatnonzero(np.diff(rec[:, 8]) != 0) + 1
    idx = np.concatenate([[0], change])
    return _stamps_ns(rec)[idx], rec[idx, 8]


def _write_hand_csv(path, rec):
    """``rostopic echo -p /hand`` of a std_msgs/Float64 command topic."""
    stamps, values = _hand_events(rec)
    lines = ["%time,field.data"] + [
        f"{s},{repr(float(v))}" for s, v in zip(stamps, values, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def _write_bag(path, rec, *, ros1, valid=None, hand_topic="/hand", mcap=False, hand_bool=False):
    """A ROS 1 bag or ROS 2 bag (directory; sqlite3 or mcap storage) of EndpointState messages
    and a Float64 (or Bool) hand topic."""
    pytest.importorskip("rosbags")
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(ENDPOINT_STATE_DEFINITION, ENDPOINT_STATE_TYPE))
    ty = store.types
    Time, Vec = ty["builtin_interfaces/msg/Time"], ty["geometry_msgs/msg/Vector3"]
    zero = Vec(x=0.0, y=0.0, z=0.0)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    stamps = _stamps_ns(rec)
    valid = np.ones(len(rec), bool) if valid is None else valid
    if ros1:
        writer = Writer1(path)
    else:
        from rosbags.rosbag2 import StoragePlugin

        plugin = StoragePlugin.MCAP if mcap else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
    hand_type = "std_msgs/msg/Bool" if hand_bool else "std_msgs/msg/Float64"
    with writer:
        conn = writer.add_connection(ENDPOINT_TOPIC, ENDPOINT_STATE_TYPE, typestore=store)
        hconn = writer.add_connection(hand_topic, hand_type, typestore=store)
        for s, v in zip(*_hand_events(rec), strict=True):
            value = bool(v) if hand_bool else float(v)
            writer.write(hconn, int(s), serialize(ty[hand_type](data=value), hand_type))
        for k, row in enumerate(rec):
            stamp = Time(sec=int(stamps[k] // 10**9), nanosec=int(stamps[k] % 10**9))
            header = (
                ty["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="base")
                if ros1
                else ty["std_msgs/msg/Header"](stamp=stamp, frame_id="base")
            )
            msg = ty[ENDPOINT_STATE_TYPE](
                header=header,
                pose=ty["geometry_msgs/msg/Pose"](
                    position=ty["geometry_msgs/msg/Point"](x=row[1], y=row[2], z=row[3]),
                    orientation=ty["geometry_msgs/msg/Quaternion"](
                        x=row[4], y=row[5], z=row[6], w=row[7]
                    ),
                ),
                twist=ty["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                wrench=ty["geometry_msgs/msg/Wrench"](force=zero, torque=zero),
                valid=bool(valid[k]),
            )
            writer.write(conn, int(stamps[k]), serialize(msg, ENDPOINT_STATE_TYPE))
    return path


@pytest.fixture
def rec():
    return _recording(np.random.default_rng(0))


# -- round trips ---------------------------------------------------------------------------------
@pytest.mark.parametrize("flip", [True, False])
@pytest.mark.parametrize("through_pi", [True, False])
def test_round_trip_positions_exact_orientations_to_1e9(flip, through_pi):
    rng = np.random.default_rng(1)
    recs = [_recording(rng, n=n, flip_every_other=flip, through_pi=through_pi) for n in (150, 211)]
    if flip:
        assert np.all(np.sum(recs[0][1:, 4:8] * recs[0][:-1, 4:8], axis=1) < 0)
    adapter = SawyerTrajectoryAdapter(n_steps=120)
    states = adapter.fit_transform(recs)
    assert states.shape == (2, 120, 7)
    poses = adapter.inverse_transform(states)
    resampled = adapter.resample(recs)
    assert poses.shape == resampled.shape == (2, 120, 9)
    np.testing.assert_array_equal(poses[..., 1:4], resampled[..., 1:4])  # exact
    np.testing.assert_array_equal(poses[..., 8], resampled[..., 8])
    for m, r in enumerate(recs):
        pos, quat, hand = _slerp_reference(r, 120)
        np.testing.assert_allclose(resampled[m, :, 1:4], pos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(resampled[m, :, 8], hand, rtol=0, atol=1e-12)
        assert _same_rotation(poses[m, :, 4:8], quat) < 1e-9
        assert _same_rotation(resampled[m, :, 4:8], quat) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(poses[..., 4:8], axis=-1), 1.0, atol=1e-12)
    # the first and last samples of every recording survive exactly
    for m, r in enumerate(recs):
        np.testing.assert_array_equal(poses[m, [0, -1], 1:4], r[[0, -1], 1:4])


def test_rotation_vectors_continuous_through_pi(rec):
    adapter = SawyerTrajectoryAdapter(n_steps=200)
    states = adapter.fit_transform([rec])
    rv = states[0, :, 3:6]
    steps = np.linalg.norm(np.diff(rv, axis=0), axis=1)
    assert steps.max() < 0.05  # no jump of ~2π at the wrap, none at the sign flips
    angle = np.linalg.norm(rv, axis=1)
    assert angle.min() < 0.7 * np.pi and angle.max() > 1.3 * np.pi  # really went through π


def test_states_round_trip_through_poses(rec):
    adapter = SawyerTrajectoryAdapter(n_steps=90).fit([rec])
    states = adapter.transform([rec])
    poses = adapter.inverse_transform(states)
    # the poses, as a recording, read back to the same states
    again = adapter.transform(list(poses))
    np.testing.assert_allclose(again, states, rtol=0, atol=1e-9)
    # quaternions come out sign-continuous, first with w >= 0
    assert np.all(np.sum(poses[0, 1:, 4:8] * poses[0, :-1, 4:8], axis=1) > 0)
    assert poses[0, 0, 7] >= 0


def test_inverse_transform_times_and_scale(rec):
    adapter = SawyerTrajectoryAdapter(n_steps=50, position_scale=100.0)
    states = adapter.fit_transform([rec, rec[:100]])
    np.testing.assert_allclose(states[0, 0, :3], 100 * rec[0, 1:4], rtol=1e-14)
    np.testing.assert_allclose(adapter.durations_, [rec[-1, 0], rec[99, 0]])
    assert adapter.duration_ == pytest.approx(np.median(adapter.durations_))
    poses = adapter.inverse_transform(states)
    np.testing.assert_allclose(poses[0, :, 0], np.linspace(0, adapter.duration_, 50))
    np.testing.assert_allclose(poses[0, 0, 1:4], rec[0, 1:4], rtol=1e-14)
    fixed = SawyerTrajectoryAdapter(n_steps=50, duration=4.0, workspace="ignore").fit([rec])
    assert fixed.inverse_transform(states[0])[-1, 0] == 4.0  # a single trajectory works too


def test_continuous_rotvec_is_the_nearest_equivalent():
    """Against a plain sequential reference: each step the equivalent nearest the previous."""
    rng = np.random.default_rng(3)
    s = np.linspace(0, 1, 400)
    axis = np.column_stack([np.sin(2 * s), np.ones_like(s), 0.3 * np.cos(3 * s)])
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = -0.5 + 3.3 * np.pi * s  # through 0, π, 2π and 3π
    q = Rotation.from_rotvec(angle[:, None] * axis).as_quat()
    q *= rng.choice([-1.0, 1.0], size=(len(q), 1))  # random signs
    got = continuous_rotvec(q)

    expected = [Rotation.from_quat(q[0]).as_rotvec()]
    for qn in q[1:]:
        r = Rotation.from_quat(qn).as_rotvec()
        theta = np.linalg.norm(r)
        u = r / theta
        cands = [(theta + 2 * np.pi * k) * u for k in range(-3, 4)]
        expected.append(min(cands, key=lambda c: np.linalg.norm(c - expected[-1])))
    np.testing.assert_allclose(got, np.array(expected), atol=1e-9)
    np.testing.assert_allclose(got, angle[:, None] * axis, atol=1e-9)  # the true path
    # and back to the same rotations
    assert _same_rotation(quaternions_from_rotvec(got), q) < 1e-12


def test_reference_puts_every_demo_on_the_same_side_of_the_wrap():
    down = Rotation.from_quat([0.0, 1.0, 0.0, 0.0])  # pointing down: angle π
    # π ± 0.05 about y: scipy's rotation vectors (angle <= π) lie on opposite sides of the wrap
    tilts = [Rotation.from_rotvec([0.0, 0.05, 0.0]), Rotation.from_rotvec([0.0, -0.05, 0.0])]
    canonical = np.array([(tl * down).as_rotvec() for tl in tilts])
    assert np.linalg.norm(canonical[0] - canonical[1]) > 5
    t = np.linspace(0, 1, 20)
    recs = []
    for tl in tilts:
        q = np.tile((tl * down).as_quat(), (20, 1))
        recs.append(np.column_stack([t, np.zeros((20, 3)), q, np.zeros(20)]))
    states = SawyerTrajectoryAdapter(n_steps=10).fit_transform(recs)
    assert np.linalg.norm(states[0, 0, 3:6] - states[1, 0, 3:6]) < 0.2
    apart = SawyerTrajectoryAdapter(n_steps=10, orientation_reference=None).fit_transform(recs)
    assert np.linalg.norm(apart[0, 0, 3:6] - apart[1, 0, 3:6]) > 5
    given = SawyerTrajectoryAdapter(n_steps=10, orientation_reference=down.as_quat())
    assert np.linalg.norm(np.diff(given.fit_transform(recs)[:, 0, 3:6], axis=0)) < 0.2


# -- real-format logs ----------------------------------------------------------------------------
@pytest.fixture
def logged(rec):
    """The recording as the robot logs it: three rows flagged invalid and holding junk."""
    valid = np.ones(len(rec), bool)
    valid[[5, 6, 40]] = False
    corrupted = rec.copy()
    corrupted[~valid, 1:8] = [9.0, 9.0, 9.0, 0.0, 0.0, 0.0, 1.0]
    return corrupted, valid, rec[valid]


def test_rostopic_csvs_read_to_the_states_of_the_valid_rows(tmp_path, rec, logged):
    corrupted, valid, kept = logged
    adapter = SawyerTrajectoryAdapter(n_steps=150)
    expected = adapter.fit_transform([kept])
    endpoint = _write_rostopic_csv(tmp_path / "endpoint.csv", corrupted, valid=valid)
    hand = _write_hand_csv(tmp_path / "hand.csv", rec)  # the hand as a separate command topic
    merged = _write_rostopic_csv(
        tmp_path / "merged.csv", corrupted, valid=valid, hand_column="hand"
    )
    states = adapter.transform([(endpoint, hand), merged, (str(endpoint), str(hand))])
    for k in range(3):
        np.testing.assert_allclose(states[k], expected[0], rtol=0, atol=1e-12, err_msg=str(k))
    # read_recording gives the plain layout, time from the first valid sample
    plain = read_recording(endpoint, hand_source=hand)
    np.testing.assert_allclose(plain[:, 0], kept[:, 0] - kept[0, 0], atol=1e-9)
    np.testing.assert_array_equal(plain[:, 1:], kept[:, 1:])


def test_ros1_and_ros2_bags_read_to_the_same_states(tmp_path, rec, logged):
    pytest.importorskip("rosbags")
    corrupted, valid, kept = logged
    adapter = SawyerTrajectoryAdapter(n_steps=150, hand_topic="/hand")
    expected = adapter.fit_transform([kept])
    bag1 = _write_bag(tmp_path / "demo.bag", corrupted, ros1=True, valid=valid)
    bag2 = _write_bag(tmp_path / "demo_ros2", corrupted, ros1=False, valid=valid)
    # A ROS 2 bag recorded without message definitions: the Intera type must be registered.
    import sqlite3

    db = next(bag2.glob("*.db3"))
    bare = tmp_path / "bare_ros2"
    bare.mkdir()
    for f in bag2.iterdir():
        (bare / f.name).write_bytes(f.read_bytes())
    with sqlite3.connect(bare / db.name) as con:
        con.execute("DELETE FROM message_definitions")
    sources = [bag1, bag2, bare, str(bag1), bare / db.name]
    states = adapter.transform(sources)
    for k in range(len(sources)):
        np.testing.assert_allclose(states[k], expected[0], rtol=0, atol=1e-12, err_msg=str(k))
    # a bag's end-effector states joined with a hand CSV instead of a hand topic
    hand = _write_hand_csv(tmp_path / "hand.csv", rec)
    no_topic = SawyerTrajectoryAdapter(n_steps=150).fit([kept])
    np.testing.assert_allclose(no_topic.transform([(bag1, hand)])[0], expected[0], atol=1e-12)
    with pytest.raises(ValueError, match=r"demo\.bag.*hand_topic"):
        no_topic.transform([bag1])


def test_header_stamp_time_column(tmp_path, rec):
    path = _write_rostopic_csv(tmp_path / "e.csv", rec, hand_column="hand")
    a = SawyerTrajectoryAdapter(n_steps=40, time_column="field.header.stamp")
    b = SawyerTrajectoryAdapter(n_steps=40)
    np.testing.assert_allclose(a.fit_transform([path]), b.fit_transform([rec]), atol=1e-12)


def test_plain_csv_written_by_inverse_transform_reads_back(tmp_path, rec):
    adapter = SawyerTrajectoryAdapter(n_steps=60)
    states = adapter.fit_transform([rec, rec[::2]])
    poses = adapter.inverse_transform(states, path=tmp_path / "replay")
    files = sorted((tmp_path / "replay").glob("*.csv"))
    assert [f.name for f in files] == ["demo_000.csv", "demo_001.csv"]
    assert files[0].read_text().splitlines()[0] == "time,x,y,z,qx,qy,qz,qw,hand"
    # fixed precisions (issue 21): ns and µm, quaternions to 1e-9, the hand to 1e-6
    back = read_recording(files[1])
    np.testing.assert_allclose(back[:, :4], poses[1][:, :4], rtol=0, atol=5e-7)
    np.testing.assert_allclose(back[:, 4:8], poses[1][:, 4:8], rtol=0, atol=5e-10)
    np.testing.assert_allclose(back[:, 8], poses[1][:, 8], rtol=0, atol=5e-7)
    np.testing.assert_allclose(adapter.transform(files), states, atol=2e-6)
    adapter.inverse_transform(states, path=[tmp_path / "a.csv", tmp_path / "b.csv"])
    assert (tmp_path / "b.csv").is_file()
    with pytest.raises(ValueError, match="3 files for 2 trajectories"):
        adapter.inverse_transform(states, path=[tmp_path / f"{k}.csv" for k in range(3)])


@pytest.mark.parametrize("how", ["previous", "linear", "nearest"])
def test_hand_join(tmp_path, how):
    t = np.arange(6) * 0.1
    rec = np.column_stack([t, np.zeros((6, 3)), np.tile([0, 0, 0, 1.0], (6, 1)), np.zeros(6)])
    endpoint = _write_rostopic_csv(tmp_path / "e.csv", rec)
    stamps = _stamps_ns(rec)
    # hand messages at 0.12 s (0 -> 1) and 0.38 s (-> 0), between the pose samples
    (tmp_path / "h.csv").write_text(
        f"%time,field.data\n{stamps[0] + 120_000_000},1.0\n{stamps[0] + 380_000_000},0.0\n"
    )
    hand = read_recording(endpoint, hand_source=tmp_path / "h.csv", hand_join=how)[:, 8]
    expected = {
        "previous": [1, 1, 1, 1, 0, 0],  # last message at or before; before the first: its value
        "nearest": [1, 1, 1, 0, 0, 0],
        "linear": np.interp(t, [0.12, 0.38], [1.0, 0.0]),
    }[how]
    np.testing.assert_allclose(hand, expected, atol=1e-12)


def test_in_memory_dict_and_3d_array(rec):
    d = {
        "time": rec[:, 0],
        "position": rec[:, 1:4],
        "orientation": rec[:, 4:8],
        "hand": rec[:, 8],
        "valid": np.r_[False, np.ones(len(rec) - 1, bool)],
    }
    adapter = SawyerTrajectoryAdapter(n_steps=30).fit([rec[1:]])
    np.testing.assert_allclose(adapter.transform([d]), adapter.transform([rec[1:]]), atol=1e-12)
    stacked = np.stack([rec, rec])
    np.testing.assert_array_equal(adapter.transform(stacked)[1], adapter.transform([rec])[0])


# -- malformed logs ------------------------------------------------------------------------------
def _malformed(tmp_path, rec):
    good = _write_rostopic_csv(tmp_path / "good.csv", rec, hand_column="hand")
    lines = good.read_text().splitlines()
    cases = {}

    def write(name, text):
        p = tmp_path / name
        p.write_text(text)
        return p

    cases["empty"] = (write("empty.csv", ""), "empty")
    cases["header only"] = (write("header.csv", lines[0] + "\n"), "no data rows")
    header = lines[0].split(",")
    drop = header.index("field.pose.orientation.w")
    cut = "\n".join(",".join(f for i, f in enumerate(ln.split(",")) if i != drop) for ln in lines)
    cases["missing column"] = (write("nocol.csv", cut), "missing column.*orientation.w")
    swapped = lines[:]
    swapped[10], swapped[11] = swapped[11], swapped[10]
    cases["non-monotonic"] = (
        write("backwards.csv", "\n".join(swapped)),
        "not strictly increasing.*line 11",
    )
    dup = lines[:]
    dup[12] = dup[11]
    cases["repeated stamp"] = (write("dup.csv", "\n".join(dup)), "repeats the time stamp")
    nan = lines[:]
    f = nan[20].split(",")
    f[header.index("field.pose.position.y")] = "nan"
    nan[20] = ",".join(f)
    cases["NaN row"] = (write("nan.csv", "\n".join(nan)), r"NaN.*line 21 \(y\)")
    blank = lines[:]
    f = blank[7].split(",")
    f[header.index("field.pose.position.x")] = ""
    blank[7] = ",".join(f)
    cases["missing value"] = (write("blank.csv", "\n".join(blank)), r"NaN or missing.*line 8")
    text = lines[:]
    f = text[3].split(",")
    f[header.index("field.pose.position.z")] = "abc"
    text[3] = ",".join(f)
    cases["not a number"] = (write("text.csv", "\n".join(text)), "line 4.*'abc' is not a number")
    short = lines[:]
    short[5] = ",".join(short[5].split(",")[:-3])
    cases["short row"] = (write("short.csv", "\n".join(short)), "line 6 has")
    nohand = _write_rostopic_csv(tmp_path / "nohand.csv", rec)
    cases["no hand"] = (nohand, "missing hand signal")
    plain = write("plain.csv", "time,x,y,z,qx,qy,qz\n0,0,0,0,0,0,0\n1,0,0,0,0,0,0\n")
    cases["plain missing"] = (plain, "missing column.*qw")
    invalid = rec.copy()
    allbad = _write_rostopic_csv(
        tmp_path / "invalid.csv",
        invalid,
        valid=np.r_[True, np.zeros(len(rec) - 1, bool)],
        hand_column="hand",
    )
    cases["all invalid"] = (allbad, "at least 2 samples after dropping")
    return cases


@pytest.mark.parametrize(
    "case",
    [
        "empty",
        "header only",
        "missing column",
        "non-monotonic",
        "repeated stamp",
        "NaN row",
        "missing value",
        "not a number",
        "short row",
        "no hand",
        "plain missing",
        "all invalid",
    ],
)
def test_malformed_logs_name_the_file_and_the_problem(tmp_path, rec, case):
    path, problem = _malformed(tmp_path, rec)[case]
    adapter = SawyerTrajectoryAdapter(n_steps=20)
    with pytest.raises(ValueError, match=problem) as info:
        adapter.fit([path])
    assert str(path) in str(info.value)


def test_malformed_hand_log_and_bag(tmp_path, rec):
    endpoint = _write_rostopic_csv(tmp_path / "e.csv", rec)
    (tmp_path / "h.csv").write_text("%time,field.data\n200,1\n100,0\n")
    with pytest.raises(ValueError, match=r"h\.csv.*not monotonic"):
        read_recording(endpoint, hand_source=tmp_path / "h.csv")
    (tmp_path / "h2.csv").write_text("%time,other\n200,1\n")
    with pytest.raises(ValueError, match=r"h2\.csv.*missing column"):
        read_recording(endpoint, hand_source=tmp_path / "h2.csv")
    with pytest.raises(FileNotFoundError, match="nothere.csv"):
        read_recording(tmp_path / "nothere.csv")
    pytest.importorskip("rosbags")
    bag = _write_bag(tmp_path / "x.bag", rec, ros1=True)
    with pytest.raises(ValueError, match=r"x\.bag.*no topic '/other'"):
        read_recording(bag, topic="/other", hand_topic="/hand")
    with pytest.raises(ValueError, match=r"x\.bag.*no hand topic '/gripper'"):
        read_recording(bag, hand_topic="/gripper")
    (tmp_path / "junk.bag").write_bytes(b"not a bag at all")
    with pytest.raises(ValueError, match=r"junk\.bag.*could not be read"):
        read_recording(tmp_path / "junk.bag", hand_topic="/hand")


def test_in_memory_errors_name_the_recording(rec):
    adapter = SawyerTrajectoryAdapter(n_steps=20)
    bad = rec.copy()
    bad[4, 2] = np.nan
    with pytest.raises(ValueError, match=r"recording 1: NaN.*row 4"):
        adapter.fit([rec, bad])
    back = rec.copy()
    back[9, 0] = back[8, 0] - 0.01
    with pytest.raises(ValueError, match=r"recording 0: time is not strictly increasing.*row 9"):
        adapter.fit([back])
    with pytest.raises(ValueError, match=r"recording 0:.*shape \(n_samples, 9\)"):
        adapter.fit([rec[:, :8]])
    with pytest.raises(ValueError, match="recording 0: missing key"):
        adapter.fit([{"time": rec[:, 0]}])
    zero = rec.copy()
    zero[3, 4:8] = 0
    with pytest.raises(ValueError, match="zero quaternion at row 3"):
        adapter.fit([zero])
    with pytest.raises(ValueError, match="wrap it in a list"):
        adapter.fit("demo.csv")
    with pytest.raises(ValueError, match=r"X\[None\]"):
        adapter.fit(rec)
    with pytest.raises(ValueError, match="at least one recording"):
        adapter.fit([])


# -- frames, critical points, estimator behaviour ------------------------------------------------
def test_frames_for():
    plants = np.array([[0.6, 0.0, -0.05], [0.7, 0.1, -0.05]])
    bucket, home = np.array([0.3, -0.55, -0.15]), np.array([0.45, 0.2, 0.3])
    F = SawyerTrajectoryAdapter(position_scale=100.0).frames_for(plants, bucket, home)
    assert F.shape == (2, 3, 8, 8)
    A, b = split(F)
    np.testing.assert_array_equal(A, np.broadcast_to(np.eye(7), (2, 3, 7, 7)))
    np.testing.assert_allclose(b[:, 0, :3], 100 * plants)
    np.testing.assert_allclose(b[:, 1, :3], np.broadcast_to(100 * bucket, (2, 3)))
    np.testing.assert_allclose(b[:, 2, :3], np.broadcast_to(100 * home, (2, 3)))
    np.testing.assert_array_equal(b[..., 3:], 0.0)
    assert SawyerTrajectoryAdapter().frames_for(plants).shape == (2, 1, 8, 8)
    assert SawyerTrajectoryAdapter().frames_for(np.stack([plants, plants], 1)).shape == (2, 2, 8, 8)
    with pytest.raises(ValueError, match="fixed position 0"):
        SawyerTrajectoryAdapter().frames_for(plants, [1.0, 2.0])


def test_critical_points_batched_states_and_poses(rec):
    adapter = SawyerTrajectoryAdapter(n_steps=100)
    states = adapter.fit_transform([rec, rec[::3]])
    poses = adapter.inverse_transform(states)
    a, b = adapter.critical_points(states), critical_points(poses)
    np.testing.assert_allclose(a.position, b.position, atol=1e-12)
    np.testing.assert_array_equal(a.index, b.index)
    assert a.position.shape == (2, 3, 3) and a.index.shape == (2, 3)
    assert a.names == ("start", "grab", "place")
    assert np.all(a.found)
    np.testing.assert_array_equal(a.position[:, 0], states[:, 0, :3])
    h = states[..., 6]
    for m in range(2):
        g, p = a.index[m, 1], a.index[m, 2]
        assert h[m, g - 1] <= 0.5 < h[m, g] and h[m, p - 1] > 0.5 >= h[m, p]
    # a trajectory whose hand never closes: no grab, no place
    open_hand = states.copy()
    open_hand[1, :, 6] = 0.0
    c = critical_points(open_hand)
    assert c.found[1].tolist() == [True, False, False]
    assert np.all(np.isnan(c.position[1, 1:])) and c.index[1, 1:].tolist() == [-1, -1]
    single = critical_points(states[0])
    assert single.position.shape == (3, 3)


def test_feature_names_clone_pickle(rec):
    adapter = SawyerTrajectoryAdapter(n_steps=25, hand="gripper")
    assert adapter.get_feature_names_out().tolist() == ["x", "y", "z", "rx", "ry", "rz", "gripper"]
    adapter.fit([rec])
    restored = pickle.loads(pickle.dumps(adapter))
    np.testing.assert_array_equal(restored.transform([rec]), adapter.transform([rec]))
    assert clone(adapter).get_params() == adapter.get_params()
    with pytest.raises(Exception, match="not fitted"):
        SawyerTrajectoryAdapter().transform([rec])
    with pytest.raises(ValueError, match="n_steps"):
        SawyerTrajectoryAdapter(n_steps=1).fit([rec])


def test_write_recording_rejects_bad_shapes(tmp_path):
    with pytest.raises(ValueError, match=r"shape \(n_samples, 9\)"):
        write_recording(tmp_path / "x.csv", np.zeros((3, 7)))
