r"""
=====================
Frame weights α and γ
=====================

αTP-GMR weights each frame at each step by its relevance (paper eq. 7):

.. math::

   \alpha_{n,j} = \frac{m(\tilde\Sigma^{(j)}_n)^{\gamma}}{\sum_k m(\tilde\Sigma^{(k)}_n)^{\gamma}},

where :math:`\tilde\Sigma^{(j)}_n` is the spread of the demonstrations at step ``n`` seen from
frame ``j``. With the formula as written, ``γ < 0`` favours the frame in which the demonstrations
agree, ``γ = 0`` weights the frames equally, and a larger ``|γ|`` makes the hand-over from one
frame to the other steeper (the paper's Fig. 4). This example shows α for several γ, and the
paper's cost that ``gamma="auto"`` minimises.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

from sklearn_tpgmr import AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.relevance import (
    frame_relevance_weights,
    log_relevance,
    weighted_trajectory_cost,
)

data = make_reaching(random_state=0)
model = AlphaTPGMR(n_components=3, gamma="auto").fit(data.X, data.frames)
print(f"γ chosen by the paper's cost: {model.gamma_:.3f}")

# %%
# Relevance and weights
# ---------------------
# ``relevance_covariances_`` holds the per-step covariances :math:`\tilde\Sigma` of shape
# ``(n_frames, n_steps, d, d)``; the functions of :mod:`sklearn_tpgmr.relevance` turn them
# into weights for any γ, exactly as the estimator does (including its smoothing window).
log_m = log_relevance(model.relevance_covariances_, model.relevance)
gammas = [0.0, -0.25, -0.5, -1.0, -2.0, -5.0]
t = model.times_

fig, (ax_spread, ax_alpha) = plt.subplots(1, 2, figsize=(12, 4))
ax_spread.plot(t, log_m[0], color="tab:red", label="start frame")
ax_spread.plot(t, log_m[1], color="tab:blue", label="goal frame")
ax_spread.set(xlabel="time", ylabel="log det Σ̃", title="spread of the demonstrations per frame")
ax_spread.legend()
for k, gamma in enumerate(gammas):
    alpha = frame_relevance_weights(log_m, gamma, window=model.smoothing_window)
    shade = 0.25 + 0.75 * k / (len(gammas) - 1)
    ax_alpha.plot(t, alpha[0], color=plt.cm.Reds(shade), label=f"γ = {gamma:g}")
    ax_alpha.plot(t, alpha[1], color=plt.cm.Blues(shade))
ax_alpha.set(xlabel="time", ylabel="α", title="start (red) and goal (blue) weights")
ax_alpha.legend(fontsize="small", loc="center left", bbox_to_anchor=(1.0, 0.5))
fig.tight_layout()
plt.show()

# %%
# At the start the demonstrations agree in the start frame (they all leave it along its
# x-axis), at the end in the goal frame; in between neither frame is much better. At γ = 0 both
# weights are 1/2 everywhere — plain TP-GMR; as γ goes below zero the weights approach 0 and 1,
# and the switch from the start frame to the goal frame becomes steeper.
#
# The paper's cost
# ----------------
# ``gamma="auto"`` reproduces every training demonstration from its own frames and minimises the
# squared error weighted by the covariance of each generated point (eq. 8–10): a coarse grid over
# the scales of γ, then a bounded golden-section search around the best grid point. Evaluating
# the same cost on a fine grid shows what the search does. Here the cost has a single minimum; on
# other data it has several, which is why the search starts with a grid
# (:ref:`sphx_glr_auto_examples_plot_gamma_search.py`).
grid = np.linspace(-10.0, 0.0, 81)
costs = []
for gamma in grid:
    fixed = AlphaTPGMR(n_components=3, gamma=gamma).fit(data.X, data.frames)
    mean, cov = fixed.predict(data.frames, return_cov=True)
    costs.append(weighted_trajectory_cost(data.X, mean, cov, fixed.cost_weighting))

fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(grid, costs, color="0.3", label="cost on a grid")
searched = model.gamma_search_
inside = searched["gamma"] >= grid[0]
ax.plot(
    searched["gamma"][inside],
    searched["cost"][inside],
    "o",
    ms=4,
    color="tab:orange",
    label="the search's evaluations",
)
ax.axvline(model.gamma_, color="tab:orange", ls="--", label=f"γ_ = {model.gamma_:.3f}")
ax.set(xlabel="γ", ylabel="cost ℓ(γ)", title="the paper's variance-weighted cost")
ax.legend()
fig.tight_layout()
plt.show()

# %%
# ``gamma_search_`` records every γ the search evaluated, in order; the first evaluations lie
# outside this plot's range (the default bounds are the authors' ``(-125, 0)``).
print(np.round(searched["gamma"], 3))
