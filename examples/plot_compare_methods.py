"""
=============================
TP-GMR vs αTP-GMR vs mPGMM
=============================

The paper's first experiment on the package's reaching data: each method is fitted on three
demonstrations and reproduces the fourth from its frames (exhaustive leave-one-out), then all
three generate trajectories for start frames away from the demonstrations.

* :class:`~sklearn_tpgmr.TPGMR` fuses the frames' local models with equal weight;
* :class:`~sklearn_tpgmr.AlphaTPGMR` weights each frame at each step by its relevance, with γ
  chosen by the paper's cost (``gamma="auto"``);
* :class:`~sklearn_tpgmr.MPGMM` is the parametric GMM baseline, whose centres are linear in the
  frames' parameters.
"""

# %%
import warnings

import matplotlib.pyplot as plt
import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import LeaveOneOut, cross_validate

from sklearn_tpgmr import MPGMM, TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.frames import from_pose
from sklearn_tpgmr.model_selection import (
    neg_mean_euclidean_error_scorer,
    neg_trajectory_rmse_scorer,
)

warnings.simplefilter("ignore", ConvergenceWarning)  # mPGMM's EM is slow to settle here

data = make_reaching(random_state=0)
methods = {
    "TP-GMR": TPGMR(n_components=3),
    "αTP-GMR": AlphaTPGMR(n_components=3, gamma="auto"),
    "mPGMM": MPGMM(n_components=3),
}

# %%
# Leave-one-out errors
# --------------------
# Both metrics: the trajectory RMSE (what ``score`` returns, negated) and the mean Euclidean
# error, which is what the paper's Table I prints; mean ± standard deviation over the folds.
scoring = {"rmse": neg_trajectory_rmse_scorer, "mean_euclidean": neg_mean_euclidean_error_scorer}
print(f"{'method':10s} {'RMSE':>17s} {'mean Euclidean':>17s}")
for name, model in methods.items():
    cv = cross_validate(model, data.X, data.frames, cv=LeaveOneOut(), scoring=scoring)
    rmse, mee = -cv["test_rmse"], -cv["test_mean_euclidean"]
    print(
        f"{name:10s} {rmse.mean():8.4f} ± {rmse.std(ddof=1):.4f} "
        f"{mee.mean():8.4f} ± {mee.std(ddof=1):.4f}"
    )

# %%
# Reproductions of the held-out demonstrations
# --------------------------------------------
# ``cross_val_predict`` does not apply (these models predict from frames, not from ``X``), so
# the leave-one-out loop is written out.
held_out = {name: np.empty_like(data.X) for name in methods}
for train, test in LeaveOneOut().split(data.X):
    for name, model in methods.items():
        fitted = model.fit(data.X[train], data.frames[train])
        held_out[name][test] = fitted.predict(data.frames[test])

# %%
# New start frames
# ----------------
# The demonstrations start 1.3 to 1.7 m from the goal, up and to the right of it. New starts:
# the same directions from the goal, at up to twice the distance, heading for the goal; the goal
# stays where it was demonstrated.
goal = data.frames[0, 1]
bearing, distance = np.meshgrid(np.radians([10.0, 45.0, 80.0]), [1.0, 2.0, 3.0])
starts = (
    goal[:2, 2] + distance.reshape(-1, 1) * np.c_[np.cos(bearing.ravel()), np.sin(bearing.ravel())]
)
headings = bearing.ravel() + np.pi
new_frames = np.stack(
    [from_pose(starts, headings), np.broadcast_to(goal, (len(starts), 3, 3))], axis=1
)
fitted = {name: model.fit(data.X, data.frames) for name, model in methods.items()}

colors = {"TP-GMR": "tab:orange", "αTP-GMR": "tab:blue", "mPGMM": "tab:green"}
fig, axes = plt.subplots(2, 3, figsize=(12, 8), sharex="row", sharey="row")
for col, name in enumerate(methods):
    ax = axes[0, col]
    ax.set_title(f"{name}: held-out reproductions")
    for m, (x, y) in enumerate(zip(data.X, held_out[name], strict=True)):
        ax.plot(*x.T, color="0.7", lw=3, label="demonstration" if m == 0 else None)
        ax.plot(*y.T, color=colors[name], lw=1.5, label="reproduction" if m == 0 else None)
    ax.legend(loc="best", fontsize=8)
    ax = axes[1, col]
    ax.set_title(f"{name}: new start frames")
    for k, (start, y) in enumerate(zip(starts, fitted[name].predict(new_frames), strict=True)):
        ax.plot(*y.T, color=colors[name], lw=1.2, label="reproduction" if k == 0 else None)
        ax.plot(*start, "o", color="tab:red", ms=4, label="new start" if k == 0 else None)
    ax.plot(*goal[:2, 2], "s", color="k", ms=6, label="goal")
    ax.legend(loc="best", fontsize=8)
for ax in axes.ravel():
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
fig.tight_layout()
plt.show()

# %%
# αTP-GMR starts at every start frame and enters the goal from above, even three times as far
# out as the demonstrations; TP-GMR blends the two frames' models at every step and, away from
# the demonstrations, neither starts at the start nor ends in the goal; mPGMM's centres move
# linearly with the frames' parameters, which holds only near the demonstrated ones.
