"""
======================================================
The γ search: a coarse grid, then a bounded refinement
======================================================

``AlphaTPGMR(gamma="auto")`` chooses γ by the paper's cost (eq. 8–10): the covariance-weighted
squared error of the training demonstrations reproduced from their own frames. The paper
minimises it with MATLAB's ``fminbnd``, a bounded golden-section search that assumes a single
minimum. The cost often has several. Here, one novice's three demonstrations of the simulated
horticulture study (:func:`~sklearn_tpgmr.datasets.make_horticulture`, 8-D states, three frames)
give a cost with a shallow minimum on the bound −125 and a deeper one near γ = −1.
"""

# %%
import warnings

import matplotlib.pyplot as plt
import numpy as np

from sklearn_tpgmr import AlphaTPGMR
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
from sklearn_tpgmr.datasets import make_horticulture
from sklearn_tpgmr.relevance import weighted_trajectory_cost

study = make_horticulture(n_participants=2, random_state=0)
adapter = SawyerTrajectoryAdapter(n_steps=100, position_scale=100.0)
X = adapter.fit_transform(study.recordings[1])
frames = adapter.frames_for(np.asarray(study.targets[1]), study.bucket, study.home)
warnings.simplefilter("ignore")  # EM on three 8-D demonstrations warns of thin components

searched = AlphaTPGMR().fit(X, frames)  # the default: gamma_grid=25, then the refinement
paper = AlphaTPGMR(gamma_grid=0).fit(X, frames)  # fminbnd alone, as the paper


def cost(gamma):
    """The paper's cost of a fixed γ, from the fitted model's public predict."""
    model = AlphaTPGMR(gamma=gamma).fit(X, frames)
    mean, cov = model.predict(frames, return_cov=True)
    return weighted_trajectory_cost(X, mean, cov)


print(f"global search: γ = {searched.gamma_:.3f}, cost {cost(searched.gamma_):.4f}")
print(f"fminbnd alone: γ = {paper.gamma_:.3f}, cost {cost(paper.gamma_):.4f}")
print(f"γ = 0 (TP-GMR): cost {cost(0.0):.4f}")

# %%
# The cost against γ on a symmetric-log axis (linear within ``|γ| < 10^-3``), the 25 grid points,
# the refinement between the best grid point's neighbours, and the γ each search chose.
dense = -np.concatenate([np.geomspace(125.0, 1e-3, 80), [0.0]])
curve = [cost(g) for g in dense]
record = searched.gamma_search_
n_grid = searched.gamma_grid

fig, ax = plt.subplots(figsize=(7.5, 4))
ax.plot(dense, curve, color="0.6", lw=1, label="cost ℓ(γ)")
ax.plot(
    record["gamma"][:n_grid],
    record["cost"][:n_grid],
    "o",
    color="tab:blue",
    ms=5,
    label=f"grid ({n_grid} points)",
)
ax.plot(
    record["gamma"][n_grid:],
    record["cost"][n_grid:],
    "x",
    color="tab:orange",
    ms=6,
    label=f"refinement ({len(record['gamma']) - n_grid} evaluations)",
)
ax.plot(
    paper.gamma_search_["gamma"],
    paper.gamma_search_["cost"],
    "+",
    color="tab:red",
    ms=7,
    label="fminbnd alone (gamma_grid=0)",
)
ax.axvline(searched.gamma_, color="tab:orange", ls="--", label=f"γ_ = {searched.gamma_:.3f}")
ax.axvline(paper.gamma_, color="tab:red", ls=":", label=f"fminbnd's γ = {paper.gamma_:.1f}")
ax.set_xscale("symlog", linthresh=1e-3)
ax.set_xlim(-200.0, 0.0)
ax.set(
    xlabel="γ (symmetric-log axis)",
    ylabel="cost ℓ(γ)",
    title="the paper's cost on one novice's demonstrations",
)
ax.legend(fontsize=8)
fig.tight_layout()
plt.show()

# %%
# ``fminbnd`` starts at the golden sections of ``(-125, 0)``, about −77 and −48, where the cost
# falls towards the bound, and never evaluates a γ above −47: it ends on the bound, at a cost
# above that of plain TP-GMR (γ = 0). The grid sees the whole range of scales γ acts on — the
# weights depend on ``γ · log m``, so ``|γ|`` from ``10^-3`` (almost uniform) to 125 (all or
# nothing) — and the refinement then gets the deeper minimum to ``xatol``. ``gamma_`` is the
# best value evaluated, so its cost is never above γ = 0's.
