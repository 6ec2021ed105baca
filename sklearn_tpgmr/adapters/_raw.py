"""What every log reader returns: one recording as read, before validation (private)."""

import os

#: Columns of the plain CSV (and of in-memory recordings), the hand signal's name last.
PLAIN_COLUMNS = ("time", "x", "y", "z", "qx", "qy", "qz", "qw", "hand")


class Raw:
    """One recording as read: times (raw units), poses ``(n, 7)``, hand ``(n,)``, valid flags."""

    def __init__(self, source, t, per_second, pose, hand, valid, rows, row_word, time_name="time"):
        self.source = source  # a name for messages: the file, or "recording 3"
        self.t = t  # int64 (nanoseconds) or float, in units of 1 / per_second seconds
        self.per_second = per_second
        self.pose = pose
        self.hand = hand
        self.valid = valid
        self.rows = rows  # line numbers (files) or row indices (arrays), for messages
        self.row_word = row_word
        self.time_name = time_name  # the time column, for messages about time units


def fail(source, problem):
    """A ``ValueError`` naming the recording (file or index) and the problem."""
    return ValueError(f"{source}: {problem}")


def is_path(value):
    return isinstance(value, (str, os.PathLike))


def relative_seconds(t, per_second, origin, origin_per_second):
    """``t - origin`` in seconds, exact in integer nanoseconds when both share the unit."""
    if per_second == origin_per_second:
        return (t - origin) / per_second
    return t / per_second - origin / origin_per_second
