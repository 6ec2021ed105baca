"""The paper's real-world study (section V-C): horticultural sorting with a Sawyer arm.

For every participant's three demonstrations, fit TP-GMR and αTP-GMR, generate a trajectory for
each of the 100 plants of the tray, and measure the position error at the critical points
(start, grab, place) against where the demonstrations put them relative to their frames (home,
plant, bucket). The paired errors are tested with Anderson–Darling (normality of the differences)
and the Wilcoxon signed-rank test, as in the paper.
"""

import time

import numpy as np
from joblib import Parallel, delayed, parallel_config
from scipy import stats
from sklearn.base import clone
from sklearn.utils import Bunch

from .._compat import anderson_normal
from ..adapters import SawyerTrajectoryAdapter
from ..datasets import make_horticulture
from ..regression import TPGMR, AlphaTPGMR

__all__ = ["horticulture_models", "run_horticulture", "horticulture_text", "PAPER_MEDIANS"]

#: The paper's medians of the grab error (its text swaps the two; see the departures page).
PAPER_MEDIANS = {"TP-GMR": 5.0541, "αTP-GMR": 3.4763}
POINTS = ("start", "grab", "place")


def horticulture_models(n_components=5):
    """The two methods compared, with the settings used for the study.

    Per-frame fusion (``fusion="gmr"``, the authors' order) keeps the reproductions smooth with
    three frames in an 8-D state and three demonstrations; αTP-GMR smooths its weights over 31 of
    the 100 steps so that the hand-over between frames is gradual.

    Parameters
    ----------
    n_components : int, default=5
        Mixture components of both models.

    Returns
    -------
    models : dict of str to estimator
        Unfitted ``"TP-GMR"`` (:class:`~sklearn_tpgmr.TPGMR`) and ``"αTP-GMR"``
        (:class:`~sklearn_tpgmr.AlphaTPGMR`), as :func:`run_horticulture` takes them.

    Examples
    --------
    >>> from sklearn_tpgmr.experiments.horticulture import horticulture_models
    >>> models = horticulture_models(n_components=4)
    >>> sorted(models)
    ['TP-GMR', 'αTP-GMR']
    >>> [(m.n_components, m.fusion) for m in models.values()]
    [(4, 'gmr'), (4, 'gmr')]
    >>> models["αTP-GMR"].smoothing_window, models["αTP-GMR"].gamma_grid
    (31, 0)
    """
    return {
        "TP-GMR": TPGMR(n_components=n_components, fusion="gmr"),
        # The paper's bounded γ search (fminbnd), as the study used: its figures stay reproduced.
        # The package default (gamma_grid=25) gives a median grab error of 2.65 cm against 1.66
        # here on the simulated study: the global minimum of the training cost is not the
        # γ that generalises best on this data (see the tuning page).
        "αTP-GMR": AlphaTPGMR(
            n_components=n_components, fusion="gmr", smoothing_window=31, gamma_grid=0
        ),
    }


def _participant(recordings, targets, study, models, adapter):
    """Critical-point errors ``{method: (n_plants, 3)}`` for one participant (NaN: not found)."""
    adapter = clone(adapter)
    X = adapter.fit_transform(recordings)
    scale = adapter.position_scale
    frames = adapter.frames_for(targets, study.bucket, study.home)
    tray_frames = adapter.frames_for(study.tray, study.bucket, study.home)
    # Where each critical point lies relative to its own frame, averaged over the demos.
    origins = (
        np.stack(
            [
                np.broadcast_to(study.home, targets.shape),
                targets,
                np.broadcast_to(study.bucket, targets.shape),
            ],
            axis=1,
        )
        * scale
    )  # (n_demos, 3 points, 3)
    demo_points = adapter.critical_points(X).position
    offsets = np.nanmean(demo_points - origins, axis=0)
    tray_origins = (
        np.stack(
            [
                np.broadcast_to(study.home, study.tray.shape),
                study.tray,
                np.broadcast_to(study.bucket, study.tray.shape),
            ],
            axis=1,
        )
        * scale
    )
    reference = tray_origins + offsets
    errors = {}
    # Participants are the parallel tasks: the plants are reproduced here, not re-split into tasks
    # (under Dask, whose backend sizes every call by the cluster, a model's own n_jobs would send
    # every chunk of plants back to the cluster as a task).
    with parallel_config(backend="sequential"):
        for name, model in models.items():
            fitted = clone(model).fit(X, frames)
            points = adapter.critical_points(fitted.predict(tray_frames)).position
            errors[name] = np.linalg.norm(points - reference, axis=-1)  # NaN where not found
    return errors


def run_horticulture(
    study=None,
    *,
    models=None,
    n_steps=100,
    position_scale=100.0,
    n_jobs=None,
    random_state=0,
    progress=None,
):
    """Run the horticultural sorting experiment.

    Parameters
    ----------
    study : sklearn.utils.Bunch, default=None
        A study as :func:`~sklearn_tpgmr.datasets.make_horticulture` or
        :func:`~sklearn_tpgmr.datasets.load_horticulture` return it; ``None`` simulates the
        paper's 36 participants × 3 demonstrations with ``random_state``.
    models : dict of str to estimator, default=None
        Must hold two methods; ``None`` uses :func:`horticulture_models`.
    n_steps : int, default=100
        Steps each recording is resampled to.
    position_scale : float, default=100.0
        Positions in centimetres, so that the models' absolute regularisers are small against
        the data's spread; errors are reported in these units.
    n_jobs : int, default=None
        Participants run in parallel through joblib.
    random_state : int, default=0
        Seed of the simulated study when ``study`` is None.
    progress : callable, default=None
        Called with a message before the long step.

    Returns
    -------
    results : dict
        ``errors`` {method: ndarray (n_participants, n_plants, 3)} (start, grab, place; NaN
        where a trajectory never closes or opens the hand), ``median`` {method: {point:
        float}}, ``missing`` {method: {point: int}}, ``anderson`` and ``wilcoxon`` (dicts of
        floats, on the paired grab errors), ``units``.

    Examples
    --------
    >>> from sklearn_tpgmr.datasets import make_horticulture
    >>> from sklearn_tpgmr.experiments.horticulture import run_horticulture
    >>> study = make_horticulture(n_participants=2, random_state=0)
    >>> results = run_horticulture(study, n_steps=50)
    >>> results["errors"]["TP-GMR"].shape
    (2, 100, 3)
    """
    study = make_horticulture(random_state=random_state) if study is None else study
    models = horticulture_models() if models is None else models
    if len(models) != 2:
        raise ValueError(f"models must hold two methods to compare; found {len(models)}.")
    adapter = SawyerTrajectoryAdapter(n_steps=n_steps, position_scale=position_scale)
    n = len(study.recordings)
    if progress is not None:
        progress(f"fitting {', '.join(models)} for {n} participants × {len(study.tray)} plants")
    # Each task gets its participant's recordings and only the tray, bucket and home, not the
    # whole study: tasks are pickled to workers (processes, Dask) one by one.
    scene = Bunch(tray=study.tray, bucket=study.bucket, home=study.home)
    try:  # streamed, so that progress reports each participant as it completes
        parallel = Parallel(n_jobs=n_jobs, return_as="generator")
    except ValueError:  # a backend that cannot stream (joblib 1.3's Dask): all at the end
        parallel = Parallel(n_jobs=n_jobs)
    tasks = parallel(
        delayed(_participant)(
            study.recordings[p], np.asarray(study.targets[p]), scene, models, adapter
        )
        for p in range(n)
    )
    per_participant, start = [], time.perf_counter()
    for p, result in enumerate(tasks, start=1):  # in order, as each participant completes
        per_participant.append(result)
        if progress is not None:
            progress(f"[{p}/{n}] participant {p - 1}: done, {time.perf_counter() - start:.1f} s")
    errors = {name: np.stack([e[name] for e in per_participant]) for name in models}
    first, second = models
    a, b = errors[first][..., 1].ravel(), errors[second][..., 1].ravel()
    both = np.isfinite(a) & np.isfinite(b)
    diff = a[both] - b[both]
    ad_statistic, ad_pvalue = anderson_normal(diff)
    wilcoxon = stats.wilcoxon(a[both], b[both], method="approx")
    return {
        "errors": errors,
        "median": {
            m: {p: float(np.nanmedian(e[..., i])) for i, p in enumerate(POINTS)}
            for m, e in errors.items()
        },
        "missing": {
            m: {p: int(np.count_nonzero(np.isnan(e[..., i]))) for i, p in enumerate(POINTS)}
            for m, e in errors.items()
        },
        "anderson": {
            "statistic": ad_statistic,
            "pvalue": ad_pvalue,
        },
        "wilcoxon": {
            "statistic": float(wilcoxon.statistic),
            # Signed like MATLAB's signrank: positive when the first method's errors are larger.
            "z": float(abs(wilcoxon.zstatistic) * np.sign(np.median(diff))),
            "pvalue": float(wilcoxon.pvalue),
            "n_pairs": int(both.sum()),
        },
        "methods": list(models),
        "n_participants": n,
        "n_plants": len(study.tray),
        "units": "cm" if position_scale == 100.0 else f"metres × {position_scale:g}",
    }


def horticulture_text(results):
    """Plain-text table of the study beside the paper's medians.

    Parameters
    ----------
    results : dict
        Output of :func:`run_horticulture`.

    Returns
    -------
    text : str
        A title, the median errors at the start, grab and place points per method, the paper's
        medians, the count of critical points not found and the two tests.

    Examples
    --------
    >>> from sklearn_tpgmr.datasets import make_horticulture
    >>> from sklearn_tpgmr.experiments.horticulture import horticulture_text, run_horticulture
    >>> study = make_horticulture(n_participants=1, random_state=0)
    >>> lines = horticulture_text(run_horticulture(study, n_steps=50)).splitlines()
    >>> lines[1].split()
    ['TP-GMR', 'αTP-GMR']
    >>> [line.split()[:2] for line in lines[2:5]]
    [['median', 'start'], ['median', 'grab'], ['median', 'place']]
    >>> print(lines[5])
    paper's medians of the grab error: TP-GMR 5.0541, αTP-GMR 3.4763
    """
    first, second = results["methods"]
    units = results["units"]
    lines = [
        f"Horticultural sorting ({results['n_participants']} participants × 3 demonstrations, "
        f"{results['n_plants']} plants each); position error at the critical points ({units})",
        f"{'':14s}" + "".join(f"{m:>12s}" for m in results["methods"]),
    ]
    for point in POINTS:
        row = f"{'median ' + point:14s}"
        row += "".join(f"{results['median'][m][point]:12.3f}" for m in results["methods"])
        lines.append(row)
    lines.append(
        "paper's medians of the grab error: "
        + ", ".join(f"{m} {v:.4f}" for m, v in PAPER_MEDIANS.items())
    )
    missing = {m: sum(v.values()) for m, v in results["missing"].items()}
    lines.append(f"critical points not found (hand never closes/opens): {missing}")
    ad, w = results["anderson"], results["wilcoxon"]
    # scipy interpolates Anderson-Darling p-values within a table that ends at 0.01.
    ad_p = "p ≤ 0.01" if ad["pvalue"] <= 0.01 else f"p = {ad['pvalue']:.3g}"
    w_p = "p < 1e-300" if w["pvalue"] == 0.0 else f"p = {w['pvalue']:.3g}"
    verdict = "rejected" if ad["pvalue"] < 0.05 else "not rejected"
    lines.append(
        f"Anderson–Darling on the paired grab differences: A² = {ad['statistic']:.3f}, {ad_p} "
        f"(normality {verdict} at 5 %; the paper also found the residuals non-normal)"
    )
    lines.append(
        f"Wilcoxon signed-rank, {first} vs {second} grab errors: Z = {w['z']:.4f}, {w_p} over "
        f"{w['n_pairs']} pairs (paper: Z = 8.6621, p < 1e-17)"
    )
    return "\n".join(lines)
