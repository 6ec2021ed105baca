"""The paper's experiments: correctness of the tables and the qualitative results.

On make_reaching (fixed random_state) the paper's ordering must hold; on PbDlib's Data02 (skipped
when the file is absent) the issue's acceptance figures are checked.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.datasets import load_pbdlib, make_reaching
from sklearn_tpgmr.experiments import (
    PAPER_TABLE_I,
    PAPER_TABLE_II,
    alpha_vs_gamma,
    extrapolation_grid,
    format_table,
    generalisation_tests,
    generalisation_text,
    leave_one_out,
    orient_like_paper,
    reaching_estimators,
    reproduce_reaching,
    results_to_json,
    table_i_text,
    table_ii_text,
)
from sklearn_tpgmr.frames import split
from sklearn_tpgmr.metrics import mean_euclidean_error

DATA02 = Path(__file__).resolve().parents[2] / "shared/data/pbdlib/Data02.mat"
needs_data02 = pytest.mark.skipif(
    not DATA02.is_file(), reason=f"PbDlib's Data02.mat not found at {DATA02}"
)


@pytest.fixture(scope="module")
def reaching():
    return make_reaching(random_state=0)


@pytest.fixture(scope="module")
def estimators(reaching):
    return reaching_estimators(reaching.times, "authors")


@pytest.fixture(scope="module")
def loo(reaching, estimators):
    return leave_one_out(reaching.X, reaching.frames, estimators)


@pytest.fixture(scope="module")
def grid(reaching, estimators):
    return extrapolation_grid(reaching.X, reaching.frames, estimators, n_points=11)


def test_leave_one_out_matches_a_manual_fold_loop(reaching, loo, estimators):
    X, F = reaching.X, reaching.frames
    errors = []
    for k in range(len(X)):
        train = np.arange(len(X)) != k
        model = clone(estimators["TP-GMR"]).fit(X[train], F[train])
        errors.append(mean_euclidean_error(X[[k]], model.predict(F[[k]])))
    row = loo["TP-GMR"]
    np.testing.assert_allclose(row["mean_euclidean_error"], errors, rtol=1e-12)
    assert row["mean_euclidean_error_mean"] == pytest.approx(np.mean(errors))
    assert row["mean_euclidean_error_std"] == pytest.approx(np.std(errors, ddof=1))
    assert row["reproductions"].shape == X.shape
    assert row["gamma"] is None
    assert np.all(loo["αTP-GMR"]["gamma"] < 0)  # γ tuned per fold, favouring the tight frame


def test_leave_one_out_in_parallel_gives_the_same_table(reaching):
    models = {"TP-GMR": TPGMR(reg_covar=1e-6)}
    serial = leave_one_out(reaching.X, reaching.frames, models)
    parallel = leave_one_out(reaching.X, reaching.frames, models, n_jobs=2)
    np.testing.assert_allclose(serial["TP-GMR"]["rmse"], parallel["TP-GMR"]["rmse"])


def test_table_i_ordering_on_make_reaching(loo):
    for metric in ("mean_euclidean_error_mean", "rmse_mean"):
        assert loo["αTP-GMR"][metric] < loo["TP-GMR"][metric]
        assert loo["αTP-GMR"][metric] < loo["mPGMM"][metric]
    for row in loo.values():
        assert np.all(row["rmse"] >= row["mean_euclidean_error"])


def test_grid_is_one_batched_prediction_per_method(reaching, estimators, grid):
    assert grid["frames"].shape == (121, 2, 3, 3)
    _, b = split(grid["frames"])
    np.testing.assert_allclose(b[:, 1], np.broadcast_to([-0.8, -0.8], (121, 2)))
    np.testing.assert_allclose(b[:11, 0, 0], grid["x"])  # x runs fastest
    assert grid["x"][0] == -5 and grid["x"][-1] == 5
    model = clone(estimators["αTP-GMR"]).fit(reaching.X, reaching.frames)
    some = [0, 60, 120]
    np.testing.assert_allclose(
        model.predict(grid["frames"][some]), grid["methods"]["αTP-GMR"]["trajectories"][some]
    )


def test_grid_maps_agree_with_their_summaries(grid):
    for row in grid["methods"].values():
        for key in ("path_length", "end_point_error", "constraint_error"):
            assert row[key].shape == (11, 11)
            assert row[f"{key}_mean"] == pytest.approx(row[key].mean())
            assert row[f"{key}_std"] == pytest.approx(row[key].std(ddof=1))
        np.testing.assert_allclose(row["end_point_error"], row["start_end_error"].mean(-1))
        np.testing.assert_array_equal(
            row["constraint_error"], row["constraint_error_per_box"].sum(-1)
        )


def _distance_to_demo_starts(grid, X):
    gx, gy = np.meshgrid(grid["x"], grid["y"])
    cells = np.stack([gx, gy], -1)[..., None, :]
    return np.linalg.norm(cells - X[:, 0], axis=-1).min(axis=-1)


def _check_grid_ordering(grid, X):
    """The paper's Table II claims, as stated in the issue's acceptance."""
    tp, alpha, mp = (grid["methods"][m] for m in ("TP-GMR", "αTP-GMR", "mPGMM"))
    assert alpha["end_point_error_mean"] < 0.1
    assert alpha["end_point_error_std"] < 0.05
    assert alpha["end_point_error_mean"] < min(
        tp["end_point_error_mean"], mp["end_point_error_mean"]
    )
    assert alpha["constraint_error_mean"] < min(
        tp["constraint_error_mean"], mp["constraint_error_mean"]
    )
    # TP-GMR degrades away from the demonstrations; αTP-GMR stays flat.
    dist = _distance_to_demo_starts(grid, X)
    near, far = dist < 1.5, dist > 4.0
    assert tp["end_point_error"][far].mean() > 2 * tp["end_point_error"][near].mean()
    assert np.corrcoef(dist.ravel(), tp["end_point_error"].ravel())[0, 1] > 0.3
    assert alpha["end_point_error"][far].mean() < 1.5 * alpha["end_point_error"][near].mean()


def test_table_ii_ordering_on_make_reaching(reaching, grid):
    _check_grid_ordering(grid, reaching.X)


def test_generalisation_alpha_keeps_the_local_structure(reaching, estimators):
    result = generalisation_tests(reaching.X, reaching.frames, estimators)
    assert result["names"] == ["goal rotated 120°", "goal rotated 240°", "goal 90°, start 270°"]
    F = result["frames"]
    A, _ = split(F)
    goal_angle = np.degrees(np.arctan2(A[:, 1, 1, 0], A[:, 1, 0, 0])) % 360
    np.testing.assert_allclose(goal_angle, [120, 240, 90])
    ce = {m: row["constraint_error"] for m, row in result["methods"].items()}
    assert np.all(ce["αTP-GMR"] < ce["TP-GMR"])
    assert np.all(ce["αTP-GMR"] < ce["mPGMM"])
    assert np.all(result["methods"]["αTP-GMR"]["start_end_error"] < 0.1)


def test_alpha_vs_gamma_steepens_with_gamma(reaching, estimators):
    result = alpha_vs_gamma(
        reaching.X, reaching.frames, estimators["αTP-GMR"], gammas=[0.0, -0.5, -2.0, -10.0]
    )
    alpha = result["alpha"]
    assert alpha.shape == (4, 2, 200)
    np.testing.assert_allclose(alpha.sum(axis=1), 1.0)
    np.testing.assert_allclose(alpha[0], 0.5)
    spread = np.abs(alpha - 0.5).mean(axis=(1, 2))
    assert np.all(np.diff(spread) > 0)
    # Start frame first, goal frame at the end (the paper's Fig. 4).
    assert alpha[-1, 0, 0] > 0.9 and alpha[-1, 1, -1] > 0.9
    model = clone(estimators["αTP-GMR"]).fit(reaching.X, reaching.frames)
    np.testing.assert_allclose(result["fitted_alpha"], model.frame_weights_)
    assert result["fitted_gamma"] == pytest.approx(model.gamma_)


def test_alpha_vs_gamma_needs_an_alpha_model(reaching):
    with pytest.raises(TypeError, match="AlphaTPGMR"):
        alpha_vs_gamma(reaching.X, reaching.frames, TPGMR())


def test_orient_like_paper_reverses_only_the_data02_layout(reaching):
    X, F, flipped = orient_like_paper(reaching.X, reaching.frames)
    assert not flipped and X is not None
    Xr, Fr, flipped = orient_like_paper(reaching.X[:, ::-1], reaching.frames[:, ::-1])
    assert flipped
    np.testing.assert_array_equal(Xr, reaching.X)
    np.testing.assert_array_equal(Fr, reaching.frames)


@pytest.mark.parametrize(
    "call, error, match",
    [
        (lambda d: leave_one_out(d.X, d.frames, [TPGMR()]), TypeError, "dict"),
        (lambda d: leave_one_out(d.X, d.frames, {"x": object()}), TypeError, "fit/predict"),
        (
            lambda d: leave_one_out(
                d.X, np.repeat(d.frames[:, None], d.X.shape[1], axis=1), {"t": TPGMR()}
            ),
            ValueError,
            "static frames",
        ),
        (lambda d: leave_one_out(d.X[:1], d.frames[:1], {"t": TPGMR()}), ValueError, "X"),
        (lambda d: reaching_estimators(d.times, "matlab"), ValueError, "setting"),
        (
            lambda d: extrapolation_grid(d.X, d.frames, {"t": TPGMR()}, n_points=1),
            ValueError,
            "n_points",
        ),
        (
            lambda d: extrapolation_grid(d.X, d.frames, {"t": TPGMR()}, extent=-1.0),
            ValueError,
            "extent",
        ),
    ],
)
def test_bad_input_is_rejected(reaching, call, error, match):
    with pytest.raises(error, match=match):
        call(reaching)


def test_text_tables_put_the_papers_numbers_beside_ours(loo, grid):
    text = table_i_text({"authors": loo})
    for name, (mean, std) in PAPER_TABLE_I.items():
        line = next(li for li in text.splitlines() if li.startswith(name))
        assert f"{mean:.3f} ± {std:.3f}" in line
        assert f"{loo[name]['mean_euclidean_error_mean']:.3f}" in line
    text = table_ii_text(grid)
    for name, row in PAPER_TABLE_II.items():
        line = next(li for li in text.splitlines() if li.startswith(name))
        ours = f"{grid['methods'][name]['constraint_error_mean']:.2f}"
        paper = f"{row['constraint_error'][0]:.2f}"
        assert line.index(ours) < line.index(paper)  # ours, then the paper's, adjacent
    assert format_table([["a", "b"]], [["1", "22"]]).splitlines()[1] == "-  --"


def test_reproduce_reaching_quick_and_its_json(tmp_path):
    messages = []
    results = reproduce_reaching(quick=True, progress=messages.append)
    assert sorted(results["table_i"]) == ["authors", "pbdlib"]
    assert len(results["table_ii"]["x"]) == 21
    assert any("done" in m for m in messages)
    assert results["differences"][0].startswith("The data are make_reaching")
    path = results_to_json(results, tmp_path / "results.json")
    loaded = json.loads(path.read_text())
    assert "trajectories" not in loaded["table_ii"]["methods"]["TP-GMR"]
    assert np.shape(loaded["table_ii"]["methods"]["TP-GMR"]["end_point_error"]) == (21, 21)
    assert np.shape(loaded["generalisation"]["methods"]["αTP-GMR"]["generated"]) == (3, 200, 2)
    assert loaded["table_i"]["authors"]["TP-GMR"]["rmse_mean"] == pytest.approx(
        results["table_i"]["authors"]["TP-GMR"]["rmse_mean"]
    )
    text = generalisation_text(results["generalisation"])
    assert "goal rotated 120°" in text


@needs_data02
def test_data02_table_i_matches_the_paper_with_the_authors_settings():
    data = load_pbdlib(DATA02)
    table = leave_one_out(data.X, data.frames, reaching_estimators(data.times, "authors"))
    tp = table["TP-GMR"]
    assert round(tp["mean_euclidean_error_mean"], 3) == PAPER_TABLE_I["TP-GMR"][0]
    assert round(tp["mean_euclidean_error_std"], 3) == PAPER_TABLE_I["TP-GMR"][1]
    assert table["αTP-GMR"]["mean_euclidean_error_mean"] < 0.85 * tp["mean_euclidean_error_mean"]
    # The authors' code's figure (0.210 ± 0.125) as the docs print it, and its γ per fold.
    assert round(table["αTP-GMR"]["mean_euclidean_error_mean"], 4) == 0.2104
    assert round(table["αTP-GMR"]["mean_euclidean_error_std"], 4) == 0.1253
    np.testing.assert_allclose(table["αTP-GMR"]["gamma"], [-0.48, -0.55, -1.07, -0.44], atol=0.01)


@needs_data02
def test_data02_grid_acceptance():
    data = load_pbdlib(DATA02)
    X, F, flipped = orient_like_paper(data.X, data.frames)
    assert flipped
    grid = extrapolation_grid(X, F, reaching_estimators(data.times, "authors"), n_points=21)
    _check_grid_ordering(grid, X)
