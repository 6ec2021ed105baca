"""TransformedTrajectoryRegressor: recordings in, poses out, in scikit-learn's model selection."""

import numpy as np
import pytest
from sklearn.model_selection import GridSearchCV, KFold, LeaveOneOut, cross_val_score

from sklearn_tpgmr import (
    TPGMR,
    AlphaTPGMR,
    SawyerTrajectoryAdapter,
    TransformedTrajectoryRegressor,
)
from sklearn_tpgmr.datasets import make_horticulture


@pytest.fixture(scope="module")
def study():
    """Two participants' demonstrations: 6 ragged recordings (different lengths)."""
    data = make_horticulture(n_participants=2, random_state=0)
    recordings = [r for p in data.recordings for r in p]
    assert len({len(r) for r in recordings}) > 1
    targets = data.targets.reshape(-1, 3)
    adapter = SawyerTrajectoryAdapter(n_steps=60, position_scale=100.0)
    frames = adapter.frames_for(targets, data.bucket, data.home)
    return recordings, frames, adapter, data


def _model(adapter, regressor=None):
    return TransformedTrajectoryRegressor(regressor or TPGMR(n_components=4), adapter)


def test_fit_predict_poses(study):
    recordings, frames, adapter, _ = study
    model = _model(adapter).fit(recordings, frames)
    assert isinstance(model.regressor_, TPGMR) and model.regressor_ is not model.regressor
    assert model.transformer_ is not adapter  # clones, the parameters stay unfitted
    assert not hasattr(adapter, "duration_")
    poses = model.predict(frames[:2])
    assert poses.shape == (2, 60, 9)
    states = model.regressor_.predict(frames[:2])
    np.testing.assert_array_equal(model.predict_states(frames[:2]), states)
    np.testing.assert_array_equal(poses, model.transformer_.inverse_transform(states))
    np.testing.assert_allclose(np.linalg.norm(poses[..., 4:8], axis=-1), 1.0, atol=1e-12)
    poses_cov, cov = model.predict(frames[:2], return_cov=True)
    np.testing.assert_array_equal(poses_cov, poses)
    assert cov.shape == (2, 60, 7, 7)
    # the generated grabs happen near the plants (positions are back in metres)
    grabs = model.transformer_.critical_points(poses)
    assert np.all(grabs.found[:, 1])
    score = model.score(recordings, frames)
    # positions and hand only (the adapter's score_features): never radians added to cm
    keep = [0, 1, 2, 6]
    truth, reproduced = (
        model.transform(recordings)[..., keep],
        model.predict_states(frames)[..., keep],
    )
    per_demo = np.sqrt(np.mean(np.sum((truth - reproduced) ** 2, axis=-1), axis=-1))
    assert score == pytest.approx(-per_demo.mean(), rel=1e-12)
    assert score != model.regressor_.score(model.transform(recordings), frames)


def test_grid_search_over_the_regressor(study):
    recordings, frames, adapter, _ = study
    search = GridSearchCV(_model(adapter), {"regressor__n_components": [3, 5]}, cv=KFold(3)).fit(
        recordings, frames
    )
    assert search.best_params_["regressor__n_components"] in (3, 5)
    assert search.best_estimator_.predict(frames[:1]).shape == (1, 60, 9)
    assert np.all(np.isfinite(search.cv_results_["mean_test_score"]))


def test_grid_search_over_gamma(study):
    recordings, frames, adapter, _ = study
    model = _model(adapter, AlphaTPGMR(n_components=4, gamma=0.0))
    search = GridSearchCV(model, {"regressor__gamma": [0.0, -2.0]}, cv=KFold(3))
    search.fit(recordings, frames)
    assert search.best_params_["regressor__gamma"] in (0.0, -2.0)
    assert search.best_estimator_.regressor_.gamma_ == search.best_params_["regressor__gamma"]


def test_cross_val_score_on_a_list_and_an_array(study):
    recordings, frames, adapter, _ = study
    scores = cross_val_score(_model(adapter), recordings, frames, cv=LeaveOneOut())
    assert scores.shape == (6,) and np.all(np.isfinite(scores)) and np.all(scores < 0)
    # The same demonstrations as one 3-D array of equal-length recordings.
    same_length = np.stack([r[:800] for r in recordings])
    by_array = cross_val_score(_model(adapter), same_length, frames, cv=KFold(3))
    by_list = cross_val_score(_model(adapter), list(same_length), frames, cv=KFold(3))
    np.testing.assert_allclose(by_array, by_list)


def test_fit_on_files(study, tmp_path):
    recordings, frames, adapter, data = study
    written = make_horticulture(n_participants=2, random_state=0, directory=tmp_path)
    files = [str(f) for p in written.files for f in p]
    a = _model(adapter).fit(files, frames).predict(frames)
    b = _model(adapter).fit(recordings, frames).predict(frames)
    np.testing.assert_allclose(a, b, atol=1e-8)


def test_parameters_are_validated(study):
    recordings, frames, adapter, _ = study
    with pytest.raises(ValueError, match="regressor"):
        TransformedTrajectoryRegressor(object(), adapter).fit(recordings, frames)
