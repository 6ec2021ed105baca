"""The γ search of ``AlphaTPGMR(gamma="auto")`` on every data set the package ships or reads.

``python benchmarks/gamma_search.py [--participants N]`` prints, per data set: TP-GMR's
leave-one-out trajectory RMSE; αTP-GMR's with the paper's search alone (``gamma_grid=0``) and
with the default global search, each as a ratio to TP-GMR's; and, for a fit on all
demonstrations, the cost of the chosen γ as a ratio to the cost of γ = 0 (TP-GMR) and the
number of cost evaluations. The tests (``tests/test_gamma_search.py``) check the same
properties on fewer sets; this script gives the full figures. The shared sets are read from
``../shared/data`` beside the repository and left out when absent.
"""

import argparse
import warnings
from pathlib import Path

import numpy as np
from sklearn.base import clone

from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
from sklearn_tpgmr.datasets import load_pbdlib, make_horticulture, make_reaching
from sklearn_tpgmr.frames import from_affine
from sklearn_tpgmr.metrics import trajectory_rmse
from sklearn_tpgmr.relevance import weighted_trajectory_cost

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


def data_sets(n_participants):
    """``{name: (X, frames, times)}``: the package's generators and the shared files present."""
    sets = {}
    data02 = SHARED / "pbdlib" / "Data02.mat"
    if data02.is_file():
        data = load_pbdlib(data02)
        sets["Data02 (PbDlib's time scale)"] = (data.X, data.frames, 0.1 * data.times)
    for seed in range(4):
        data = make_reaching(random_state=seed)
        sets[f"make_reaching({seed})"] = (data.X, data.frames, None)
    study = make_horticulture(n_participants=n_participants, random_state=0)
    adapter = SawyerTrajectoryAdapter(n_steps=100, position_scale=100.0)
    for p in range(n_participants):
        X = adapter.fit_transform(study.recordings[p])
        frames = adapter.frames_for(np.asarray(study.targets[p]), study.bucket, study.home)
        sets[f"make_horticulture, participant {p}"] = (X, frames, None)
    for name in ("robin3d", "gui_tp_hmm_reg", "deriv02"):
        path = SHARED / "more" / f"{name}.npz"
        if path.is_file():
            with np.load(path) as z:
                sets[name] = (z["X"], from_affine(z["A"], z["b"]), None)
    return sets


def loo_rmse(model, X, frames):
    """Mean over the exhaustive leave-one-out folds of the held-out trajectory RMSE."""
    errors = []
    for k in range(len(X)):
        train = np.arange(len(X)) != k
        fitted = clone(model).fit(X[train], frames[train])
        errors.append(trajectory_rmse(X[~train], fitted.predict(frames[~train])))
    return float(np.mean(errors))


def cost(model, X, frames):
    """The fitted model's γ cost, from its reproductions of the demonstrations."""
    mean, cov = model.predict(frames, return_cov=True)
    return weighted_trajectory_cost(X, mean, cov, model.cost_weighting, model.normalize_cost)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--participants", type=int, default=12, help="horticulture participants")
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # thin components on three 8-D demonstrations
    header = (
        f"{'data set':36s} {'TP-GMR':>9s} {'paper/TP':>9s} {'grid/TP':>8s}"
        f" {'paper c/c0':>10s} {'grid c/c0':>9s} {'evals':>7s}"
    )
    print(header)
    worst = {"paper": 0.0, "grid": 0.0}
    for name, (X, frames, times) in data_sets(args.participants).items():
        tp = loo_rmse(TPGMR(times=times), X, frames)
        paper = AlphaTPGMR(times=times, gamma_grid=0)
        grid = AlphaTPGMR(times=times)
        ratios = {k: loo_rmse(m, X, frames) / tp for k, m in (("paper", paper), ("grid", grid))}
        c0 = cost(AlphaTPGMR(times=times, gamma=0.0).fit(X, frames), X, frames)
        paper.fit(X, frames)
        grid.fit(X, frames)
        evals = f"{len(paper.gamma_search_['gamma'])}/{len(grid.gamma_search_['gamma'])}"
        print(
            f"{name:36s} {tp:9.4f} {ratios['paper']:9.3f} {ratios['grid']:8.3f}"
            f" {cost(paper, X, frames) / c0:10.3f} {cost(grid, X, frames) / c0:9.3f} {evals:>7s}",
            flush=True,
        )
        worst = {k: max(worst[k], ratios[k]) for k in worst}
    print(
        f"worst LOO ratio to TP-GMR: paper's search {worst['paper']:.3f}, grid {worst['grid']:.3f}"
    )


if __name__ == "__main__":
    main()
