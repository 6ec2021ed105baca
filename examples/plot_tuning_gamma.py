"""
=================================================
Tuning γ: GridSearchCV and GoldenSectionSearchCV
=================================================

``AlphaTPGMR(gamma="auto")`` chooses γ by the paper's cost on the training demonstrations. To
choose it by how well the model reproduces demonstrations it has *not* seen, search a fixed
``gamma`` by cross-validation — with scikit-learn's
:class:`~sklearn.model_selection.GridSearchCV` over a list of values, or with
:class:`~sklearn_tpgmr.model_selection.GoldenSectionSearchCV`, a bounded golden-section search
over an interval that needs fewer evaluations. Both use leave-one-out here, the paper's protocol,
and the estimator's own score (minus the trajectory RMSE).
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
from sklearn.model_selection import GridSearchCV, LeaveOneOut, cross_val_score

from sklearn_tpgmr import AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.model_selection import GoldenSectionSearchCV

data = make_reaching(random_state=0)
base = AlphaTPGMR(n_components=3, gamma=0.0)
bounds = (-5.0, 0.0)

grid = GridSearchCV(base, {"gamma": np.linspace(*bounds, 21)}, cv=LeaveOneOut())
grid.fit(data.X, data.frames)

golden = GoldenSectionSearchCV(base, "gamma", bounds, cv=LeaveOneOut(), xatol=1e-2)
golden.fit(data.X, data.frames)

n_grid = len(grid.cv_results_["params"])
print(
    f"grid:   γ = {grid.best_params_['gamma']:.3f}, LOO RMSE {-grid.best_score_:.4f}, "
    f"{n_grid} values"
)
print(
    f"golden: γ = {golden.best_params_['gamma']:.3f}, LOO RMSE {-golden.best_score_:.4f}, "
    f"{golden.n_evaluations_} values"
)

# %%
# Both searches refit the best value on all demonstrations (``best_estimator_``), and predict
# through it. ``cv_results_`` has one row per evaluated value — for the golden-section search, in
# the order of evaluation.
fig, ax = plt.subplots(figsize=(7, 4))
ax.plot(
    grid.cv_results_["param_gamma"].astype(float),
    -grid.cv_results_["mean_test_score"],
    "o-",
    color="0.5",
    label=f"GridSearchCV ({n_grid} values)",
)
ax.plot(
    golden.cv_results_["param_gamma"],
    -golden.cv_results_["mean_test_score"],
    "o",
    color="tab:orange",
    label=f"GoldenSectionSearchCV ({golden.n_evaluations_} values)",
)
for k, (g, s) in enumerate(
    zip(golden.cv_results_["param_gamma"], -golden.cv_results_["mean_test_score"], strict=True)
):
    if k < 6:
        ax.annotate(str(k + 1), (g, s), textcoords="offset points", xytext=(4, 4), fontsize=8)
ax.axvline(golden.best_params_["gamma"], color="tab:orange", ls="--")
ax.set(
    xlabel="γ",
    ylabel="leave-one-out trajectory RMSE",
    title="cross-validated error against γ (numbers: order of evaluation)",
)
ax.legend()
fig.tight_layout()
plt.show()

# %%
# Where the score has a single optimum in the interval, the golden-section search lands on it
# with a fraction of the fits. It assumes that shape: where the score has several local optima,
# the search finds one of them, possibly on a bound — look at ``cv_results_``, or search a
# coarse grid first and the best bracket second.
#
# Honest evaluation
# -----------------
# The best score of a search is measured on the folds that chose γ, so it is optimistic. Nesting
# the search in an outer leave-one-out estimates how the whole procedure does on a new
# demonstration; ``gamma="auto"`` needs no nesting, since its cost uses the training
# demonstrations only.
nested = -cross_val_score(golden, data.X, data.frames, cv=LeaveOneOut())
auto = -cross_val_score(AlphaTPGMR(n_components=3), data.X, data.frames, cv=LeaveOneOut())
print(f"nested golden-section search: LOO RMSE {nested.mean():.4f} ± {nested.std(ddof=1):.4f}")
print(f"gamma='auto' (paper's cost):   LOO RMSE {auto.mean():.4f} ± {auto.std(ddof=1):.4f}")
