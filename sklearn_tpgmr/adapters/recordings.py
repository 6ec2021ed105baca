"""Sawyer recordings: one demonstration as the robot logged it, read from any source or written.

A recording is one demonstration as the robot logged it: time stamps, end-effector positions,
orientations as quaternions ``(x, y, z, w)`` and a hand (gripper) signal, at whatever rate and
length. :func:`read_recording` reads one into the plain column layout, :func:`write_recording`
writes one as a plain CSV; :class:`~sklearn_tpgmr.adapters.SawyerTrajectoryAdapter` reads sets
of them.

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

from pathlib import Path

import numpy as np
from sklearn.utils import Bunch

from .._validation import MAX_ABS_VALUE
from ._bags import (
    ENDPOINT_STATE_DEFINITION,
    ENDPOINT_STATE_TYPE,
    ENDPOINT_TOPIC,
    is_bag,
    read_bag,
)
from ._csv import read_csv_recording, read_hand_csv
from ._hand import join_hand
from ._raw import PLAIN_COLUMNS, Raw, fail, is_path, relative_seconds

__all__ = [
    "ENDPOINT_STATE_DEFINITION",
    "ENDPOINT_STATE_TYPE",
    "ENDPOINT_TOPIC",
    "PLAIN_COLUMNS",
    "read_recording",
    "write_recording",
]


def _from_array(value, source):
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{source} must be an array of numbers ({exc}).") from None
    if array.ndim != 2 or array.shape[1] != len(PLAIN_COLUMNS):
        raise fail(
            source,
            f"an in-memory recording must have shape (n_samples, {len(PLAIN_COLUMNS)}) with "
            f"columns {', '.join(PLAIN_COLUMNS)}; found shape {array.shape}.",
        )
    if array.shape[0] == 0:
        raise fail(source, "the recording is empty.")
    n = array.shape[0]
    return Raw(source, array[:, 0], 1.0, array[:, 1:8], array[:, 8], None, np.arange(n), "row")


def _from_dict(value, source):
    missing = [k for k in ("time", "position", "orientation", "hand") if k not in value]
    if missing:
        raise fail(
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
            raise fail(source, f"{name!r} must have shape {shape}; found {arr.shape}.")
    if hand.shape != (n,):
        raise fail(source, f"'hand' must have shape ({n},); found {hand.shape}.")
    if n == 0:
        raise fail(source, "the recording is empty.")
    valid = value.get("valid")
    valid = None if valid is None else np.asarray(valid, dtype=bool).reshape(-1)
    if valid is not None and valid.shape != (n,):
        raise fail(source, f"'valid' must have shape ({n},); found {valid.shape}.")
    return Raw(source, t, 1.0, np.hstack([pos, quat]), hand, valid, np.arange(n), "row")


def load_recording(recording, index, params):
    """Any supported recording -> a validated ``Raw`` with valid rows only."""
    source = f"recording {index}"
    hand_file = None
    if isinstance(recording, tuple) and len(recording) == 2 and all(map(is_path, recording)):
        recording, hand_file = recording
    if is_path(recording):
        path = Path(recording)
        hand_log = None
        if is_bag(path):
            raw, hand_log = read_bag(
                path,
                topic=params["topic"],
                hand_topic=params["hand_topic"],
                time_column=params["time_column"],
            )
        else:
            raw = read_csv_recording(path, hand=params["hand"], time_column=params["time_column"])
        source = raw.source
        if hand_file is not None:
            hand_log = read_hand_csv(
                hand_file, hand=params["hand"], time_column=params["time_column"]
            )
            source = f"{raw.source} (hand signal {hand_file})"
        if hand_log is not None:
            raw.hand = join_hand(raw, hand_log, source, params["hand_join"])
            raw.source = source
        elif raw.hand is None:
            where = (
                "set hand_topic to the bag's hand-signal topic"
                if is_bag(path)
                else f"add a {params['hand']!r} column, or pass (endpoint_csv, hand_csv)"
            )
            raise fail(raw.source, f"missing hand signal: no column {params['hand']!r}; {where}.")
    elif isinstance(recording, dict):
        raw = _from_dict(recording, source)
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
        raise fail(src, f"needs at least 2 samples{extra}; found {t.shape[0]}.")
    values = np.column_stack([t.astype(float), pose, hand])
    finite = np.all(np.isfinite(values) & (np.abs(values) <= MAX_ABS_VALUE), axis=1)
    if not np.all(finite):
        k, n_bad = int(np.argmax(~finite)), int(np.count_nonzero(~finite))
        names = np.array(("time",) + PLAIN_COLUMNS[1:8] + ("hand",))
        bad = ", ".join(names[~np.isfinite(values[k])])
        if np.all(np.isfinite(values[k])):
            bad = ", ".join(names[np.abs(values[k]) > MAX_ABS_VALUE])
            raise fail(
                src,
                f"values beyond +-{MAX_ABS_VALUE:.0e} at {raw.row_word} {rows[k]} ({bad}): not a "
                "pose in any unit.",
            )
        raise fail(
            src,
            f"NaN or missing (or infinite) values in {n_bad} row{'s' if n_bad > 1 else ''}, the "
            f"first at {raw.row_word} {rows[k]} ({bad}).",
        )
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        what = "repeats the time stamp of" if dt[k] == 0 else "goes back in time from"
        raise fail(
            src,
            f"time is not strictly increasing: {raw.row_word} {rows[k + 1]} {what} "
            f"{raw.row_word} {rows[k]} ({t[k + 1]} after {t[k]}).",
        )
    norms = np.linalg.norm(pose[:, 3:], axis=1)
    if np.any(norms < 1e-6):
        k = int(np.argmax(norms < 1e-6))
        raise fail(src, f"zero quaternion at {raw.row_word} {rows[k]}.")
    seconds = relative_seconds(t, raw.per_second, t[0], raw.per_second)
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
    r = load_recording(recording, 0, params)
    return np.column_stack([r.time, r.position, r.quaternion, r.hand])


def write_recording(path, recording, *, hand="hand", extra=()):
    """Write one recording ``(n_samples, 9)`` as a plain CSV ``time,x,y,z,qx,qy,qz,qw,hand``.

    Values are written with 17 significant digits, so reading the file back gives the same
    floats.

    Parameters
    ----------
    path : str or path-like
    recording : array-like of shape (n_samples, 9)
    hand : str, default="hand"
        Header of the hand column.
    extra : sequence of str, default=()
        Headers of more columns after the nine (``recording`` then has ``9 + len(extra)``), e.g.
        ``("vx", "vy", "vz")`` for velocities; readers ignore them.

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
    n_columns = len(PLAIN_COLUMNS) + len(extra)
    if recording.ndim != 2 or recording.shape[1] != n_columns:
        raise ValueError(
            f"recording must have shape (n_samples, {n_columns}); found {recording.shape}."
        )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = ",".join(PLAIN_COLUMNS[:-1] + (hand, *extra))
    np.savetxt(path, recording, delimiter=",", header=header, comments="", fmt="%.17g")
    return path
