"""The γ search of ``AlphaTPGMR(gamma="auto")``: a coarse log-spaced grid, then the bounded search.

The paper's search (MATLAB ``fminbnd``, ``gamma_grid=0``) assumes one minimum; the reproduction
cost has several, so the package first evaluates a grid over the scales of γ and refines
between the best point's neighbours. What it must guarantee: the global minimum of a
multi-modal cost, cost(γ_) <= cost(0) (γ = 0 is plain TP-GMR), and, on every data set the
package ships or reads, a leave-one-out error no worse than TP-GMR's by more than 1 %.
"""

import warnings
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone

from sklearn_tpgmr import TPGMR, AlphaTPGMR, _gamma_search
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
from sklearn_tpgmr.datasets import load_pbdlib, make_horticulture, make_reaching
from sklearn_tpgmr.frames import from_affine
from sklearn_tpgmr.metrics import trajectory_rmse
from sklearn_tpgmr.relevance import gamma_grid_points, weighted_trajectory_cost

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
DATA02 = SHARED / "pbdlib" / "Data02.mat"
MORE = ["robin3d", "gui_tp_hmm_reg", "deriv02"]


def _data_set(name):
    """``(X, frames, times)`` of a named set; skips when a shared file is absent."""
    if name == "Data02":
        if not DATA02.is_file():
            pytest.skip(f"PbDlib's Data02.mat is not at {DATA02} (shared/ data folder absent)")
        data = load_pbdlib(DATA02)
        return data.X, data.frames, 0.1 * data.times  # PbDlib's demo time scale
    if name.startswith("reaching"):
        data = make_reaching(random_state=int(name[-1]))
        return data.X, data.frames, None
    if name.startswith("horticulture"):
        # One participant's three demonstrations, as the horticulture experiment fits them.
        participant = int(name[-1])
        study = make_horticulture(n_participants=participant + 1, random_state=0)
        adapter = SawyerTrajectoryAdapter(n_steps=100, position_scale=100.0)
        X = adapter.fit_transform(study.recordings[participant])
        targets = np.asarray(study.targets[participant])
        return X, adapter.frames_for(targets, study.bucket, study.home), None
    path = SHARED / "more" / f"{name}.npz"
    if not path.is_file():
        pytest.skip(f"{path} is absent (shared/ data folder absent)")
    with np.load(path) as z:
        return z["X"], from_affine(z["A"], z["b"]), None


DATA_SETS = [
    "Data02",
    "reaching0",
    "reaching1",
    "reaching2",
    "horticulture0",
    "horticulture1",
    *MORE,
]


# -- the grid --------------------------------------------------------------------------------------
def test_grid_covers_the_scales_of_gamma():
    grid = gamma_grid_points((-125.0, 0.0), 25)
    assert grid.size == 25 and np.all(np.diff(grid) > 0)
    assert grid[0] == -125.0 and grid[-1] == 0.0 and grid[-2] == pytest.approx(-1e-3)
    # Log-spaced magnitudes: a constant ratio between neighbours.
    ratios = grid[:-2] / grid[1:-1]
    np.testing.assert_allclose(ratios, (125.0 / 1e-3) ** (1 / 23), rtol=1e-12)


def test_grid_on_both_sides_and_away_from_zero():
    grid = gamma_grid_points((-10.0, 10.0), 13)
    assert grid[0] == -10.0 and grid[-1] == 10.0 and 0.0 in grid
    np.testing.assert_allclose(grid, -grid[::-1], atol=0)  # symmetric bounds, symmetric grid
    away = gamma_grid_points((-10.0, -1.0), 4)
    np.testing.assert_allclose(away, [-10.0, -(10 ** (2 / 3)), -(10 ** (1 / 3)), -1.0])


@pytest.mark.parametrize("bounds, n", [((0.0, -1.0), 5), ((-1.0, 0.0), 2)])
def test_grid_rejects_bad_arguments(bounds, n):
    with pytest.raises(ValueError, match="bounds|n must"):
        gamma_grid_points(bounds, n)


@pytest.mark.parametrize("value", [1, 2])
def test_gamma_grid_below_three_is_rejected_before_any_work(value):
    data = make_reaching(n_demos=3, n_steps=40, random_state=0)
    with pytest.raises(ValueError, match=r"gamma_grid must be 0 .* or at least 3 .*; found"):
        AlphaTPGMR(gamma_grid=value).fit(data.X, data.frames)


# -- a multi-modal cost ----------------------------------------------------------------------------
def _two_minima(gammas):
    """A shallow minimum at γ = -120 (cost 1) and the global one at γ = -0.3 (cost 0.1)."""
    g = np.asarray(gammas, dtype=float)
    return 1.0 + 1e-5 * (g + 120.0) ** 2 - 0.9 * np.exp(-(((g + 0.3) / 0.1) ** 2))


@pytest.fixture
def two_minima(monkeypatch):
    monkeypatch.setattr(_gamma_search._GammaCost, "evaluate", lambda self, g: _two_minima(g))
    return make_reaching(n_demos=3, n_steps=40, random_state=0)


def test_grid_then_refinement_finds_the_global_minimum(two_minima):
    model = AlphaTPGMR(gamma="auto").fit(two_minima.X, two_minima.frames)
    assert model.gamma_ == pytest.approx(-0.3, abs=1e-3)
    search = model.gamma_search_
    grid = gamma_grid_points((-125.0, 0.0), 25)
    # Every evaluation in order: the grid first, then the refinement inside its best bracket.
    np.testing.assert_array_equal(search["gamma"][:25], grid)
    best = int(np.argmin(_two_minima(grid)))
    refinement = search["gamma"][25:]
    assert refinement.size >= 5
    assert np.all((refinement >= grid[best - 1]) & (refinement <= grid[best + 1]))
    np.testing.assert_allclose(search["cost"], _two_minima(search["gamma"]), rtol=0, atol=0)
    assert model.gamma_ == search["gamma"][np.argmin(search["cost"])]


def test_the_papers_bounded_search_alone_ends_in_the_shallow_minimum(two_minima):
    model = AlphaTPGMR(gamma="auto", gamma_grid=0).fit(two_minima.X, two_minima.frames)
    assert model.gamma_ == pytest.approx(-120.0, abs=0.1)
    assert np.all(model.gamma_search_["gamma"] < -40.0)  # it never looked near the global one


def test_the_grid_keeps_zero_when_it_is_best(monkeypatch):
    # A cost whose minimum is γ = 0 exactly (plain TP-GMR): the search must not leave it.
    monkeypatch.setattr(_gamma_search._GammaCost, "evaluate", lambda self, g: 1.0 + g**2)
    data = make_reaching(n_demos=3, n_steps=40, random_state=0)
    assert AlphaTPGMR().fit(data.X, data.frames).gamma_ == 0.0


# -- real data -------------------------------------------------------------------------------------
def _cost(model, X, frames):
    """The model's own γ cost, recomputed from its public predict (not from the search)."""
    mean, cov = model.predict(frames, return_cov=True)
    return weighted_trajectory_cost(X, mean, cov, model.cost_weighting, model.normalize_cost)


@pytest.mark.parametrize("name", DATA_SETS)
def test_tuned_gamma_costs_no_more_than_plain_tpgmr(name):
    X, frames, times = _data_set(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # EM on three 8-D demonstrations warns of thin components
        tuned = AlphaTPGMR(times=times).fit(X, frames)
        plain = AlphaTPGMR(times=times, gamma=0.0).fit(X, frames)
    assert tuned.gamma_search_["gamma"][0] == -125.0
    assert _cost(tuned, X, frames) <= _cost(plain, X, frames) * (1 + 1e-12)


def _loo_rmse(model, X, frames):
    errors = []
    for k in range(len(X)):
        train = np.arange(len(X)) != k
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fitted = clone(model).fit(X[train], frames[train])
        errors.append(trajectory_rmse(X[~train], fitted.predict(frames[~train])))
    return float(np.mean(errors))


@pytest.mark.parametrize("name", DATA_SETS)
def test_alpha_tpgmr_loses_to_tpgmr_by_at_most_one_percent(name):
    X, frames, times = _data_set(name)
    tp = _loo_rmse(TPGMR(times=times), X, frames)
    alpha = _loo_rmse(AlphaTPGMR(times=times), X, frames)
    assert alpha <= 1.01 * tp


def test_the_papers_search_alone_can_cost_more_than_plain_tpgmr():
    # The case: on the hand-drawn mouse demonstrations fminbnd ends on the bound, at
    # three times the cost of γ = 0; the guarantee above is the grid's doing.
    X, frames, _ = _data_set("gui_tp_hmm_reg")
    paper = AlphaTPGMR(gamma_grid=0).fit(X, frames)
    plain = AlphaTPGMR(gamma=0.0).fit(X, frames)
    assert paper.gamma_ < -100.0
    assert _cost(paper, X, frames) > 2.0 * _cost(plain, X, frames)


# -- the leave-one-out cost ------------------------------------------------------------------------
def test_leave_one_out_cost_is_each_demo_reproduced_without_it():
    data = make_reaching(n_demos=4, n_steps=60, random_state=1)
    X, frames = data.X, data.frames
    model = AlphaTPGMR(gamma_cost="leave-one-out").fit(X, frames)
    search = model.gamma_search_
    # Independently, through the public API: fit without demonstration m at a fixed γ,
    # reproduce m from its frames, the paper's cost of that one reproduction; summed over m.
    for index in (0, 7, 24, len(search["gamma"]) - 1):
        gamma = search["gamma"][index]
        total = 0.0
        for m in range(len(X)):
            keep = np.arange(len(X)) != m
            fold = AlphaTPGMR(gamma=gamma).fit(X[keep], frames[keep])
            total += _cost(fold, X[~keep], frames[~keep])
        assert search["cost"][index] == pytest.approx(total, rel=1e-10)
    zero = np.flatnonzero(search["gamma"] == 0.0)
    assert search["cost"].min() <= search["cost"][zero[0]]
    assert model.gamma_ == search["gamma"][np.argmin(search["cost"])]


def test_leave_one_out_cost_needs_three_demonstrations():
    data = make_reaching(n_demos=2, n_steps=40, random_state=0)
    with pytest.raises(ValueError, match="gamma_cost='leave-one-out' .* at least 3"):
        AlphaTPGMR(gamma_cost="leave-one-out").fit(data.X, data.frames)


@pytest.mark.parametrize("fusion, expected", [("product", 0.2070), ("gmr", 0.2172)])
def test_data02_leave_one_out_cost(fusion, expected):
    # On Data02 the γ that generalises lies far from the training cost's global minimum; the
    # held-out cost finds it (the tuning page): "product" below the paper's search's 0.2096.
    X, frames, times = _data_set("Data02")
    tp = _loo_rmse(TPGMR(times=times, fusion=fusion), X, frames)
    model = AlphaTPGMR(times=times, fusion=fusion, gamma_cost="leave-one-out")
    alpha = _loo_rmse(model, X, frames)
    assert alpha == pytest.approx(expected, abs=1e-4)
    assert alpha <= 0.75 * tp
