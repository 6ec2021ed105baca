"""Rethink Robotics Sawyer end-effector recordings <-> fixed-length state trajectories.

A recording is one demonstration as the robot logged it: time stamps, end-effector positions,
orientations as quaternions ``(x, y, z, w)`` and a hand (gripper) signal, at whatever rate and
length. :class:`SawyerTrajectoryAdapter` turns a set of recordings into the state trajectories the
estimators take, ``(n_demos, n_steps, 7)`` with columns ``[x, y, z, rx, ry, rz, hand]``
(position, rotation vector, hand; time is not a column, the estimators add it), and turns
generated state trajectories back into poses a robot can replay.

Sources a recording can come from
---------------------------------
- a CSV written by ``rostopic echo -p /robot/limb/right/endpoint_state`` (Intera's
  ``intera_core_msgs/EndpointState``: ``%time`` in nanoseconds, ``field.pose.position.x|y|z``,
  ``field.pose.orientation.x|y|z|w``, twist, wrench, ``field.valid``), with the hand signal either
  as a column of the same file or in a second CSV (e.g. ``rostopic echo -p /hand``) joined by time;
- a plain CSV ``time,x,y,z,qx,qy,qz,qw,hand`` (time in seconds; what
  :meth:`SawyerTrajectoryAdapter.inverse_transform` writes for replay);
- a ROS 1 bag (``.bag``) or ROS 2 bag (directory) read with ``rosbags`` (the ``ros`` extra), the
  Intera message type registered from its definition when the bag does not carry it;
- in memory: an array ``(n_samples, 9)`` in the plain CSV's column order, or a dict with keys
  ``"time"``, ``"position"``, ``"orientation"`` (quaternions ``x, y, z, w``), ``"hand"`` and
  optionally ``"valid"``.
"""

import csv
import numbers
import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils import Bunch
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ..frames import from_pose
from ..preprocessing import interpolate_rows

__all__ = [
    "ENDPOINT_STATE_DEFINITION",
    "ENDPOINT_STATE_TYPE",
    "ENDPOINT_TOPIC",
    "PLAIN_COLUMNS",
    "SawyerTrajectoryAdapter",
    "continuous_rotvec",
    "critical_points",
    "quaternions_from_rotvec",
    "read_recording",
    "write_recording",
]

#: Columns of the plain CSV (and of in-memory recordings), the hand signal's name last.
PLAIN_COLUMNS = ("time", "x", "y", "z", "qx", "qy", "qz", "qw", "hand")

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

_ROSTOPIC_POSE = tuple(f"field.pose.position.{a}" for a in "xyz") + tuple(
    f"field.pose.orientation.{a}" for a in "xyzw"
)
_ROSTOPIC_VALID = "field.valid"
_ROSTOPIC_DATA = "field.data"
_TRUE = {"true", "1", "1.0"}
_FALSE = {"false", "0", "0.0"}
_BAG_SUFFIXES = {".bag", ".db3", ".mcap"}
# Larger magnitudes are no pose, time stamp (integer nanoseconds are kept apart) or hand value.
_MAX_ABS = 1e100
_TWO_PI = 2.0 * np.pi


# -- raw recordings ------------------------------------------------------------------------------
class _Raw:
    """One recording as read: times (raw units), poses ``(n, 7)``, hand ``(n,)``, valid flags."""

    def __init__(self, source, t, per_second, pose, hand, valid, rows, row_word):
        self.source = source  # a name for messages: the file, or "recording 3"
        self.t = t  # int64 (nanoseconds) or float, in units of 1 / per_second seconds
        self.per_second = per_second
        self.pose = pose
        self.hand = hand
        self.valid = valid
        self.rows = rows  # line numbers (files) or row indices (arrays), for messages
        self.row_word = row_word


def _fail(source, problem):
    return ValueError(f"{source}: {problem}")


def _is_path(value):
    return isinstance(value, (str, os.PathLike))


def _read_csv(path):
    """Header and data rows of a CSV file; the rows' line numbers (1-based, header = 1)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file.")
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.reader(handle)
            lines = [row for row in reader]
    except UnicodeDecodeError as exc:
        raise _fail(
            path,
            f"not a text CSV file: byte {exc.object[exc.start]:#04x} at offset {exc.start} is not "
            "UTF-8 text (a binary file, or a ROS bag without the .bag suffix?).",
        ) from None
    except csv.Error as exc:
        raise _fail(path, f"line {reader.line_num} is not valid CSV ({exc}).") from None
    numbered = [(k + 1, row) for k, row in enumerate(lines) if any(c.strip() for c in row)]
    if not numbered:
        raise _fail(path, "the file is empty (no header, no data).")
    header = [c.strip() for c in numbered[0][1]]
    body = numbered[1:]
    if not body:
        raise _fail(path, "the file has a header but no data rows.")
    for line, row in body:
        if len(row) != len(header):
            raise _fail(
                path, f"line {line} has {len(row)} fields, but the header has {len(header)}."
            )
    return header, [row for _, row in body], np.array([line for line, _ in body])


def _column(header, rows, name):
    return [row[header.index(name)].strip() for row in rows]


def _require(path, header, names, kind):
    missing = [n for n in names if n not in header]
    if missing:
        shown = ", ".join(header[:14]) + (", ..." if len(header) > 14 else "")
        raise _fail(
            path, f"missing column(s) {', '.join(missing)} for a {kind}; found columns: {shown}."
        )


def _floats(path, name, values, lines):
    out = np.empty(len(values))
    for k, v in enumerate(values):
        try:
            out[k] = float(v) if v != "" else np.nan
        except ValueError:
            raise _fail(path, f"line {lines[k]}, column {name!r}: {v!r} is not a number.") from None
    return out


def _times(path, name, values, lines):
    """Time stamps: integers kept exact as int64 (nanoseconds), otherwise floats."""
    try:
        return np.array([int(v) for v in values], dtype=np.int64)
    except (ValueError, OverflowError):
        return _floats(path, name, values, lines)


def _bools(path, name, values, lines):
    out = np.empty(len(values), dtype=bool)
    for k, v in enumerate(values):
        low = v.lower()
        if low in _TRUE:
            out[k] = True
        elif low in _FALSE:
            out[k] = False
        else:
            raise _fail(path, f"line {lines[k]}, column {name!r}: {v!r} is not a boolean.")
    return out


def _per_second(name):
    """ROS time columns (``%time``, ``*.stamp``) count nanoseconds; others count seconds."""
    return 1e9 if name.startswith("%time") or name.endswith("stamp") else 1.0


def _read_csv_recording(path, *, hand, time_column):
    header, rows, lines = _read_csv(path)
    rostopic = any(c.startswith("%time") or c.startswith("field.") for c in header)
    if rostopic:
        _require(path, header, (time_column,) + _ROSTOPIC_POSE, "rostopic echo -p endpoint log")
        tcol, pose_cols = time_column, _ROSTOPIC_POSE
        valid_col = _ROSTOPIC_VALID if _ROSTOPIC_VALID in header else None
    else:
        _require(path, header, PLAIN_COLUMNS[:8], "plain recording (time,x,y,z,qx,qy,qz,qw,hand)")
        tcol, pose_cols = "time", PLAIN_COLUMNS[1:8]
        valid_col = "valid" if "valid" in header else None
    t = _times(path, tcol, _column(header, rows, tcol), lines)
    pose = np.stack([_floats(path, c, _column(header, rows, c), lines) for c in pose_cols], axis=1)
    h = _floats(path, hand, _column(header, rows, hand), lines) if hand in header else None
    valid = _bools(path, valid_col, _column(header, rows, valid_col), lines) if valid_col else None
    return _Raw(str(path), t, _per_second(tcol), pose, h, valid, lines, "line")


def _read_hand_csv(path, *, hand, time_column):
    """A hand-signal log: times and values (``hand`` column, else ``field.data``)."""
    header, rows, lines = _read_csv(path)
    tcol = next((c for c in (time_column, "%time", "time") if c in header), None)
    vcol = next((c for c in (hand, _ROSTOPIC_DATA) if c in header), None)
    if tcol is None or vcol is None:
        raise _fail(
            path,
            f"missing column(s) for a hand-signal log: needs a time column ({time_column!r}, "
            f"'%time' or 'time') and a value column ({hand!r} or {_ROSTOPIC_DATA!r}); found "
            f"columns: {', '.join(header[:14])}.",
        )
    t = _times(path, tcol, _column(header, rows, tcol), lines)
    h = _floats(path, vcol, _column(header, rows, vcol), lines)
    return t, _per_second(tcol), h, lines


def _ros_typestore(ros1):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(ENDPOINT_STATE_DEFINITION, ENDPOINT_STATE_TYPE))
    return store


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
            raise _fail(
                path,
                f"the bag is damaged: a message could not be read ({type(exc).__name__}: {exc}).",
            ) from None
        yield conn, timestamp, msg


def _read_bag(path, *, topic, hand_topic, time_column):
    """End-effector states (and the hand topic, if any) of a ROS 1 or ROS 2 bag."""
    path = Path(path)
    if path.suffix in (".db3", ".mcap") and (path.parent / "metadata.yaml").is_file():
        path = path.parent  # a ROS 2 bag is its directory
    ros1 = path.suffix == ".bag"
    # What the path is can be told without rosbags; only reading a real bag needs it.
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise _fail(path, "a directory, but not a ROS 2 bag (it has no metadata.yaml).")
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise ImportError(
            f"{path}: reading ROS bags needs the 'rosbags' package: pip install "
            "'sklearn-tpgmr[ros]' (or pip install rosbags)."
        ) from None
    try:
        reader = AnyReader([path], default_typestore=_ros_typestore(ros1))
        reader.open()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such bag.") from None
    except Exception as exc:  # rosbags raises its own error types for corrupt bags
        raise _fail(path, f"could not be read as a ROS bag ({exc}).") from None
    try:
        topics = sorted({c.topic for c in reader.connections})
        pose_conns = [c for c in reader.connections if c.topic == topic]
        if not pose_conns:
            raise _fail(path, f"no topic {topic!r} in the bag; its topics are {topics}.")
        hand_conns = [c for c in reader.connections if c.topic == hand_topic]
        if hand_topic is not None and not hand_conns:
            raise _fail(path, f"no hand topic {hand_topic!r} in the bag; its topics are {topics}.")
        stamps, poses, valid, hand_t, hand_v = [], [], [], [], []
        header_time = time_column.endswith("stamp")
        for conn, timestamp, msg in _messages(reader, pose_conns + hand_conns, path):
            if header_time and hasattr(msg, "header"):
                timestamp = int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)
            if conn.topic == topic:
                if not hasattr(msg, "pose"):
                    raise _fail(path, f"topic {topic!r} ({conn.msgtype}) has no 'pose' field.")
                p, q = msg.pose.position, msg.pose.orientation
                stamps.append(timestamp)
                poses.append((p.x, p.y, p.z, q.x, q.y, q.z, q.w))
                valid.append(bool(getattr(msg, "valid", True)))
            else:
                if not hasattr(msg, "data"):
                    raise _fail(
                        path, f"hand topic {hand_topic!r} ({conn.msgtype}) has no 'data' field."
                    )
                hand_t.append(timestamp)
                hand_v.append(float(msg.data))
    finally:
        reader.close()
    if not stamps:
        raise _fail(path, f"topic {topic!r} has no messages.")
    raw = _Raw(
        str(path),
        np.array(stamps, dtype=np.int64),
        1e9,
        np.array(poses, dtype=float),
        None,
        np.array(valid),
        np.arange(len(stamps)),
        "message",
    )
    hand_log = None
    if hand_topic is not None:
        if not hand_t:
            raise _fail(path, f"hand topic {hand_topic!r} has no messages.")
        order = np.argsort(np.array(hand_t, dtype=np.int64), kind="stable")
        hand_log = (np.array(hand_t, dtype=np.int64)[order], 1e9, np.array(hand_v)[order], order)
    return raw, hand_log


def _relative_seconds(t, per_second, origin, origin_per_second):
    """``t - origin`` in seconds, exact in integer nanoseconds when both share the unit."""
    if per_second == origin_per_second:
        return (t - origin) / per_second
    return t / per_second - origin / origin_per_second


def _join_hand(raw, hand_log, source, how):
    """Hand values at the recording's time stamps from a separate hand log."""
    t_h, per_second, h, lines = hand_log
    origin = raw.t[0]
    th = _relative_seconds(t_h, per_second, origin, raw.per_second)
    tr = _relative_seconds(raw.t, raw.per_second, origin, raw.per_second)
    if not (np.all(np.isfinite(th)) and np.all(np.isfinite(h))):
        bad = int(np.argmax(~(np.isfinite(th) & np.isfinite(h))))
        raise _fail(source, f"the hand signal has NaN or missing values (line {lines[bad]}).")
    if th.shape[0] > 1 and np.any(np.diff(th) < 0):
        k = int(np.argmax(np.diff(th) < 0))
        raise _fail(
            source,
            f"time is not monotonic in the hand signal: line {lines[k + 1]} goes back in time.",
        )
    if how == "linear":
        return np.interp(tr, th, h)
    i = np.searchsorted(th, tr, side="right") - 1  # last hand sample at or before each state
    if how == "nearest":
        j = np.clip(i + 1, 0, th.shape[0] - 1)
        i_c = np.clip(i, 0, th.shape[0] - 1)
        i = np.where(np.abs(th[j] - tr) < np.abs(tr - th[i_c]), j, i_c)
    return h[np.clip(i, 0, th.shape[0] - 1)]  # before the first hand sample: its value


def _from_array(value, source):
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{source} must be an array of numbers ({exc}).") from None
    if array.ndim != 2 or array.shape[1] != len(PLAIN_COLUMNS):
        raise _fail(
            source,
            f"an in-memory recording must have shape (n_samples, {len(PLAIN_COLUMNS)}) with "
            f"columns {', '.join(PLAIN_COLUMNS)}; found shape {array.shape}.",
        )
    if array.shape[0] == 0:
        raise _fail(source, "the recording is empty.")
    n = array.shape[0]
    return _Raw(source, array[:, 0], 1.0, array[:, 1:8], array[:, 8], None, np.arange(n), "row")


def _from_dict(value, source):
    missing = [k for k in ("time", "position", "orientation", "hand") if k not in value]
    if missing:
        raise _fail(
            source,
            f"missing key(s) {', '.join(missing)}; an in-memory recording needs 'time', "
            "'position', 'orientation' (quaternions x, y, z, w) and 'hand'.",
        )
    t = np.asarray(value["time"], dtype=float).reshape(-1)
    n = t.shape[0]
    pos = np.asarray(value["position"], dtype=float)
    quat = np.asarray(value["orientation"], dtype=float)
    hand = np.asarray(value["hand"], dtype=float).reshape(-1)
    for name, arr, shape in (("position", pos, (n, 3)), ("orientation", quat, (n, 4))):
        if arr.shape != shape:
            raise _fail(source, f"{name!r} must have shape {shape}; found {arr.shape}.")
    if hand.shape != (n,):
        raise _fail(source, f"'hand' must have shape ({n},); found {hand.shape}.")
    if n == 0:
        raise _fail(source, "the recording is empty.")
    valid = value.get("valid")
    valid = None if valid is None else np.asarray(valid, dtype=bool).reshape(-1)
    if valid is not None and valid.shape != (n,):
        raise _fail(source, f"'valid' must have shape ({n},); found {valid.shape}.")
    return _Raw(source, t, 1.0, np.hstack([pos, quat]), hand, valid, np.arange(n), "row")


def _load(recording, index, params):
    """Any supported recording -> a validated :class:`_Raw` with valid rows only."""
    source = f"recording {index}"
    hand_file = None
    if isinstance(recording, tuple) and len(recording) == 2 and all(map(_is_path, recording)):
        recording, hand_file = recording
    if _is_path(recording):
        path = Path(recording)
        hand_log = None
        if path.suffix in _BAG_SUFFIXES or path.is_dir():
            raw, hand_log = _read_bag(
                path,
                topic=params["topic"],
                hand_topic=params["hand_topic"],
                time_column=params["time_column"],
            )
        else:
            raw = _read_csv_recording(path, hand=params["hand"], time_column=params["time_column"])
        source = raw.source
        if hand_file is not None:
            hand_log = _read_hand_csv(
                hand_file, hand=params["hand"], time_column=params["time_column"]
            )
            source = f"{raw.source} (hand signal {hand_file})"
        if hand_log is not None:
            raw.hand = _join_hand(raw, hand_log, source, params["hand_join"])
            raw.source = source
        elif raw.hand is None:
            where = (
                "set hand_topic to the bag's hand-signal topic"
                if path.suffix in _BAG_SUFFIXES or path.is_dir()
                else f"add a {params['hand']!r} column, or pass (endpoint_csv, hand_csv)"
            )
            raise _fail(raw.source, f"missing hand signal: no column {params['hand']!r}; {where}.")
    elif isinstance(recording, dict):
        raw = _from_dict(recording, source)
    elif isinstance(recording, Bunch):  # pragma: no cover - Bunch is a dict
        raw = _from_dict(dict(recording), source)
    else:
        raw = _from_array(recording, source)
    return _validate(raw)


def _validate(raw):
    src = raw.source
    keep = np.ones(raw.t.shape[0], dtype=bool) if raw.valid is None else raw.valid
    t, pose, hand, rows = raw.t[keep], raw.pose[keep], raw.hand[keep], raw.rows[keep]
    if t.shape[0] < 2:
        dropped = int(np.count_nonzero(~keep))
        extra = f" after dropping {dropped} invalid (valid == false) rows" if dropped else ""
        raise _fail(src, f"needs at least 2 samples{extra}; found {t.shape[0]}.")
    values = np.column_stack([t.astype(float), pose, hand])
    finite = np.all(np.isfinite(values) & (np.abs(values) <= _MAX_ABS), axis=1)
    if not np.all(finite):
        k, n_bad = int(np.argmax(~finite)), int(np.count_nonzero(~finite))
        names = np.array(("time",) + PLAIN_COLUMNS[1:8] + ("hand",))
        bad = ", ".join(names[~np.isfinite(values[k])])
        if np.all(np.isfinite(values[k])):
            bad = ", ".join(names[np.abs(values[k]) > _MAX_ABS])
            raise _fail(
                src,
                f"values beyond +-{_MAX_ABS:.0e} at {raw.row_word} {rows[k]} ({bad}): not a "
                "pose in any unit.",
            )
        raise _fail(
            src,
            f"NaN or missing (or infinite) values in {n_bad} row{'s' if n_bad > 1 else ''}, the "
            f"first at {raw.row_word} {rows[k]} ({bad}).",
        )
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        what = "repeats the time stamp of" if dt[k] == 0 else "goes back in time from"
        raise _fail(
            src,
            f"time is not strictly increasing: {raw.row_word} {rows[k + 1]} {what} "
            f"{raw.row_word} {rows[k]} ({t[k + 1]} after {t[k]}).",
        )
    norms = np.linalg.norm(pose[:, 3:], axis=1)
    if np.any(norms < 1e-6):
        k = int(np.argmax(norms < 1e-6))
        raise _fail(src, f"zero quaternion at {raw.row_word} {rows[k]}.")
    seconds = _relative_seconds(t, raw.per_second, t[0], raw.per_second)
    return Bunch(source=src, time=seconds, position=pose[:, :3], quaternion=pose[:, 3:], hand=hand)


def read_recording(
    source,
    *,
    hand="hand",
    hand_source=None,
    time_column="%time",
    topic=ENDPOINT_TOPIC,
    hand_topic=None,
    hand_join="previous",
):
    r"""Read one Sawyer recording into the plain column layout, invalid rows dropped.

    Parameters
    ----------
    source : str, path-like, ndarray or dict
        A ``rostopic echo -p`` CSV, a plain CSV, a ROS 1 bag (``.bag``), a ROS 2 bag
        (directory), an array ``(n_samples, 9)`` or a dict (see the module docstring).
    hand : str, default="hand"
        Name of the hand-signal column (in the CSV, or in the hand log).
    hand_source : str or path-like, default=None
        A second CSV holding the hand signal, joined to ``source`` by time (its time stamps
        must be on the same clock: ``%time`` nanoseconds, or ``time`` in seconds).
    time_column : str, default="%time"
        Time column of ``rostopic echo -p`` logs (``"%time"``, the receipt time, or
        ``"field.header.stamp"``); for bags, ``"...stamp"`` means the header stamp instead of
        the record time.
    topic, hand_topic : str, default="/robot/limb/right/endpoint_state", None
        Bag topics of the end-effector state and of the hand signal (a message with ``data``).
    hand_join : {"previous", "linear", "nearest"}, default="previous"
        How a separate hand log is sampled at the state's time stamps: the last value at or
        before each stamp (a command signal), linear interpolation, or the nearest value.

    Returns
    -------
    recording : ndarray of shape (n_samples, 9)
        Columns ``time, x, y, z, qx, qy, qz, qw, hand``; time in seconds from the first valid
        sample.

    Raises
    ------
    ValueError
        For a malformed log, naming the file and the problem (missing columns, an empty file,
        NaN rows, time stamps that are not strictly increasing, ...).

    Examples
    --------
    A ``rostopic echo -p`` log of the end-effector state whose middle sample is flagged invalid,
    and the hand signal logged on a topic of its own:

    >>> import tempfile
    >>> from pathlib import Path
    >>> from sklearn_tpgmr.adapters import read_recording
    >>> pose = [f"field.pose.position.{a}" for a in "xyz"]
    >>> pose += [f"field.pose.orientation.{a}" for a in "xyzw"]
    >>> state = ",".join(["%time", *pose, "field.valid"]) + "\n"
    >>> state += "1000000000,0.5,0,0.2,0,0,0,1,True\n"
    >>> state += "1500000000,0.6,0,0.2,0,0,0,1,False\n"
    >>> state += "2000000000,0.7,0,0.2,0,0,0,1,True\n"
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     log, hand = Path(tmp, "endpoint.csv"), Path(tmp, "hand.csv")
    ...     _ = log.write_text(state)
    ...     _ = hand.write_text("%time,field.data\n1000000000,0\n1900000000,1\n")
    ...     recording = read_recording(log, hand_source=hand)
    >>> recording[:, [0, 1, 8]]  # time (s), x and hand of the two valid samples
    array([[0. , 0.5, 0. ],
           [1. , 0.7, 1. ]])
    """
    recording = (source, hand_source) if hand_source is not None else source
    params = dict(
        hand=hand, time_column=time_column, topic=topic, hand_topic=hand_topic, hand_join=hand_join
    )
    r = _load(recording, 0, params)
    return np.column_stack([r.time, r.position, r.quaternion, r.hand])


def write_recording(path, recording, *, hand="hand"):
    """Write one recording ``(n_samples, 9)`` as a plain CSV ``time,x,y,z,qx,qy,qz,qw,hand``.

    Values are written with 17 significant digits, so reading the file back gives the same
    floats.

    Parameters
    ----------
    path : str or path-like
    recording : array-like of shape (n_samples, 9)
    hand : str, default="hand"
        Header of the last column.

    Returns
    -------
    path : pathlib.Path

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from sklearn_tpgmr.adapters import read_recording, write_recording
    >>> t = np.linspace(0.0, 1.0, 5)
    >>> recording = np.zeros((5, 9))
    >>> recording[:, 0], recording[:, 1], recording[:, 7], recording[:, 8] = t, 0.1 * t, 1, t > 0.5
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = write_recording(Path(tmp, "demo.csv"), recording)
    ...     header = path.read_text().splitlines()[0]
    ...     back = read_recording(path)
    >>> header
    'time,x,y,z,qx,qy,qz,qw,hand'
    >>> np.array_equal(back, recording)
    True
    """
    recording = np.asarray(recording, dtype=float)
    if recording.ndim != 2 or recording.shape[1] != len(PLAIN_COLUMNS):
        raise ValueError(
            f"recording must have shape (n_samples, {len(PLAIN_COLUMNS)}); found {recording.shape}."
        )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = ",".join(PLAIN_COLUMNS[:-1] + (hand,))
    np.savetxt(path, recording, delimiter=",", header=header, comments="", fmt="%.17g")
    return path


# -- orientations --------------------------------------------------------------------------------
def continuous_rotvec(quaternions, reference=None):
    """Rotation vectors of quaternion sequences, continuous along the sequence axis.

    A rotation has many rotation vectors, ``r + 2πk r/|r|``; scipy returns the one with angle in
    ``[0, π]``, which jumps when the angle passes π and ignores the quaternion's sign. Here the
    axis is kept on one side from step to step and the signed angle is unwrapped, so each step
    gets the equivalent rotation vector nearest the previous one (up to the change of axis
    between steps), and the first step gets the one nearest ``reference``.

    Parameters
    ----------
    quaternions : array-like of shape (..., n_steps, 4)
        Quaternions ``(x, y, z, w)`` in any sign; need not be normalised.
    reference : array-like of shape (3,), default=None
        Rotation vector the first step of each sequence should be near; ``None`` keeps scipy's
        (angle ``<= π``).

    Returns
    -------
    rotvec : ndarray of shape (..., n_steps, 3)

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from sklearn_tpgmr.adapters.sawyer import continuous_rotvec
    >>> angles = np.linspace(0.9, 1.1, 5) * np.pi            # through π about z
    >>> q = Rotation.from_rotvec(angles[:, None] * [0, 0, 1]).as_quat()
    >>> (continuous_rotvec(q)[:, 2] / np.pi).round(2)
    array([0.9 , 0.95, 1.  , 1.05, 1.1 ])
    """
    q = np.asarray(quaternions, dtype=float)
    if q.ndim < 2 or q.shape[-1] != 4:
        raise ValueError(f"quaternions must have shape (..., n_steps, 4); found {q.shape}.")
    lead = q.shape[:-1]
    r = Rotation.from_quat(q.reshape(-1, 4)).as_rotvec().reshape(lead + (3,))
    theta = np.linalg.norm(r, axis=-1)
    axis = r / np.where(theta > 0, theta, 1.0)[..., None]
    axis[theta == 0] = (1.0, 0.0, 0.0)  # identity: any axis, the angle is 0
    dots = np.sum(axis[..., 1:, :] * axis[..., :-1, :], axis=-1)
    sign = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=-1)
    sign = np.concatenate([np.ones(lead[:-1] + (1,)), sign], axis=-1)
    axis = sign[..., None] * axis
    phi = np.unwrap(sign * theta, period=_TWO_PI, axis=-1)
    if reference is not None:
        ref = np.asarray(reference, dtype=float).reshape(3)
        along = axis[..., 0, :] @ ref
        k = np.round((along - phi[..., 0]) / _TWO_PI)
        phi = phi + _TWO_PI * k[..., None]
    return phi[..., None] * axis


def quaternions_from_rotvec(rotvec):
    """Quaternions ``(x, y, z, w)`` of rotation-vector sequences, sign-continuous along them.

    The first quaternion of each sequence has ``w >= 0``; each next one is on the same side as
    the previous (positive dot product), as a robot controller expects.

    Parameters
    ----------
    rotvec : array-like of shape (..., n_steps, 3)

    Returns
    -------
    quaternions : ndarray of shape (..., n_steps, 4)

    Examples
    --------
    Two nearby orientations about z, 0.9 and 1.1 half turns, the second written with an angle
    below π the way :meth:`scipy.spatial.transform.Rotation.as_rotvec` gives it: scipy's
    quaternions (columns ``qz, qw``) jump to the other side, these do not.

    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from sklearn_tpgmr.adapters.sawyer import quaternions_from_rotvec
    >>> rotvec = np.outer([0.9, -0.9], [0.0, 0.0, np.pi])
    >>> Rotation.from_rotvec(rotvec).as_quat().round(3)[:, 2:]
    array([[ 0.988,  0.156],
           [-0.988,  0.156]])
    >>> quaternions_from_rotvec(rotvec).round(3)[:, 2:]
    array([[ 0.988,  0.156],
           [ 0.988, -0.156]])
    """
    r = np.asarray(rotvec, dtype=float)
    lead = r.shape[:-1]
    q = Rotation.from_rotvec(r.reshape(-1, 3)).as_quat().reshape(lead + (4,))
    dots = np.sum(q[..., 1:, :] * q[..., :-1, :], axis=-1)
    first = np.where(q[..., :1, 3] < 0, -1.0, 1.0)
    sign = np.concatenate([first, first * np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=-1)], -1)
    return q * sign[..., None]


# -- critical points -----------------------------------------------------------------------------
def critical_points(trajectories, *, threshold=0.5):
    """Start, grab (the hand closes) and place (the hand opens) points of trajectories.

    The hand counts as closed where its signal is above ``threshold``. The grab is the first
    crossing from open to closed, the place the first crossing back to open after it; their
    positions are interpolated linearly at the crossing between the two steps around it.

    Parameters
    ----------
    trajectories : array-like of shape (..., n_steps, 7) or (..., n_steps, 9)
        State trajectories ``[x, y, z, rx, ry, rz, hand]`` (what the adapter's ``transform``
        and the estimators' ``predict`` give) or poses ``[time, x, y, z, qx, qy, qz, qw,
        hand]`` (what ``inverse_transform`` gives); positions come out in the input's units.
    threshold : float, default=0.5
        Hand signal above which the hand is closed.

    Returns
    -------
    points : sklearn.utils.Bunch
        ``position`` of shape (..., 3, 3): start, grab and place positions (NaN where not
        found); ``index`` of shape (..., 3): the step at (start) or just after (grab, place) each
        point, -1 where not found; ``found`` of shape (..., 3), bool; ``names`` =
        ``("start", "grab", "place")``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.adapters.sawyer import critical_points
    >>> traj = np.zeros((5, 7))
    >>> traj[:, 0] = np.arange(5.0)                   # x moves 0, 1, 2, 3, 4
    >>> traj[:, 6] = [0, 0, 1, 1, 0]                  # close between 1 and 2, open between 3 and 4
    >>> points = critical_points(traj)
    >>> points.position[:, 0], points.index
    (array([0. , 1.5, 3.5]), array([0, 2, 4]))
    """
    Y = np.asarray(trajectories, dtype=float)
    if Y.ndim < 2 or Y.shape[-1] not in (7, 9):
        raise ValueError(
            "trajectories must have shape (..., n_steps, 7) (states) or (..., n_steps, 9) "
            f"(poses); found {Y.shape}."
        )
    lead = Y.shape[:-2]
    T = Y.shape[-2]
    if T < 2:
        raise ValueError(f"trajectories need at least 2 steps; found {T}.")
    Y = Y.reshape((-1, T, Y.shape[-1]))
    pos = Y[..., :3] if Y.shape[-1] == 7 else Y[..., 1:4]
    h = Y[..., -1]
    closed = h > threshold
    closes = ~closed[:, :-1] & closed[:, 1:]  # crossing between step j and j + 1
    opens = closed[:, :-1] & ~closed[:, 1:]
    grab_found = closes.any(axis=1)
    grab = np.argmax(closes, axis=1)
    after = np.arange(T - 1)[None, :] > grab[:, None]
    opens_after = opens & after & grab_found[:, None]
    place_found = opens_after.any(axis=1)
    place = np.argmax(opens_after, axis=1)
    rows = np.arange(Y.shape[0])

    def at_crossing(j):
        h0, h1 = h[rows, j], h[rows, j + 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.clip(np.nan_to_num((threshold - h0) / (h1 - h0)), 0.0, 1.0)
        return pos[rows, j] + f[:, None] * (pos[rows, j + 1] - pos[rows, j])

    found = np.stack([np.ones_like(grab_found), grab_found, place_found], axis=1)
    index = np.stack([np.zeros_like(grab), grab + 1, place + 1], axis=1)
    position = np.stack([pos[:, 0], at_crossing(grab), at_crossing(place)], axis=1)
    index = np.where(found, index, -1)
    position = np.where(found[..., None], position, np.nan)
    return Bunch(
        position=position.reshape(lead + (3, 3)),
        index=index.reshape(lead + (3,)),
        found=found.reshape(lead + (3,)),
        names=("start", "grab", "place"),
    )


# -- the transformer -----------------------------------------------------------------------------
class SawyerTrajectoryAdapter(TransformerMixin, BaseEstimator):
    """Sawyer end-effector recordings <-> fixed-length state trajectories.

    ``transform`` reads each recording (file, bag or array; see :func:`read_recording`), drops
    the rows with ``valid == false``, normalises its time to ``[0, 1]`` and resamples it at
    ``n_steps`` equally spaced instants: positions and hand signal by linear interpolation,
    orientations by spherical linear interpolation (:class:`scipy.spatial.transform.Slerp`).
    Orientations become rotation vectors kept continuous along each trajectory and across the
    recordings (see :func:`continuous_rotvec`), which is what the Gaussian models need: the
    paper's state ``[position, axis-angle, hand]`` (Sena et al. 2019, section V-C).
    ``inverse_transform`` turns states back into poses (positions, quaternions, hand) for replay.

    Parameters
    ----------
    n_steps : int, default=200
        Steps per state trajectory.
    hand : str, default="hand"
        Name of the hand-signal column in CSV logs (and of the last output feature).
    hand_join : {"previous", "linear", "nearest"}, default="previous"
        How a separate hand log (second CSV or bag topic) is sampled at the end-effector's time
        stamps; ``"previous"`` holds the last command, right for an open/close signal.
    hand_threshold : float, default=0.5
        Hand signal above which the hand is closed (for :meth:`critical_points`).
    time_column : str, default="%time"
        Time column of ``rostopic echo -p`` logs (``"%time"`` or ``"field.header.stamp"``,
        both nanoseconds); plain CSVs always use ``time`` (seconds).
    topic : str, default="/robot/limb/right/endpoint_state"
        Bag topic of the ``intera_core_msgs/EndpointState`` messages.
    hand_topic : str, default=None
        Bag topic of the hand signal (any message with a numeric ``data`` field).
    position_scale : float, default=1.0
        Factor from the recordings' position unit (metres for Sawyer logs) to the state's, e.g.
        100 for centimetres; frames from :meth:`frames_for` use the same unit, and
        ``inverse_transform`` divides it out again.
    orientation_reference : "mean", array-like of shape (4,) or None, default="mean"
        Orientation (quaternion ``x, y, z, w``) whose rotation vector the first step of every
        trajectory is brought near, so that all demonstrations land on the same side of the π
        wrap; ``"mean"`` learns it in ``fit`` (the mean orientation of all samples), ``None``
        uses scipy's rotation vectors (angle ``<= π``) for the first steps.
    duration : float, default=None
        Duration (seconds) given to the poses of ``inverse_transform``; ``None`` uses the
        median duration of the fitted recordings.

    Attributes
    ----------
    reference_rotvec_ : ndarray of shape (3,) or None
        Rotation vector of the orientation reference.
    durations_ : ndarray of shape (n_recordings,)
        Duration in seconds of each fitted recording (first to last valid sample).
    duration_ : float
        Duration used by ``inverse_transform``.

    See Also
    --------
    sklearn_tpgmr.compose.TransformedTrajectoryRegressor : this adapter in front of a model.
    sklearn_tpgmr.preprocessing.resample_demos : the same resampling for plain arrays.
    read_recording : one recording in the plain column layout.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
    >>> t = np.linspace(0.0, 2.0, 50)
    >>> rec = np.column_stack([t, 0.5 + 0.1 * t, 0 * t, 0.2 + 0 * t,      # x, y, z
    ...                        0 * t, 1 + 0 * t, 0 * t, 0 * t,           # pointing down
    ...                        (t > 1).astype(float)])                   # hand closes at 1 s
    >>> adapter = SawyerTrajectoryAdapter(n_steps=100)
    >>> states = adapter.fit_transform([rec, rec])
    >>> states.shape, adapter.get_feature_names_out().tolist()
    ((2, 100, 7), ['x', 'y', 'z', 'rx', 'ry', 'rz', 'hand'])
    >>> adapter.inverse_transform(states).shape      # time, x, y, z, qx, qy, qz, qw, hand
    (2, 100, 9)
    """

    _parameter_constraints: dict = {
        "n_steps": [Interval(numbers.Integral, 2, None, closed="left")],
        "hand": [str],
        "hand_join": [StrOptions({"previous", "linear", "nearest"})],
        "hand_threshold": [Interval(numbers.Real, None, None, closed="neither")],
        "time_column": [str],
        "topic": [str],
        "hand_topic": [str, None],
        "position_scale": [Interval(numbers.Real, 0.0, None, closed="neither")],
        "orientation_reference": [StrOptions({"mean"}), "array-like", None],
        "duration": [Interval(numbers.Real, 0.0, None, closed="neither"), None],
    }

    def __init__(
        self,
        n_steps=200,
        hand="hand",
        *,
        hand_join="previous",
        hand_threshold=0.5,
        time_column="%time",
        topic=ENDPOINT_TOPIC,
        hand_topic=None,
        position_scale=1.0,
        orientation_reference="mean",
        duration=None,
    ):
        self.n_steps = n_steps
        self.hand = hand
        self.hand_join = hand_join
        self.hand_threshold = hand_threshold
        self.time_column = time_column
        self.topic = topic
        self.hand_topic = hand_topic
        self.position_scale = position_scale
        self.orientation_reference = orientation_reference
        self.duration = duration

    # -- reading and resampling --------------------------------------------------------------
    def _read(self, X):
        """Validated recordings, one Bunch (time, position, quaternion, hand) each."""
        if _is_path(X) or isinstance(X, dict):
            raise ValueError(
                "X must be a sequence of recordings (a list of files, bags, arrays or dicts, or "
                f"an array of shape (n_recordings, n_samples, 9)); found a single "
                f"{type(X).__name__}: wrap it in a list."
            )
        if isinstance(X, np.ndarray) and X.dtype != object and X.ndim != 3:
            raise ValueError(
                "X must be a sequence of recordings or an array of shape (n_recordings, "
                f"n_samples, 9); found an array of shape {X.shape}."
                + (" A single recording needs a leading axis: X[None]." if X.ndim == 2 else "")
            )
        try:
            n = len(X)
        except TypeError:
            raise TypeError(
                f"X must be a sequence of recordings; found {type(X).__name__}."
            ) from None
        if n == 0:
            raise ValueError("X must hold at least one recording; found none.")
        params = self.get_params()
        return [_load(X[m], m, params) for m in range(n)]

    def _resample(self, recordings):
        """Positions ``(n, T, 3)``, quaternions ``(n, T, 4)`` and hand ``(n, T)`` on the grid."""
        grid = np.linspace(0.0, 1.0, self.n_steps)
        pos, quat, hand = [], [], []
        for r in recordings:  # one interpolation per recording
            u = r.time / r.time[-1]
            pos.append(interpolate_rows(u, r.position, grid))
            hand.append(interpolate_rows(u, r.hand, grid))
            quat.append(Slerp(u, Rotation.from_quat(r.quaternion))(grid).as_quat())
        return np.stack(pos), np.stack(quat), np.stack(hand)

    def _fit(self, recordings):
        self.durations_ = np.array([r.time[-1] for r in recordings])
        self.duration_ = float(
            np.median(self.durations_) if self.duration is None else self.duration
        )
        ref = self.orientation_reference
        if ref is None:
            self.reference_rotvec_ = None
        elif isinstance(ref, str):  # "mean"
            quats = np.concatenate([r.quaternion for r in recordings])
            self.reference_rotvec_ = Rotation.from_quat(quats).mean().as_rotvec()
        else:
            q = np.asarray(ref, dtype=float)
            if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-6:
                raise ValueError(
                    "orientation_reference must be 'mean', None or a quaternion (x, y, z, w) of "
                    f"shape (4,); found {ref!r}."
                )
            self.reference_rotvec_ = Rotation.from_quat(q).as_rotvec()
        return self

    def _states(self, recordings):
        pos, quat, hand = self._resample(recordings)
        rotvec = continuous_rotvec(quat, self.reference_rotvec_)
        return np.concatenate([pos * self.position_scale, rotvec, hand[..., None]], axis=-1)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Learn the orientation reference and the recordings' durations.

        Parameters
        ----------
        X : sequence of recordings
            Files (``rostopic echo -p`` CSV, plain CSV, ROS bag), ``(endpoint_csv,
            hand_csv)`` pairs, arrays ``(n_samples, 9)`` or dicts; or an array
            ``(n_recordings, n_samples, 9)``.
        y : None
            Ignored.

        Returns
        -------
        self : SawyerTrajectoryAdapter
        """
        return self._fit(self._read(X))

    @_fit_context(prefer_skip_nested_validation=True)
    def fit_transform(self, X, y=None):
        """Fit and transform, reading every recording once.

        Parameters
        ----------
        X : sequence of recordings
        y : None
            Ignored.

        Returns
        -------
        states : ndarray of shape (n_recordings, n_steps, 7)
        """
        recordings = self._read(X)
        return self._fit(recordings)._states(recordings)

    def transform(self, X):
        """Resample recordings into state trajectories ``[x, y, z, rx, ry, rz, hand]``.

        Parameters
        ----------
        X : sequence of recordings
            As for :meth:`fit`.

        Returns
        -------
        states : ndarray of shape (n_recordings, n_steps, 7)
            Positions (times ``position_scale``), continuous rotation vectors (radians) and the
            hand signal at ``n_steps`` equally spaced instants of normalised time.
        """
        check_is_fitted(self)
        return self._states(self._read(X))

    def resample(self, X):
        """Recordings resampled to ``n_steps``, in the plain pose layout (no rotation vectors).

        What ``inverse_transform(transform(X))`` gives back: use it to compare a round trip.

        Parameters
        ----------
        X : sequence of recordings

        Returns
        -------
        poses : ndarray of shape (n_recordings, n_steps, 9)
            ``time`` (normalised time times each recording's own duration), positions in the
            recordings' unit, Slerp-interpolated quaternions, hand.
        """
        recordings = self._read(X)
        pos, quat, hand = self._resample(recordings)
        grid = np.linspace(0.0, 1.0, self.n_steps)
        t = grid[None, :] * np.array([r.time[-1] for r in recordings])[:, None]
        return np.concatenate([t[..., None], pos, quat, hand[..., None]], axis=-1)

    def inverse_transform(self, X, *, path=None):
        """Turn state trajectories back into poses, optionally written as plain CSVs.

        Parameters
        ----------
        X : array-like of shape (n_trajectories, n_steps, 7) or (n_steps, 7)
            State trajectories, e.g. a model's ``predict`` output.
        path : str, path-like or sequence of them, default=None
            Where to write the poses as plain CSVs (``time,x,y,z,qx,qy,qz,qw,hand``, ready to
            replay): a directory (files ``demo_000.csv``, ...) or one file name per trajectory.

        Returns
        -------
        poses : ndarray of shape (n_trajectories, n_steps, 9) or (n_steps, 9)
            ``time`` (``np.linspace(0, duration_, n_steps)``), positions in the recordings' unit,
            unit quaternions ``(x, y, z, w)`` (sign-continuous, first with ``w >= 0``), hand.
        """
        check_is_fitted(self)
        S = np.asarray(X, dtype=float)
        single = S.ndim == 2
        if single:
            S = S[None]
        if S.ndim != 3 or S.shape[-1] != 7:
            raise ValueError(
                "X must be state trajectories of shape (n_trajectories, n_steps, 7) "
                f"[x, y, z, rx, ry, rz, hand]; found shape {np.shape(X)}."
            )
        if not np.all(np.isfinite(S)):
            raise ValueError("X must be finite; found NaN or inf.")
        n, T, _ = S.shape
        t = np.broadcast_to(np.linspace(0.0, self.duration_, T)[None, :, None], (n, T, 1))
        poses = np.concatenate(
            [t, S[..., :3] / self.position_scale, quaternions_from_rotvec(S[..., 3:6]), S[..., 6:]],
            axis=-1,
        )
        if path is not None:
            self._write(poses, path)
        return poses[0] if single else poses

    def _write(self, poses, path):
        if _is_path(path):
            directory = Path(path)
            if directory.suffix == ".csv" and poses.shape[0] == 1:
                files = [directory]
            else:
                files = [directory / f"demo_{m:03d}.csv" for m in range(poses.shape[0])]
        else:
            files = [Path(p) for p in path]
            if len(files) != poses.shape[0]:
                raise ValueError(
                    f"path lists {len(files)} files for {poses.shape[0]} trajectories."
                )
        for file, pose in zip(files, poses, strict=True):
            write_recording(file, pose, hand=self.hand)
        return files

    def get_feature_names_out(self, input_features=None):
        """Names of the state features: ``x, y, z, rx, ry, rz`` and the hand column's name.

        Parameters
        ----------
        input_features : None
            Ignored (recordings have no feature names to pass through).

        Returns
        -------
        names : ndarray of str, shape (7,)
        """
        return np.asarray(["x", "y", "z", "rx", "ry", "rz", self.hand], dtype=object)

    # -- task frames and evaluation ----------------------------------------------------------
    def frames_for(self, targets, *fixed):
        """Task frames for the paper's Sawyer set-up: ``A = I``, ``b = [p, 0, 0, 0, 0]``.

        Parameters
        ----------
        targets : array-like of shape (n, 3) or (n, k, 3)
            Positions that change per demonstration or query, e.g. plant positions (in the
            recordings' unit).
        *fixed : array-like of shape (3,) or (n, 3)
            More frame positions, e.g. the bucket and the start (home) position; each adds one
            frame after the targets'.

        Returns
        -------
        frames : ndarray of shape (n, P, 8, 8)
            Homogeneous frames over the state ``[x, y, z, rx, ry, rz, hand]``: identity
            orientation, origin at the position (scaled by ``position_scale``), zero offset on
            the orientation and hand.

        Examples
        --------
        >>> import numpy as np
        >>> from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
        >>> plants = np.array([[0.6, 0.0, 0.0], [0.7, 0.1, 0.0]])
        >>> F = SawyerTrajectoryAdapter().frames_for(plants, [0.3, -0.5, 0.1], [0.45, 0.15, 0.3])
        >>> F.shape, F[1, 0, :3, 7].tolist()
        ((2, 3, 8, 8), [0.7, 0.1, 0.0])
        """
        t = np.asarray(targets, dtype=float)
        if t.ndim == 1:
            t = t[None]
        if t.ndim == 2:
            t = t[:, None, :]
        if t.ndim != 3 or t.shape[-1] != 3:
            raise ValueError(f"targets must have shape (n, 3) or (n, k, 3); found {t.shape}.")
        parts = [t]
        for j, f in enumerate(fixed):
            f = np.asarray(f, dtype=float)
            if f.shape not in ((3,), (t.shape[0], 3)):
                raise ValueError(
                    f"fixed position {j} must have shape (3,) or ({t.shape[0]}, 3); found "
                    f"{f.shape}."
                )
            parts.append(np.broadcast_to(f, (t.shape[0], 3))[:, None, :])
        positions = np.concatenate(parts, axis=1) * self.position_scale
        if not np.all(np.isfinite(positions)):
            raise ValueError("frame positions must be finite; found NaN or inf.")
        return from_pose(positions, n_extra_dims=4)

    def critical_points(self, trajectories):
        """Start, grab and place points (see :func:`critical_points`), at ``hand_threshold``.

        Parameters
        ----------
        trajectories : array-like of shape (..., n_steps, 7) or (..., n_steps, 9)
            States or poses.

        Returns
        -------
        points : sklearn.utils.Bunch
            ``position`` (..., 3, 3), ``index`` (..., 3), ``found`` (..., 3), ``names``.
        """
        return critical_points(trajectories, threshold=self.hand_threshold)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        tags.input_tags.string = True
        return tags
