"""All reaching experiments in one call, and their results as JSON (used by the command line)."""

import json
import time
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np

from ..datasets import make_reaching
from . import _paper
from .reaching import (
    SETTINGS,
    alpha_vs_gamma,
    extrapolation_grid,
    generalisation_tests,
    leave_one_out,
    orient_like_paper,
    pocket_directions,
    reaching_estimators,
)

__all__ = ["reproduce_reaching", "results_to_json"]

# Table I leaves one demonstration out and αTP-GMR needs two to estimate frame relevance.
_MIN_DEMOS = 3


def check_reaching_data(data):
    """Refuse, before any work, data the reaching experiments cannot run on.

    The experiments need at least three demonstrations of a planar task (``d = 2``) with two
    frames, start and goal: the grid moves the start frame over a plane and the generalisation
    tests rotate it in that plane.
    """
    X, frames = np.asarray(data.X), np.asarray(data.frames)
    if X.ndim != 3 or frames.ndim != 4:
        raise ValueError(
            f"the reaching experiments need demonstrations (n_demos, n_steps, 2) and static "
            f"frames (n_demos, 2, 3, 3); found shapes {X.shape} and {frames.shape}."
        )
    if X.shape[0] < _MIN_DEMOS:
        raise ValueError(
            f"the reaching experiments need at least {_MIN_DEMOS} demonstrations (Table I leaves "
            f"one out, and αTP-GMR needs two to estimate frame relevance); found {X.shape[0]}."
        )
    if X.shape[2] != 2 or frames.shape[1:] != (2, 3, 3):
        raise ValueError(
            "the reaching experiments are planar with a start and a goal frame: they need "
            f"2-D demonstrations and 2 frames of shape (3, 3); found {X.shape[2]}-D "
            f"demonstrations and frames of shape {frames.shape[1:]}."
        )


def _steps(progress):
    """Step reporter: ``step(i, n, label)`` announces a step and returns its ``done()``."""

    def step(i, n, label):
        start = time.perf_counter()
        if progress is not None:
            progress(f"[{i}/{n}] {label} ...")

        def done(detail=""):
            if progress is not None:
                extra = f", {detail}" if detail else ""
                progress(f"[{i}/{n}] {label}: done in {time.perf_counter() - start:.1f} s{extra}")

        return done

    return step


def reproduce_reaching(
    data=None, *, quick=False, grid_setting="authors", n_jobs=None, progress=None, source=None
):
    """Run Table I, Table II, the generalisation tests and Fig. 4 on one reaching data set.

    Parameters
    ----------
    data : sklearn.utils.Bunch, default=None
        ``X``, ``frames`` and ``times`` (as from :func:`~sklearn_tpgmr.datasets.load_pbdlib`);
        ``None`` uses ``make_reaching(random_state=0)``.
    quick : bool, default=False
        A 21 × 21 grid and four γ values instead of 41 × 41 and six.
    grid_setting : {"authors", "pbdlib"}, default="authors"
        The hyper-parameters (see :data:`SETTINGS`) of the grid, the generalisation tests and
        Fig. 4; Table I is computed for both.
    n_jobs : int, default=None
        Parallel fits through joblib.
    progress : callable, default=None
        Called with a message at the start and end of every step (e.g. ``print``).
    source : str, default=None
        A description of the data for the report (default: inferred).

    Returns
    -------
    results : dict
        ``"data"`` (description, shapes, whether it was reversed for the grid), ``"settings"``,
        ``"table_i"`` (setting -> :func:`leave_one_out` output), ``"table_ii"``
        (:func:`extrapolation_grid` output), ``"generalisation"``, ``"alpha_vs_gamma"``,
        ``"demos"`` (the data in the paper's direction with their pocket directions),
        ``"loo_demos"`` (the data as given), ``"paper"`` and ``"differences"``.

    Raises
    ------
    ValueError
        Before any work, for data the experiments cannot run on: fewer than three
        demonstrations, or not planar (``d = 2``) with a start and a goal frame.

    Examples
    --------
    On three short generated demonstrations (the full-size run takes minutes):

    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import reproduce_reaching
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> results = reproduce_reaching(data, quick=True)
    >>> sorted(results["table_i"])
    ['authors', 'pbdlib']
    >>> results["table_ii"]["methods"]["αTP-GMR"]["end_point_error"].shape
    (21, 21)
    """
    if data is None:
        data = make_reaching(random_state=0)
        source = source or "make_reaching(random_state=0)"
        is_paper_data = False
    else:
        check_reaching_data(data)
        source = source or "user data"
        is_paper_data = True
    n_total = 5
    step = _steps(progress)

    table_i = {}
    for i, setting in enumerate(("pbdlib", "authors"), start=1):
        done = step(i, n_total, f"Table I, leave-one-out, {setting} settings")
        table_i[setting] = leave_one_out(
            data.X, data.frames, reaching_estimators(data.times, setting), n_jobs=n_jobs
        )
        done(
            ", ".join(
                f"{m} {r['mean_euclidean_error_mean']:.3f}" for m, r in table_i[setting].items()
            )
        )

    X, frames, reversed_ = orient_like_paper(data.X, data.frames)
    estimators = reaching_estimators(data.times, grid_setting)
    n_points = 21 if quick else 41
    done = step(3, n_total, f"Table II, extrapolation grid of {n_points} × {n_points} start frames")
    grid = extrapolation_grid(X, frames, estimators, n_points=n_points, n_jobs=n_jobs)
    done(", ".join(f"{m} {r['end_point_error_mean']:.3f} m" for m, r in grid["methods"].items()))

    done = step(4, n_total, "generalisation tests (rotated goal and start frames)")
    generalisation = generalisation_tests(X, frames, estimators, n_jobs=n_jobs)
    done()

    done = step(5, n_total, "frame weights α for several γ (Fig. 4)")
    gammas = (0.0, -0.5, -2.0, -10.0) if quick else (0.0, -0.25, -0.5, -1.0, -2.0, -10.0)
    alphas = alpha_vs_gamma(X, frames, estimators["αTP-GMR"], gammas=gammas)
    done(f"fitted γ = {alphas['fitted_gamma']:.3f}")

    differences = list(_paper.DIFFERENCES)
    if not is_paper_data:
        differences.insert(
            0,
            f"The data are {source}, not the paper's Data02: compare the methods' ordering and "
            "patterns with the paper, not the values (run with --data Data02.mat for those).",
        )
    return {
        "data": {
            "source": source,
            "n_demos": int(data.X.shape[0]),
            "n_steps": int(data.X.shape[1]),
            "n_frames": int(data.frames.shape[1]),
            "reversed_for_grid": bool(reversed_),
        },
        "settings": {"table_i": SETTINGS, "grid": grid_setting},
        "table_i": table_i,
        "table_ii": grid,
        "generalisation": generalisation,
        "alpha_vs_gamma": alphas,
        "demos": {"X": X, "frames": frames, "pocket_directions": pocket_directions(X, frames)},
        "loo_demos": {"X": np.asarray(data.X), "frames": np.asarray(data.frames)},
        "paper": {"table_i": _paper.TABLE_I, "table_ii": _paper.TABLE_II},
        "differences": differences,
    }


def _jsonable(value, drop):
    if isinstance(value, dict):
        return {str(k): _jsonable(v, drop) for k, v in value.items() if k not in drop}
    if is_dataclass(value):
        return _jsonable(asdict(value), drop)
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, drop) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def results_to_json(results, path, *, drop=("trajectories",)):
    """Write :func:`reproduce_reaching` results as JSON (arrays as nested lists).

    Parameters
    ----------
    results : dict
    path : str or path-like
    drop : tuple of str, default=("trajectories",)
        Keys left out wherever they occur (the grid's trajectories are large; the generalisation
        and leave-one-out trajectories are kept under other keys).

    Returns
    -------
    path : pathlib.Path

    Examples
    --------
    >>> import json
    >>> import tempfile
    >>> from pathlib import Path
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import reproduce_reaching, results_to_json
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> results = reproduce_reaching(data, quick=True)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = results_to_json(results, Path(tmp, "results.json"))
    ...     saved = json.loads(path.read_text())
    >>> sorted(saved) == sorted(results)
    True
    >>> "trajectories" in saved["table_ii"]["methods"]["TP-GMR"]  # dropped
    False
    >>> len(saved["generalisation"]["methods"]["TP-GMR"]["generated"])  # one per test
    3
    """
    gen = results["generalisation"]["methods"]
    payload = dict(results)
    payload["generalisation"] = dict(results["generalisation"])
    payload["generalisation"]["methods"] = {
        m: {**row, "generated": row["trajectories"]} for m, row in gen.items()
    }
    path = Path(path)
    path.write_text(json.dumps(_jsonable(payload, set(drop)), ensure_ascii=False, indent=1))
    return path
