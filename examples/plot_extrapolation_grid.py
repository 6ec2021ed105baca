"""
==================================
Extrapolation grid: the heat maps
==================================

The paper's second experiment (its Table II and Fig. 5): each method, fitted on the four
demonstrations, generates a trajectory from start frames placed on a 10 m × 10 m grid centred on
``(0, 0)``, with the demonstrations' mean start orientation; the goal frame stays where it was
demonstrated. The demonstrated starts lie within about 1.5 m of the goal, so most of the grid is
far outside them. Each trajectory gets three figures:

* **end-point error**: distance of its first point from the start frame's origin and of its last
  point from the goal's, averaged;
* **constraint error**: boxes, in the start and goal frames' coordinates, hold the first and last
  10 points of every demonstration; a trajectory that leaves and enters like the demonstrations
  puts 10 points in each. The error is ``|count − 10|``, summed over the two boxes;
* **path length**.

:func:`sklearn_tpgmr.experiments.extrapolation_grid` runs it; the figures come from
:mod:`sklearn_tpgmr.metrics` (:func:`~sklearn_tpgmr.metrics.end_point_error`,
:func:`~sklearn_tpgmr.metrics.constraint_error`, :func:`~sklearn_tpgmr.metrics.path_length`).
"""

# %%
import warnings

import matplotlib.pyplot as plt
from matplotlib.colors import LogNorm, Normalize
from sklearn.exceptions import ConvergenceWarning

from sklearn_tpgmr import MPGMM, TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.experiments import extrapolation_grid

warnings.simplefilter("ignore", ConvergenceWarning)  # mPGMM's EM is slow to settle here

data = make_reaching(random_state=0)
methods = {
    "TP-GMR": TPGMR(n_components=3),
    "αTP-GMR": AlphaTPGMR(n_components=3, gamma="auto"),
    "mPGMM": MPGMM(n_components=3),
}
grid = extrapolation_grid(data.X, data.frames, methods, extent=10.0, n_points=21)

print(f"{'':10s} {'end-point error':>18s} {'constraint error':>18s} {'path length':>14s}")
for name, res in grid["methods"].items():
    print(
        f"{name:10s} {res['end_point_error_mean']:9.3f} ± {res['end_point_error_std']:5.3f}"
        f" {res['constraint_error_mean']:9.2f} ± {res['constraint_error_std']:5.2f}"
        f" {res['path_length_mean']:7.2f} ± {res['path_length_std']:4.2f}"
    )

# %%
# The heat maps
# -------------
# One column per method, one row per figure (the end-point error on a log scale); each cell is
# one start position of the grid.
# The white crosses are the demonstrated starts, the black square the goal.
rows = [
    ("end_point_error", "end-point error (m)", "magma", "log"),
    ("constraint_error", "constraint error (points)", "viridis", "linear"),
    ("path_length", "path length (m)", "cividis", "linear"),
]
x, y = grid["x"], grid["y"]
extent = [x[0], x[-1], y[0], y[-1]]
starts = data.frames[:, 0, :2, 2]
goal = data.frames[0, 1, :2, 2]
fig, axes = plt.subplots(3, 3, figsize=(11, 10), sharex=True, sharey=True)
for r, (key, label, cmap, scale) in enumerate(rows):
    maps = [grid["methods"][name][key] for name in methods]
    vmin, vmax = min(m.min() for m in maps), max(m.max() for m in maps)
    norm = LogNorm(max(vmin, 1e-3), vmax) if scale == "log" else Normalize(vmin, vmax)
    for c, (name, values) in enumerate(zip(methods, maps, strict=True)):
        ax = axes[r, c]
        image = ax.imshow(values, origin="lower", extent=extent, cmap=cmap, norm=norm)
        ax.plot(*starts.T, "x", color="w", ms=5, label="demonstrated start")
        ax.plot(*goal, "s", color="k", ms=5, label="goal")
        if r == 0:
            ax.set_title(name)
    fig.colorbar(image, ax=axes[r], label=label, shrink=0.9)
fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncols=2)
for ax in axes[-1]:
    ax.set_xlabel("start x (m)")
for ax in axes[:, 0]:
    ax.set_ylabel("start y (m)")
plt.show()

# %%
# TP-GMR's end-point error is small only near the line through the demonstrated starts (start
# frames oriented like the demonstrations' and placed the way they were) and grows away from it:
# the goal frame's model, fused with equal weight, drags the start of the trajectory away from a
# far start frame, and the start frame's model pulls the end away from the goal. αTP-GMR hands
# each end of the trajectory to the frame that is relevant there, so its end-point error stays
# small over the whole grid, and its constraint error is the lowest over most of it. mPGMM's
# centres are linear in the frame parameters: right near the demonstrations, wrong far from them.
#
# A few trajectories
# ------------------
# The trajectories generated from the start frames on the edge of the grid, 5 m from its centre.
n = len(x)
edge = [0, 5, 10, 15, 20]
picks = [iy * n + ix for iy in edge for ix in edge if ix in (0, n - 1) or iy in (0, n - 1)]
fig, axes = plt.subplots(1, 3, figsize=(12, 4.6), sharex=True, sharey=True, layout="constrained")
for ax, name in zip(axes, methods, strict=True):
    for k, i in enumerate(picks):
        trajectory = grid["methods"][name]["trajectories"][i]
        ax.plot(*trajectory.T, color="tab:gray", lw=1, label="reproduction" if k == 0 else None)
        start = grid["frames"][i, 0, :2, 2]
        ax.plot(*start, "o", color="tab:red", ms=3, label="start frame" if k == 0 else None)
    ax.plot(*goal, "s", color="k", ms=5, label="goal")
    ax.set_title(name)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.legend(loc="best", fontsize=8)
axes[0].set_ylabel("y (m)")
plt.show()
