"""MPGMM: EM of the parametric GMM, recovery of linear centres, Data02, model selection, input."""

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from sklearn import config_context
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import GridSearchCV, LeaveOneOut, cross_val_score

from sklearn_tpgmr import MPGMM
from sklearn_tpgmr.datasets import load_pbdlib
from sklearn_tpgmr.frames import from_affine, planar_rotation
from sklearn_tpgmr.metrics import mean_euclidean_error, trajectory_rmse
from sklearn_tpgmr.pgmm import task_parameter_vector

DATA02 = Path(__file__).resolve().parents[2] / "shared/data/pbdlib/Data02.mat"

# The generating model of the linear data set: component i dwells at a_i + s * g_i during the
# i-th third of the time, s being the goal's position along the line x = 1.
_OFFSETS = np.array([[0.0, 0.0], [0.5, 0.2], [1.0, 0.0]])
_SLOPES = np.array([[0.0, 0.0], [0.0, 0.5], [0.0, 1.0]])
_NOISE = 0.01
_STEPS_PER_COMPONENT = 30


def _linear_frames(s):
    """Start frame at the origin, goal frame at (1, s); identity orientations."""
    s = np.asarray(s, dtype=float)
    origins = np.zeros(s.shape + (2, 2))
    origins[..., 1, 0] = 1.0
    origins[..., 1, 1] = s
    return from_affine(np.eye(2), origins)


def _true_centres(s, times):
    """Generating centres ``[t, x]`` of every component for goal positions ``s``: (n, K, 3)."""
    t_mid = times.reshape(len(_OFFSETS), _STEPS_PER_COMPONENT).mean(axis=1)
    x = _OFFSETS + np.asarray(s, dtype=float)[:, None, None] * _SLOPES
    return np.concatenate([np.broadcast_to(t_mid[:, None], x.shape[:-1] + (1,)), x], axis=-1)


def _linear_data(s, random_state=0):
    """Demonstrations drawn from the generating model, with their frames and time stamps."""
    K, T = len(_OFFSETS), _STEPS_PER_COMPONENT
    times = np.linspace(0.0, 1.0, K * T)
    rng = np.random.default_rng(random_state)
    x = _OFFSETS + np.asarray(s)[:, None, None] * _SLOPES  # (n, K, 2)
    X = np.repeat(x, T, axis=1) + _NOISE * rng.standard_normal((len(s), K * T, 2))
    return X, _linear_frames(s), times


def _data02():
    if not DATA02.is_file():
        pytest.skip(f"PbDlib's Data02.mat not found at {DATA02} (shared data folder absent)")
    return load_pbdlib(DATA02)


@pytest.fixture(scope="module")
def linear():
    X, frames, times = _linear_data([0.0, 0.5, 1.0, 1.5, 2.0])
    return X, frames, times


# -- task parameters --------------------------------------------------------------------------
def test_task_parameter_vector_layout():
    A = np.array([[1.0, 2.0], [3.0, 4.0]])
    frames = np.stack([from_affine(A, [5.0, 6.0]), from_affine(np.eye(2), [7.0, 8.0])])
    omega = task_parameter_vector(frames[None])
    # b_1, then A_1 column by column, then frame 2 likewise, then the constant.
    np.testing.assert_array_equal(
        omega, [[5.0, 6.0, 1.0, 3.0, 2.0, 4.0, 7.0, 8.0, 1.0, 0.0, 0.0, 1.0, 1.0]]
    )
    np.testing.assert_array_equal(
        task_parameter_vector(frames[None], "position"), [[5.0, 6.0, 7.0, 8.0, 1.0]]
    )


# -- EM ---------------------------------------------------------------------------------------
def test_fitted_attributes_and_shapes(linear):
    X, frames, times = linear
    model = MPGMM(times=times, reg_covar=1e-6).fit(X, frames)
    L = 2 * (2 + 4) + 1
    assert model.weights_.shape == (3,)
    np.testing.assert_allclose(model.weights_.sum(), 1.0)
    assert model.centers_coef_.shape == (3, 3, L)
    assert model.covariances_.shape == (3, 3, 3)
    np.testing.assert_allclose(model.covariances_, np.swapaxes(model.covariances_, 1, 2))
    assert np.all(np.linalg.eigvalsh(model.covariances_) > 0)
    assert model.converged_ is True
    assert 5 < model.n_iter_ <= model.max_iter
    assert model.lower_bounds_.shape == (model.n_iter_,)
    assert model.lower_bound_ == model.lower_bounds_[-1]
    assert (model.n_features_in_, model.n_frames_in_) == (2, 2)
    np.testing.assert_array_equal(model.times_, times)


def test_em_never_decreases_the_likelihood_without_regularisation():
    # With reg_covar = 0 the M-step is the exact maximiser, so EM is monotone. A negative tol
    # (refused by parameter validation, skipped here) runs all max_iter iterations.
    data = _data02()
    model = MPGMM(times=data.times, reg_covar=0.0, tol=-1e6, max_iter=40)
    with pytest.warns(ConvergenceWarning, match="did not converge in max_iter=40"):
        with config_context(skip_parameter_validation=True):
            model.fit(data.X, data.frames)
    assert model.n_iter_ == 40 and not model.converged_
    assert np.diff(model.lower_bounds_).min() > -1e-10
    assert model.lower_bounds_[-1] > model.lower_bounds_[0] + 1.0


@pytest.mark.parametrize("task_parameters", ["position", "position_orientation"])
def test_recovers_linear_generating_centres(linear, task_parameters):
    X, frames, times = linear
    model = MPGMM(times=times, task_parameters=task_parameters, reg_covar=1e-6).fit(X, frames)
    # Training situations, one between them and one a little beyond the last.
    s = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 0.75, 2.25])
    omega = task_parameter_vector(_linear_frames(s), task_parameters)
    fitted = np.einsum("kdl,nl->nkd", model.centers_coef_, omega)
    # Each fitted centre is a regression on ~30 points per situation with noise 0.01: its error
    # is about 0.002; 0.01 is five of those.
    np.testing.assert_allclose(fitted, _true_centres(s, times), atol=0.01)
    np.testing.assert_allclose(model.weights_, 1 / 3, atol=0.01)
    # Spatial covariance: the noise (plus reg_covar), estimated from 150 points per component
    # (relative standard error 12 %; 35 % is three of those); no time-space coupling beyond that.
    spatial = model.covariances_[:, 1:, 1:]
    np.testing.assert_allclose(np.diagonal(spatial, axis1=1, axis2=2), _NOISE**2 + 1e-6, rtol=0.35)
    np.testing.assert_allclose(spatial[:, 0, 1], 0.0, atol=0.35 * _NOISE**2)


def test_reproduces_a_new_goal_on_the_line(linear):
    X, frames, times = linear
    model = MPGMM(times=times, task_parameters="position", reg_covar=1e-6).fit(X, frames)
    new = _linear_frames([0.75])
    y = model.predict(new)
    # Mid-segment steps sit on the generating centres (GMR is dominated by one component there).
    mid = np.arange(len(_OFFSETS)) * _STEPS_PER_COMPONENT + _STEPS_PER_COMPONENT // 2
    np.testing.assert_allclose(y[0, mid], _true_centres([0.75], times)[0, :, 1:], atol=0.01)


# -- reproduction -----------------------------------------------------------------------------
def test_predict_is_batched_and_accepts_new_times(linear):
    X, frames, times = linear
    model = MPGMM(times=times).fit(X, frames)
    batch, cov = model.predict(frames, return_cov=True)
    assert batch.shape == X.shape and cov.shape == X.shape + (2,)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    singles = np.concatenate([model.predict(frames[[m]]) for m in range(len(frames))])
    np.testing.assert_allclose(batch, singles, rtol=0, atol=1e-12)
    coarse = model.predict(frames, times=times[::3])
    np.testing.assert_allclose(coarse, batch[:, ::3], rtol=0, atol=1e-12)


def test_time_varying_frames_that_do_not_move_match_static_frames(linear):
    X, frames, times = linear
    moving = np.broadcast_to(frames[:, None], (len(X), len(times)) + frames.shape[1:])
    static_model = MPGMM(times=times).fit(X, frames)
    moving_model = MPGMM(times=times).fit(X, moving)
    np.testing.assert_allclose(moving_model.centers_coef_, static_model.centers_coef_, atol=1e-10)
    np.testing.assert_allclose(
        moving_model.predict(moving), static_model.predict(frames), atol=1e-10
    )


def test_score_is_minus_trajectory_rmse(linear):
    X, frames, times = linear
    model = MPGMM(times=times).fit(X, frames)
    assert model.score(X, frames) == pytest.approx(-trajectory_rmse(X, model.predict(frames)))
    assert model.score(X, frames) < 0


# -- Data02 (paper Table I) -------------------------------------------------------------------
def _loo(data, **params):
    """Leave-one-out reproductions of every demonstration, (n_demos, n_steps, d)."""
    out = np.empty_like(data.X)
    for m in range(len(data.X)):
        train = np.arange(len(data.X)) != m
        model = MPGMM(n_components=3, init_params="time", **params)
        out[m] = model.fit(data.X[train], data.frames[train]).predict(data.frames[[m]])[0]
    return out


@pytest.mark.parametrize(
    "setting, time_scale, reg_covar",
    [("PbDlib demo", 0.1, 1e-4), ("authors' code", 1.0, 1e-8)],
)
def test_leave_one_out_on_data02(setting, time_scale, reg_covar):
    data = _data02()
    times = time_scale * data.times
    y = _loo(data, times=times, reg_covar=reg_covar)
    assert np.all(np.isfinite(y))
    rmse = trajectory_rmse(data.X, y, per_trajectory=True)
    mee = mean_euclidean_error(data.X, y, per_trajectory=True)
    print(
        f"\nMPGMM leave-one-out on Data02 ({setting}: times={time_scale}*t, reg={reg_covar:g}): "
        f"RMSE {rmse.mean():.3f} ± {rmse.std(ddof=1):.3f}, mean Euclidean error "
        f"{mee.mean():.3f} ± {mee.std(ddof=1):.3f} (paper Table I: 0.270 ± 0.140)"
    )
    # The same protocol through scikit-learn's model selection gives the same figure.
    scores = cross_val_score(
        MPGMM(times=times, reg_covar=reg_covar), data.X, data.frames, cv=LeaveOneOut()
    )
    np.testing.assert_allclose(-scores, rmse, rtol=1e-10)
    # Better than ignoring the frames: the mean of the training demonstrations.
    blind = np.stack([np.delete(data.X, m, axis=0).mean(axis=0) for m in range(len(data.X))])
    assert rmse.mean() < trajectory_rmse(data.X, blind)
    # Every reproduction starts in the first third of its way from the start frame (frame 0,
    # where every demonstration starts) to the goal frame.
    start, goal = data.frames[:, 0, :2, 2], data.frames[:, 1, :2, 2]
    start_error = np.linalg.norm(y[:, 0] - start, axis=1)
    assert np.all(start_error < np.linalg.norm(goal - start, axis=1) / 3)


# -- scikit-learn integration -----------------------------------------------------------------
def test_grid_search_over_task_parameters_and_components(linear):
    X, frames, times = linear
    search = GridSearchCV(
        MPGMM(times=times, reg_covar=1e-6),
        {"task_parameters": ["position", "position_orientation"], "n_components": [1, 3]},
        cv=LeaveOneOut(),
    ).fit(X, frames)
    assert np.all(np.isfinite(search.cv_results_["mean_test_score"]))
    # Three components generated the data; one Gaussian cannot follow three dwell points.
    assert search.best_params_["n_components"] == 3
    assert search.best_estimator_.centers_coef_.shape[0] == 3


def test_random_init_is_seeded(linear):
    X, frames, times = linear
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        a = MPGMM(times=times, init_params="random", random_state=0).fit(X, frames)
        b = MPGMM(times=times, init_params="random", random_state=0).fit(X, frames)
    np.testing.assert_array_equal(a.centers_coef_, b.centers_coef_)


def test_verbose_prints_progress(linear, capsys):
    X, frames, times = linear
    model = MPGMM(times=times, verbose=1).fit(X, frames)
    out = capsys.readouterr().out.splitlines()
    # The initial GMM's EM first (it has no progress of its own otherwise), then the PGMM's:
    # one line per iteration, the last one the fitted lower bound.
    init = [line for line in out if line.startswith("PGMM initial GMM EM iteration ")]
    pgmm = [line for line in out if line.startswith("PGMM EM iteration ")]
    assert init and len(init) + len(pgmm) == len(out)
    assert out.index(init[-1]) < out.index(pgmm[0])
    assert len(pgmm) == model.n_iter_
    assert pgmm[-1] == (
        f"PGMM EM iteration {model.n_iter_}: average log-likelihood {model.lower_bound_:.6f}"
    )
    MPGMM(times=times, verbose=2, max_iter=6, tol=1e-300).fit(X, frames)
    timed = capsys.readouterr().out.splitlines()
    assert len(timed) >= 12 and all(re.search(r"\(\d[^)]* s\)$", line) for line in timed)


# -- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "params, match",
    [
        ({"task_parameters": "orientation"}, "task_parameters"),
        ({"n_components": 0}, "n_components"),
        ({"reg_covar": -1.0}, "reg_covar"),
        ({"init_params": "pca"}, "init_params"),
        ({"n_components": 200}, "time bins"),
    ],
)
def test_bad_parameters(linear, params, match):
    X, frames, times = linear
    with pytest.raises(ValueError, match=match):
        MPGMM(times=times, **params).fit(X, frames)


def test_bad_fit_input(linear):
    X, frames, times = linear
    with pytest.raises(ValueError, match="X must be a 3-D array"):
        MPGMM().fit(X[0], frames)
    with pytest.raises(ValueError, match="frames has 4 entries along axis 0, but X has 5"):
        MPGMM().fit(X, frames[:4])
    with pytest.raises(ValueError, match="times has 10 stamps, but X has 90 steps"):
        MPGMM(times=np.arange(10.0)).fit(X, frames)
    bad = X.copy()
    bad[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="X must be finite"):
        MPGMM().fit(bad, frames)
    singular = frames.copy()
    singular[0, 1, :2, :2] = 0.0
    with pytest.raises(ValueError, match="singular orientation block"):
        MPGMM().fit(X, singular)


def test_bad_predict_and_score_input(linear):
    X, frames, times = linear
    model = MPGMM(times=times).fit(X, frames)
    with pytest.raises(ValueError, match="frames has 1 frames per situation, but the model has 2"):
        model.predict(frames[:, :1])
    with pytest.raises(ValueError, match="expected \\(3, 3\\) homogeneous"):
        model.predict(np.tile(np.eye(4), (1, 2, 1, 1)))
    rotated = from_affine(planar_rotation(0.3), [[0.0, 0.0], [1.0, 0.0]])[None]
    with pytest.raises(ValueError, match="times must be strictly increasing"):
        model.predict(rotated, times=times[::-1])
    with pytest.raises(ValueError, match="X has 45 steps, but the model reproduces 90"):
        model.score(X[:, :45], frames)
    with pytest.raises(ValueError, match="frames has 4 entries along axis 0, but X has 5"):
        model.score(X, frames[:4])


# -- the M-step against its formula written out ----------------------------------------------
def _m_step_written_out(xi, omega, resp, reg_covar):
    """The textbook M-step over every point: ``Z_k = cross_k (Gram_k + λI)^+`` (L x L)."""
    L, D = omega.shape[1], xi.shape[1]
    nk = resp.sum(axis=0) + 10 * np.finfo(float).eps
    cross = np.einsum("nk,nd,nl->kdl", resp, xi, omega)
    gram = np.einsum("nk,nl,nm->klm", resp, omega, omega) + reg_covar * np.eye(L)
    coef = cross @ np.linalg.pinv(gram, rcond=1e-12, hermitian=True)
    diff = xi[:, None, :] - np.einsum("kdl,nl->nkd", coef, omega)
    cov = np.einsum("nk,nki,nkj->kij", resp, diff, diff) / nk[:, None, None]
    return nk / xi.shape[0], coef, cov + reg_covar * np.eye(D)


@pytest.mark.parametrize("moving", [False, True])
@pytest.mark.parametrize("reg_covar", [1e-4, 0.0])
def test_m_step_matches_the_pseudo_inverse_formula(moving, reg_covar):
    from sklearn_tpgmr.pgmm import _m_step, _Situations

    rng = np.random.default_rng(1)
    n, T, d, P = 4, 6, 2, 3
    shape = (n, T, P) if moving else (n, P)
    A = planar_rotation(rng.uniform(-3, 3, shape)) * rng.uniform(0.5, 2, shape + (1, 1))
    frames = from_affine(A, rng.uniform(-1, 1, shape + (d,)))
    if not moving:
        frames[:, 0] = frames[0, 0]  # a fixed frame: the Gram matrix is rank-deficient
    omega = task_parameter_vector(frames if moving else frames[:, None])  # (n, S, L)
    xi = rng.standard_normal((n * T, d + 1))
    resp = rng.dirichlet(np.ones(3), size=n * T)
    resp[: T // 2, 1] = 0.0  # a situation a component does not see at all
    resp /= resp.sum(axis=1, keepdims=True)
    flat = omega.reshape(-1, omega.shape[-1])
    situations = _Situations(flat, T // omega.shape[1])
    # Fewer situations than task parameters takes the dual, more the primal form.
    assert (situations.gram is None) == moving
    got = _m_step(xi, situations, resp, reg_covar)
    want = _m_step_written_out(xi, np.repeat(flat, T // omega.shape[1], axis=0), resp, reg_covar)
    # Round-off times the ridge's condition number (~1e5 here with reg_covar = 1e-4).
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-10 * max(1.0, np.abs(w).max()))
