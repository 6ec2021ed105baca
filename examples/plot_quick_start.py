"""
===========
Quick start
===========

Fit a task-parameterised model on four reaching demonstrations and reproduce the movement for a
start pose that was never demonstrated.

Each demonstration of :func:`~sklearn_tpgmr.datasets.make_reaching` leaves a start "pocket" along
the start frame's x-axis and enters a goal pocket from above. The data are two arrays: the
demonstrations ``X`` of shape ``(n_demos, n_steps, 2)`` and the homogeneous task frames
``frames`` of shape ``(n_demos, n_frames, 3, 3)`` (frame 0 the start, frame 1 the goal).
"""

# %%
# The data
# --------
import matplotlib.pyplot as plt
import numpy as np

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.frames import from_pose

data = make_reaching(random_state=0)
print(data.X.shape, data.frames.shape)


def draw_frame(ax, frame, color, size=0.2, label=None):
    """Draw a frame's origin and x-axis (long) and y-axis (short)."""
    origin, (x_axis, y_axis) = frame[:2, 2], frame[:2, :2].T
    ax.plot(*origin, "o", color=color, label=label)
    ax.plot(*np.c_[origin, origin + size * x_axis], color=color, lw=2)
    ax.plot(*np.c_[origin, origin + 0.5 * size * y_axis], color=color, lw=1)


# %%
# Fit and reproduce
# -----------------
# ``fit(X, frames)`` learns a TP-GMM with one set of Gaussians per frame; ``predict(frames)``
# moves them to new frames, fuses them and regresses on time. ``score`` is minus the
# trajectory RMSE of the reproductions of the demonstrations from their own frames.
model = TPGMR(n_components=3).fit(data.X, data.frames)
reproductions = model.predict(data.frames)
print(f"trajectory RMSE on the demonstrations: {-model.score(data.X, data.frames):.4f}")

# %%
# A new situation is a new set of frames: here start frames at new positions and headings,
# with the goal where it was. All queries are reproduced in one call.
positions = np.array([[0.6, 0.9], [1.0, -0.2], [-0.2, 1.2]])
headings = np.radians([-120.0, 180.0, -80.0])
goal = data.frames[0, 1]
new_frames = np.stack(
    [from_pose(positions, headings), np.broadcast_to(goal, (len(positions), 3, 3))], axis=1
)
new_trajectories, cov = model.predict(new_frames, return_cov=True)
print(new_trajectories.shape, cov.shape)

# %%
# Demonstrations (grey) and their reproductions (blue) on the left; reproductions for new
# start frames on the right. Start frames in red, the goal frame in blue.
fig, axes = plt.subplots(1, 2, figsize=(10, 4.5), sharex=True, sharey=True)
for ax, title in zip(axes, ["demonstrated situations", "new start frames"], strict=True):
    ax.set_title(title)
    ax.set_aspect("equal")
    draw_frame(ax, goal, "tab:blue", label="goal frame")
for m, (x, y, F) in enumerate(zip(data.X, reproductions, data.frames, strict=True)):
    first = m == 0
    axes[0].plot(*x.T, color="0.6", lw=3, label="demonstration" if first else None)
    axes[0].plot(*y.T, color="tab:blue", lw=1.5, label="reproduction" if first else None)
    draw_frame(axes[0], F[0], "tab:red", label="start frame" if first else None)
for k, (y, F) in enumerate(zip(new_trajectories, new_frames, strict=True)):
    axes[1].plot(*y.T, color="tab:blue", lw=1.5, label="reproduction" if k == 0 else None)
    draw_frame(axes[1], F[0], "tab:red", label="start frame" if k == 0 else None)
axes[0].set_ylabel("y (m)")
for ax in axes:
    ax.set_xlabel("x (m)")
    ax.legend(loc="best", fontsize=8)
fig.tight_layout()
plt.show()
