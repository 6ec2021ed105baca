"""
=============================================
How far to trust a query: extrapolation score
=============================================

A reproduction for frames far from the demonstrated ones is an extrapolation, and TP-GMR's
errors grow there. :func:`~sklearn_tpgmr.extrapolation.extrapolation_score` says, per query,
how far its frames are from the demonstrations' before anything is reproduced.

**Definition.** TP-GMR moves exactly with a rigid motion of all the frames of a situation, so
only the frames' poses *relative to each other* matter: the score describes a situation by the
origin and orientation of every frame in the coordinates of a reference frame
(:func:`~sklearn_tpgmr.extrapolation.relative_poses`), standardises each entry by its spread over
the demonstrations, and returns the Mahalanobis distance of the query from the demonstrations'
mean under their Ledoit-Wolf shrunk covariance (four demonstrations do not determine a full
covariance). It is dimensionless: about ``sqrt(k)`` for ``k`` entries at a typical
demonstration, growing linearly with the distance outside.

Here it is drawn over the paper's extrapolation grid (start frames on a 10 m × 10 m grid, the
goal fixed) next to the end-point error of TP-GMR and αTP-GMR, and the rank correlation between
score and error is reported.
"""

# %%
import warnings

import matplotlib.pyplot as plt
from matplotlib.colors import LogNorm
from scipy.stats import spearmanr
from sklearn.exceptions import ConvergenceWarning

from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.experiments import extrapolation_grid
from sklearn_tpgmr.extrapolation import extrapolation_score

warnings.simplefilter("ignore", ConvergenceWarning)

data = make_reaching(random_state=0)
methods = {"TP-GMR": TPGMR(n_components=3), "αTP-GMR": AlphaTPGMR(n_components=3)}
grid = extrapolation_grid(data.X, data.frames, methods, extent=10.0, n_points=21)
score = extrapolation_score(data.frames, grid["frames"]).reshape(21, 21)

correlations = {}
for name in methods:
    error = grid["methods"][name]["end_point_error"]
    correlations[name] = spearmanr(score.ravel(), error.ravel())[0]
    print(f"{name:8s} Spearman rank correlation of score and end-point error: "
          f"{correlations[name]:.2f}")  # fmt: skip

# %%
# The maps
# --------
# White crosses: the demonstrated starts; black square: the goal.
x, y = grid["x"], grid["y"]
extent = [x[0], x[-1], y[0], y[-1]]
starts, goal = data.frames[:, 0, :2, 2], data.frames[0, 1, :2, 2]
fig, axes = plt.subplots(1, 3, figsize=(14, 4.3), sharex=True, sharey=True)
panels = [("extrapolation score (dimensionless)", score, "viridis")] + [
    (f"{name} end-point error (m); ρ = {correlations[name]:.2f}",
     grid["methods"][name]["end_point_error"], "magma")
    for name in methods
]  # fmt: skip
errors = [grid["methods"][name]["end_point_error"] for name in methods]
error_norm = LogNorm(max(min(e.min() for e in errors), 1e-3), max(e.max() for e in errors))
for ax, (title, values, cmap) in zip(axes, panels, strict=True):
    norm = LogNorm(values.min(), values.max()) if cmap == "viridis" else error_norm
    image = ax.imshow(values, origin="lower", extent=extent, cmap=cmap, norm=norm)
    ax.plot(*starts.T, "x", color="w", ms=6, label="demonstrated start")
    ax.plot(*goal, "s", color="k", ms=5, label="goal")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("start x (m)")
    ax.legend(fontsize="small", loc="lower left")
    label = title.split(";")[0]
    fig.colorbar(image, ax=ax, shrink=0.85, label=label)
axes[0].set_ylabel("start y (m)")
fig.tight_layout()
plt.show()

# %%
# Score against error
# -------------------
fig, ax = plt.subplots(figsize=(6, 4.2))
for name, color in zip(methods, ("tab:orange", "tab:green"), strict=True):
    error = grid["methods"][name]["end_point_error"].ravel()
    ax.loglog(score.ravel(), error, ".", color=color, ms=4,
              label=f"{name} (Spearman ρ = {correlations[name]:.2f})")  # fmt: skip
ax.set_xlabel("extrapolation score (dimensionless)")
ax.set_ylabel("end-point error (m)")
ax.legend()
fig.tight_layout()
plt.show()

# %%
# TP-GMR's end-point error follows the score closely: the further the start frame sits from
# where the demonstrations put it relative to the goal, the further its trajectory starts
# from it. αTP-GMR hands each end of the movement to the frame that matters there and keeps its
# error small over most of the grid, so the score ranks its errors only loosely: a large score
# flags a query outside the demonstrations, not necessarily a bad reproduction.
