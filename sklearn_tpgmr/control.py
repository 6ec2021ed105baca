"""Controller-ready trajectories: linear quadratic tracking of a reproduction.

A reproduction (``predict(frames, return_cov=True)``) is a sequence of Gaussians
:math:`\\mathcal N(\\mu_t, \\Sigma_t)`: it does not start where the robot is, has no velocities,
and says through :math:`\\Sigma_t` where precision matters. :class:`LQTracker` turns it into a
plan a robot executes, following the minimal intervention principle of PbDlib: each dimension is
a chain of ``order`` integrators (``order=2``: state position and velocity, command
acceleration) and the plan minimises

.. math::

    \\sum_{t=1}^{T-1} (p_t - \\mu_t)^\\top \\Sigma_t^{-1} (p_t - \\mu_t)
    + \\sum_{t=0}^{T-2} u_t^\\top R\\, u_t,

from the robot's current state :math:`x_0`, so that it tracks tightly where the demonstrations
agree and loosely where they vary. Via-points add terms :math:`(p_t - v)^\\top \\Lambda_v
(p_t - v)`; they are folded into the step's Gaussian as a product (precisions add).

Two solution routes give the same plan: the backward Riccati recursion (the default; linear in
the number of steps, and the source of the feedback gains) and the batch least-squares form
(one linear system over all commands; cubic in the number of steps). The recursion is sequential
in time by nature, so it loops over the steps; each step is batched over queries and dimensions.
"""

import numbers
from typing import NamedTuple

import numpy as np

from . import _gaussian as G
from ._validation import _as_float_array, _check_finite, check_times

__all__ = ["LQTracker", "TrackingPlan", "integrator_dynamics"]

# Memory budget of one chunk of queries in the batch route (its dense systems are the big part).
_BATCH_CHUNK_BYTES = 256 * 2**20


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


class TrackingPlan(NamedTuple):
    """A planned trajectory with its commands and time-varying feedback gains.

    Returned by :meth:`LQTracker.plan`. A controller follows it with
    ``u_t = gains[t] (states[t] - x_t) + commands[t]`` (:meth:`command`), which corrects a
    measured state ``x_t`` that has left the plan.

    Parameters
    ----------
    states : ndarray of shape (n_queries, n_steps, order, n_dims)
        Planned positions (``states[..., 0, :]``) and their derivatives.
    commands : ndarray of shape (n_queries, n_steps - 1, n_dims)
        The feedforward commands (highest derivative), one per interval.
    gains : ndarray of shape (n_queries, n_steps - 1, n_dims, order, n_dims)
        Feedback gains ``K_t`` from the backward Riccati recursion.
    times : ndarray of shape (n_steps,)
        The time stamps of the plan.
    columns : ndarray of int
        The columns of the reproduction the plan tracks (its ``n_dims``): all of a Euclidean
        reproduction's, all but the quaternion's of a pose model's.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.control import LQTracker
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> mean = np.c_[t, 0 * t][None]  # one query, 2-D, moving along x
    >>> cov = np.broadcast_to(1e-2 * np.eye(2), (1, 11, 2, 2))
    >>> plan = LQTracker(control_weight=1e-4).plan(mean, cov, t)
    >>> plan.positions.shape, plan.velocities.shape, plan.gains.shape
    ((1, 11, 2), (1, 11, 2), (1, 10, 2, 2, 2))
    """

    states: np.ndarray
    commands: np.ndarray
    gains: np.ndarray
    times: np.ndarray
    columns: np.ndarray

    @property
    def positions(self):
        """Planned positions, ``(n_queries, n_steps, n_dims)``."""
        return self.states[..., 0, :]

    @property
    def velocities(self):
        """Planned velocities, ``(n_queries, n_steps, n_dims)`` (zero for ``order=1``)."""
        if self.states.shape[-2] < 2:
            return np.zeros_like(self.positions)
        return self.states[..., 1, :]

    def trajectories(self, mean):
        """The reference with its tracked columns replaced by the planned positions.

        For a pose model the quaternion columns stay the reference's: state trajectories to
        replay, e.g. through the Sawyer adapter's ``inverse_transform``.

        Parameters
        ----------
        mean : array-like of shape (n_queries, n_steps, n_features)
            The reproductions the plan was made from.

        Returns
        -------
        states : ndarray of shape (n_queries, n_steps, n_features)

        Examples
        --------
        >>> import numpy as np
        >>> from sklearn_tpgmr.control import LQTracker
        >>> t = np.linspace(0.0, 1.0, 11)
        >>> mean = np.zeros((1, 11, 8))  # [x, y, z, qx, qy, qz, qw, hand]
        >>> mean[..., 6] = 1.0
        >>> cov = np.broadcast_to(np.eye(7), (1, 11, 7, 7))  # tangent space: 7 x 7
        >>> plan = LQTracker().plan(mean, cov, t, orientation=3, x0=[0.1, 0, 0, 0])
        >>> plan.columns.tolist()
        [0, 1, 2, 7]
        >>> states = plan.trajectories(mean)
        >>> states[0, 0].tolist()
        [0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        """
        states = np.array(mean, dtype=float)
        if states.shape[:2] != self.states.shape[:2]:
            raise ValueError(
                f"mean must have {self.states.shape[:2]} queries and steps, as the plan; found "
                f"shape {states.shape}."
            )
        states[..., self.columns] = self.positions
        return states

    def command(self, step, state):
        """The feedback command at ``step`` for measured states: ``K (x̂ - x) + u_ff``.

        Parameters
        ----------
        step : int
            Index of the interval, ``0 <= step < n_steps - 1``.
        state : array-like of shape (n_queries, order, n_dims)
            The measured states (position and derivatives) of every query.

        Returns
        -------
        u : ndarray of shape (n_queries, n_dims)

        Examples
        --------
        >>> import numpy as np
        >>> from sklearn_tpgmr.control import LQTracker
        >>> t = np.linspace(0.0, 1.0, 11)
        >>> cov = np.broadcast_to(np.eye(1), (1, 11, 1, 1))
        >>> plan = LQTracker().plan(np.zeros((1, 11, 1)), cov, t)
        >>> bool(plan.command(0, [[[0.1], [0.0]]])[0, 0] < 0)  # pushed up: pulled back down
        True
        """
        error = self.states[:, step] - np.asarray(state, dtype=float)
        return self.commands[:, step] + np.einsum("qdke,qke->qd", self.gains[:, step], error)


class LQTracker:
    """Linear quadratic tracking of reproductions: the minimal intervention controller.

    Plans, for each query, the trajectory of a chain of integrators per dimension that follows a
    reproduction's means with the reproduction's precisions as tracking weights and ``R =
    diag(control_weight)`` on the commands, starting exactly at the robot's state ``x0``. The
    plan comes with the feedback gains of the backward Riccati recursion (see
    :class:`TrackingPlan`). Nothing is fitted: construct once, call :meth:`plan` on each
    reproduction.

    Parameters
    ----------
    order : int, default=2
        Integrators per dimension: 1 (state position, command velocity), 2 (position and
        velocity, command acceleration), 3 (up to acceleration, command jerk).
    control_weight : float or array-like of shape (n_dims,), default=1e-2
        ``R``, the weight of the squared commands (per dimension if an array) against the
        tracking terms, which are squared Mahalanobis distances under the reproduction's
        covariances. In units of 1 / command²: smaller values track more tightly. 1e-2 suits
        reproductions in metres or PbDlib units over a few seconds (``order=2``).
    method : {"riccati", "batch"}, default="riccati"
        How the plan is solved. ``"riccati"``: the backward recursion, O(n_steps) per query, for
        long horizons and many queries. ``"batch"``: one least-squares system over all commands
        (O(n_steps³)), the transparent form, convenient for short horizons and via-point editing.
        Both give the same plan (tested to 1e-8) and the same gains, which always come from the
        recursion.

    See Also
    --------
    sklearn_tpgmr.TPGMR.predict : reproductions with ``return_cov=True``.

    Notes
    -----
    Commands are held constant between time stamps and the dynamics are exact for that
    (:func:`integrator_dynamics`); steps may be unequal. Step 0 carries no tracking term (the
    plan starts at ``x0``); the reference's velocities are not tracked, only its positions, so the
    plan's velocities are those the tracking needs. The recursion is a loop over time steps (it is
    sequential by nature) and each of its steps is batched over queries and dimensions; the batch
    route has no loop over time.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.control import LQTracker
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> data = make_reaching(n_demos=4, n_steps=100, random_state=0)
    >>> model = TPGMR(n_components=3).fit(data.X, data.frames)
    >>> mean, cov = model.predict(data.frames, return_cov=True)
    >>> plan = LQTracker().plan(mean, cov, model.times_, x0=mean[:, 0] + 0.05)
    >>> plan.states.shape, plan.commands.shape
    ((4, 100, 2, 2), (4, 99, 2))
    >>> bool(np.allclose(plan.positions[:, 0], mean[:, 0] + 0.05))
    True
    """

    def __init__(self, order=2, control_weight=1e-2, method="riccati"):
        self.order = order
        self.control_weight = control_weight
        self.method = method

    def _check_params(self, n_dims):
        order = _check_order(self.order)
        if self.method not in ("riccati", "batch"):
            raise ValueError(f"method must be 'riccati' or 'batch'; found {self.method!r}.")
        r = _as_float_array(self.control_weight, "control_weight")
        if r.ndim > 1 or (r.ndim == 1 and r.shape[0] != n_dims):
            raise ValueError(
                f"control_weight must be a float or an array of shape ({n_dims},) (one per "
                f"dimension); found shape {r.shape}."
            )
        _check_finite(r, "control_weight")
        if np.any(r <= 0):
            raise ValueError(f"control_weight must be positive; found {r.tolist()}.")
        return order, np.broadcast_to(r, (n_dims,)).astype(float)

    def plan(self, mean, cov, times, *, x0=None, via_points=None, orientation=None):
        """Plan controller-ready trajectories that track reproductions.

        Parameters
        ----------
        mean : array-like of shape (n_queries, n_steps, n_dims)
            The reproductions' means (``predict(..., return_cov=True)[0]``).
        cov : array-like of shape (n_queries, n_steps, n_dims, n_dims)
            Their covariances; their inverses weigh the tracking at each step.
        times : array-like of shape (n_steps,)
            Time stamps (e.g. the model's ``times_``); they set the time steps.
        x0 : array-like, default=None
            The robot's current state. Shape ``(n_dims,)`` or ``(n_queries, n_dims)``: positions,
            at rest; ``(n_queries, m, n_dims)`` with ``m <= order``: positions and their first
            ``m - 1`` derivatives (e.g. ``m=2``: position and velocity), higher ones zero.
            ``None``: each reproduction's first mean, at rest.
        via_points : sequence of (time, position, precision), default=None
            Extra tracking terms: pass near ``position`` (shape ``(n_dims,)``, or
            ``(n_queries, n_dims)`` for one per query) at the step nearest ``time``, with weight
            ``precision`` (a float, a diagonal of shape ``(n_dims,)``, or a matrix
            ``(n_dims, n_dims)``, symmetric positive definite). A precision ``1/s²`` asks for the
            point within about ``s`` where the reproduction is much looser.
        orientation : int, array-like of 4 int or None, default=None
            For a pose model's reproduction, the columns of ``mean`` holding its unit
            quaternion (as the estimator's ``orientation``): the first of four consecutive
            columns, or their indices. The plan then tracks the other columns (positions, hand)
            with the matching rows of ``cov``, which is in the tangent space
            ``(n_features - 1)``-square with the three rotation-vector coordinates in the
            quaternion's place. The orientation is left to the reference: not tracked, not
            started from the robot's orientation, no gains; ``x0`` and via-points are over the
            tracked columns.

        Returns
        -------
        plan : TrackingPlan
            States ``(n_queries, n_steps, order, n_dims)`` (``states[:, 0]`` equals ``x0``),
            commands ``(n_queries, n_steps - 1, n_dims)`` and gains
            ``(n_queries, n_steps - 1, n_dims, order, n_dims)``.

        Examples
        --------
        >>> import numpy as np
        >>> from sklearn_tpgmr.control import LQTracker
        >>> t = np.linspace(0.0, 2.0, 201)
        >>> mean = np.zeros((1, 201, 2))
        >>> cov = np.broadcast_to(0.1 * np.eye(2), (1, 201, 2, 2))
        >>> plan = LQTracker().plan(mean, cov, t, via_points=[(1.0, [0.5, 0.0], 1e6)])
        >>> plan.positions[0, 100].round(2).tolist()
        [0.5, 0.0]
        """
        mean, cov, columns = _euclidean_part(mean, cov, orientation)
        mean, cov, times = _check_reference(mean, cov, times)
        n_queries, n_steps, n_dims = mean.shape
        order, r = self._check_params(n_dims)
        x0 = _check_x0(x0, mean, order)
        # Entry-major layout (trailing axes: steps, queries): small matrices, long vectors.
        precision = G.ldl_inv_soa(G.ldl_soa(cov.transpose(2, 3, 1, 0), "reproduction covariance"))
        info = np.einsum("detq,qte->dtq", precision, mean)
        precision, info = _add_via_points(via_points, precision, info, times)
        A, B = _full_dynamics(times, order, n_dims)
        gains, feedforward = _riccati(A, B, precision, info, r)
        if self.method == "riccati":
            states, commands = _roll_out(A, B, gains, feedforward, x0)
        else:
            states, commands = _batch_solve(times, order, precision, info, r, x0)
        shape = (n_queries, n_steps - 1, n_dims, order, n_dims)
        return TrackingPlan(
            states.reshape(n_queries, n_steps, order, n_dims),
            commands,
            np.ascontiguousarray(gains.transpose(3, 0, 1, 2)).reshape(shape),
            times.copy(),
            columns,
        )


# -- validation -----------------------------------------------------------------------------------
def _euclidean_part(mean, cov, orientation):
    """The columns to track: all, or for a pose reproduction all but the quaternion's."""
    mean = _as_float_array(mean, "mean")
    columns = np.arange(mean.shape[-1] if mean.ndim else 0)
    if orientation is None:
        return mean, cov, columns
    n = columns.shape[0]
    quat = np.atleast_1d(np.asarray(orientation))
    if quat.shape == (1,) and np.issubdtype(quat.dtype, np.integer):
        quat = quat[0] + np.arange(4)
    if (
        quat.shape != (4,)
        or not np.issubdtype(quat.dtype, np.integer)
        or np.any(np.diff(quat) != 1)
        or quat[0] < 0
        or quat[-1] >= n
    ):
        raise ValueError(
            "orientation must name four consecutive quaternion columns of mean, as the first "
            f"index (an int) or the four indices, within its {n} columns; found {orientation!r}."
        )
    cov = _as_float_array(cov, "cov")
    if cov.shape[-2:] != (n - 1, n - 1):
        raise ValueError(
            f"cov of a pose reproduction must be ({n - 1}, {n - 1}) per step (the tangent "
            f"space, as predict(..., return_cov=True) gives); found {cov.shape}."
        )
    keep = np.setdiff1d(columns, quat)
    tangent = np.r_[np.arange(quat[0]), np.arange(quat[0] + 3, n - 1)]
    return mean[..., keep], cov[..., tangent[:, None], tangent], keep


def _check_reference(mean, cov, times):
    mean = _as_float_array(mean, "mean")
    if mean.ndim != 3:
        hint = " One reproduction of shape (n_steps, n_dims) needs a leading axis: mean[None]."
        raise ValueError(
            "mean must be a 3-D array of shape (n_queries, n_steps, n_dims); found "
            f"{mean.ndim}-D array of shape {mean.shape}.{hint if mean.ndim == 2 else ''}"
        )
    if 0 in mean.shape or mean.shape[1] < 2:
        raise ValueError(f"mean needs at least 2 steps and 1 dimension; found shape {mean.shape}.")
    _check_finite(mean, "mean")
    cov = _as_float_array(cov, "cov")
    expected = mean.shape + (mean.shape[-1],)
    if cov.shape != expected:
        raise ValueError(
            f"cov must have shape {expected} (one covariance per query and step, as "
            f"predict(..., return_cov=True) gives); found {cov.shape}."
        )
    _check_finite(cov, "cov")
    return mean, cov, check_times(times, mean.shape[1])


def _check_x0(x0, mean, order):
    n_queries, _, n_dims = mean.shape
    state = np.zeros((n_queries, order, n_dims))
    if x0 is None:
        state[:, 0] = mean[:, 0]
        return state.reshape(n_queries, -1)
    x = _as_float_array(x0, "x0")
    if x.ndim == 1:
        x = np.broadcast_to(x, (n_queries, x.shape[0]))
    if x.ndim == 2:
        x = x[:, None, :]
    if x.ndim != 3 or x.shape[0] != n_queries or x.shape[2] != n_dims or x.shape[1] > order:
        raise ValueError(
            f"x0 must have shape ({n_dims},), ({n_queries}, {n_dims}) or ({n_queries}, m, "
            f"{n_dims}) with m <= order = {order} (position, then derivatives); found "
            f"{np.shape(x0)}."
        )
    _check_finite(x, "x0")
    state[:, : x.shape[1]] = x
    return state.reshape(n_queries, -1)


def _via_precision(value, n_dims, i):
    lam = _as_float_array(value, f"via_points[{i}] precision")
    _check_finite(lam, f"via_points[{i}] precision")
    if lam.ndim == 0:
        lam = lam * np.eye(n_dims)
    elif lam.shape == (n_dims,):
        lam = np.diag(lam)
    elif lam.shape != (n_dims, n_dims):
        raise ValueError(
            f"via_points[{i}] precision must be a float, shape ({n_dims},) or ({n_dims}, "
            f"{n_dims}); found shape {lam.shape}."
        )
    lam = G.symmetrize(lam)
    if np.linalg.eigvalsh(lam)[0] <= 0:
        raise ValueError(
            f"via_points[{i}] precision must be positive definite; found eigenvalues "
            f"{np.linalg.eigvalsh(lam).round(6).tolist()}."
        )
    return lam


def _add_via_points(via_points, precision, info, times):
    """Fold each via-point into its step's Gaussian: precisions add, so do informations."""
    if via_points is None:
        return precision, info
    if not isinstance(via_points, list | tuple):
        raise TypeError(
            "via_points must be a list of (time, position, precision) tuples; found "
            f"{type(via_points).__name__}."
        )
    n_dims, _, n_queries = info.shape
    precision, info = precision.copy(), info.copy()
    for i, item in enumerate(via_points):
        if not isinstance(item, list | tuple) or len(item) != 3:
            raise ValueError(
                f"via_points[{i}] must be a (time, position, precision) tuple; found {item!r}."
            )
        time, position, lam = item
        if not isinstance(time, numbers.Real) or not times[0] < time <= times[-1]:
            raise ValueError(
                f"via_points[{i}] time must be a number in ({times[0]:g}, {times[-1]:g}] (the "
                f"plan starts at x0 at {times[0]:g}); found {time!r}."
            )
        step = int(np.argmin(np.abs(times - time)))
        step = max(step, 1)
        p = _as_float_array(position, f"via_points[{i}] position")
        if p.shape not in ((n_dims,), (n_queries, n_dims)):
            raise ValueError(
                f"via_points[{i}] position must have shape ({n_dims},) or ({n_queries}, "
                f"{n_dims}); found {p.shape}."
            )
        _check_finite(p, f"via_points[{i}] position")
        lam = _via_precision(lam, n_dims, i)
        precision[:, :, step] += lam[..., None]
        info[:, step] += lam @ np.broadcast_to(p, (n_queries, n_dims)).T
    return precision, info


# -- the two solution routes ----------------------------------------------------------------------
def _full_dynamics(times, order, n_dims):
    """Per-dimension dynamics on the stacked state ``(p_1..p_D, p'_1..p'_D, ...)``."""
    A1, B1 = integrator_dynamics(times, order)
    eye = np.eye(n_dims)
    n = order * n_dims
    A = np.einsum("tij,de->tidje", A1, eye).reshape(-1, n, n)
    B = np.einsum("ti,de->tide", B1, eye).reshape(-1, n, n_dims)
    return A, B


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
    for start in range(0, n_queries, chunk):  # chunks of queries bound the memory, not a hot loop
        part = slice(start, start + chunk)
        lam = precision[part, 1:]
        W = np.swapaxes(G.cholesky(lam, "tracking precision"), -1, -2)
        free = np.einsum("tj,qjd->qtd", Sx[0, 1:], x0[part])
        residual = info[part, 1:] - np.einsum("qtde,qte->qtd", lam, free)  # Λ (mu - S_x x0)
        rows = np.einsum("qtfe,ts->qtfse", W, S).reshape(-1, m, m)
        H = np.swapaxes(rows, -1, -2) @ rows + control
        g = np.einsum("ts,qtd->qsd", S, residual).reshape(-1, m, 1)
        commands[part] = np.linalg.solve(H, g).reshape(-1, n_steps - 1, n_dims)
    states = np.einsum("kts,qsd->qtkd", Su, commands) + np.einsum("ktj,qjd->qtkd", Sx, x0)
    return states.reshape(n_queries, n_steps, order * n_dims), commands
