"""The tracker and its plan."""

import numbers
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from .. import _gaussian as G
from .._validation import _as_float_array, _check_finite
from ._checks import _add_via_points, _check_reference, _check_x0, tracked_layout
from ._dynamics import _check_order, _full_dynamics
from ._solvers import _batch_solve, _riccati, _roll_out

__all__ = ["LQTracker", "TrackingPlan"]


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
        The columns of the reproduction that the plan's Euclidean dimensions track: all of a
        Euclidean reproduction's, all but the quaternion's of a pose model's.
    rotation : int or None, default=None
        When the orientation is tracked (``q0``), the first of the plan's three tangent-space
        orientation dimensions (body-frame rotation vectors from the reference); else None.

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
    rotation: int | None = None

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

        For a pose model the quaternion columns stay the reference's, or, when the orientation
        is tracked, become ``q_ref ⊗ exp(omega)`` (sign-continuous with the reference): state
        trajectories to replay, e.g. through the Sawyer adapter's ``inverse_transform``.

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
        if self.rotation is None:
            states[..., self.columns] = self.positions
            return states
        omega = np.arange(self.rotation, self.rotation + 3)
        states[..., self.columns] = np.delete(self.positions, omega, axis=-1)
        quat = np.setdiff1d(np.arange(states.shape[-1]), self.columns)
        turned = Rotation.from_quat(states[..., quat].reshape(-1, 4)) * Rotation.from_rotvec(
            self.positions[..., omega].reshape(-1, 3)
        )
        q = turned.as_quat().reshape(states[..., quat].shape)
        same_side = np.sum(q * states[..., quat], axis=-1, keepdims=True) >= 0
        states[..., quat] = np.where(same_side, q, -q)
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
        n_intervals = self.commands.shape[1]
        if isinstance(step, bool) or not isinstance(step, numbers.Integral):
            raise TypeError(f"step must be an int; found {type(step).__name__}.")
        if not 0 <= step < n_intervals:
            raise ValueError(f"step must be in [0, {n_intervals}); found {step}.")
        state = _as_float_array(state, "state")
        if state.shape != self.states[:, step].shape:
            raise ValueError(
                f"state must have shape {self.states[:, step].shape} (n_queries, order, n_dims); "
                f"found {state.shape}."
            )
        _check_finite(state, "state")
        error = self.states[:, step] - state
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
        ``R``, the weight of the squared commands (per dimension of the plan if an array: for a
        pose with ``q0``, the tangent dimensions in the plan's order) against the tracking
        terms, which are squared Mahalanobis distances under the reproduction's covariances.
        In units of 1 / command²: smaller values track more tightly. 1e-2 suits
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

    def __repr__(self):
        params = ", ".join(
            f"{k}={getattr(self, k)!r}" for k in ("order", "control_weight", "method")
        )
        return f"{type(self).__name__}({params})"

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

    def plan(self, mean, cov, times, *, x0=None, via_points=None, orientation=None, q0=None):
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
            quaternion's place. Without ``q0`` the orientation is left to the reference: not
            tracked, not started from the robot's orientation, no gains. ``x0`` and via-points
            are over the Euclidean columns (``plan.columns``).
        q0 : array-like of shape (4,) or (n_queries, 4), default=None
            With ``orientation``: the robot's current orientation (unit quaternion ``x, y, z,
            w``; ``q`` and ``-q`` alike). The orientation is then tracked too, in the tangent
            space around the reference: the plan gains three dimensions ``omega`` (at
            ``plan.rotation``, where the quaternion was), the body-frame rotation vector
            ``log(q_ref^-1 q)`` from the reference's orientation, with reference 0, the
            covariances' orientation block (and its correlations with the rest) as weights, and
            the same chain of integrators; it starts at ``log(q_ref^-1 q0)``. A first-order
            model (the reference's own rotation is taken as followed exactly), accurate for
            deviations of a few tens of degrees.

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
        layout = tracked_layout(mean, cov, orientation, q0)
        mean, cov, times = _check_reference(layout.reference, layout.cov, times)
        n_queries, n_steps, n_dims = mean.shape
        order, r = self._check_params(n_dims)
        x0 = _start_state(x0, mean, order, layout)
        # Entry-major layout (trailing axes: steps, queries): small matrices, long vectors.
        precision = G.ldl_inv_soa(G.ldl_soa(cov.transpose(2, 3, 1, 0), "reproduction covariance"))
        info = np.einsum("detq,qte->dtq", precision, mean)
        precision, info = _add_via_points(via_points, precision, info, times, layout.dims)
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
            layout.columns,
            layout.rotation,
        )


def _start_state(x0, reference, order, layout):
    """``x0`` over the Euclidean dimensions, with the start orientation's tangent if tracked."""
    euclid = _check_x0(x0, reference[..., layout.dims], order)
    n_queries, n_dims = reference.shape[0], reference.shape[-1]
    if layout.rotation is None:
        return euclid
    state = np.zeros((n_queries, order, n_dims))
    state[:, :, layout.dims] = euclid.reshape(n_queries, order, -1)
    state[:, 0, layout.rotation : layout.rotation + 3] = layout.omega0
    return state.reshape(n_queries, -1)
