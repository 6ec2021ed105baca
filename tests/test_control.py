"""Linear quadratic tracking (sklearn_tpgmr.control) against independent computations.

The references written here: the dynamics from ``scipy.linalg.expm`` (Van Loan's augmented
matrix), the plan as one dense least-squares problem solved by ``numpy.linalg.lstsq`` with the
transfer matrices built by stepping those dynamics, the stationary gain of
``scipy.linalg.solve_discrete_are``, and a double integrator simulated step by step.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.linalg import expm, solve_discrete_are
from scipy.spatial.transform import Rotation

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.control import LQTracker, integrator_dynamics

ORDERS = [1, 2, 3]


@pytest.fixture(scope="module")
def reproduction(data02):
    """Data02's reproductions of its four demonstrations (means, covariances, times)."""
    model = TPGMR(n_components=3, times=data02.times).fit(data02.X, data02.frames)
    mean, cov = model.predict(data02.frames, return_cov=True)
    return mean, cov, data02.times


def random_reference(rng, n_queries=3, n_steps=30, n_dims=2, uneven=True):
    steps = rng.uniform(0.5, 1.5, n_steps - 1) if uneven else np.ones(n_steps - 1)
    times = 0.3 + np.r_[0.0, np.cumsum(0.02 * steps)]
    mean = np.cumsum(0.05 * rng.standard_normal((n_queries, n_steps, n_dims)), axis=1)
    L = 0.1 * rng.standard_normal((n_queries, n_steps, n_dims, n_dims))
    cov = L @ np.swapaxes(L, -1, -2) + 1e-3 * np.eye(n_dims)
    return mean, cov, times


def expm_dynamics(dt, order):
    """``A, B`` of a chain of integrators under zero-order hold, from one matrix exponential."""
    M = np.zeros((order + 1, order + 1))
    M[np.arange(order), np.arange(1, order + 1)] = 1.0  # shift: x_i' = x_{i+1}, x_{order} = u
    E = expm(M * dt)
    return E[:order, :order], E[:order, order]


def lstsq_plan(mean, cov, times, order, r, x0, via=()):
    """One query's plan as a stacked least-squares problem, built by stepping the dynamics."""
    T, D = mean.shape
    n = order * D
    blocks = [expm_dynamics(dt, order) for dt in np.diff(times)]
    A = [np.kron(a, np.eye(D)) for a, _ in blocks]
    B = [np.kron(b[:, None], np.eye(D)) for _, b in blocks]
    # x_t = Phi_t x0 + sum_s Gamma_ts u_s, stepped forward one interval at a time.
    Phi, Gamma = [np.eye(n)], [np.zeros((n, (T - 1) * D))]
    for t in range(T - 1):
        Phi.append(A[t] @ Phi[-1])
        nxt = A[t] @ Gamma[-1]
        nxt[:, t * D : (t + 1) * D] += B[t]
        Gamma.append(nxt)
    rows, rhs = [], []
    for t in range(1, T):
        precision = np.linalg.inv(cov[t])
        target = mean[t]
        for step, point, lam in via:
            if step == t:
                target = np.linalg.solve(precision + lam, precision @ target + lam @ point)
                precision = precision + lam
        W = np.linalg.cholesky(precision).T  # |W e|^2 = e' precision e
        rows.append(W @ Gamma[t][:D])
        rhs.append(W @ (target - Phi[t][:D] @ x0))
    rows.append(np.sqrt(r) * np.eye((T - 1) * D))
    rhs.append(np.zeros((T - 1) * D))
    u = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    states = np.stack([Phi[t] @ x0 + Gamma[t] @ u for t in range(T)])
    return states.reshape(T, order, D), u.reshape(T - 1, D)


@pytest.mark.parametrize("order", ORDERS)
def test_dynamics_equal_the_matrix_exponential(order):
    times = np.array([0.0, 0.01, 0.035, 0.2, 1.2])
    A, B = integrator_dynamics(times, order)
    for t, dt in enumerate(np.diff(times)):
        A_ref, B_ref = expm_dynamics(dt, order)
        assert_allclose(A[t], A_ref, rtol=1e-12, atol=1e-15)
        assert_allclose(B[t], B_ref, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("order", ORDERS)
def test_batch_and_riccati_agree_on_data02(reproduction, order):
    """Both routes, from an off-reference start with a velocity, with a via-point: to 1e-8."""
    mean, cov, times = reproduction
    x0 = np.stack([mean[:, 0] + [0.1, -0.05], np.broadcast_to([0.3, 0.2], (4, 2))], axis=1)
    via = [(1.2, mean[:, 119] + 0.05, 1e4)]
    kwargs = dict(x0=x0[:, : min(order, 2)], via_points=via)
    recursive = LQTracker(order=order).plan(mean, cov, times, **kwargs)
    batch = LQTracker(order=order, method="batch").plan(mean, cov, times, **kwargs)
    assert_allclose(batch.positions, recursive.positions, rtol=0, atol=1e-8)
    assert_allclose(batch.commands, recursive.commands, rtol=0, atol=1e-8)
    assert_allclose(batch.states, recursive.states, rtol=0, atol=1e-8)
    assert_array_equal(batch.gains, recursive.gains)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("method", ["riccati", "batch"])
def test_plan_equals_a_dense_least_squares_solve(order, method):
    """Uneven steps, full covariances, a velocity at the start and a via-point."""
    rng = np.random.default_rng(order)
    mean, cov, times = random_reference(rng, n_queries=2, n_steps=25)
    x0 = rng.standard_normal((2, order, 2))
    lam = np.array([[400.0, 100.0], [100.0, 300.0]])
    point = rng.standard_normal((2, 2))
    plan = LQTracker(order=order, control_weight=1e-3, method=method).plan(
        mean, cov, times, x0=x0, via_points=[(times[11] + 1e-4, point, lam)]
    )
    for q in range(2):
        states, commands = lstsq_plan(
            mean[q], cov[q], times, order, 1e-3, x0[q].ravel(), via=[(11, point[q], lam)]
        )
        assert_allclose(plan.states[q], states, rtol=1e-7, atol=1e-9)
        assert_allclose(plan.commands[q], commands, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize("order", ORDERS)
def test_long_horizon_gains_reach_the_stationary_riccati_solution(order):
    """Constant weights over 3,000 steps: the first gain is scipy's discrete ARE gain."""
    n_steps, dt, r = 3000, 0.01, 1e-2
    cov = np.array([[0.02, 0.005], [0.005, 0.01]])
    times = dt * np.arange(n_steps)
    mean = np.zeros((1, n_steps, 2))
    plan = LQTracker(order=order, control_weight=r).plan(
        mean, np.broadcast_to(cov, (1, n_steps, 2, 2)), times
    )
    a, b = expm_dynamics(dt, order)
    A, B = np.kron(a, np.eye(2)), np.kron(b[:, None], np.eye(2))
    Q = np.zeros((2 * order, 2 * order))
    Q[:2, :2] = np.linalg.inv(cov)
    R = r * np.eye(2)
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    assert_allclose(plan.gains[0, 0].reshape(2, -1), K, rtol=1e-8)
    # The stationary closed loop is stable: what makes the feedback bring a pushed robot back.
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0


@pytest.mark.parametrize("order", ORDERS)
def test_a_tiny_control_weight_follows_the_mean(reproduction, order):
    """From a start state that moves like the reference (finite-difference derivatives).

    Measured max deviations: 4e-12, 5e-9, 1.8e-5 for orders 1, 2, 3 (the jerk-commanded chain
    needs the smallest weight to follow the mean's sharpest turn, at step 129).
    """
    mean, cov, times = reproduction
    dt = times[1] - times[0]
    velocity = (mean[:, 1] - mean[:, 0]) / dt
    acceleration = (mean[:, 2] - 2 * mean[:, 1] + mean[:, 0]) / dt**2
    x0 = np.stack([mean[:, 0], velocity, acceleration], axis=1)[:, :order]
    plan = LQTracker(order=order, control_weight=1e-12).plan(mean, cov, times, x0=x0)
    assert np.max(np.abs(plan.positions - mean)) < 1e-3


def test_a_realistic_weight_deviates_where_the_variance_is_large(reproduction):
    """Minimal intervention on Data02: the high-variance half of the steps is tracked loosely."""
    mean, cov, times = reproduction
    plan = LQTracker(control_weight=1e-2).plan(mean, cov, times)
    deviation = np.linalg.norm(plan.positions - mean, axis=-1)[:, 1:]
    variance = np.trace(cov, axis1=-2, axis2=-1)[:, 1:]
    high = variance > np.median(variance, axis=1, keepdims=True)
    loose, tight = deviation[high].mean(), deviation[~high].mean()
    print(f"mean deviation: high-variance half {loose:.4f}, low-variance half {tight:.4f}")
    assert loose > 3.0 * tight
    # and it is a trade-off, not a failure to track: the plan stays inside the reproduction
    error = plan.positions - mean
    mahalanobis = np.sqrt(np.einsum("qti,qtij,qtj->qt", error, np.linalg.inv(cov), error))
    assert np.max(mahalanobis) < 2.0


def test_the_plan_starts_at_x0_and_meets_the_reference(reproduction):
    mean, cov, times = reproduction
    offset = np.array([0.1, -0.1])
    x0 = np.stack([mean[:, 0] + offset, np.broadcast_to([0.5, 0.0], (4, 2))], axis=1)
    tracker = LQTracker()
    plan = tracker.plan(mean, cov, times, x0=x0)
    assert_array_equal(plan.states[:, 0], x0)
    on_reference = tracker.plan(mean, cov, times)
    assert_array_equal(on_reference.states[:, 0, 0], mean[:, 0])
    assert_array_equal(on_reference.states[:, 0, 1], 0.0)
    error = plan.positions - mean
    mahalanobis = np.sqrt(np.einsum("qti,qtij,qtj->qt", error, np.linalg.inv(cov), error))
    assert np.all(mahalanobis[:, 0] > 10.0)
    # Inside one standard deviation of the reproduction within 15 steps (0.15 s) and for good.
    assert np.all(mahalanobis[:, 15:] < 1.0)
    # Within 1 % of the initial offset of the plan that starts on the reference within 70 steps
    # (measured: 62-63 steps; the plan converges slowly where the reproduction is loose).
    gap = np.linalg.norm(plan.positions - on_reference.positions, axis=-1)
    assert np.all(gap[:, 70:] < 0.01 * np.linalg.norm(offset))
    assert np.all(gap[:, 30] > 0.01 * np.linalg.norm(offset))


def test_via_points_are_met_within_their_standard_deviation(reproduction):
    """A via-point of precision 1/s² off the reproduction, s = 1 mm, is passed within s."""
    mean, cov, times = reproduction
    point = mean[:, 100] + [0.1, 0.05]  # 0.11 off the mean, about half a standard deviation
    s = 1e-3
    plan = LQTracker().plan(mean, cov, times, via_points=[(times[100], point, 1 / s**2)])
    miss = np.linalg.norm(plan.positions[:, 100] - point, axis=-1)
    assert np.all(miss < s)
    # Looser via-points are met more loosely, and without one the plan stays near the mean.
    free = LQTracker().plan(mean, cov, times)
    misses = [np.linalg.norm(free.positions[:, 100] - point, axis=-1)]
    for lam in (1e2, 1e4, 1e6):
        looser = LQTracker().plan(mean, cov, times, via_points=[(times[100], point, lam)])
        misses.append(np.linalg.norm(looser.positions[:, 100] - point, axis=-1))
    assert np.all(np.diff(np.array(misses), axis=0) < 0)


def test_via_point_positions_per_query_and_at_the_nearest_step():
    rng = np.random.default_rng(0)
    mean, cov, times = random_reference(rng, n_queries=3, uneven=False)
    points = rng.standard_normal((3, 2))
    tracker = LQTracker()
    between = times[10] + 0.4 * (times[11] - times[10])
    plan = tracker.plan(mean, cov, times, via_points=[(between, points, 1e8)])
    assert_allclose(plan.positions[:, 10], points, atol=1e-3)
    for q in range(3):
        alone = tracker.plan(
            mean[q : q + 1], cov[q : q + 1], times, via_points=[(between, points[q], 1e8)]
        )
        assert_allclose(plan.states[q], alone.states[0], rtol=1e-12, atol=1e-12)


def test_queries_are_planned_independently():
    rng = np.random.default_rng(1)
    mean, cov, times = random_reference(rng, n_queries=5)
    x0 = rng.standard_normal((5, 2))
    plan = LQTracker(order=3).plan(mean, cov, times, x0=x0)
    for q in range(5):
        alone = LQTracker(order=3).plan(mean[q : q + 1], cov[q : q + 1], times, x0=x0[q])
        assert_allclose(plan.states[q], alone.states[0], rtol=1e-12, atol=1e-12)
        assert_allclose(plan.gains[q], alone.gains[0], rtol=1e-12, atol=1e-12)


def test_per_dimension_control_weights_are_a_diagonal_R():
    rng = np.random.default_rng(2)
    mean, cov, times = random_reference(rng, n_queries=1, n_steps=15)
    r = np.array([1e-3, 1e-1])
    plan = LQTracker(control_weight=r).plan(mean, cov, times)
    x0 = np.r_[mean[0, 0], 0.0, 0.0]
    # R = diag(r) is the problem with R = I in the units y_d = sqrt(r_d) p_d (commands scale
    # alike; the tracking term is unchanged with the covariance rescaled): the dense solve there.
    c = np.sqrt(r)
    scaled = lstsq_plan(
        mean[0] * c, cov[0] * np.outer(c, c), times, 2, 1.0, (x0.reshape(2, 2) * c).ravel()
    )
    assert_allclose(plan.positions[0], scaled[0][:, 0] / c, rtol=1e-7, atol=1e-10)


def test_feedback_brings_a_pushed_double_integrator_back(reproduction):
    """Simulate the robot (a double integrator), push it mid-way, follow u = K(x̂ - x) + u_ff."""
    mean, cov, times = reproduction
    plan = LQTracker().plan(mean, cov, times, x0=mean[:, 0] + [0.1, -0.1])
    dt = np.diff(times)
    closed, open_loop = plan.states[:, 0].copy(), plan.states[:, 0].copy()
    for t in range(len(dt)):
        if t == 100:  # a push: 0.2 sideways at 1 unit/s
            for x in (closed, open_loop):
                x[:, 0, 0] += 0.2
                x[:, 1, 0] += 1.0
        for x, u in ((closed, plan.command(t, closed)), (open_loop, plan.commands[:, t])):
            x[:, 0] += dt[t] * x[:, 1] + 0.5 * dt[t] ** 2 * u
            x[:, 1] += dt[t] * u
        if t == 100:
            assert np.all(np.linalg.norm(closed[:, 0] - plan.positions[:, t + 1], axis=-1) > 0.2)
    final = np.linalg.norm(closed[:, 0] - plan.positions[:, -1], axis=-1)
    drift = np.linalg.norm(open_loop[:, 0] - plan.positions[:, -1], axis=-1)
    assert np.all(final < 1e-3)
    assert np.all(drift > 1.0)
    # Without a push the feedback changes nothing: the plan is its own closed loop.
    x = plan.states[:, 0].copy()
    for t in range(len(dt)):
        u = plan.command(t, x)
        x[:, 0] += dt[t] * x[:, 1] + 0.5 * dt[t] ** 2 * u
        x[:, 1] += dt[t] * u
    assert_allclose(x, plan.states[:, -1], atol=1e-9)


def test_order_one_has_no_velocity_state():
    rng = np.random.default_rng(3)
    mean, cov, times = random_reference(rng, n_queries=2, n_steps=10)
    plan = LQTracker(order=1).plan(mean, cov, times)
    assert plan.states.shape == (2, 10, 1, 2)
    assert_array_equal(plan.velocities, 0.0)
    assert_allclose(np.diff(plan.positions, axis=1), np.diff(times)[:, None] * plan.commands)


BAD = [
    (dict(order=0), {}, ValueError, "order must be an int >= 1"),
    (dict(order=2.0), {}, ValueError, "order must be an int"),
    (dict(method="qp"), {}, ValueError, "method must be 'riccati' or 'batch'"),
    (dict(control_weight=0.0), {}, ValueError, "control_weight must be positive"),
    (dict(control_weight=[1.0, 2.0, 3.0]), {}, ValueError, r"control_weight must be .* \(2,\)"),
    (dict(control_weight=np.nan), {}, ValueError, "control_weight must be finite"),
    ({}, dict(x0=np.zeros(3)), ValueError, "x0 must have shape"),
    ({}, dict(x0=np.zeros((2, 3, 2))), ValueError, r"m <= order = 2"),
    ({}, dict(x0=[np.nan, 0.0]), ValueError, "x0 must be finite"),
    ({}, dict(via_points=(0.1, [0, 0], 1.0)), ValueError, r"via_points\[0\] must be a"),
    ({}, dict(via_points=[(0.3, [0, 0], 1.0)]), ValueError, r"via_points\[0\] time"),
    ({}, dict(via_points=[(5.0, [0, 0], 1.0)]), ValueError, r"via_points\[0\] time"),
    ({}, dict(via_points=[(0.4, [0, 0, 0], 1.0)]), ValueError, r"\[0\] position must have"),
    ({}, dict(via_points=[(0.4, [0, 0], -1.0)]), ValueError, "positive definite"),
    ({}, dict(via_points=[(0.4, [0, 0], np.ones(3))]), ValueError, r"\[0\] precision must be"),
    ({}, dict(via_points=np.zeros((1, 3))), TypeError, "via_points must be a list"),
]


@pytest.mark.parametrize(("params", "kwargs", "error", "match"), BAD)
def test_bad_parameters_and_arguments_are_named(params, kwargs, error, match):
    rng = np.random.default_rng(0)
    mean, cov, times = random_reference(rng, n_queries=2, n_steps=10)
    with pytest.raises(error, match=match):
        LQTracker(**params).plan(mean, cov, times, **kwargs)


def test_bad_references_are_named():
    rng = np.random.default_rng(0)
    mean, cov, times = random_reference(rng, n_queries=2, n_steps=10)
    tracker = LQTracker()
    with pytest.raises(ValueError, match=r"mean must be a 3-D array.*mean\[None\]"):
        tracker.plan(mean[0], cov[0], times)
    with pytest.raises(ValueError, match=r"cov must have shape \(2, 10, 2, 2\)"):
        tracker.plan(mean, cov[:, :, :1], times)
    with pytest.raises(ValueError, match="times has 9 stamps"):
        tracker.plan(mean, cov, times[:-1])
    with pytest.raises(ValueError, match="times must be strictly increasing"):
        tracker.plan(mean, cov, times[::-1].copy())
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        tracker.plan(mean, -cov, times)
    with pytest.raises(ValueError, match="mean needs at least 2 steps"):
        tracker.plan(mean[:, :1], cov[:, :1], times[:1])
    with pytest.raises(ValueError, match="mean must be finite"):
        tracker.plan(np.where(mean > 0.1, np.nan, mean), cov, times)


def test_feedback_commands_check_their_arguments():
    rng = np.random.default_rng(8)
    mean, cov, times = random_reference(rng, n_queries=2, n_steps=10)
    plan = LQTracker().plan(mean, cov, times)
    with pytest.raises(ValueError, match=r"step must be in \[0, 9\); found 9"):
        plan.command(9, plan.states[:, 0])
    with pytest.raises(TypeError, match="step must be an int"):
        plan.command(1.0, plan.states[:, 0])
    with pytest.raises(ValueError, match=r"state must have shape \(2, 2, 2\)"):
        plan.command(0, plan.states[0, 0])
    with pytest.raises(ValueError, match="state must be finite"):
        plan.command(0, np.full((2, 2, 2), np.nan))


def test_repr_names_the_parameters():
    assert repr(LQTracker(order=3)) == "LQTracker(order=3, control_weight=0.01, method='riccati')"


def test_inputs_are_not_modified():
    rng = np.random.default_rng(4)
    mean, cov, times = random_reference(rng)
    copies = [a.copy() for a in (mean, cov, times)]
    point = np.zeros(2)
    LQTracker(method="batch").plan(mean, cov, times, via_points=[(times[5], point, 1.0)])
    for a, b in zip((mean, cov, times), copies, strict=True):
        assert_array_equal(a, b)
    assert_array_equal(point, 0.0)


def test_a_pose_reproduction_tracks_positions_and_hand_and_keeps_the_orientation():
    """Layout [x, y, z, qx, qy, qz, qw, hand]; tangent covariances [x, y, z, ωx, ωy, ωz, hand]."""
    rng = np.random.default_rng(5)
    euclid, cov_e, times = random_reference(rng, n_queries=2, n_steps=20, n_dims=4)
    quat = rng.standard_normal((2, 20, 4))
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    mean = np.concatenate([euclid[..., :3], quat, euclid[..., 3:]], axis=-1)
    cov = np.zeros((2, 20, 7, 7))
    tangent = [0, 1, 2, 6]
    cov[:, :, np.array(tangent)[:, None], tangent] = cov_e
    cov[..., [3, 4, 5], [3, 4, 5]] = 0.01  # orientation block: ignored by the tracker
    x0 = rng.standard_normal((2, 4))
    tracker = LQTracker()
    for orientation in (3, [3, 4, 5, 6]):
        plan = tracker.plan(mean, cov, times, x0=x0, orientation=orientation)
        alone = tracker.plan(euclid, cov_e, times, x0=x0)
        assert_array_equal(plan.columns, [0, 1, 2, 7])
        assert_allclose(plan.states, alone.states, rtol=1e-13, atol=1e-13)
        states = plan.trajectories(mean)
        assert_array_equal(states[..., 3:7], quat)
        assert_array_equal(states[..., [0, 1, 2, 7]], plan.positions)
    with pytest.raises(ValueError, match="orientation must name four consecutive"):
        tracker.plan(mean, cov, times, orientation=5)
    with pytest.raises(ValueError, match="orientation must name four consecutive"):
        tracker.plan(mean, cov, times, orientation=[3, 4, 6, 7])
    with pytest.raises(ValueError, match=r"cov of a pose reproduction must be \(7, 7\)"):
        tracker.plan(mean, cov[..., :6, :6], times, orientation=3)
    with pytest.raises(ValueError, match="queries and steps"):
        plan.trajectories(mean[:1])


def test_a_plan_replays_through_the_sawyer_adapter_with_velocities(tmp_path):
    """Planned positions and velocities written by inverse_transform, read back consistent."""
    from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter, read_recording
    from sklearn_tpgmr.datasets import make_horticulture

    study = make_horticulture(n_participants=1, random_state=0)
    adapter = SawyerTrajectoryAdapter(n_steps=80, position_scale=100.0)
    states = adapter.fit_transform(study.recordings[0])
    frames = adapter.frames_for(study.targets[0], study.bucket, study.home)
    model = TPGMR(n_components=4).fit(states, frames)
    mean, cov = model.predict(frames[:2], return_cov=True)
    replay_times = np.linspace(0.0, adapter.duration_, 80)  # the poses' time stamps
    plan = LQTracker().plan(mean, cov, replay_times, x0=mean[:, 0] + 1.0)  # 1 cm off
    poses = adapter.inverse_transform(
        plan.trajectories(mean), path=tmp_path, velocities=plan.velocities[..., :3]
    )
    assert poses.shape == (2, 80, 12)
    files = sorted(tmp_path.glob("*.csv"))
    assert files[0].read_text().splitlines()[0] == "time,x,y,z,qx,qy,qz,qw,hand,vx,vy,vz"
    written = np.loadtxt(files[1], delimiter=",", skiprows=1)
    assert_allclose(written, poses[1], rtol=0, atol=5e-7)  # the replay file's fixed precisions
    assert_allclose(read_recording(files[1]), poses[1, :, :9], rtol=0, atol=5e-7)
    assert_allclose(poses[..., 1:4], plan.positions[..., :3] / 100.0, rtol=1e-12)
    # Constant acceleration over each step: the mean velocity of a step is its end points' mean.
    dt = np.diff(poses[0, :, 0])
    step_speed = np.diff(poses[..., 1:4], axis=1) / dt[:, None]
    assert_allclose(step_speed, 0.5 * (poses[:, 1:, 9:] + poses[:, :-1, 9:]), atol=1e-9)
    assert np.abs(poses[..., 9:]).max() > 0.01  # they move
    with pytest.raises(ValueError, match=r"velocities must have shape \(2, 80, 3\)"):
        adapter.inverse_transform(plan.trajectories(mean), velocities=plan.velocities)


def pose_reference(rng, n_queries=2, n_steps=40):
    """[x, y, z, qx, qy, qz, qw, hand] turning about z, block-diagonal tangent covariances."""
    euclid, cov_e, times = random_reference(rng, n_queries, n_steps, n_dims=4, uneven=False)
    angle = np.linspace(0.0, 1.5, n_steps)[None, :, None] * [0.0, 0.0, 1.0]
    quat = Rotation.from_rotvec(np.tile(angle, (n_queries, 1, 1)).reshape(-1, 3))
    quat = quat.as_quat().reshape(n_queries, n_steps, 4)
    mean = np.concatenate([euclid[..., :3], quat, euclid[..., 3:]], axis=-1)
    cov = np.zeros((n_queries, n_steps, 7, 7))
    tangent = np.array([0, 1, 2, 6])
    cov[:, :, tangent[:, None], tangent] = cov_e
    cov[..., [3, 4, 5], [3, 4, 5]] = 0.02
    return mean, cov, times, euclid, cov_e


def hamilton(a, b):
    """Quaternion products ``a ⊗ b`` in (x, y, z, w) order, written out."""
    (ax, ay, az, aw), (bx, by, bz, bw) = np.moveaxis(a, -1, 0), np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def geodesic_angle(a, b):
    return 2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0))


def test_the_orientation_is_tracked_in_the_tangent_space_from_q0():
    rng = np.random.default_rng(6)
    mean, cov, times, euclid, cov_e = pose_reference(rng)
    reference_q = mean[..., 3:7]
    tilt = np.array([np.sin(np.radians(15)), 0.0, 0.0, np.cos(np.radians(15))])  # 30° about x
    q0 = hamilton(reference_q[:, 0], tilt)
    x0 = euclid[:, 0] + 0.05
    via = [(times[20], euclid[:, 20] + 0.1, 1e4)]
    tracker = LQTracker(control_weight=1e-3)
    plan = tracker.plan(mean, cov, times, x0=x0, orientation=3, q0=q0, via_points=via)
    assert plan.rotation == 3 and plan.states.shape == (2, 40, 2, 7)
    # Start: the rotation vector of q_ref^-1 ⊗ q0, written out, is 30° about x.
    relative = hamilton(reference_q[:, 0] * [-1, -1, -1, 1], q0)
    half = np.arctan2(np.linalg.norm(relative[:, :3], axis=-1), relative[:, 3])
    omega0 = 2 * half[:, None] * relative[:, :3] / np.sin(half)[:, None]
    assert_allclose(plan.states[:, 0, 0, 3:6], omega0, atol=1e-12)
    assert_allclose(omega0, [[np.radians(30), 0, 0]] * 2, atol=1e-12)
    states = plan.trajectories(mean)
    assert_allclose(geodesic_angle(states[:, 0, 3:7], q0), 0.0, atol=1e-7)
    # Back to the reference's orientation: from 30° to under 1° within 20 steps (0.4 s).
    angle = np.degrees(geodesic_angle(states[..., 3:7], reference_q))
    assert_allclose(angle[:, 0], 30.0, atol=1e-6)
    assert np.all(angle[:, 20:] < 1.0) and np.all(angle[:, 10] > 1.0)
    assert_allclose(np.linalg.norm(states[..., 3:7], axis=-1), 1.0, atol=1e-12)
    # Block-diagonal covariances decouple the orientation from the rest: the Euclidean part is
    # the plan with the orientation left to the reference.
    left = tracker.plan(mean, cov, times, x0=x0, orientation=3, via_points=via)
    assert_allclose(np.delete(plan.states, [3, 4, 5], axis=-1), left.states, atol=1e-12)
    assert_allclose(states[..., [0, 1, 2, 7]], left.trajectories(mean)[..., [0, 1, 2, 7]])
    # q and -q are the same orientation, in the reference and in q0.
    flipped = mean.copy()
    flipped[:, ::2, 3:7] *= -1
    again = tracker.plan(flipped, cov, times, x0=x0, orientation=3, q0=-q0, via_points=via)
    assert_allclose(again.states, plan.states, atol=1e-12)
    # Started on the reference's orientation, the orientation stays on it.
    on = tracker.plan(mean, cov, times, x0=x0, orientation=3, q0=reference_q[:, 0])
    assert_allclose(on.states[..., 3:6], 0.0, atol=1e-12)


def test_orientation_tracking_uses_the_correlations_of_the_tangent_covariance():
    """Positions correlated with the orientation: pushing the position turns the orientation."""
    rng = np.random.default_rng(7)
    mean, cov, times, euclid, _ = pose_reference(rng, n_queries=1)
    L = 0.1 * rng.standard_normal((1, 1, 7, 7))
    cov = np.broadcast_to(L @ np.swapaxes(L, -1, -2) + 1e-3 * np.eye(7), cov.shape)  # correlated
    q_ref = mean[:, 0, 3:7]
    plan = LQTracker().plan(
        mean, cov, times, x0=euclid[:, 0] + [0.2, 0, 0, 0], orientation=3, q0=q_ref
    )
    assert np.abs(plan.states[0, 1:, 0, 3]).max() > 1e-3  # x off the mean: ωx follows it
    single = LQTracker().plan(
        mean, cov, times, x0=euclid[:, 0] + [0.2, 0, 0, 0], orientation=3, q0=q_ref[0]
    )
    assert_allclose(single.states, plan.states, atol=1e-14)
    with pytest.raises(ValueError, match="q0 is an orientation"):
        LQTracker().plan(euclid, cov[..., :4, :4], times, q0=q_ref)
    with pytest.raises(ValueError, match=r"q0 must have shape \(4,\) or \(1, 4\)"):
        LQTracker().plan(mean, cov, times, orientation=3, q0=np.ones(3))
    with pytest.raises(ValueError, match="q0 must hold unit quaternions"):
        LQTracker().plan(mean, cov, times, orientation=3, q0=np.zeros(4))
