"""
===========================================
Controller-ready trajectories (LQ tracking)
===========================================

A TP-GMR reproduction is a sequence of Gaussians, not yet something a robot executes: it does not
start where the robot is, it has no velocities, and it says through its covariances where
precision matters. :class:`~sklearn_tpgmr.control.LQTracker` plans, for each reproduction, the
motion of a double integrator (position and velocity, acceleration command) that tracks the means
with the reproduction's precisions as weights: tightly where the demonstrations agree, loosely
where they vary (the minimal intervention principle of PbDlib). The plan starts at the robot's
state and comes with time-varying feedback gains, so a controller can correct a disturbance
online: ``u_t = K_t (x̂_t - x_t) + u_t^ff``.

The data are PbDlib's ``Data02.mat`` reaching demonstrations (four demonstrations, two frames,
200 steps of 0.01 s), read with :func:`~sklearn_tpgmr.datasets.load_pbdlib`; without the file
the example falls back on :func:`~sklearn_tpgmr.datasets.make_reaching`.
"""

# %%
# Reproductions with their covariances
# ------------------------------------
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.control import LQTracker
from sklearn_tpgmr.datasets import load_pbdlib, make_reaching

try:
    HERE = Path(__file__).resolve().parent
except NameError:  # run interactively
    HERE = Path.cwd()
DATA02 = HERE.parent.parent / "shared" / "data" / "pbdlib" / "Data02.mat"
data = load_pbdlib(DATA02) if DATA02.is_file() else make_reaching(random_state=0)
print("Data02" if DATA02.is_file() else "make_reaching", data.X.shape)

model = TPGMR(n_components=3, times=data.times).fit(data.X, data.frames)
mean, cov = model.predict(data.frames, return_cov=True)

# %%
# Plans from where the robot is
# -----------------------------
# The robot starts 0.14 off the reproduction's first point, moving at 0.5 units/s. With
# ``control_weight=1e-2`` (acceleration commands weighed against squared Mahalanobis distances)
# each plan rejoins its reproduction within about a tenth of a second, then follows it closely
# where the covariance is small (the start and the end, where the frames pin the motion) and
# cuts corners where it is large. With a tiny control weight it would follow the mean exactly.
offset = np.array([0.1, -0.1])
x0 = np.stack([mean[:, 0] + offset, np.broadcast_to([0.5, 0.0], mean[:, 0].shape)], axis=1)
tracker = LQTracker(order=2, control_weight=1e-2)
plan = tracker.plan(mean, cov, data.times, x0=x0)
print(plan.states.shape, plan.commands.shape, plan.gains.shape)

deviation = np.linalg.norm(plan.positions - mean, axis=-1)[:, 1:]
variance = np.trace(cov, axis1=-2, axis2=-1)[:, 1:]
high = variance > np.median(variance, axis=1, keepdims=True)
print(f"mean deviation from the reproduction: {deviation[high].mean():.4f} where the variance is")
print(f"high, {deviation[~high].mean():.4f} where it is low (including the start transient)")


def ellipses(ax, mean, cov, every=10, color="tab:blue"):
    """One-standard-deviation ellipses of the reproduction."""
    angle = np.linspace(0, 2 * np.pi, 40)
    circle = np.stack([np.cos(angle), np.sin(angle)])
    for m, c in zip(mean[::every], cov[::every], strict=True):
        ax.fill(*(m[:, None] + np.linalg.cholesky(c) @ circle), color=color, alpha=0.12, lw=0)


fig, ax = plt.subplots(figsize=(6, 5))
for q in range(mean.shape[0]):
    ellipses(ax, mean[q], cov[q])
    ax.plot(*mean[q].T, color="tab:blue", lw=1, label="reproduction" if q == 0 else None)
    ax.plot(*plan.positions[q].T, color="tab:orange", lw=2, label="plan" if q == 0 else None)
    ax.plot(*x0[q, 0], "o", color="tab:orange")
ax.set(title="LQ tracking of TP-GMR reproductions", xlabel="$x_1$ (m)", ylabel="$x_2$ (m)")
ax.set_aspect("equal")
ax.legend()
plt.show()

# %%
# A push, and the feedback that brings the robot back
# ---------------------------------------------------
# The robot is simulated as a double integrator, stepped with the same time stamps. Half-way,
# it is pushed 0.2 sideways with a velocity of 1 unit/s. Replaying the planned accelerations
# alone (open loop) leaves it off for good; the feedback ``plan.command(t, x)`` brings it back
# onto the plan.
dt = np.diff(data.times)
push = len(dt) // 2
closed, open_loop = plan.states[:, 0].copy(), plan.states[:, 0].copy()
paths = {"feedback": [closed[:, 0].copy()], "open loop": [open_loop[:, 0].copy()]}
for t in range(len(dt)):
    if t == push:
        for x in (closed, open_loop):
            x[:, 0, 0] += 0.2
            x[:, 1, 0] += 1.0
    for x, u, name in (
        (closed, plan.command(t, closed), "feedback"),
        (open_loop, plan.commands[:, t], "open loop"),
    ):
        x[:, 0] += dt[t] * x[:, 1] + 0.5 * dt[t] ** 2 * u
        x[:, 1] += dt[t] * u
        paths[name].append(x[:, 0].copy())
paths = {name: np.stack(p, axis=1) for name, p in paths.items()}
for name, path in paths.items():
    final = np.linalg.norm(path[:, -1] - plan.positions[:, -1], axis=-1)
    print(f"{name:9s}: final distance to the plan {final.max():.2e}")

fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
q = 0
ellipses(axes[0], mean[q], cov[q])
axes[0].plot(*plan.positions[q].T, color="tab:orange", lw=2, label="plan")
axes[0].plot(*paths["open loop"][q].T, "--", color="0.5", label="open loop")
axes[0].plot(*paths["feedback"][q].T, color="tab:green", label="feedback")
axes[0].plot(*plan.positions[q, push + 1], "x", color="k", ms=9, mew=2, label="push")
axes[0].set(title="pushed half-way", xlabel="$x_1$ (m)", ylabel="$x_2$ (m)")
axes[0].set_aspect("equal")
axes[0].legend(fontsize="small")
for name, style in (("open loop", "--"), ("feedback", "-")):
    error = np.linalg.norm(paths[name][q] - plan.positions[q], axis=-1)
    axes[1].semilogy(data.times, np.maximum(error, 1e-12), style, label=name)
axes[1].set(title="distance to the plan", xlabel="time (s)", ylabel="distance (m)", ylim=(1e-6, 2))
axes[1].legend()
fig.tight_layout()
plt.show()

# %%
# Passing through a via-point
# ---------------------------
# ``via_points`` add (time, position, precision) terms, folded into the step's Gaussian as a
# product: here "pass within about 1 mm (precision 1/0.001²) of a point 0.1 off the
# reproduction at t = 1 s". The plan bends to it and returns to the reproduction where the
# demonstrations agree. The batch least-squares route gives the same plan.
point = mean[:, 99] + [0.1, 0.05]
via = [(data.times[99], point, 1e6)]
with_via = tracker.plan(mean, cov, data.times, via_points=via)
batch = LQTracker(control_weight=1e-2, method="batch").plan(mean, cov, data.times, via_points=via)
miss = np.linalg.norm(with_via.positions[:, 99] - point, axis=-1)
print(f"via-point missed by at most {miss.max():.1e}")
print(f"batch and recursion differ by {np.abs(batch.states - with_via.states).max():.1e}")

fig, ax = plt.subplots(figsize=(6, 5))
ellipses(ax, mean[q], cov[q])
ax.plot(*mean[q].T, color="tab:blue", lw=1, label="reproduction")
ax.plot(*with_via.positions[q].T, color="tab:orange", lw=2, label="plan with via-point")
ax.plot(*point[q], "*", color="tab:red", ms=14, label="via-point (t = 1 s)")
ax.set(title="via-point", xlabel="$x_1$ (m)", ylabel="$x_2$ (m)")
ax.set_aspect("equal")
ax.legend()
plt.show()
