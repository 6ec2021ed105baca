"""Benchmark cases LQ1-LQ2: linear quadratic tracking of reproductions (``sklearn_tpgmr.control``).

The reproductions are TP-GMR's for 1,000 new start frames of the reaching data (d = 2, 200
steps, with covariances); only the planning is timed.

- ``LQ1``: :meth:`~sklearn_tpgmr.control.LQTracker.plan` of 1,000 trajectories in one call, the
  Riccati route (target 0.5 s on 2 cores). The reference is the textbook recursion written per
  query with single-matrix NumPy (``numpy.linalg.solve`` per step), on a subset of the queries,
  scaled linearly.
- ``LQ2``: the batch least-squares route on 20 of them (no target: it is O(n_steps³) per query
  and meant for short horizons); the note gives its largest difference to the recursion.
"""

import numpy as np

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.control import LQTracker, integrator_dynamics

__all__ = ["tracking_cases"]

TARGET_S = 0.5


def _reference_plan(mean, cov, times, r):
    """One query, order 2: the recursion and the roll-out with one matrix at a time."""
    n_steps, d = mean.shape
    A1, B1 = integrator_dynamics(times, 2)
    A = [np.kron(a, np.eye(d)) for a in A1]
    B = [np.kron(b[:, None], np.eye(d)) for b in B1]
    C = np.eye(2 * d)[:d]
    R = r * np.eye(d)
    lam = np.linalg.inv(cov)
    P = C.T @ lam[-1] @ C
    p = C.T @ lam[-1] @ mean[-1]
    K, k = [None] * (n_steps - 1), [None] * (n_steps - 1)
    for t in range(n_steps - 2, -1, -1):
        M = R + B[t].T @ P @ B[t]
        K[t] = np.linalg.solve(M, B[t].T @ P @ A[t])
        k[t] = np.linalg.solve(M, B[t].T @ p)
        closed = A[t] - B[t] @ K[t]
        P = C.T @ lam[t] @ C + A[t].T @ P @ closed
        p = C.T @ lam[t] @ mean[t] + closed.T @ p
    x = np.r_[mean[0], np.zeros(d)]
    states = [x]
    for t in range(n_steps - 1):
        x = A[t] @ x + B[t] @ (k[t] - K[t] @ x)
        states.append(x)
    return np.array(states)


def _reproductions(n_queries):
    from benchmarks.__main__ import reaching, reaching_queries

    X, F, times = reaching()
    model = TPGMR(n_components=3, times=times).fit(X, F)
    mean, cov = model.predict(reaching_queries(n_queries, F[0, 1]), return_cov=True)
    return mean, cov, times


def tracking_cases(cfg, row, timed, peak_mb):
    """Rows LQ1 and LQ2 (see the module docstring); ``row``, ``timed``, ``peak_mb`` of the suite."""
    n_queries, n_ref, n_batch = 1000, max(2, cfg["ref_queries"]), 20
    mean, cov, times = _reproductions(n_queries)
    tracker = LQTracker()
    plan = tracker.plan(mean, cov, times)
    runs = timed(lambda: tracker.plan(mean, cov, times), cfg["repeats"])
    reference = []
    for _ in range(cfg["ref_repeats"]):
        ref = timed(
            lambda: [_reference_plan(mean[q], cov[q], times, 1e-2) for q in range(n_ref)], 1, 0
        )
        reference.append(ref[0] * n_queries / n_ref)
    expected = np.stack([_reference_plan(mean[q], cov[q], times, 1e-2) for q in range(n_ref)])
    gap = np.max(np.abs(plan.states[:n_ref].reshape(n_ref, len(times), -1) - expected))
    first = row(
        "LQ1",
        "LQ tracking: 1,000 plans, 200 steps",
        runs,
        peak_mb(lambda: tracker.plan(mean, cov, times)),
        reference,
        ref_note=f"on {n_ref} of {n_queries} queries",
        note=f"Riccati route; max |state - per-query reference| {gap:.1e}",
    )
    batch = LQTracker(method="batch")
    part = slice(0, n_batch)
    batch_plan = batch.plan(mean[part], cov[part], times)
    gap = np.max(np.abs(batch_plan.states - plan.states[part]))
    second = row(
        "LQ2",
        f"LQ tracking, batch route: {n_batch} plans",
        timed(lambda: batch.plan(mean[part], cov[part], times), max(1, cfg["repeats"] // 4)),
        note=f"max |batch - Riccati| {gap:.1e}",
    )
    first.update(target_s=TARGET_S, met=bool(first["median_s"] <= TARGET_S))
    return [first, second]
