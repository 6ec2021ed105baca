"""Idle time and timing differences between demonstrations (private).

- :func:`moving_span` finds where a recording starts and stops moving, so that a wait before
  the motion (or after it) does not stretch the normalised time of that demonstration alone;
- :func:`dtw_grids` aligns demonstrations in time by dynamic time warping on their positions:
  for each, the instants at which to sample it so that it follows a reference demonstration's
  timing. The hand signal (and the orientation) are sampled at the same instants, so they stay
  aligned with the positions.
"""

import numpy as np


def moving_span(time, position, hand, *, speed, window):
    """First and last sample of the moving part of one recording.

    The speed at each sample is the distance travelled over a ``window`` (seconds) centred on
    it, divided by that window's length, which averages out sensor noise that a
    sample-to-sample speed would turn into motion. The span keeps one sample of rest on either
    side, and never cuts through a hand change (a grasp made while standing still is part of
    the task).

    Returns
    -------
    start, stop : int
        Indices into the recording; ``stop`` is included.
    """
    n = time.shape[0]
    t_lo = np.maximum(time - window / 2, time[0])
    t_hi = np.minimum(time + window / 2, time[-1])
    ahead = np.column_stack([np.interp(t_hi, time, position[:, k]) for k in range(3)])
    behind = np.column_stack([np.interp(t_lo, time, position[:, k]) for k in range(3)])
    moving = np.linalg.norm(ahead - behind, axis=1) > speed * (t_hi - t_lo)
    if not moving.any():
        return 0, n - 1
    start, stop = int(np.argmax(moving)), int(n - 1 - np.argmax(moving[::-1]))
    if hand is not None:
        changes = np.flatnonzero(np.diff(hand) != 0)
        if changes.size:
            start, stop = min(start, int(changes[0])), max(stop, int(changes[-1]) + 1)
    return max(start - 1, 0), min(stop + 1, n - 1)


def _accumulated_cost(cost):
    """DTW accumulated cost ``D`` of costs ``(n, T, T)``, steps (1, 0), (0, 1) and (1, 1).

    ``D[i, j] = c[i, j] + min(D[i-1, j], D[i-1, j-1], D[i, j-1])``. Within a row the last term
    chains along ``j``; unrolled, ``D[i, j] = S[j] + min_{k <= j} (a[k] - S[k-1])`` with ``S`` the
    running sum of the row's costs and ``a[k] = min(D[i-1, k], D[i-1, k-1])``: one cumulative
    minimum per row, batched over the sequences.
    """
    n, T, _ = cost.shape
    D = np.empty_like(cost)
    D[:, 0] = np.cumsum(cost[:, 0], axis=-1)
    inf = np.full((n, 1), np.inf)
    for i in range(1, T):  # the recursion's own order; each row is one vector operation
        above = D[:, i - 1]
        a = np.minimum(above, np.concatenate([inf, above[:, :-1]], axis=-1))
        S = np.cumsum(cost[:, i], axis=-1)
        D[:, i] = S + np.minimum.accumulate(a - (S - cost[:, i]), axis=-1)
    return D


def _warping_paths(D):
    """Mean matched column of every row along the optimal path, from ``(T-1, T-1)`` back."""
    n, T, _ = D.shape
    rows = np.arange(n)
    i = np.full(n, T - 1)
    j = np.full(n, T - 1)
    total = np.zeros((n, T))
    count = np.zeros((n, T))
    padded = np.pad(D, ((0, 0), (1, 0), (1, 0)), constant_values=np.inf)
    padded[:, 0, 0] = 0.0  # the step before (0, 0)
    for _ in range(2 * T - 1):  # a path has at most 2T - 1 cells
        active = (i >= 0) & (j >= 0)
        if not active.any():
            break
        np.add.at(total, (rows[active], i[active]), j[active])
        np.add.at(count, (rows[active], i[active]), 1)
        steps = np.stack(
            [padded[rows, i, j], padded[rows, i, j + 1], padded[rows, i + 1, j]], axis=-1
        )  # (i-1, j-1), (i-1, j), (i, j-1) in the unpadded indices
        move = np.argmin(steps, axis=-1)
        i = np.where(active, i - (move != 2), i)
        j = np.where(active, j - (move != 1), j)
        done = (i < 0) | (j < 0)
        i, j = np.where(done, -1, i), np.where(done, -1, j)
    return total / count


def dtw_grids(reference, positions):
    """Sampling instants (normalised time) that align each sequence to the reference's timing.

    Parameters
    ----------
    reference : ndarray of shape (T, 3)
        Positions of the reference demonstration on the uniform grid of ``T`` steps.
    positions : ndarray of shape (n, T, 3)
        Positions of the demonstrations on the same grid.

    Returns
    -------
    grids : ndarray of shape (n, T)
        Non-decreasing instants in ``[0, 1]``, from 0 to 1: where to sample each recording.
    cost : ndarray of shape (n,)
        The accumulated DTW cost of each alignment (for choosing a reference).
    """
    T = reference.shape[0]
    cost = np.linalg.norm(reference[None, :, None, :] - positions[:, None, :, :], axis=-1)
    D = _accumulated_cost(cost)
    return _warping_paths(D) / (T - 1), D[:, -1, -1]


def medoid(positions):
    """Index of the demonstration whose DTW cost to all the others is least."""
    totals = [dtw_grids(positions[m], positions)[1].sum() for m in range(positions.shape[0])]
    return int(np.argmin(totals))
