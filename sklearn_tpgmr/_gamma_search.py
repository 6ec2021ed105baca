"""The γ search of ``AlphaTPGMR(gamma="auto")``: the cost, a coarse grid, a bounded refinement.

The cost (paper eq. 8-10) reproduces demonstrations from their own frames: the training ones
(``gamma_cost="training"``, the paper's) or each one with the model fitted without it
(``"leave-one-out"``). The frames move the local models once; each γ only re-fuses them, and the
grid's γ are fused in cache-sized batches. See the user guide's tuning page.
"""

import numpy as np
from scipy.optimize import minimize_scalar
from sklearn.base import clone

from ._fusion import frame_maps
from .relevance import frame_relevance_weights, gamma_grid_points, trajectory_costs


def tune_gamma(model, X, frames):
    """γ minimising the paper's reproduction cost: a coarse grid, then a bounded search.

    ``gamma_grid=0`` is the paper's search alone (MATLAB's ``fminbnd`` over the bounds).
    Returns γ and every evaluation in order.
    """
    cost = (_GammaCost if model.gamma_cost == "training" else _LeaveOneOutCost)(model, X, frames)
    bounds = tuple(float(b) for b in model.gamma_bounds)
    if not model.gamma_grid:
        result = minimize_scalar(
            cost, bounds=bounds, method="bounded", options={"xatol": model.xatol}
        )
        return float(result.x), cost.search()
    grid = gamma_grid_points(bounds, model.gamma_grid)
    best = int(np.argmin(cost.batch(grid)))
    bracket = (grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)])
    minimize_scalar(cost, bounds=bracket, method="bounded", options={"xatol": model.xatol})
    search = cost.search()
    # The best γ evaluated: never worse than any grid point, γ = 0 (TP-GMR) included.
    return float(search["gamma"][np.argmin(search["cost"])]), search


class _CostRecord:
    """A γ cost (``evaluate``, over an array of γ) that records every evaluation, in order."""

    def __init__(self, verbose):
        self.verbose = verbose
        self.gammas, self.costs = [], []

    def __call__(self, gamma):
        return float(self.batch(np.array([gamma]))[0])

    def batch(self, gammas):
        """Costs of every γ in ``gammas`` (recorded in order)."""
        out = self.evaluate(np.asarray(gammas, dtype=float))
        for gamma, value in zip(gammas, out, strict=True):
            self.gammas.append(float(gamma))
            self.costs.append(float(value))
            if self.verbose:
                print(f"gamma {gamma:.6g}: cost {value:.6g}")
        return out

    def search(self):
        """Every evaluation so far, in order: ``{"gamma": ndarray, "cost": ndarray}``."""
        return {"gamma": np.asarray(self.gammas), "cost": np.asarray(self.costs)}


class _GammaCost(_CostRecord):
    """The γ cost of a fitted αTP-GMR on demonstrations ``X`` (its training ones, or held out).

    The training frames move the local models once; each γ (or batch of γ) only re-fuses them.
    """

    # Doubles that the temporaries of one batch of γ may hold (1 MB): the fusion is bound by
    # memory traffic, so a batch pays only while it stays about cache-sized.
    _BATCH_DOUBLES = 2**17

    def __init__(self, model, X, frames):
        super().__init__(model.verbose)
        self.model, self.X = model, X
        self.kernel = model._kernel()  # the pose model's with orientation set
        self.state = model._reproduction_
        self.moved = self.kernel.move(self.state, *self.kernel.frame_terms(*frame_maps(frames)))
        K, P, D = model.means_.shape
        per_gamma = X.shape[0] * self.kernel.doubles_per_query(
            K, P, D, X.shape[1], True, frames.ndim == 5
        )
        self.batch_size = max(1, self._BATCH_DOUBLES // per_gamma)
        if getattr(model, "orientation", None) is not None:  # a pose kernel: one γ at a time
            self.batch_size = 1

    def evaluate(self, gammas):
        """Costs of every γ in ``gammas``, fused ``batch_size`` at a time."""
        m = self.model
        out = np.empty(len(gammas))
        n, T = self.X.shape[:2]
        P = m.n_frames_in_
        for start in range(0, len(gammas), self.batch_size):
            part = gammas[start : start + self.batch_size]
            G = len(part)
            alpha = frame_relevance_weights(m._log_relevance_, part, m.smoothing_window)
            weights = P * np.swapaxes(alpha, 1, 2).reshape(G * T, P)
            state, moved = self.state, self.moved
            if G > 1:
                state, moved = self.kernel.repeat(state, moved, G)
            mean, cov = self.kernel.fuse(state, moved, weights, True)
            target = self.X
            if getattr(m, "orientation", None) is not None:  # the error in tangent space
                from ._pose_model import pose_error

                target, mean = pose_error(m, self.X, mean)[None], np.zeros(cov.shape[:-1])
            d, e = mean.shape[-1], cov.shape[-1]
            mean = np.swapaxes(mean.reshape(n, G, T, d), 0, 1)
            cov = np.swapaxes(cov.reshape(n, G, T, e, e), 0, 1)
            out[start : start + G] = trajectory_costs(
                target, mean, cov, m.cost_weighting, m.normalize_cost
            )
        return out


class _LeaveOneOutCost(_CostRecord):
    """The γ cost of each demonstration reproduced by the model fitted without it, summed."""

    def __init__(self, model, X, frames):
        super().__init__(model.verbose)
        self.folds = []
        for m in range(X.shape[0]):
            keep = np.arange(X.shape[0]) != m
            fold = clone(model).set_params(gamma=0.0, verbose=0).fit(X[keep], frames[keep])
            self.folds.append(_GammaCost(fold, X[~keep], frames[~keep]))

    def evaluate(self, gammas):
        """Summed held-out costs of every γ in ``gammas``."""
        return sum(fold.evaluate(gammas) for fold in self.folds)
