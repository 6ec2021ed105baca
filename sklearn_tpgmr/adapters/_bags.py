"""ROS 1 bags (``.bag``) and ROS 2 bags (a directory, ``.db3``, ``.mcap``) via rosbags (private)."""

from pathlib import Path

import numpy as np

from ._raw import Raw, fail

#: The topic Intera publishes the right arm's end-effector state on.
ENDPOINT_TOPIC = "/robot/limb/right/endpoint_state"

#: ROS message type of the end-effector state.
ENDPOINT_STATE_TYPE = "intera_core_msgs/msg/EndpointState"
#: Definition of that message type (Intera's ``EndpointState.msg``), registered with ``rosbags``
#: when a bag does not carry it.
ENDPOINT_STATE_DEFINITION = """\
std_msgs/Header header
geometry_msgs/Pose pose
geometry_msgs/Twist twist
geometry_msgs/Wrench wrench
bool valid
"""

BAG_SUFFIXES = {".bag", ".db3", ".mcap"}


def is_bag(path):
    """Whether a path names a bag (by its suffix, or a directory: a ROS 2 bag)."""
    return path.suffix in BAG_SUFFIXES or path.is_dir()


def _ros_typestore(ros1):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(ENDPOINT_STATE_DEFINITION, ENDPOINT_STATE_TYPE))
    return store


def _bag_path(path):
    """The path rosbags opens: a ROS 2 bag is its directory. Checked without rosbags."""
    path = Path(path)
    if path.suffix in (".db3", ".mcap") and (path.parent / "metadata.yaml").is_file():
        path = path.parent
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise fail(path, "a directory, but not a ROS 2 bag (it has no metadata.yaml).")
    return path


def _open(path):
    """An open ``rosbags`` reader of the bag, with the Intera message type registered."""
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise ImportError(
            f"{path}: reading ROS bags needs the 'rosbags' package: pip install "
            "'sklearn-tpgmr[ros]' (or pip install rosbags)."
        ) from None
    try:
        reader = AnyReader([path], default_typestore=_ros_typestore(path.suffix == ".bag"))
        reader.open()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such bag.") from None
    except Exception as exc:  # rosbags raises its own error types for corrupt bags
        raise fail(path, f"could not be read as a ROS bag ({exc}).") from None
    return reader


def _connections(reader, path, topic, hand_topic):
    """The connections of the pose topic and of the hand topic (empty when not asked)."""
    topics = sorted({c.topic for c in reader.connections})
    pose_conns = [c for c in reader.connections if c.topic == topic]
    if not pose_conns:
        raise fail(path, f"no topic {topic!r} in the bag; its topics are {topics}.")
    hand_conns = [c for c in reader.connections if c.topic == hand_topic]
    if hand_topic is not None and not hand_conns:
        raise fail(path, f"no hand topic {hand_topic!r} in the bag; its topics are {topics}.")
    return pose_conns, hand_conns


def _messages(reader, connections, path):
    """``(connection, time stamp, message)`` of a bag, failing with the bag's name if damaged."""
    records = reader.messages(connections=connections)
    while True:
        try:
            conn, timestamp, raw = next(records)
            msg = reader.deserialize(raw, conn.msgtype)
        except StopIteration:
            return
        except Exception as exc:  # rosbags' own error types, struct and decoding errors
            raise fail(
                path,
                f"the bag is damaged: a message could not be read ({type(exc).__name__}: {exc}).",
            ) from None
        yield conn, timestamp, msg


def _header_stamp(msg, timestamp):
    """The message header's stamp in nanoseconds, or the record time if it has no header."""
    if not hasattr(msg, "header"):
        return timestamp
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


def _collect(reader, path, topic, hand_topic, time_column):
    """Pose samples ``(stamps, poses, valid)`` and hand samples ``(stamps, values)``."""
    pose_conns, hand_conns = _connections(reader, path, topic, hand_topic)
    stamps, poses, valid, hand_t, hand_v = [], [], [], [], []
    header_time = time_column.endswith("stamp")
    for conn, timestamp, msg in _messages(reader, pose_conns + hand_conns, path):
        if header_time:
            timestamp = _header_stamp(msg, timestamp)
        if conn.topic == topic:
            if not hasattr(msg, "pose"):
                raise fail(path, f"topic {topic!r} ({conn.msgtype}) has no 'pose' field.")
            p, q = msg.pose.position, msg.pose.orientation
            stamps.append(timestamp)
            poses.append((p.x, p.y, p.z, q.x, q.y, q.z, q.w))
            valid.append(bool(getattr(msg, "valid", True)))
        else:
            if not hasattr(msg, "data"):
                raise fail(path, f"hand topic {hand_topic!r} ({conn.msgtype}) has no 'data' field.")
            hand_t.append(timestamp)
            hand_v.append(float(msg.data))
    return (stamps, poses, valid), (hand_t, hand_v)


def _hand_log(path, hand_topic, hand_t, hand_v):
    """The hand samples as a log ``(times, per_second, values, message numbers)``, in time order."""
    if hand_topic is None:
        return None
    if not hand_t:
        raise fail(path, f"hand topic {hand_topic!r} has no messages.")
    order = np.argsort(np.array(hand_t, dtype=np.int64), kind="stable")
    return np.array(hand_t, dtype=np.int64)[order], 1e9, np.array(hand_v)[order], order


def read_bag(path, *, topic, hand_topic, time_column):
    """End-effector states (and the hand topic, if any) of a ROS 1 or ROS 2 bag."""
    path = _bag_path(path)
    reader = _open(path)
    try:
        (stamps, poses, valid), (hand_t, hand_v) = _collect(
            reader, path, topic, hand_topic, time_column
        )
    finally:
        reader.close()
    if not stamps:
        raise fail(path, f"topic {topic!r} has no messages.")
    n = len(stamps)
    t = np.array(stamps, dtype=np.int64)
    raw = Raw(
        str(path),
        t,
        1e9,
        np.array(poses, dtype=float),
        None,
        np.array(valid),
        np.arange(n),
        "message",
    )
    return raw, _hand_log(path, hand_topic, hand_t, hand_v)
