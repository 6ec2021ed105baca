"""
===============================================================
Choosing the number of components: BIC next to leave-one-out CV
===============================================================

Two ways of choosing ``n_components`` of a TP-GMM:

* the **Bayesian information criterion** of the fitted model, ``bic(X, frames)`` (and ``aic``),
  as for scikit-learn's :class:`~sklearn.mixture.GaussianMixture`: the demonstrations'
  log-likelihood in global coordinates (each component's product over the frames), penalised
  by ``p log N`` with ``p = (K − 1) + K P D + K P D (D + 1) / 2`` free parameters (``P`` frames,
  ``D`` = time + the state's dimensions) and ``N`` the number of points; one fit per candidate;
* **leave-one-out cross-validation** of the reproductions (the paper's protocol): a fit per
  demonstration and candidate, scored by the trajectory RMSE of the held-out demonstration.

BIC treats every time step as an independent point. Steps of a smooth demonstration are not:
the log-likelihood keeps growing with components that follow the curve more closely. On the
reaching data the two criteria agree here; on the horticulture study (three demonstrations of
a 7-D state) BIC keeps more components than the reproductions of held-out demonstrations can
use. Cross-validation asks the question that matters for generalisation, at the price of more
fits.
"""

# %%
import warnings

import matplotlib.pyplot as plt
import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import LeaveOneOut, cross_val_score

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
from sklearn_tpgmr.datasets import make_horticulture, make_reaching

warnings.simplefilter("ignore", ConvergenceWarning)


def compare(X, frames, candidates, **params):
    """BIC of the model fitted on everything, and the LOO RMSE, for each n_components."""
    bic, loo = [], []
    for k in candidates:
        model = TPGMR(k, **params)
        bic.append(model.fit(X, frames).bic(X, frames))
        loo.append(-cross_val_score(model, X, frames, cv=LeaveOneOut()).mean())
    return np.array(bic), np.array(loo)


# %%
# Data02-like reaching demonstrations
# -----------------------------------
# Four planar demonstrations from a start frame to a goal frame (``make_reaching``, the layout
# of PbDlib's Data02).
reaching = make_reaching(random_state=0)
candidates = np.arange(1, 9)
bic_r, loo_r = compare(reaching.X, reaching.frames, candidates)

# %%
# The horticulture study
# ----------------------
# One participant's three demonstrations of picking a plant (positions in centimetres,
# rotation vector, hand): a 7-D state in three frames, so each component carries
# ``3 × (8 + 36) = 132`` parameters.
study = make_horticulture(n_participants=1, random_state=0)
adapter = SawyerTrajectoryAdapter(n_steps=100, position_scale=100.0)
states = adapter.fit_transform(study.recordings[0])
frames = adapter.frames_for(study.targets[0], study.bucket, study.home)
candidates_h = np.arange(1, 8)
bic_h, loo_h = compare(states, frames, candidates_h, fusion="gmr")

# %%
# Both criteria side by side
# --------------------------
fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex="col")
for col, (name, ks, bic, loo) in enumerate(
    [
        ("reaching (make_reaching)", candidates, bic_r, loo_r),
        ("horticulture (make_horticulture)", candidates_h, bic_h, loo_h),
    ]
):
    axes[0, col].plot(ks, bic, "o-", color="tab:blue", label="BIC")
    axes[0, col].axvline(ks[np.argmin(bic)], color="tab:blue", ls=":", label="its minimum")
    axes[0, col].legend(fontsize="small")
    axes[0, col].set_title(name)
    axes[0, col].set_ylabel("BIC (dimensionless, lower is better)")
    axes[1, col].plot(ks, loo, "o-", color="tab:orange", label="leave-one-out RMSE")
    axes[1, col].axvline(ks[np.argmin(loo)], color="tab:orange", ls=":", label="its minimum")
    axes[1, col].legend(fontsize="small")
    unit = "m" if col == 0 else "state units (cm, rad, hand)"
    axes[1, col].set_ylabel(f"LOO trajectory RMSE ({unit})")
    axes[1, col].set_xlabel("n_components K")
fig.tight_layout()
plt.show()

for name, ks, bic, loo in [
    ("reaching", candidates, bic_r, loo_r),
    ("horticulture", candidates_h, bic_h, loo_h),
]:
    print(
        f"{name:13s} BIC picks K = {ks[np.argmin(bic)]}, leave-one-out picks K = "
        f"{ks[np.argmin(loo)]} (RMSE {loo.min():.3f}; at BIC's K {loo[np.argmin(bic)]:.3f})"
    )

# %%
# On data drawn from a TP-GMM, with independent points, BIC recovers the number of components
# that generated them (the package's tests check it on several seeds). On demonstrations it
# is a quick first look, and cross-validation of the reproductions the deciding figure.
