"""Discrete dynamics of chains of integrators, step by step and in closed form."""

import numbers

import numpy as np

from .._validation import check_times


def integrator_dynamics(times, order=2):
    """Exact discrete dynamics of a chain of integrators between consecutive time stamps.

    With the command held constant over each interval (zero-order hold), the state
    ``x = (p, p', ..., p^(order-1))`` of one dimension moves as ``x_{t+1} = A_t x_t + B_t u_t``
    with ``A_t[i, j] = dt^(j-i) / (j-i)!`` (``j >= i``) and ``B_t[i] = dt^(order-i) / (order-i)!``,
    ``dt = times[t+1] - times[t]``. The same matrices act on every spatial dimension.

    Parameters
    ----------
    times : array-like of shape (n_steps,)
        Strictly increasing time stamps.
    order : int, default=2
        Number of integrators: 1 (command velocity), 2 (acceleration), 3 (jerk).

    Returns
    -------
    A : ndarray of shape (n_steps - 1, order, order)
    B : ndarray of shape (n_steps - 1, order)

    Examples
    --------
    >>> from sklearn_tpgmr.control import integrator_dynamics
    >>> A, B = integrator_dynamics([0.0, 0.5, 1.5], order=2)
    >>> A[1].tolist(), B[1].tolist()
    ([[1.0, 1.0], [0.0, 1.0]], [0.5, 1.0])
    """
    order = _check_order(order)
    t = check_times(times, np.size(times))
    dt = np.diff(t)
    power = np.arange(order)[None, :] - np.arange(order)[:, None]  # j - i
    fact = _factorial(np.maximum(power, 0))
    A = np.where(power >= 0, dt[:, None, None] ** np.maximum(power, 0) / fact, 0.0)
    rest = order - np.arange(order)
    B = dt[:, None] ** rest / _factorial(rest)
    return A, B


def _factorial(k):
    k = np.asarray(k)
    out = np.ones(k.shape)
    for i in range(2, int(k.max(initial=1)) + 1):
        out = np.where(k >= i, out * i, out)
    return out


def _check_order(order):
    if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order < 1:
        raise ValueError(f"order must be an int >= 1 (2: acceleration command); found {order!r}.")
    return int(order)


def _full_dynamics(times, order, n_dims):
    """Per-dimension dynamics on the stacked state ``(p_1..p_D, p'_1..p'_D, ...)``."""
    A1, B1 = integrator_dynamics(times, order)
    eye = np.eye(n_dims)
    n = order * n_dims
    A = np.einsum("tij,de->tidje", A1, eye).reshape(-1, n, n)
    B = np.einsum("ti,de->tide", B1, eye).reshape(-1, n, n_dims)
    return A, B


def _transfer(times, order):
    """Closed-form maps from ``x0`` and the commands to every state, without a time loop.

    Derivative ``k`` at ``tau_t`` (time since the start) is
    ``sum_j x0_j tau_t^(j-k)/(j-k)! + sum_{s<t} u_s [(tau_t - tau_s)^m - (tau_t - tau_{s+1})^m]
    / m!`` with ``m = order - k``: the integral of the held command over its interval.
    Returns ``Su`` of shape (order, n_steps, n_steps - 1) and ``Sx`` (order, n_steps, order).
    """
    tau = times - times[0]
    k = np.arange(order)[:, None, None]
    m = order - k
    lo = np.clip(tau[:, None] - tau[None, :-1], 0.0, None)  # tau_t - tau_s, 0 when s >= t
    hi = np.clip(tau[:, None] - tau[None, 1:], 0.0, None)
    Su = (lo**m - hi**m) / _factorial(m)
    j = np.arange(order)[None, None, :]
    power = j - k
    Sx = np.where(power >= 0, tau[None, :, None] ** np.maximum(power, 0), 0.0)
    Sx = Sx / _factorial(np.maximum(power, 0))
    return Su, Sx
