"""The hand signal of a separate log, sampled at the end-effector's time stamps (private)."""

import numpy as np

from ._raw import fail, relative_seconds


def join_hand(raw, hand_log, source, how):
    """Hand values at the recording's time stamps from a separate hand log."""
    t_h, per_second, h, lines = hand_log
    origin = raw.t[0]
    th = relative_seconds(t_h, per_second, origin, raw.per_second)
    tr = relative_seconds(raw.t, raw.per_second, origin, raw.per_second)
    if not (np.all(np.isfinite(th)) and np.all(np.isfinite(h))):
        bad = int(np.argmax(~(np.isfinite(th) & np.isfinite(h))))
        raise fail(source, f"the hand signal has NaN or missing values (line {lines[bad]}).")
    if th.shape[0] > 1 and np.any(np.diff(th) < 0):
        k = int(np.argmax(np.diff(th) < 0))
        raise fail(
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
