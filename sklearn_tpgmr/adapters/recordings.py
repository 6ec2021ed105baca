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

import warnings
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
from ._columns import (
    DataFrameTable,
    hand_log_from_table,
    is_dataframe,
    looks_like_hand_log,
    recording_from_table,
)
from ._csv import CsvTable
from ._hand import join_hand
from ._raw import PLAIN_COLUMNS, Raw, fail, is_path, relative_seconds

# Plausible time spans of a robot log; outside them the time column's unit is probably not the
# one assumed (nanoseconds read as seconds, milliseconds as seconds, seconds as nanoseconds).
_MIN_DURATION, _MAX_DURATION = 1e-3, 86400.0
_MIN_INTERVAL, _MAX_INTERVAL = 1e-5, 5.0

__all__ = [
    "ENDPOINT_STATE_DEFINITION",
    "ENDPOINT_STATE_TYPE",
    "ENDPOINT_TOPIC",
    "PLAIN_COLUMNS",
    "read_recording",
    "write_recording",
]


def _from_array(value, source, hand):
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{source} must be an array of numbers ({exc}).") from None
    widths = (8, 9) if hand is None else (9,)  # without a gripper the hand column may be absent
    if array.ndim != 2 or array.shape[1] not in widths:
        raise fail(
            source,
            f"an in-memory recording must have shape (n_samples, {len(PLAIN_COLUMNS)}) with "
            f"columns {', '.join(PLAIN_COLUMNS)}"
            + (" (or 8 without the hand)" if hand is None else "")
            + f"; found shape {array.shape}.",
        )
    if array.shape[0] == 0:
        raise fail(source, "the recording is empty.")
    n = array.shape[0]
    h = array[:, 8] if array.shape[1] == 9 else None
    return Raw(source, array[:, 0], 1.0, array[:, 1:8], h, None, np.arange(n), "row")


def _from_dict(value, source, hand):
    needed = ("time", "position", "orientation") + (("hand",) if hand is not None else ())
    missing = [k for k in needed if k not in value]
    if missing:
        raise fail(
            source,
            f"missing key(s) {', '.join(missing)}; an in-memory recording needs 'time', "
            "'position', 'orientation' (quaternions x, y, z, w) and 'hand' (unless hand=None).",
        )
    t = np.asarray(value["time"], dtype=float).reshape(-1)
    n = t.shape[0]
    arrays = {k: np.asarray(value[k], dtype=float) for k in ("position", "orientation")}
    if hand is not None:
        arrays["hand"] = np.asarray(value["hand"], dtype=float).reshape(-1)
    if value.get("valid") is not None:
        arrays["valid"] = np.asarray(value["valid"], dtype=bool).reshape(-1)
    shapes = {"position": (n, 3), "orientation": (n, 4), "hand": (n,), "valid": (n,)}
    for name, arr in arrays.items():
        if arr.shape != shapes[name]:
            raise fail(source, f"{name!r} must have shape {shapes[name]}; found {arr.shape}.")
    if n == 0:
        raise fail(source, "the recording is empty.")
    pose = np.hstack([arrays["position"], arrays["orientation"]])
    h, valid = arrays.get("hand"), arrays.get("valid")
    return Raw(source, t, 1.0, pose, h, valid, np.arange(n), "row")


def _is_table(value):
    return is_path(value) or is_dataframe(value)


def _split_pair(recording):
    """``(recording, hand source)`` of an ``(endpoint, hand log)`` pair, else ``(it, None)``."""
    if isinstance(recording, tuple) and len(recording) == 2 and all(map(_is_table, recording)):
        return recording
    return recording, None


def _read_source(recording, source, params):
    """The recording as read, its hand log (bags with a hand topic), whether it is a bag."""
    hand, time_column = params["hand"], params["time_column"]
    if is_path(recording):
        path = Path(recording)
        if is_bag(path):
            raw, hand_log = read_bag(
                path,
                topic=params["topic"],
                hand_topic=params["hand_topic"],
                time_column=time_column,
            )
            return raw, hand_log, True
        table = CsvTable(path)
    elif is_dataframe(recording):
        table = DataFrameTable(recording, source)
    elif isinstance(recording, dict):
        return _from_dict(recording, source, hand), None, False
    else:
        return _from_array(recording, source, hand), None, False
    return recording_from_table(table, hand=hand, time_column=time_column), None, False


def _missing_hand(raw, bag, hand):
    where = (
        "set hand_topic to the bag's hand-signal topic"
        if bag
        else f"add a {hand!r} column, or pass (endpoint_csv, hand_csv)"
    )
    return fail(
        raw.source,
        f"missing hand signal: no column {hand!r}; {where} (hand=None reads recordings without "
        "a gripper).",
    )


def load_recording(recording, index, params):
    """Any supported recording -> a validated ``Bunch`` with valid rows only."""
    source = f"recording {index}"
    recording, hand_source = _split_pair(recording)
    raw, hand_log, bag = _read_source(recording, source, params)
    hand_time = "%time" if bag else raw.time_name
    if hand_source is not None and params["hand"] is not None:
        table = (
            DataFrameTable(hand_source, f"{source} (hand signal)")
            if is_dataframe(hand_source)
            else CsvTable(hand_source)
        )
        hand_log = hand_log_from_table(
            table, hand=params["hand"], time_column=params["time_column"]
        )
        hand_time = hand_log[4]
        raw.source = f"{raw.source} (hand signal {table.source})"
    if params["hand"] is None:
        raw.hand = None  # a recording without a gripper: no hand feature
    elif hand_log is not None:
        raw.hand = join_hand(
            raw,
            hand_log[:4],
            raw.source,
            params["hand_join"],
            params["hand_initial"],
            (raw.time_name, hand_time),
        )
    elif raw.hand is None:
        raise _missing_hand(raw, bag, params["hand"])
    return _validate(raw)


def _check_finite(raw, t, pose, hand, rows):
    columns = [t.astype(float)] + list(pose.T) + ([] if hand is None else [hand])
    finite = np.ones(t.shape[0], dtype=bool)
    for column in columns:  # column by column: no (n, 9) copy of a long log
        finite &= np.abs(column) <= MAX_ABS_VALUE  # False for NaN too
    if np.all(finite):
        return
    k, n_bad = int(np.argmax(~finite)), int(np.count_nonzero(~finite))
    values = np.array([column[k] for column in columns])[None]
    names = np.array(("time",) + PLAIN_COLUMNS[1:8] + ("hand",))[: values.shape[1]]
    k_row, k = k, 0
    bad = ", ".join(names[~np.isfinite(values[k])])
    if np.all(np.isfinite(values[k])):
        bad = ", ".join(names[np.abs(values[k]) > MAX_ABS_VALUE])
        raise fail(
            raw.source,
            f"values beyond +-{MAX_ABS_VALUE:.0e} at {raw.row_word} {rows[k_row]} ({bad}): not a "
            "pose in any unit.",
        )
    raise fail(
        raw.source,
        f"NaN or missing (or infinite) values in {n_bad} row{'s' if n_bad > 1 else ''}, the "
        f"first at {raw.row_word} {rows[k_row]} ({bad}).",
    )


def _check_time_units(raw, seconds):
    """Warn on durations or sample rates no robot log has: a time column read in a wrong unit."""
    duration, interval = seconds[-1], float(np.median(np.diff(seconds)))
    unit = "nanoseconds" if raw.per_second == 1e9 else "seconds"
    problem = None
    if not _MIN_DURATION <= duration <= _MAX_DURATION:
        problem = f"a duration of {duration:.3g} s"
    elif not _MIN_INTERVAL <= interval <= _MAX_INTERVAL:
        problem = f"a median sample interval of {interval:.3g} s ({1 / interval:.3g} Hz)"
    if problem is not None:
        warnings.warn(
            f"{raw.source}: column {raw.time_name!r}, read as {unit}, gives {problem}: is the "
            "column in another unit (ROS '%time' and '*.stamp' count nanoseconds, 'time' counts "
            "seconds)?",
            stacklevel=4,
        )


def _validate(raw):
    src = raw.source
    keep = np.ones(raw.t.shape[0], dtype=bool) if raw.valid is None else raw.valid
    t, pose, rows = raw.t[keep], raw.pose[keep], raw.rows[keep]
    hand = None if raw.hand is None else raw.hand[keep]
    if t.shape[0] < 2:
        dropped = int(np.count_nonzero(~keep))
        extra = f" after dropping {dropped} invalid (valid == false) rows" if dropped else ""
        raise fail(src, f"needs at least 2 samples{extra}; found {t.shape[0]}.")
    _check_finite(raw, t, pose, hand, rows)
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
    _check_time_units(raw, seconds)
    if hand is not None and np.all(hand == hand[0]):
        warnings.warn(
            f"{src}: the hand signal never changes (always {hand[0]:g}): no grab or place can be "
            "found in it. A gripper topic that publishes only on change needs a message during "
            "the recording; hand=None reads recordings without a gripper.",
            stacklevel=4,
        )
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
    hand_initial="opposite",
):
    r"""Read one Sawyer recording into the plain column layout, invalid rows dropped.

    Parameters
    ----------
    source : str, path-like, pandas.DataFrame, ndarray or dict
        A ``rostopic echo -p`` CSV, a plain CSV, a ROS 1 bag (``.bag``), a ROS 2 bag
        (directory, ``.db3`` or ``.mcap``), a DataFrame of one of the CSV layouts (columns read
        by name), an array ``(n_samples, 9)`` or a dict (see the module docstring).
    hand : str or None, default="hand"
        Name of the hand-signal column (in the CSV, or in the hand log); ``None`` for a
        recording without a gripper (no hand column is read or returned).
    hand_source : str, path-like or pandas.DataFrame, default=None
        A second log holding the hand signal (``hand`` column, else ``field.data``, numbers or
        ``True`` / ``False``), joined to ``source`` by time (its time stamps must be on the same
        clock: ``%time`` nanoseconds, or ``time`` in seconds; time ranges that do not overlap
        are an error).
    time_column : str, default="%time"
        Time column of ``rostopic echo -p`` logs (``"%time"``, the receipt time, or
        ``"field.header.stamp"``); for bags, ``"...stamp"`` means the header stamp instead of
        the record time.
    topic, hand_topic : str, default="/robot/limb/right/endpoint_state", None
        Bag topics of the end-effector state and of the hand signal (a message with ``data``).
    hand_join : {"previous", "linear", "nearest"}, default="previous"
        How a separate hand log is sampled at the state's time stamps: the last value at or
        before each stamp (a command signal), linear interpolation, or the nearest value.
    hand_initial : "opposite", "first" or float, default="opposite"
        The hand before a separate log's first message. Gripper topics that publish only on
        change first publish the first *change*, so by default the hand is the opposite state
        before it (``1 - v`` for a 0 / 1 signal; the log's other level); a first message that
        comes with the recording's first three samples is the initial state and holds from the
        start. ``"first"`` always holds the first message's value; a number is the value.

    Returns
    -------
    recording : ndarray of shape (n_samples, 9), or (n_samples, 8) when ``hand=None``
        Columns ``time, x, y, z, qx, qy, qz, qw, hand``; time in seconds from the first valid
        sample.

    Warns
    -----
    UserWarning
        When the hand signal never changes (no grab or place can be found), and when the time
        column gives an implausible duration or sample rate for a robot log (its unit is
        probably not the one assumed; the message names the column).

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
        hand=hand,
        time_column=time_column,
        topic=topic,
        hand_topic=hand_topic,
        hand_join=hand_join,
        hand_initial=hand_initial,
    )
    r = load_recording(recording, 0, params)
    return np.column_stack([r.time, r.position, r.quaternion] + ([] if hand is None else [r.hand]))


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


def _single_pair_hint(X):
    """A message for ``X = (endpoint, hand_log)`` passed without its list, else None."""
    if not (isinstance(X, tuple) and len(X) == 2 and all(map(is_path, X))):
        return None
    second = Path(X[1])
    if is_bag(second) or not second.is_file():
        return None
    try:
        if not looks_like_hand_log(CsvTable(second)):
            return None
    except ValueError:
        return None
    return (
        f"X looks like a single (endpoint log, hand log) pair, {X!r}: a sequence of recordings "
        f"is expected, so pass [({str(X[0])!r}, {str(X[1])!r})] (a list of pairs)."
    )


def read_many(X, params):
    """The recordings of ``X`` (any sequence of them, or a 3-D array), validated, in order."""
    if is_path(X) or isinstance(X, dict) or is_dataframe(X):
        raise ValueError(
            "X must be a sequence of recordings (a list of files, bags, DataFrames, arrays or "
            f"dicts, or an array of shape (n_recordings, n_samples, 9)); found a single "
            f"{type(X).__name__}: wrap it in a list."
        )
    hint = _single_pair_hint(X)
    if hint is not None:
        raise ValueError(hint)
    if isinstance(X, np.ndarray) and X.dtype.kind in "US":  # an array of paths
        X = X.tolist()
    elif isinstance(X, np.ndarray) and X.dtype != object and X.ndim != 3:
        raise ValueError(
            "X must be a sequence of recordings or an array of shape (n_recordings, "
            f"n_samples, 9); found an array of shape {X.shape}."
            + (" A single recording needs a leading axis: X[None]." if X.ndim == 2 else "")
        )
    try:
        items = list(X)  # by position: a pandas Series of paths may have any index
    except TypeError:
        raise TypeError(f"X must be a sequence of recordings; found {type(X).__name__}.") from None
    if not items:
        raise ValueError("X must hold at least one recording; found none.")
    return [load_recording(item, m, params) for m, item in enumerate(items)]
