"""The two solution routes: the backward Riccati recursion and batch least squares."""

import numpy as np

from .. import _gaussian as G
from .._blas import single_thread_blas
from ._dynamics import _transfer

# Memory budget of one chunk of queries in the batch route (its dense systems are the big part).
_BATCH_CHUNK_BYTES = 256 * 2**20


def _riccati(A, B, precision, info, r):
    """Backward recursion of the cost-to-go ``x'P x - 2 x'p``: gains ``K_t`` and ``k_t``.

    The optimal command is ``u_t = k_t - K_t x_t`` with ``K_t = M^-1 B'PA``, ``k_t = M^-1 B'p``
    and ``M = R + B'PB``; then ``P <- Q_t + A'PA - (B'PA)' K_t`` and ``p <- q_t + A'p - K_t'B'p``.
    Sequential in time by nature: the loop runs over steps, each step over all queries at once.
    Arrays are entry-major, queries last (``P`` is (n, n, n_queries)): the products with the
    shared ``A_t``, ``B_t`` are single matrix products, the rest elementwise on long vectors.
    Returns ``gains`` (n_steps - 1, n_dims, n, n_queries) and ``feedforward`` (n_steps - 1,
    n_dims, n_queries).
    """
    n_dims, n_steps, n_queries = info.shape
    n = A.shape[-1]
    P = np.zeros((n, n, n_queries))
    p = np.zeros((n, n_queries))
    P[:n_dims, :n_dims] = precision[:, :, -1]
    p[:n_dims] = info[:, -1]
    R = np.diag(r)[..., None]
    gains = np.empty((n_steps - 1, n_dims, n, n_queries))
    feedforward = np.empty((n_steps - 1, n_dims, n_queries))
    for t in range(n_steps - 2, -1, -1):
        BtP = (B[t].T @ P.reshape(n, -1)).reshape(n_dims, n, n_queries)
        M = B[t].T[None] @ BtP + R
        N = A[t].T[None] @ BtP  # B'PA
        Bp = B[t].T @ p
        rhs = np.concatenate([N, Bp[:, None]], axis=1)
        solution = G.ldl_solve_soa(G.ldl_soa(M, "Riccati (R + B'PB)"), rhs)
        K, k = solution[:, :n], solution[:, n]
        gains[t], feedforward[t] = K, k
        AtP = (A[t].T @ P.reshape(n, -1)).reshape(n, n, n_queries)
        P = A[t].T[None] @ AtP - np.einsum("aiq,ajq->ijq", N, K)
        P = 0.5 * (P + P.transpose(1, 0, 2))
        p = A[t].T @ p - np.einsum("aiq,aq->iq", K, Bp)
        P[:n_dims, :n_dims] += precision[:, :, t]
        p[:n_dims] += info[:, t]
    return gains, feedforward


def _roll_out(A, B, gains, feedforward, x0):
    """States (n_queries, n_steps, n) and commands of the optimal closed loop from ``x0``."""
    n_intervals, n_dims, n, n_queries = gains.shape
    states = np.empty((n_intervals + 1, n, n_queries))
    commands = np.empty((n_intervals, n_dims, n_queries))
    states[0] = x0.T
    for t in range(n_intervals):
        commands[t] = feedforward[t] - np.einsum("aiq,iq->aq", gains[t], states[t])
        states[t + 1] = A[t] @ states[t] + B[t] @ commands[t]
    return states.transpose(2, 0, 1), commands.transpose(2, 0, 1)


def _batch_solve(times, order, precision, info, r, x0):
    """All commands at once: the normal equations of one least-squares problem per query.

    ``min_u |W (S u - (mu - S_x x0))|^2 + u' R u`` with ``W_t' W_t = Lambda_t``, that is
    ``(S'ΛS + R) u = S'Λ (mu - S_x x0)``. (A QR factorisation of the stacked system would be
    better conditioned but is several times slower; the normal equations agree with the
    recursion to about 1e-10 at realistic control weights.)
    """
    precision, info = precision.transpose(3, 2, 0, 1), info.transpose(2, 1, 0)
    n_queries, n_steps, n_dims = info.shape
    Su, Sx = _transfer(times, order)
    S = Su[0, 1:]  # positions at steps 1.. from the commands (step 0 is x0)
    x0 = x0.reshape(n_queries, order, n_dims)
    m = (n_steps - 1) * n_dims
    control = np.diag(np.tile(r, n_steps - 1))
    chunk = max(1, int(_BATCH_CHUNK_BYTES // (8 * 3 * m * m)))
    commands = np.empty((n_queries, n_steps - 1, n_dims))
    # One BLAS thread: many mid-sized factorisations gain nothing from BLAS's threads, and on a
    # busy machine their waiting made the route five times slower (measured, 20 plans).
    with single_thread_blas():
        for start in range(0, n_queries, chunk):  # chunks of queries bound the memory
            part = slice(start, start + chunk)
            lam = precision[part, 1:]
            W = np.swapaxes(G.cholesky(lam, "tracking precision"), -1, -2)
            free = np.einsum("tj,qjd->qtd", Sx[0, 1:], x0[part])
            residual = info[part, 1:] - np.einsum("qtde,qte->qtd", lam, free)  # Λ(mu - S_x x0)
            rows = np.einsum("qtfe,ts->qtfse", W, S).reshape(-1, m, m)
            H = np.swapaxes(rows, -1, -2) @ rows + control
            g = np.einsum("ts,qtd->qsd", S, residual).reshape(-1, m, 1)
            commands[part] = np.linalg.solve(H, g).reshape(-1, n_steps - 1, n_dims)
    states = np.einsum("kts,qsd->qtkd", Su, commands) + np.einsum("ktj,qjd->qtkd", Sx, x0)
    return states.reshape(n_queries, n_steps, order * n_dims), commands
