"""Persistence: every estimator round-trips through pickle, joblib and skops, and skops loading
trusts only the package's types, so a tampered file is refused before any of it runs."""

import importlib
import inspect
import io
import json
import os
import pickle
import pkgutil
import warnings
import zipfile

import joblib
import numpy as np
import pytest
from conftest import make_demos
from numpy.testing import assert_array_equal
from sklearn.base import BaseEstimator
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import KFold, LeaveOneOut

import sklearn_tpgmr
from sklearn_tpgmr import (
    MPGMM,
    TPGMM,
    TPGMR,
    AlphaTPGMR,
    SawyerTrajectoryAdapter,
    TransformedTrajectoryRegressor,
)
from sklearn_tpgmr.datasets import make_horticulture
from sklearn_tpgmr.model_selection import (
    GoldenSectionSearchCV,
    neg_end_point_error_scorer,
    neg_trajectory_rmse_scorer,
)
from sklearn_tpgmr.persistence import dump, load, trusted_types

sio = pytest.importorskip("skops.io")
from skops.io.exceptions import UntrustedTypesFoundException  # noqa: E402


@pytest.fixture(scope="module")
def demos():
    return make_demos(4, 30)


@pytest.fixture(scope="module")
def study():
    data = make_horticulture(n_participants=1, random_state=0)
    adapter = SawyerTrajectoryAdapter(n_steps=40, position_scale=100.0)
    frames = adapter.frames_for(data.targets[0], data.bucket, data.home)
    return data.recordings[0], frames, adapter


def _fit(name, demos, study):
    """A fitted instance of every estimator, in the configurations whose state differs."""
    X, F = demos
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        if name == "TPGMM":
            return TPGMM(3).fit(X, F)
        if name == "TPGMR":
            return TPGMR(3, times=np.linspace(0.0, 2.0, X.shape[1])).fit(X, F)
        if name == "TPGMR-gmr-relative":
            return TPGMR(3, fusion="gmr", reg_covar_scale="relative").fit(X, F)
        if name == "AlphaTPGMR-auto":
            return AlphaTPGMR(3, gamma="auto").fit(X, F)
        if name == "AlphaTPGMR-fixed":
            return AlphaTPGMR(3, gamma=-2.0, fusion="gmr").fit(X, F)
        if name == "MPGMM":
            return MPGMM(3, task_parameters="position").fit(X, F)
        if name == "GoldenSectionSearchCV-loo":
            search = GoldenSectionSearchCV(
                AlphaTPGMR(3), "gamma", (-5.0, 0.0), cv=LeaveOneOut(), max_iter=4
            )
            return search.fit(X, F)
        if name == "GoldenSectionSearchCV-kfold-scorer":
            search = GoldenSectionSearchCV(
                TPGMR(3),
                "reg_covar",
                (1e-5, 1e-3),
                cv=KFold(2),
                scoring=neg_end_point_error_scorer,
                max_iter=3,
            )
            return search.fit(X, F)
        recordings, frames, adapter = study
        if name == "SawyerTrajectoryAdapter":
            return SawyerTrajectoryAdapter(n_steps=40, position_scale=100.0).fit(recordings)
        assert name == "TransformedTrajectoryRegressor"
        return TransformedTrajectoryRegressor(AlphaTPGMR(3, gamma=-1.0), adapter).fit(
            recordings, frames
        )


NAMES = [
    "TPGMM",
    "TPGMR",
    "TPGMR-gmr-relative",
    "AlphaTPGMR-auto",
    "AlphaTPGMR-fixed",
    "MPGMM",
    "GoldenSectionSearchCV-loo",
    "GoldenSectionSearchCV-kfold-scorer",
    "SawyerTrajectoryAdapter",
    "TransformedTrajectoryRegressor",
]


@pytest.fixture(scope="module")
def fitted(demos, study):
    return {name: _fit(name, demos, study) for name in NAMES}


def _outputs(model, demos, study):
    """What a loaded model is used for: reproductions (with covariances), scores, states."""
    X, F = demos
    recordings, frames, _ = study
    if isinstance(model, SawyerTrajectoryAdapter):
        states = model.transform(recordings)
        return [states, model.inverse_transform(states)]
    if isinstance(model, TransformedTrajectoryRegressor):
        return [model.predict(frames), model.predict_states(frames)]
    if isinstance(model, TPGMM):
        return [model.score_samples(X, F)]
    if isinstance(model, GoldenSectionSearchCV):
        return [model.predict(F), np.array(model.score(X, F))]
    out = list(model.predict(F, return_cov=True))
    return out + [np.array(model.score(X, F))]


def assert_same_state(a, b, where="model"):
    """Recursively equal: estimators by type and __dict__, arrays bitwise with their dtype."""
    if isinstance(a, BaseEstimator) or type(a).__module__.startswith(("sklearn", "sklearn_tpgmr")):
        if inspect.isfunction(a):
            assert a is b, where
            return
        assert type(a) is type(b), where
        assert_same_state(vars(a), vars(b), where)
    elif isinstance(a, dict):
        assert type(b) is dict and list(a) == list(b), where
        for key in a:
            assert_same_state(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_state(x, y, f"{where}[{k}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, where
        assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), where
    else:
        assert type(a) is type(b) and a == b, f"{where}: {a!r} != {b!r}"


def _round_trips(model, tmp_path):
    """The model after pickle, joblib (a file), skops via the helpers and via skops itself."""
    buffer = io.BytesIO()
    joblib.dump(model, buffer)
    buffer.seek(0)
    path = tmp_path / "model.skops"
    dump(model, path)
    dumped = sio.dumps(model)
    return {
        "pickle": pickle.loads(pickle.dumps(model)),
        "joblib": joblib.load(buffer),
        "persistence.load": load(path),
        "skops trusted_types": sio.loads(dumped, trusted=trusted_types()),
    }


@pytest.mark.parametrize("name", NAMES)
def test_every_estimator_round_trips_exactly(name, fitted, demos, study, tmp_path):
    model = fitted[name]
    expected = _outputs(model, demos, study)
    for route, loaded in _round_trips(model, tmp_path).items():
        assert loaded is not model
        assert_same_state(vars(model), vars(loaded), f"{name} via {route}")
        for a, b in zip(_outputs(loaded, demos, study), expected, strict=True):
            assert_array_equal(a, b, err_msg=f"{name} via {route}")


@pytest.mark.parametrize("name", NAMES)
def test_a_model_file_needs_only_the_trusted_types(name, fitted):
    untrusted = sio.get_untrusted_types(data=sio.dumps(fitted[name]))
    assert untrusted, "skops trusts no package type by default: the list must not be empty"
    assert set(untrusted) <= set(trusted_types()), set(untrusted) - set(trusted_types())


def test_every_public_estimator_is_trusted_and_the_list_is_only_ours():
    public = set()
    modules = [sklearn_tpgmr]
    for info in pkgutil.walk_packages(sklearn_tpgmr.__path__, "sklearn_tpgmr."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            modules.append(importlib.import_module(info.name))
    for module in modules:
        for obj in vars(module).values():
            if (
                inspect.isclass(obj)
                and issubclass(obj, BaseEstimator)
                and obj.__module__.startswith("sklearn_tpgmr")
            ):
                public.add(f"{obj.__module__}.{obj.__qualname__}")
    types = trusted_types()
    assert public <= set(types), public - set(types)
    assert len(types) == len(set(types))
    # Every name resolves to what it says, and nothing outside the package and scikit-learn's
    # splitters is trusted.
    for name in types:
        module, _, attr = name.rpartition(".")
        assert getattr(importlib.import_module(module), attr) is not None
        assert name.startswith(("sklearn_tpgmr.", "sklearn.model_selection._split."))
    assert not any(t.startswith("sklearn.") for t in trusted_types(cv_splitters=False))


class Payload:
    """An object whose loading runs code (writes a marker file): what a tampered file carries."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __setstate__(self, state):
        with open(state["marker"], "w") as handle:  # the "arbitrary code"
            handle.write("payload ran")
        self.__dict__.update(state)


def test_skops_refuses_a_file_with_an_untrusted_type_and_runs_nothing(fitted, demos, tmp_path):
    X, F = demos
    marker = tmp_path / "skops-marker"
    model = AlphaTPGMR(3, gamma=-1.0).fit(X, F)
    model.on_load = Payload(marker)  # a tampered model: one extra attribute
    path = tmp_path / "tampered.skops"
    sio.dump(model, path)
    untrusted = sio.get_untrusted_types(file=path)
    assert "test_persistence.Payload" in untrusted
    with pytest.raises(UntrustedTypesFoundException, match="test_persistence.Payload"):
        load(path)
    with pytest.raises(UntrustedTypesFoundException, match="test_persistence.Payload"):
        sio.load(path, trusted=trusted_types())
    assert not marker.exists()
    # Trusting the payload explicitly is what would run it: the marker proves the test can see it.
    sio.load(path, trusted=trusted_types() + ["test_persistence.Payload"])
    assert marker.read_text() == "payload ran"


def test_skops_refuses_a_file_edited_to_call_os_system(fitted, tmp_path):
    # Rewrite a genuine model file so that one of its functions is os.system: skops resolves
    # only trusted names, so the file is refused, and nothing is ever called on load anyway.
    path = tmp_path / "genuine.skops"
    dump(fitted["GoldenSectionSearchCV-kfold-scorer"], path)
    with zipfile.ZipFile(path) as archive:
        files = {n: archive.read(n) for n in archive.namelist()}
    schema = files["schema.json"].decode()
    assert '"sklearn_tpgmr.metrics"' in schema and '"end_point_error"' in schema
    schema = schema.replace('"sklearn_tpgmr.metrics"', f'"{os.system.__module__}"').replace(
        '"end_point_error"', '"system"'
    )
    json.loads(schema)  # still a valid skops schema
    files["schema.json"] = schema.encode()
    tampered = tmp_path / "tampered.skops"
    with zipfile.ZipFile(tampered, "w") as archive:
        for name, content in files.items():
            archive.writestr(name, content)
    assert f"{os.system.__module__}.system" in sio.get_untrusted_types(file=tampered)
    with pytest.raises(UntrustedTypesFoundException, match="system"):
        load(tampered)


def test_load_rejects_what_is_not_a_skops_file(fitted, tmp_path):
    pickled = tmp_path / "model.joblib"
    joblib.dump(fitted["TPGMR"], pickled)
    with pytest.raises(ValueError, match=r"model\.joblib is not a skops file"):
        load(pickled)
    with pytest.raises(FileNotFoundError, match=r"missing\.skops: no such file"):
        load(tmp_path / "missing.skops")
    with pytest.raises(TypeError, match="trusted must be a sequence of type names"):
        load(pickled, trusted="builtins.eval")


def test_load_trusts_extra_types_only_when_asked(demos, tmp_path):
    X, F = demos
    search = GoldenSectionSearchCV(
        TPGMR(2), "reg_covar", (1e-5, 1e-3), cv=3, scoring=_custom_scorer, max_iter=3
    ).fit(X, F)
    path = tmp_path / "custom.skops"
    dump(search, path)
    with pytest.raises(UntrustedTypesFoundException, match="_custom_scorer"):
        load(path)
    loaded = load(path, trusted=["test_persistence._custom_scorer"])
    assert_array_equal(loaded.predict(F), search.predict(F))


def _custom_scorer(estimator, X, frames):
    return neg_trajectory_rmse_scorer(estimator, X, frames)
