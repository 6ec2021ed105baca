"""Tables of named columns -> recordings: the log layouts, shared by CSV files and DataFrames.

A *table* is anything with ``source``, ``header`` (the column names), ``row_word`` ("line" for
files, "row" for DataFrames) and ``columns(spec)``, which returns the named columns parsed by kind
(``"time"``, ``"float"``, ``"hand"``, ``"bool"``) and the rows' numbers for messages. The layouts
below pick the columns: a ``rostopic echo -p`` endpoint log, a plain recording, a hand-signal log.
"""

import numpy as np

from ._raw import PLAIN_COLUMNS, Raw, fail

ROSTOPIC_POSE = tuple(f"field.pose.position.{a}" for a in "xyz") + tuple(
    f"field.pose.orientation.{a}" for a in "xyzw"
)
_ROSTOPIC_VALID = "field.valid"
_ROSTOPIC_DATA = "field.data"
_TRUE = {"true", "1", "1.0"}
_FALSE = {"false", "0", "0.0"}


# -- values, one at a time (DataFrames of strings, and the exact fallback of the CSV reader) ------
def number(text):
    """A float from its text, stricter than ``float``: no ``1_0`` (Python reads 10.0), no
    non-ASCII digits; an empty field is NaN (a missing value, reported by the validation)."""
    text = text.strip()
    if text == "":
        return np.nan
    if "_" in text or not text.isascii():
        raise ValueError(text)
    return float(text)


def hand_value(text):
    """A hand sample: a number, or ``True`` / ``False`` (``std_msgs/Bool`` logs) as 1 / 0."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return float(low == "true")
    return number(text)


def boolean(text):
    low = text.strip().lower()
    if low in _TRUE:
        return True
    if low in _FALSE:
        return False
    raise ValueError(text)


def _is_integer(text):
    text = text.strip()
    return text.lstrip("+-").isdigit() and text.isascii()


def parse(values, kind, *, source, name, rows, row_word):
    """Strings of one column -> an array of ``kind``, errors naming the row and the column."""
    if kind == "time" and all(_is_integer(v) for v in values):
        try:  # integer stamps (nanoseconds) kept exact
            return np.array([int(v) for v in values], dtype=np.int64)
        except OverflowError:
            pass
    convert, what = {
        "time": (number, "a number"),
        "float": (number, "a number"),
        "hand": (hand_value, "a number or a boolean"),
        "bool": (boolean, "a boolean"),
    }[kind]
    out = np.empty(len(values), dtype=bool if kind == "bool" else float)
    for k, v in enumerate(values):
        try:
            out[k] = convert(v)
        except (ValueError, OverflowError):
            raise fail(
                source, f"{row_word} {rows[k]}, column {name!r}: {v!r} is not {what}."
            ) from None
    return out


# -- pandas DataFrames ---------------------------------------------------------------------------
def is_dataframe(value):
    return hasattr(value, "columns") and hasattr(value, "iloc") and hasattr(value, "dtypes")


class DataFrameTable:
    """A pandas DataFrame of a log (e.g. ``pd.read_csv`` of one), read by column *names*."""

    row_word = "row"

    def __init__(self, frame, source):
        self.frame = frame
        self.source = source
        self.header = [str(c).strip() for c in frame.columns]
        if not self.header:
            raise fail(source, "the DataFrame has no columns.")

    def _column(self, name, kind):
        values = self.frame.iloc[:, self.header.index(name)].to_numpy()
        rows = np.arange(values.shape[0])
        if values.dtype.kind in "iu" and kind == "time":
            return values.astype(np.int64)
        if values.dtype.kind in "biuf":
            if kind == "bool":
                return values.astype(bool) if values.dtype.kind == "b" else values != 0
            return values.astype(float)
        texts = ["" if v is None or v != v else str(v) for v in values]  # v != v: NaN
        return parse(texts, kind, source=self.source, name=name, rows=rows, row_word="row")

    def columns(self, spec):
        n = len(self.frame)
        return {name: self._column(name, kind) for name, kind in spec}, np.arange(n)


# -- layouts --------------------------------------------------------------------------------------
def per_second(name):
    """ROS time columns (``%time``, ``*.stamp``) count nanoseconds; others count seconds."""
    return 1e9 if name.startswith("%time") or name.endswith("stamp") else 1.0


def _require(table, names, kind):
    missing = [n for n in names if n not in table.header]
    if missing:
        shown = ", ".join(table.header[:14]) + (", ..." if len(table.header) > 14 else "")
        raise fail(
            table.source,
            f"missing column(s) {', '.join(missing)} for a {kind}; found columns: {shown}.",
        )


def recording_from_table(table, *, hand, time_column):
    """A rostopic endpoint log or a plain recording -> :class:`Raw` (hand None if absent)."""
    header = table.header
    if any(c.startswith("%time") or c.startswith("field.") for c in header):
        _require(table, (time_column,) + ROSTOPIC_POSE, "rostopic echo -p endpoint log")
        tcol, pose_cols = time_column, ROSTOPIC_POSE
        valid_col = _ROSTOPIC_VALID if _ROSTOPIC_VALID in header else None
    else:
        _require(table, PLAIN_COLUMNS[:8], "plain recording (time,x,y,z,qx,qy,qz,qw,hand)")
        tcol, pose_cols = "time", PLAIN_COLUMNS[1:8]
        valid_col = "valid" if "valid" in header else None
    hand_col = hand if hand is not None and hand in header else None
    spec = [(tcol, "time")] + [(c, "float") for c in pose_cols]
    spec += [(hand_col, "hand")] if hand_col else []
    spec += [(valid_col, "bool")] if valid_col else []
    cols, rows = table.columns(spec)
    pose = np.column_stack([cols[c] for c in pose_cols])
    raw = Raw(table.source, cols[tcol], per_second(tcol), pose, None, None, rows, table.row_word)
    raw.hand = cols[hand_col] if hand_col else None
    raw.valid = cols[valid_col] if valid_col else None
    raw.time_name = tcol
    return raw


def hand_log_from_table(table, *, hand, time_column):
    """A hand-signal log ``(times, per_second, values, rows, time column)``.

    The values are the ``hand`` column, else ``field.data`` (``rostopic echo -p`` of a
    ``std_msgs/Float64`` or ``std_msgs/Bool`` topic: ``True`` / ``False`` read as 1 / 0).
    """
    tcol = next((c for c in (time_column, "%time", "time") if c in table.header), None)
    names = (hand, _ROSTOPIC_DATA) if hand is not None else (_ROSTOPIC_DATA,)
    vcol = next((c for c in names if c in table.header), None)
    if tcol is None or vcol is None:
        raise fail(
            table.source,
            f"missing column(s) for a hand-signal log: needs a time column ({time_column!r}, "
            f"'%time' or 'time') and a value column ({hand!r} or {_ROSTOPIC_DATA!r}); found "
            f"columns: {', '.join(table.header[:14])}.",
        )
    cols, rows = table.columns([(tcol, "time"), (vcol, "hand")])
    return cols[tcol], per_second(tcol), cols[vcol], rows, tcol


def looks_like_hand_log(table):
    """Whether a table has no pose columns at all (so it can only be a hand-signal log)."""
    pose = set(ROSTOPIC_POSE) | set(PLAIN_COLUMNS[1:8])
    return not pose & set(table.header)
