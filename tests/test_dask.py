"""Distributed runs: every fan-out of the package on a real Dask cluster gives the serial results.

A :class:`distributed.LocalCluster` of two worker processes on loopback runs, under
``joblib.parallel_config(backend="dask")``, a leave-one-out ``GridSearchCV`` over γ, a
``GoldenSectionSearchCV``, the extrapolation grid of the reaching experiments, batched prediction
and the per-participant loop of the horticulture study; each result is compared with the serial
run exactly. The serialisation test needs only cloudpickle (a dependency of joblib) and always runs.
"""

import sys
from pathlib import Path

import cloudpickle
import joblib
import numpy as np
import pytest
from sklearn.model_selection import GridSearchCV, LeaveOneOut

from sklearn_tpgmr import MPGMM, TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import make_horticulture, make_reaching
from sklearn_tpgmr.experiments import extrapolation_grid, reaching_estimators
from sklearn_tpgmr.experiments.horticulture import run_horticulture
from sklearn_tpgmr.model_selection import GoldenSectionSearchCV, neg_mean_euclidean_error_scorer

# The cluster set-up is the benchmarks' (repository folder beside tests/).
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.parallel import local_dask_client  # noqa: E402

GAMMAS = [-4.0, -2.0, -1.0, -0.5, 0.0]


@pytest.fixture(scope="module")
def reaching():
    return make_reaching(random_state=0)


def _assert_same(serial, distributed, path="result"):
    """Exact equality of nested dicts / lists of arrays and plain values (NaN equals NaN)."""
    if isinstance(serial, dict):
        assert serial.keys() == distributed.keys(), path
        for key in serial:
            _assert_same(serial[key], distributed[key], f"{path}[{key!r}]")
    elif isinstance(serial, np.ndarray) and serial.dtype.kind == "f":
        assert np.array_equal(serial, distributed, equal_nan=True), path
    elif isinstance(serial, np.ndarray):
        assert np.array_equal(serial, distributed), path
    else:
        assert serial == distributed, path


def _scores(cv_results):
    """``cv_results_`` without the timings (the only entries that may differ between runs)."""
    return {k: v for k, v in cv_results.items() if "time" not in k}


# -- serialisation: what joblib's process backends and Dask send to workers ----------------------
def test_fitted_models_and_their_arguments_round_trip_through_cloudpickle(reaching):
    X, frames = reaching.X, reaching.frames
    models = [
        TPGMR().fit(X, frames),
        AlphaTPGMR().fit(X, frames),
        MPGMM(task_parameters="position", max_iter=300).fit(X, frames),
        GoldenSectionSearchCV(
            AlphaTPGMR(),
            "gamma",
            (-4.0, 0.0),
            cv=2,
            max_iter=3,
            scoring=neg_mean_euclidean_error_scorer,
        ).fit(X, frames),
    ]
    for model in models:
        copy = cloudpickle.loads(cloudpickle.dumps(model))
        assert np.array_equal(copy.predict(frames), model.predict(frames)), type(model).__name__
    # The arguments of the tasks: demonstrations, frames, unfitted estimators, scorers.
    task = (X, frames, reaching_estimators(reaching.times), neg_mean_euclidean_error_scorer)
    X2, frames2, estimators2, scorer2 = cloudpickle.loads(cloudpickle.dumps(task))
    assert np.array_equal(X2, X) and np.array_equal(frames2, frames)
    for name, estimator in reaching_estimators(reaching.times).items():
        _assert_same(estimator.get_params(), estimators2[name].get_params(), name)
    fitted = models[1]
    assert scorer2(fitted, X, frames) == neg_mean_euclidean_error_scorer(fitted, X, frames)


# -- a real cluster on loopback ------------------------------------------------------------------
@pytest.fixture(scope="module")
def client():
    pytest.importorskip(
        "distributed", reason="Dask distributed is not installed (pip install -e '.[dask]')"
    )
    with local_dask_client(2) as client:
        yield client


def _on_cluster(client, func):
    """``func()`` under the Dask joblib backend; asserts that its tasks ran on the workers."""
    from distributed import get_task_stream

    with joblib.parallel_config(backend="dask"), get_task_stream(client) as stream:
        result = func()
    workers = {task["worker"] for task in stream.data}
    assert workers, "no task ran on the cluster"
    assert workers <= set(client.scheduler_info()["workers"])
    return result


def test_leave_one_out_grid_search_over_gamma(client, reaching):
    def search():
        return GridSearchCV(
            AlphaTPGMR(), {"gamma": GAMMAS}, cv=LeaveOneOut(), n_jobs=-1, error_score="raise"
        ).fit(reaching.X, reaching.frames)

    serial = search()
    distributed = _on_cluster(client, search)
    _assert_same(_scores(serial.cv_results_), _scores(distributed.cv_results_))
    assert distributed.best_params_ == serial.best_params_
    assert np.array_equal(distributed.predict(reaching.frames), serial.predict(reaching.frames))


def test_golden_section_search(client, reaching):
    def search():
        return GoldenSectionSearchCV(
            AlphaTPGMR(), "gamma", (-4.0, 0.0), cv=LeaveOneOut(), max_iter=6, n_jobs=-1
        ).fit(reaching.X, reaching.frames)

    serial = search()
    distributed = _on_cluster(client, search)
    _assert_same(_scores(serial.cv_results_), _scores(distributed.cv_results_))
    assert distributed.n_evaluations_ == serial.n_evaluations_ >= 3
    assert distributed.best_params_ == serial.best_params_


def test_extrapolation_grid(client, reaching):
    estimators = reaching_estimators(reaching.times)

    def grid(n_jobs):
        return extrapolation_grid(
            reaching.X, reaching.frames, estimators, n_points=11, n_jobs=n_jobs
        )

    serial = grid(None)
    distributed = _on_cluster(client, lambda: grid(-1))
    assert set(distributed["methods"]) == {"TP-GMR", "αTP-GMR", "mPGMM"}
    _assert_same(serial["methods"], distributed["methods"])
    assert np.array_equal(serial["frames"], distributed["frames"])


@pytest.mark.parametrize("model", [TPGMR(), AlphaTPGMR(gamma=-1.0, fusion="gmr")])
def test_batched_predict_over_many_queries(client, reaching, model):
    rng = np.random.default_rng(0)
    queries = np.repeat(reaching.frames[:1], 500, axis=0)
    queries[:, 0, :2, 2] += rng.uniform(-2.0, 2.0, (500, 2))  # start frames moved about
    fitted = model.set_params(batch_size=64).fit(reaching.X, reaching.frames)
    serial_mean, serial_cov = fitted.predict(queries, return_cov=True)
    distributed_mean, distributed_cov = _on_cluster(
        client, lambda: fitted.set_params(n_jobs=-1).predict(queries, return_cov=True)
    )
    assert distributed_mean.shape == (500, 200, 2)
    assert np.array_equal(distributed_mean, serial_mean)
    assert np.array_equal(distributed_cov, serial_cov)


def test_horticulture_participants(client):
    study = make_horticulture(n_participants=3, random_state=0)
    serial = run_horticulture(study, n_steps=50)
    distributed = _on_cluster(client, lambda: run_horticulture(study, n_steps=50, n_jobs=-1))
    assert distributed["errors"]["αTP-GMR"].shape == (3, 100, 3)
    _assert_same(serial, distributed)
