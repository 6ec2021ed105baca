"""The hand signal of a separate log, sampled at the end-effector's time stamps (private).

Gripper topics often publish only when the command changes: a log "1 at 3.5 s, 0 at 8.5 s" says
nothing about the hand before 3.5 s except that it was not 1 — it changed then. So before the
first message the hand is the *opposite* of that message's value (``hand_initial="opposite"``),
unless the first message comes with the recording's first samples (a topic that also publishes
its initial state), whose value then holds from the start; ``"first"`` always holds it, a number
gives the value.
"""

import numbers
import warnings

import numpy as np

from ._raw import fail, relative_seconds


def _opposite(h, lines, source):
    """The other state of a hand log whose first message is ``h[0]``."""
    lo, hi = float(np.min(h)), float(np.max(h))
    if lo < hi:
        return lo + hi - h[0]  # for a two-level signal, the other level
    if h[0] in (0.0, 1.0):
        return 1.0 - h[0]
    raise fail(
        source,
        f"hand_initial='opposite' needs a two-level hand signal (or 0 / 1), but the hand log "
        f"holds the single value {h[0]!r} (line {lines[0]}); pass hand_initial='first' or the "
        "value the hand had before its first message.",
    )


def _check_overlap(th, tr, source, time_names):
    """The hand log must cover the recording's time span, or lie just before it."""
    start, end = tr[0], tr[-1]
    if th[0] <= end and th[-1] >= start:
        return
    gap = th[0] - end if th[0] > end else start - th[-1]
    where = "after the recording ends" if th[0] > end else "before the recording starts"
    message = (
        f"the hand log's time stamps lie {gap:.4g} s {where} (the recording spans "
        f"{end - start:.4g} s in column {time_names[0]!r}; the hand log's column "
        f"{time_names[1]!r}): are both on the same clock and in the same unit? ROS '%time' and "
        "'*.stamp' columns count nanoseconds since 1970, a 'time' column seconds."
    )
    if th[0] > end or gap > max(end - start, 1.0):
        raise fail(source, message)
    warnings.warn(f"{source}: {message} The hand holds its last logged value.", stacklevel=5)


def join_hand(raw, hand_log, source, how, initial="opposite", time_names=("time", "time")):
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
    _check_overlap(th, tr, source, time_names)
    if how == "linear":
        values = np.interp(tr, th, h)
    else:
        i = np.searchsorted(th, tr, side="right") - 1  # last hand sample at or before each state
        if how == "nearest":
            j = np.clip(i + 1, 0, th.shape[0] - 1)
            i_c = np.clip(i, 0, th.shape[0] - 1)
            i = np.where(np.abs(th[j] - tr) < np.abs(tr - th[i_c]), j, i_c)
        values = h[np.clip(i, 0, th.shape[0] - 1)]
    before = tr < th[0]
    # A first message that comes with the recording's first samples is the initial state.
    with_start = th[0] <= tr[min(2, tr.shape[0] - 1)]
    if isinstance(initial, numbers.Real):
        values = np.where(before, float(initial), values)
    elif initial == "opposite" and not with_start and before.any():
        values = np.where(before, _opposite(h, lines, source), values)
    return values
