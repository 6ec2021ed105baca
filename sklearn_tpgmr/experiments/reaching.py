"""The paper's reaching-task experiments (section V-A and V-B) as functions returning tables.

Every function takes demonstrations ``X`` (n_demos, n_steps, d), their frames and a dict of named,
unfitted estimators, and returns plain dicts of NumPy arrays and floats (see each docstring), so
that any estimator with ``fit(X, frames)`` and ``predict(frames)`` can be compared.

- :func:`leave_one_out`: Table I, exhaustive leave-one-out errors.
- :func:`extrapolation_grid`: Table II and Fig. 5, start frames on a grid, goal fixed.
- :func:`generalisation_tests`: Fig. 6, rotated goal and start frames.
- :func:`alpha_vs_gamma`: Fig. 4, αTP-GMR's frame weights over a trajectory for several γ.
"""

import numpy as np
from joblib import Parallel, delayed
from scipy.linalg import polar
from sklearn.base import clone

from .._validation import check_demos, check_frames, check_positive_int
from ..frames import from_affine, planar_rotation, split, to_local
from ..metrics import (
    constraint_boxes,
    constraint_error,
    end_point_error,
    mean_euclidean_error,
    path_length,
    trajectory_rmse,
)
from ..pgmm import MPGMM
from ..regression import TPGMR, AlphaTPGMR
from ..relevance import frame_relevance_weights, log_relevance

__all__ = [
    "SETTINGS",
    "reaching_estimators",
    "orient_like_paper",
    "pocket_directions",
    "leave_one_out",
    "extrapolation_grid",
    "generalisation_tests",
    "alpha_vs_gamma",
]

#: The two sets of hyper-parameters Table I is reported for, by name. ``time_scale`` multiplies
#: the data's time stamps. K = 3 everywhere, as in the paper.
SETTINGS = {
    "pbdlib": {
        "description": "PbDlib's TP-GMR demo: time x 0.1, reg 1e-4, product fusion (eq. 3); "
        "αTP-GMR with the determinant (eq. 7), the normalised cost (eq. 10) and the package's "
        "global γ search (a coarse grid, then fminbnd)",
        "time_scale": 0.1,
        "reg_covar": 1e-4,
        "reg_covar_init": 1e-4,
        "gamma_grid": 25,
        "fusion": "product",
        "relevance": "det",
        "normalize_cost": True,
        "smoothing_window": 11,
    },
    "authors": {
        "description": "the authors' released code: time as recorded, reg 1e-4 at the "
        "initialisation and 1e-8 in EM, GMR in each frame then product; αTP-GMR with the spectral "
        "norm, the raw-norm cost, α smoothed over 5 steps and γ by fminbnd alone",
        "time_scale": 1.0,
        "reg_covar": 1e-8,
        "reg_covar_init": 1e-4,
        "gamma_grid": 0,
        "fusion": "gmr",
        "relevance": "norm",
        "normalize_cost": False,
        "smoothing_window": 5,
    },
}


def reaching_estimators(times, setting="authors", *, n_components=3):
    """The three methods of the paper, configured as in one of :data:`SETTINGS`.

    Parameters
    ----------
    times : array-like of shape (n_steps,)
        The data's time stamps (they are multiplied by the setting's ``time_scale``).
    setting : {"pbdlib", "authors"}, default="authors"
        Which hyper-parameters to use.
    n_components : int, default=3
        Mixture components of every model (the paper uses 3).

    Returns
    -------
    estimators : dict of str to estimator
        Unfitted ``TPGMR``, ``AlphaTPGMR`` (``gamma="auto"``) and ``MPGMM`` (task parameters: the
        frames' positions; ``max_iter=300``) under the names ``"TP-GMR"``, ``"αTP-GMR"`` and
        ``"mPGMM"``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.experiments import reaching_estimators
    >>> models = reaching_estimators(np.linspace(0, 1, 200), "pbdlib")
    >>> sorted(models)
    ['TP-GMR', 'mPGMM', 'αTP-GMR']
    >>> float(models["TP-GMR"].times[-1])
    0.1
    """
    if setting not in SETTINGS:
        raise ValueError(f"setting must be one of {sorted(SETTINGS)}; found {setting!r}.")
    s = SETTINGS[setting]
    t = s["time_scale"] * np.asarray(times, dtype=float)
    common = {"n_components": n_components, "times": t, "reg_covar": s["reg_covar"]}
    mixture = {"fusion": s["fusion"], "reg_covar_init": s["reg_covar_init"], **common}
    return {
        "TP-GMR": TPGMR(**mixture),
        "αTP-GMR": AlphaTPGMR(
            gamma_grid=s["gamma_grid"],
            relevance=s["relevance"],
            normalize_cost=s["normalize_cost"],
            smoothing_window=s["smoothing_window"],
            **mixture,
        ),
        # The PGMM's EM needs up to ~140 iterations on some leave-one-out folds of make_reaching.
        "mPGMM": MPGMM(task_parameters="position", max_iter=300, **common),
    }


def _check_inputs(X, frames, estimators):
    X = check_demos(X, min_demos=2)
    frames = check_frames(frames, n_demos=X.shape[0], n_steps=X.shape[1], n_features=X.shape[2])
    if frames.ndim != 4:
        raise ValueError(
            "the reaching experiments need static frames of shape (n_demos, n_frames, d+1, d+1); "
            f"found shape {frames.shape}."
        )
    if not isinstance(estimators, dict) or not estimators:
        raise TypeError(
            "estimators must be a non-empty dict of name -> unfitted estimator; found "
            f"{type(estimators).__name__}."
        )
    for name, est in estimators.items():
        if not (hasattr(est, "fit") and hasattr(est, "predict")):
            raise TypeError(f"estimators[{name!r}] has no fit/predict; found {type(est).__name__}.")
    return X, frames


def orient_like_paper(X, frames):
    """Put demonstrations in the paper's direction of time: start frame varies, goal is fixed.

    PbDlib's ``Data02.mat`` stores the reaching demonstrations starting at the fixed frame at
    (-0.8, -0.8), which the paper calls the goal. When the first frame is the same for every
    demonstration and the last is not, the demonstrations are reversed in time and the frame
    order is reversed; otherwise they are returned unchanged.

    Parameters
    ----------
    X : array-like of shape (n_demos, n_steps, d)
    frames : array-like of shape (n_demos, n_frames, d+1, d+1)

    Returns
    -------
    X : ndarray of shape (n_demos, n_steps, d)
    frames : ndarray of shape (n_demos, n_frames, d+1, d+1)
    reversed : bool
        Whether they were reversed.

    Examples
    --------
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import orient_like_paper
    >>> data = make_reaching(random_state=0)        # already in the paper's direction
    >>> orient_like_paper(data.X, data.frames)[2]
    False
    >>> orient_like_paper(data.X[:, ::-1], data.frames[:, ::-1])[2]
    True
    """
    X = np.asarray(X, dtype=float)
    frames = np.asarray(frames, dtype=float)

    def fixed(j):
        return np.allclose(frames[:, j], frames[:1, j], rtol=0, atol=1e-9)

    if fixed(0) and not fixed(-1):
        return X[:, ::-1].copy(), frames[:, ::-1].copy(), True
    return X, frames, False


def pocket_directions(X, frames, *, frame_indices=(0, -1)):
    """Unit local directions along which demonstrations leave the start and enter the goal.

    For the start frame, the mean local displacement over the first eighth of the demonstrations;
    for the goal frame, the mean local position over the last eighth relative to the end (where
    the demonstrations come from). Used to draw the frames as pockets.

    Parameters
    ----------
    X : array-like of shape (n_demos, n_steps, d)
    frames : array-like of shape (n_demos, n_frames, d+1, d+1)
    frame_indices : pair of int, default=(0, -1)
        Start and goal frames.

    Returns
    -------
    directions : ndarray of shape (2, d)
        Unit vectors in the start and goal frames' coordinates.

    Examples
    --------
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import pocket_directions
    >>> data = make_reaching(noise=0.0, random_state=0)
    >>> pocket_directions(data.X, data.frames).round(3) + 0.0    # out along +x, in from +y
    array([[1., 0.],
           [0., 1.]])
    """
    local = to_local(np.asarray(X, dtype=float), np.asarray(frames, dtype=float))
    k = max(2, local.shape[1] // 8)
    start, goal = frame_indices
    out = (local[:, k, start] - local[:, 0, start]).mean(axis=0)
    into = (local[:, -k, goal] - local[:, -1, goal]).mean(axis=0)
    directions = np.stack([out, into])
    return directions / np.linalg.norm(directions, axis=1, keepdims=True)


def _summary(values):
    values = np.asarray(values, dtype=float).ravel()
    std = float(values.std(ddof=1)) if values.size > 1 else 0.0
    return float(values.mean()), std


def _loo_fold(estimator, X, frames, k):
    train = np.arange(X.shape[0]) != k
    model = clone(estimator).fit(X[train], frames[train])
    y = model.predict(frames[[k]])
    return y[0], getattr(model, "gamma_", None)


def leave_one_out(X, frames, estimators, *, n_jobs=None):
    """Table I: exhaustive leave-one-out reproduction errors of every estimator.

    For each demonstration, every estimator is fitted on the others and reproduces the left-out
    one from its frames; the errors are its trajectory RMSE and its mean Euclidean error (the
    figure the paper's Table I prints as "RMSE").

    Parameters
    ----------
    X : array-like of shape (n_demos, n_steps, d)
        Demonstrations.
    frames : array-like of shape (n_demos, n_frames, d+1, d+1)
        Their frames.
    estimators : dict of str to estimator
        Unfitted estimators (cloned for every fold).
    n_jobs : int, default=None
        Folds × estimators run in parallel through joblib.

    Returns
    -------
    table : dict
        ``{name: {"rmse": (n_demos,), "mean_euclidean_error": (n_demos,), "rmse_mean",
        "rmse_std", "mean_euclidean_error_mean", "mean_euclidean_error_std",
        "reproductions": (n_demos, n_steps, d), "gamma": (n_demos,) or None}}``; standard
        deviations over folds with ``ddof=1``. ``gamma`` holds each fold's fitted ``gamma_`` when
        the estimator has one.

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import leave_one_out
    >>> data = make_reaching(random_state=0)
    >>> table = leave_one_out(data.X, data.frames, {"TP-GMR": TPGMR()})
    >>> table["TP-GMR"]["rmse"].shape
    (4,)
    """
    X, frames = _check_inputs(X, frames, estimators)
    n = X.shape[0]
    jobs = [(name, k) for name in estimators for k in range(n)]
    results = Parallel(n_jobs=n_jobs)(
        delayed(_loo_fold)(estimators[name], X, frames, k) for name, k in jobs
    )
    table = {}
    for i, name in enumerate(estimators):
        chunk = results[i * n : (i + 1) * n]
        y = np.stack([r[0] for r in chunk])
        gammas = [r[1] for r in chunk]
        rmse = trajectory_rmse(X, y, per_trajectory=True)
        mee = mean_euclidean_error(X, y, per_trajectory=True)
        row = {"rmse": rmse, "mean_euclidean_error": mee, "reproductions": y}
        row["rmse_mean"], row["rmse_std"] = _summary(rmse)
        row["mean_euclidean_error_mean"], row["mean_euclidean_error_std"] = _summary(mee)
        row["gamma"] = None if gammas[0] is None else np.asarray(gammas, dtype=float)
        table[name] = row
    return table


def _demo_like_orientation(A):
    """A rotation (or reflection) like the demos' ones: polar factor of their mean, mean scale."""
    U, _ = polar(A.mean(axis=0))
    scale = np.mean(np.abs(np.linalg.det(A)) ** (1.0 / A.shape[-1]))
    return scale * U


def _score_situations(boxes, y, frames, frame_indices):
    """Per-trajectory path length, start/end errors and per-box constraint errors."""
    _, b = split(frames)
    targets = b[:, list(frame_indices)]
    return {
        "path_length": path_length(y, per_trajectory=True),
        "start_end_error": end_point_error(targets, y, per_trajectory=True),
        "constraint_error_per_box": constraint_error(
            boxes, y, frames, per_box=True, per_trajectory=True
        ),
    }


def _fit_predict(estimator, X, frames, new_frames):
    model = clone(estimator).fit(X, frames)
    return model.predict(new_frames), model


def extrapolation_grid(
    X,
    frames,
    estimators,
    *,
    extent=10.0,
    n_points=21,
    center=(0.0, 0.0),
    frame_indices=(0, -1),
    n_box_points=10,
    n_jobs=None,
):
    """Table II: reproduce from start frames on a grid, the goal fixed (paper section V-B).

    Each estimator is fitted on all demonstrations and predicts, in one batched call, the
    trajectory of every grid situation: a start frame at a grid point with the demonstrations'
    mean orientation, and the goal frame of the first demonstration. Every trajectory gets its
    path length, end-point error (distance of its first / last point from the start / goal
    frame's origin, averaged) and constraint error (boxes of :func:`constraint_boxes` around the
    demonstrations' first / last ``n_box_points`` points; sum over the two boxes).

    Parameters
    ----------
    X : array-like of shape (n_demos, n_steps, d)
        Demonstrations in the paper's direction of time (see :func:`orient_like_paper`).
    frames : array-like of shape (n_demos, n_frames, d+1, d+1)
        Their frames.
    estimators : dict of str to estimator
        Unfitted estimators.
    extent : float, default=10.0
        Side of the square grid (the paper's 10 m).
    n_points : int, default=21
        Grid points per side.
    center : pair of float, default=(0.0, 0.0)
        Centre of the grid.
    frame_indices : pair of int, default=(0, -1)
        Start and goal frames.
    n_box_points : int, default=10
        Points per constraint box (the paper's 10).
    n_jobs : int, default=None
        Estimators fitted in parallel through joblib.

    Returns
    -------
    grid : dict
        ``"x"``, ``"y"`` (n_points,) grid coordinates; ``"frames"`` (n_points**2, n_frames,
        d+1, d+1) the situations, row-major with x fastest; ``"boxes"`` the
        :class:`~sklearn_tpgmr.metrics.ConstraintBoxes`; ``"methods"``: ``{name: {"trajectories":
        (n_points**2, n_steps, d), "path_length", "end_point_error", "constraint_error":
        (n_points, n_points) maps (rows y, columns x), "start_end_error": (n_points, n_points, 2),
        "constraint_error_per_box": (n_points, n_points, 2), and for each of the three maps
        ``<map>_mean`` and ``<map>_std`` (ddof=1)}}``.

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import extrapolation_grid
    >>> data = make_reaching(random_state=0)
    >>> grid = extrapolation_grid(data.X, data.frames, {"TP-GMR": TPGMR()}, n_points=5)
    >>> grid["methods"]["TP-GMR"]["end_point_error"].shape
    (5, 5)
    """
    X, frames = _check_inputs(X, frames, estimators)
    n_points = check_positive_int(n_points, "n_points", minimum=2)
    if not (np.isscalar(extent) and np.isfinite(extent) and extent > 0):
        raise ValueError(f"extent must be a positive float (metres); found {extent!r}.")
    if frames.shape[-1] != 3:
        raise ValueError(f"the grid needs planar frames (d = 2); found d = {frames.shape[-1] - 1}.")
    n_frames = frames.shape[1]
    start, goal = (k % n_frames for k in frame_indices)
    boxes = constraint_boxes(X, frames, n_points=n_box_points, frame_indices=(start, goal))
    x = center[0] + np.linspace(-extent / 2, extent / 2, n_points)
    y = center[1] + np.linspace(-extent / 2, extent / 2, n_points)
    gx, gy = np.meshgrid(x, y)
    A, _ = split(frames[:, start])
    grid_frames = np.repeat(frames[:1], gx.size, axis=0)
    grid_frames[:, start] = from_affine(_demo_like_orientation(A), np.stack([gx, gy], -1)).reshape(
        -1, 3, 3
    )
    fitted = Parallel(n_jobs=n_jobs)(
        delayed(_fit_predict)(est, X, frames, grid_frames) for est in estimators.values()
    )
    methods = {}
    for name, (traj, _) in zip(estimators, fitted, strict=True):
        scores = _score_situations(boxes, traj, grid_frames, (start, goal))
        row = {
            "trajectories": traj,
            "path_length": scores["path_length"].reshape(gx.shape),
            "start_end_error": scores["start_end_error"].reshape(gx.shape + (2,)),
            "constraint_error_per_box": scores["constraint_error_per_box"].reshape(gx.shape + (2,)),
        }
        row["end_point_error"] = row["start_end_error"].mean(axis=-1)
        row["constraint_error"] = row["constraint_error_per_box"].sum(axis=-1)
        for key in ("constraint_error", "end_point_error", "path_length"):
            row[f"{key}_mean"], row[f"{key}_std"] = _summary(row[key])
        methods[name] = row
    return {"x": x, "y": y, "frames": grid_frames, "boxes": boxes, "methods": methods}


#: The paper's Fig. 6: (a) goal rotated 120°, (b) goal rotated 240°, (c) goal rotated 90° and
#: start rotated 270°. ``name: (start angle, goal angle)`` in degrees.
GENERALISATION_TESTS = {
    "goal rotated 120°": (0.0, 120.0),
    "goal rotated 240°": (0.0, 240.0),
    "goal 90°, start 270°": (270.0, 90.0),
}


def generalisation_tests(
    X, frames, estimators, *, tests=None, frame_indices=(0, -1), n_box_points=10, n_jobs=None
):
    """Fig. 6: reproduce with the goal (and start) frame rotated about its own origin.

    The base situation is the demonstrations' mean start position with their mean orientation,
    and the goal frame of the first demonstration; each test rotates the start and goal frames
    by the given angles (counter-clockwise, about their origins). A method that keeps the local
    structure leaves and enters along the rotated frames: low constraint error.

    Parameters
    ----------
    X : array-like of shape (n_demos, n_steps, 2)
        Demonstrations in the paper's direction of time.
    frames : array-like of shape (n_demos, n_frames, 3, 3)
        Their frames.
    estimators : dict of str to estimator
        Unfitted estimators.
    tests : dict of str to (float, float), default=None
        Test name to (start angle, goal angle) in degrees; ``None`` gives the paper's three.
    frame_indices : pair of int, default=(0, -1)
        Start and goal frames.
    n_box_points : int, default=10
        Points per constraint box.
    n_jobs : int, default=None
        Estimators fitted in parallel through joblib.

    Returns
    -------
    result : dict
        ``"names"`` the test names; ``"frames"`` (n_tests, n_frames, 3, 3); ``"methods"``:
        ``{name: {"trajectories": (n_tests, n_steps, 2), "constraint_error": (n_tests,),
        "constraint_error_per_box": (n_tests, 2), "start_end_error": (n_tests, 2),
        "path_length": (n_tests,)}}``.

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import generalisation_tests
    >>> data = make_reaching(random_state=0)
    >>> result = generalisation_tests(data.X, data.frames, {"TP-GMR": TPGMR()})
    >>> result["names"]
    ['goal rotated 120°', 'goal rotated 240°', 'goal 90°, start 270°']
    >>> result["methods"]["TP-GMR"]["constraint_error"].shape
    (3,)
    """
    X, frames = _check_inputs(X, frames, estimators)
    tests = GENERALISATION_TESTS if tests is None else dict(tests)
    n_frames = frames.shape[1]
    start, goal = (k % n_frames for k in frame_indices)
    boxes = constraint_boxes(X, frames, n_points=n_box_points, frame_indices=(start, goal))
    A, b = split(frames[:, start])
    base = frames[0].copy()
    base[start] = from_affine(_demo_like_orientation(A), b.mean(axis=0))
    names = list(tests)
    situations = np.repeat(base[None], len(names), axis=0)
    for i, name in enumerate(names):
        for j, angle in zip((start, goal), tests[name], strict=True):
            rotation = planar_rotation(np.radians(angle))
            situations[i, j, :2, :2] = rotation @ base[j, :2, :2]
    fitted = Parallel(n_jobs=n_jobs)(
        delayed(_fit_predict)(est, X, frames, situations) for est in estimators.values()
    )
    methods = {}
    for name, (traj, _) in zip(estimators, fitted, strict=True):
        scores = _score_situations(boxes, traj, situations, (start, goal))
        scores["constraint_error"] = scores["constraint_error_per_box"].sum(axis=-1)
        methods[name] = {"trajectories": traj, **scores}
    return {"names": names, "frames": situations, "boxes": boxes, "methods": methods}


def alpha_vs_gamma(X, frames, estimator, *, gammas=(0.0, -0.25, -0.5, -1.0, -2.0, -5.0)):
    """Fig. 4: αTP-GMR's frame weights over the demonstrations' time for several γ.

    Fits ``estimator`` (an :class:`~sklearn_tpgmr.AlphaTPGMR`) once and recomputes its weights
    (eq. 7, with its relevance measure and smoothing) from its relevance covariances for every γ.

    Parameters
    ----------
    X : array-like of shape (n_demos, n_steps, d)
        Demonstrations.
    frames : array-like of shape (n_demos, n_frames, d+1, d+1)
        Their frames.
    estimator : AlphaTPGMR
        Unfitted; its own ``gamma`` is fitted too and reported as ``"fitted_gamma"``.
    gammas : sequence of float, default=(0, -0.25, -0.5, -1, -2, -5)
        The γ values to show (``γ < 0`` favours the frame where the demos vary least).

    Returns
    -------
    result : dict
        ``"gammas"`` (n_gammas,), ``"alpha"`` (n_gammas, n_frames, n_steps), ``"times"``
        (n_steps,), ``"fitted_gamma"`` float, ``"fitted_alpha"`` (n_frames, n_steps).

    Examples
    --------
    >>> from sklearn_tpgmr import AlphaTPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import alpha_vs_gamma
    >>> data = make_reaching(random_state=0)
    >>> result = alpha_vs_gamma(data.X, data.frames, AlphaTPGMR(), gammas=[0.0, -2.0])
    >>> result["alpha"].shape
    (2, 2, 200)
    >>> float(result["alpha"][0].min())          # γ = 0: equal weights
    0.5
    """
    X, frames = _check_inputs(X, frames, {"estimator": estimator})
    model = clone(estimator).fit(X, frames)
    for attr in ("relevance_covariances_", "frame_weights_", "gamma_"):
        if not hasattr(model, attr):
            raise TypeError(
                f"estimator must be an AlphaTPGMR-like model with a fitted {attr}; found "
                f"{type(estimator).__name__}."
            )
    gammas = np.asarray(gammas, dtype=float).ravel()
    log_m = log_relevance(model.relevance_covariances_, model.relevance)
    alpha = np.stack([frame_relevance_weights(log_m, g, model.smoothing_window) for g in gammas])
    return {
        "gammas": gammas,
        "alpha": alpha,
        "times": np.asarray(model.times_),
        "fitted_gamma": float(model.gamma_),
        "fitted_alpha": np.asarray(model.frame_weights_),
    }
