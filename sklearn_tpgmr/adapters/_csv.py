"""CSV logs: ``rostopic echo -p`` endpoint and hand-signal logs, plain recordings (private)."""

import csv
from pathlib import Path

import numpy as np

from ._raw import PLAIN_COLUMNS, Raw, fail

_ROSTOPIC_POSE = tuple(f"field.pose.position.{a}" for a in "xyz") + tuple(
    f"field.pose.orientation.{a}" for a in "xyzw"
)
_ROSTOPIC_VALID = "field.valid"
_ROSTOPIC_DATA = "field.data"
_TRUE = {"true", "1", "1.0"}
_FALSE = {"false", "0", "0.0"}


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
        raise fail(
            path,
            f"not a text CSV file: byte {exc.object[exc.start]:#04x} at offset {exc.start} is not "
            "UTF-8 text (a binary file, or a ROS bag without the .bag suffix?).",
        ) from None
    except csv.Error as exc:
        raise fail(path, f"line {reader.line_num} is not valid CSV ({exc}).") from None
    numbered = [(k + 1, row) for k, row in enumerate(lines) if any(c.strip() for c in row)]
    if not numbered:
        raise fail(path, "the file is empty (no header, no data).")
    header = [c.strip() for c in numbered[0][1]]
    body = numbered[1:]
    if not body:
        raise fail(path, "the file has a header but no data rows.")
    for line, row in body:
        if len(row) != len(header):
            raise fail(
                path, f"line {line} has {len(row)} fields, but the header has {len(header)}."
            )
    return header, [row for _, row in body], np.array([line for line, _ in body])


def _column(header, rows, name):
    return [row[header.index(name)].strip() for row in rows]


def _require(path, header, names, kind):
    missing = [n for n in names if n not in header]
    if missing:
        shown = ", ".join(header[:14]) + (", ..." if len(header) > 14 else "")
        raise fail(
            path, f"missing column(s) {', '.join(missing)} for a {kind}; found columns: {shown}."
        )


def _floats(path, name, values, lines):
    out = np.empty(len(values))
    for k, v in enumerate(values):
        try:
            out[k] = float(v) if v != "" else np.nan
        except ValueError:
            raise fail(path, f"line {lines[k]}, column {name!r}: {v!r} is not a number.") from None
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
            raise fail(path, f"line {lines[k]}, column {name!r}: {v!r} is not a boolean.")
    return out


def _per_second(name):
    """ROS time columns (``%time``, ``*.stamp``) count nanoseconds; others count seconds."""
    return 1e9 if name.startswith("%time") or name.endswith("stamp") else 1.0


def read_csv_recording(path, *, hand, time_column):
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
    return Raw(str(path), t, _per_second(tcol), pose, h, valid, lines, "line")


def read_hand_csv(path, *, hand, time_column):
    """A hand-signal log: times and values (``hand`` column, else ``field.data``)."""
    header, rows, lines = _read_csv(path)
    tcol = next((c for c in (time_column, "%time", "time") if c in header), None)
    vcol = next((c for c in (hand, _ROSTOPIC_DATA) if c in header), None)
    if tcol is None or vcol is None:
        raise fail(
            path,
            f"missing column(s) for a hand-signal log: needs a time column ({time_column!r}, "
            f"'%time' or 'time') and a value column ({hand!r} or {_ROSTOPIC_DATA!r}); found "
            f"columns: {', '.join(header[:14])}.",
        )
    t = _times(path, tcol, _column(header, rows, tcol), lines)
    h = _floats(path, vcol, _column(header, rows, vcol), lines)
    return t, _per_second(tcol), h, lines
