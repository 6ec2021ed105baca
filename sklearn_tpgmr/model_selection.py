"""Model selection for trajectory models: a golden-section search over one hyper-parameter, and
trajectory scorers usable as ``scoring=`` anywhere in scikit-learn.

scikit-learn's built-in scorers (``"neg_mean_squared_error"``, ``"r2"``, ...) call
``predict(X_test)`` with the demonstrations, where the package's models expect frames; the
scorers here are callables ``scorer(estimator, X, frames)`` that reproduce the demonstrations from
their frames and compare. scikit-learn has no public registry of scorer names, so pass these
objects as ``scoring=`` to its searches and to :func:`~sklearn.model_selection.cross_val_score`;
:class:`GoldenSectionSearchCV` also takes their names (:func:`get_trajectory_scorer`).
"""

import numbers
import warnings

import numpy as np
from scipy.optimize import minimize_scalar
from sklearn.exceptions import FitFailedWarning, NotFittedError
from sklearn.metrics import check_scoring, get_scorer_names
from sklearn.metrics._scorer import _check_multimetric_scoring, _MultimetricScorer
from sklearn.model_selection._search import BaseSearchCV
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from . import metrics
from ._validation import N_JOBS
from .relevance import gamma_grid_points

__all__ = [
    "GoldenSectionSearchCV",
    "get_trajectory_scorer",
    "make_trajectory_scorer",
    "neg_trajectory_rmse_scorer",
    "neg_mean_euclidean_error_scorer",
    "neg_end_point_error_scorer",
]


class _TrajectoryScorer:
    """``scorer(estimator, X, frames)`` = sign · metric(X, estimator.predict(frames)).

    With ``features``, both are restricted to those state features first.
    """

    def __init__(self, metric, sign, kwargs, features=None):
        self.metric = metric
        self.sign = sign
        self.kwargs = kwargs
        self.features = features

    def __call__(self, estimator, X, frames):
        y_true, y_pred = np.asarray(X), estimator.predict(frames)
        if self.features is not None:
            y_true, y_pred = y_true[..., self.features], y_pred[..., self.features]
        return self.sign * float(self.metric(y_true, y_pred, **self.kwargs))

    def __repr__(self):
        name = getattr(self.metric, "__name__", repr(self.metric))
        sign = "" if self.sign > 0 else ", greater_is_better=False"
        features = "" if self.features is None else f", features={list(self.features)}"
        return f"make_trajectory_scorer({name}{sign}{features})"


def make_trajectory_scorer(metric, *, greater_is_better=False, features=None, **kwargs):
    """Make a scorer from a trajectory metric ``metric(y_true, y_pred, **kwargs)``.

    The scorer is a callable ``(estimator, X, frames)`` that reproduces ``X`` from ``frames`` with
    ``estimator.predict`` and scores the reproductions; errors are negated so that greater is
    better, as scikit-learn's model selection expects.

    Parameters
    ----------
    metric : callable
        ``metric(y_true, y_pred, **kwargs) -> float`` over arrays ``(n, n_steps, d)``.
    greater_is_better : bool, default=False
        Whether the metric is a score (True) or an error (False, negated).
    features : array-like of int, default=None
        The state features the metric compares (``None``: every feature). On Sawyer states
        ``[x, y, z, rx, ry, rz, hand]``, pass the adapter's ``score_features()`` (positions and
        hand) so that a distance never adds radians to metres.
    **kwargs
        Passed to ``metric``.

    Returns
    -------
    scorer : callable

    Examples
    --------
    >>> from sklearn.model_selection import LeaveOneOut, cross_val_score
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.metrics import mean_euclidean_error
    >>> from sklearn_tpgmr.model_selection import make_trajectory_scorer
    >>> data = make_reaching(random_state=0)
    >>> scorer = make_trajectory_scorer(mean_euclidean_error)
    >>> scores = cross_val_score(TPGMR(), data.X, data.frames, cv=LeaveOneOut(), scoring=scorer)
    >>> scores.shape, bool((scores <= 0).all())
    ((4,), True)
    """
    if not callable(metric):
        raise TypeError(f"metric must be callable; found {type(metric).__name__}.")
    if features is not None:
        features = np.asarray(features)
        if features.ndim != 1 or features.size == 0 or features.dtype.kind not in "iu":
            raise ValueError(
                f"features must be a non-empty 1-D sequence of feature indices; found {features!r}."
            )
        features = features.tolist()  # plain ints: the scorer pickles and persists as it is
    return _TrajectoryScorer(metric, 1.0 if greater_is_better else -1.0, kwargs, features)


#: Negative trajectory RMSE over every feature (the default ``score`` of the package's
#: regressors); for Sawyer states prefer ``make_trajectory_scorer(trajectory_rmse,
#: features=adapter.score_features())``, which leaves out the rotation vectors.
neg_trajectory_rmse_scorer = make_trajectory_scorer(metrics.trajectory_rmse)
#: Negative mean Euclidean error (the paper's Table I figure).
neg_mean_euclidean_error_scorer = make_trajectory_scorer(metrics.mean_euclidean_error)


#: Negative end-point error: mean distance of the reproductions' first and last points from
#: the demonstrations' (the paper's "task error").
neg_end_point_error_scorer = make_trajectory_scorer(metrics.end_point_error)


class _EstimatorScore:
    """``scorer(estimator, X, frames)`` = ``estimator.score(X, frames)``: ``scoring=None``.

    scikit-learn's own pass-through scorer would do, but a fitted search keeps its scorer, and
    the package's model files trust only its own types (see :mod:`~sklearn_tpgmr.persistence`).
    """

    def __call__(self, estimator, X, frames):
        return estimator.score(X, frames)

    def __repr__(self):
        return "estimator.score"


#: The package's scorers by name, for ``scoring=`` of :class:`GoldenSectionSearchCV`.
_SCORERS = {
    "neg_trajectory_rmse": neg_trajectory_rmse_scorer,
    "neg_mean_euclidean_error": neg_mean_euclidean_error_scorer,
    "neg_end_point_error": neg_end_point_error_scorer,
}


def get_trajectory_scorer(name):
    """The package's trajectory scorer called ``name``.

    scikit-learn keeps no public registry of scorer names, so its searches take the scorer
    objects themselves (``scoring=neg_trajectory_rmse_scorer``); :class:`GoldenSectionSearchCV`
    also accepts these names, alone or in a list or dict of metrics.

    Parameters
    ----------
    name : {"neg_trajectory_rmse", "neg_mean_euclidean_error", "neg_end_point_error"}
        The scorer's name: its module-level object without ``_scorer``.

    Returns
    -------
    scorer : callable
        ``scorer(estimator, X, frames)``.

    Examples
    --------
    >>> from sklearn_tpgmr.model_selection import get_trajectory_scorer, neg_end_point_error_scorer
    >>> get_trajectory_scorer("neg_end_point_error") is neg_end_point_error_scorer
    True
    """
    if name not in _SCORERS:
        raise ValueError(
            f"no trajectory scorer called {name!r}; the package's scorers are {sorted(_SCORERS)}."
        )
    return _SCORERS[name]


def _resolve_scoring(scoring):
    """``scoring`` with the package's scorer names replaced by the scorers."""
    if isinstance(scoring, str):
        return _SCORERS.get(scoring, scoring)
    if isinstance(scoring, (list, tuple, set)) and any(s in _SCORERS for s in scoring):
        return {s: _SCORERS[s] if s in _SCORERS else check_scoring(None, s) for s in scoring}
    if isinstance(scoring, dict):
        return {k: _SCORERS.get(v, v) if isinstance(v, str) else v for k, v in scoring.items()}
    return scoring


def _is_integer_parameter(estimator, name):
    """Whether ``name`` (possibly nested, ``step__param``) takes integers only.

    Read from the owning estimator's ``_parameter_constraints`` when it has them, else from the
    type of the parameter's current value.
    """
    params = estimator.get_params(deep=True)
    owner_name, _, leaf = name.rpartition("__")
    owner = params[owner_name] if owner_name else estimator
    constraints = getattr(owner, "_parameter_constraints", {}).get(leaf)
    if constraints:
        types = {c.type if isinstance(c, Interval) else c for c in constraints}
        return numbers.Integral in types and not types & {numbers.Real, float}
    value = params[name]
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


# BaseSearchCV.fit calls _check_input_parameters after validating the parameters from
# scikit-learn 1.7 on; GoldenSectionSearchCV.fit calls it itself on older versions.
_SEARCH_CHECKS_INPUT = hasattr(BaseSearchCV, "_check_input_parameters")


class GoldenSectionSearchCV(BaseSearchCV):
    """Bounded golden-section search of one continuous hyper-parameter by cross-validation.

    Maximises the mean cross-validated score over ``bounds`` with Brent's bounded method
    (:func:`scipy.optimize.minimize_scalar` with ``method="bounded"``, the algorithm of MATLAB's
    ``fminbnd``). Built on scikit-learn's :class:`~sklearn.model_selection.GridSearchCV`
    machinery, whose ``_run_search`` here proposes the values one after the other: ``groups``,
    multi-metric ``scoring`` with ``refit``, ``error_score``, ``return_train_score`` and
    ``cv_results_`` work as there, and each value's folds run through joblib (``n_jobs``).

    Where the score is not unimodal in the parameter the plain search finds a local optimum,
    possibly on a bound. ``grid > 0`` first evaluates a coarse grid, the one of
    ``AlphaTPGMR(gamma="auto")`` (:func:`~sklearn_tpgmr.relevance.gamma_grid_points`: both
    bounds, 0 if inside, and log-spaced magnitudes from 1e-3 or the inner bound to each outer
    bound), all its values at once, then refines with the bounded search between the best grid
    value's neighbours; the best value evaluated is never worse than the best grid value.

    The search is over real numbers. For a parameter that takes integers only (read from the
    estimator's parameter constraints, e.g. ``n_components``), the proposals are rounded to the
    nearest integer in ``bounds`` and each integer is evaluated once.

    Parameters
    ----------
    estimator : estimator object
        Cloned for every evaluation.
    param_name : str
        Name of the parameter to search (nested names like ``"regressor__gamma"`` work).
    bounds : tuple of float
        ``(low, high)`` search interval.
    scoring : str, callable, list, tuple, dict or None, default=None
        As in :class:`~sklearn.model_selection.GridSearchCV`; ``None`` uses the estimator's
        ``score``. Besides scikit-learn's names, the package's scorer names
        (``"neg_trajectory_rmse"``, ``"neg_mean_euclidean_error"``, ``"neg_end_point_error"``,
        see :func:`get_trajectory_scorer`) are accepted. With several metrics, the search
        maximises the one ``refit`` names.
    cv : int, cross-validation generator or iterable, default=None
        As in scikit-learn (``None``: 5-fold); :class:`~sklearn.model_selection.LeaveOneOut` gives
        the paper's protocol, :class:`~sklearn.model_selection.LeaveOneGroupOut` with
        ``fit(X, frames, groups=...)`` leaves out one teacher or session at a time.
    xatol : float, default=1e-2
        Absolute tolerance on the parameter.
    max_iter : int, default=50
        Most evaluations of the golden-section search (after the grid, if any).
    grid : int, default=0
        Number of values of a coarse grid evaluated before the refinement (at least 3); 0 is
        the plain bounded search.
    n_jobs : int, default=None
        Folds (and grid values) run in parallel through joblib.
    refit : bool, str or callable, default=True
        Refit the best value on the whole data; with several metrics, the metric to search on
        and to refit with.
    verbose : int, default=0
        When positive, print every evaluated value and its mean score, with scikit-learn's
        message for each batch of fits (and, above 1, for each fit).
    pre_dispatch : int or str, default="2*n_jobs"
        As in :class:`~sklearn.model_selection.GridSearchCV`.
    error_score : "raise" or float, default="raise"
        Score of a fold whose fit or scoring fails; ``"raise"`` (the default here, because a
        sequential search is rarely meant to go on past a failure) raises the error. A value
        whose mean score is not finite counts as the worst for the search; one whose every fold
        fails is left out of ``cv_results_`` (scikit-learn records no such call), with a
        :class:`~sklearn.exceptions.FitFailedWarning`.
    return_train_score : bool, default=False
        Also score the training folds.

    Attributes
    ----------
    best_params_ : dict
        ``{param_name: best value}``.
    best_score_ : float
        Mean cross-validated score of the best value.
    best_index_ : int
        Row of ``cv_results_`` with the best value.
    best_estimator_ : estimator
        Refitted on the whole data (when ``refit`` is set).
    cv_results_ : dict of ndarray
        One row per evaluated value, in order, in scikit-learn's format: ``param_<name>``,
        ``params``, ``mean_test_<metric>``, ``std_test_<metric>``, ``split<k>_test_<metric>``,
        ``rank_test_<metric>`` (``<metric>`` is ``score`` for a single metric), the fit and
        score times and, with ``return_train_score``, the training scores.
    n_splits_ : int
        Number of cross-validation splits.
    n_evaluations_ : int
        Number of values evaluated.
    refit_time_ : float
        Seconds spent refitting the best value.
    scorer_ : callable or dict
        The scorer(s) used.
    multimetric_ : bool
        Whether several metrics were scored.

    See Also
    --------
    sklearn.model_selection.GridSearchCV : exhaustive search over given values.

    Examples
    --------
    >>> from sklearn.model_selection import LeaveOneOut
    >>> from sklearn_tpgmr import AlphaTPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.model_selection import GoldenSectionSearchCV
    >>> data = make_reaching(random_state=0)
    >>> search = GoldenSectionSearchCV(AlphaTPGMR(), "gamma", (-10.0, 0.0), cv=LeaveOneOut(),
    ...                                max_iter=8)
    >>> search.fit(data.X, data.frames).best_params_["gamma"] <= 0.0
    True
    >>> search.predict(data.frames).shape
    (4, 200, 2)
    """

    _parameter_constraints: dict = {
        **BaseSearchCV._parameter_constraints,
        "scoring": [
            StrOptions(set(get_scorer_names()) | set(_SCORERS)),
            callable,
            list,
            tuple,
            dict,
            None,
        ],
        "param_name": [str],
        "bounds": [tuple, list],
        "xatol": [Interval(numbers.Real, 0.0, None, closed="neither")],
        "max_iter": [Interval(numbers.Integral, 1, None, closed="left")],
        "grid": [Interval(numbers.Integral, 0, None, closed="left")],
        "n_jobs": N_JOBS,  # BaseSearchCV accepts 0, which joblib refuses only later
    }

    def __init__(
        self,
        estimator,
        param_name,
        bounds,
        *,
        scoring=None,
        cv=None,
        xatol=1e-2,
        max_iter=50,
        grid=0,
        n_jobs=None,
        refit=True,
        verbose=0,
        pre_dispatch="2*n_jobs",
        error_score="raise",
        return_train_score=False,
    ):
        super().__init__(
            estimator,
            scoring=scoring,
            n_jobs=n_jobs,
            refit=refit,
            cv=cv,
            verbose=verbose,
            pre_dispatch=pre_dispatch,
            error_score=error_score,
            return_train_score=return_train_score,
        )
        self.param_name = param_name
        self.bounds = bounds
        self.xatol = xatol
        self.max_iter = max_iter
        self.grid = grid

    def fit(self, X, y=None, **params):
        """Search the parameter, then refit the best value on all the data.

        Parameters
        ----------
        X : array-like
            Demonstrations ``(n_demos, n_steps, n_features)`` (or whatever the estimator takes).
        y : array-like, default=None
            The frames ``(n_demos, n_frames, d+1, d+1)`` for the package's regressors, split
            with the demonstrations.
        **params
            ``groups`` goes to the splitter (e.g. ``LeaveOneGroupOut``); the rest to the
            estimator's ``fit``.

        Returns
        -------
        self : GoldenSectionSearchCV
        """
        if not _SEARCH_CHECKS_INPUT:  # scikit-learn 1.6: BaseSearchCV.fit has no such hook
            self._validate_params()
            self._check_input_parameters(X, y, params)
        return super().fit(X, y, **params)

    def _check_input_parameters(self, X, y, split_params):
        # Called by BaseSearchCV.fit after the parameters are validated, before any fit.
        bounds = np.asarray(self.bounds, dtype=float)
        if bounds.shape != (2,) or not np.all(np.isfinite(bounds)) or not bounds[0] < bounds[1]:
            raise ValueError(
                f"bounds must be two finite floats (low, high) with low < high; found "
                f"{self.bounds!r}."
            )
        params = self.estimator.get_params(deep=True)
        if self.param_name not in params:
            raise ValueError(
                f"param_name {self.param_name!r} is not a parameter of "
                f"{type(self.estimator).__name__}; its parameters are {sorted(params)}."
            )
        if y is None and self.estimator.__sklearn_tags__().target_tags.required:
            raise ValueError(
                f"{type(self.estimator).__name__} needs y (the frames, passed as fit(X, frames)); "
                "found None."
            )
        if 0 < self.grid < 3:
            raise ValueError(f"grid must be 0 (no grid) or at least 3 points; found {self.grid}.")
        low, high = float(bounds[0]), float(bounds[1])
        self._integer = _is_integer_parameter(self.estimator, self.param_name)
        if self._integer and np.ceil(low) > np.floor(high):
            raise ValueError(
                f"{self.param_name} takes integers, and bounds {self.bounds!r} hold none."
            )
        self._bounds = (low, high)

    def _get_scorers(self):
        scoring = _resolve_scoring(self.scoring)
        if scoring is None:
            return _EstimatorScore(), "score"
        if callable(scoring) or isinstance(scoring, str):
            return check_scoring(self.estimator, scoring), "score"
        scorers = _check_multimetric_scoring(self.estimator, scoring)
        self._check_refit_for_multimetric(scorers)
        return _MultimetricScorer(
            scorers=scorers, raise_exc=self.error_score == "raise"
        ), self.refit

    def _run_search(self, evaluate_candidates):
        low, high = self._bounds
        scores = {}  # value -> mean score, in the order evaluated
        # A failed value counts as worse than any other (squares of it stay finite in Brent's
        # parabolic steps).
        worst = np.sqrt(np.finfo(float).max)

        integers = (np.ceil(low), np.floor(high))  # the bounds' integers, for rounding

        def value_of(x):
            if not self._integer:
                return float(x)
            return int(np.clip(np.round(x), *integers))

        def evaluate(values):
            new = list(dict.fromkeys(v for v in values if v not in scores))
            if new:
                try:
                    results = evaluate_candidates([{self.param_name: v} for v in new])
                except ValueError as exc:
                    # scikit-learn refuses to record a call whose every fit failed.
                    if self.error_score == "raise" or "fits failed" not in str(exc):
                        raise
                    warnings.warn(
                        f"every fit failed for {self.param_name} in {new}: left out of "
                        f"cv_results_, counted as the worst.{str(exc)[:2000]}",
                        FitFailedWarning,
                        stacklevel=2,
                    )
                    scores.update(dict.fromkeys(new, np.nan))
                    return [scores[v] for v in values]
                key = "mean_test_score" if "mean_test_score" in results else None
                if key is None:
                    if not isinstance(self.refit, str):
                        raise ValueError(
                            "GoldenSectionSearchCV maximises one score: with several metrics, "
                            "refit must name the metric to search on; found "
                            f"refit={self.refit!r}."
                        )
                    key = f"mean_test_{self.refit}"
                for v, s in zip(new, results[key][-len(new) :], strict=True):
                    scores[v] = float(s)
                    if self.verbose:
                        print(f"{self.param_name}={v:.6g}: mean score {s:.6g}")
            return [scores[v] for v in values]

        def negative_mean_score(x):
            (score,) = evaluate([value_of(x)])
            return -score if np.isfinite(score) else worst

        xatol = max(self.xatol, 0.5) if self._integer else self.xatol
        if self.grid:
            points = gamma_grid_points((low, high), self.grid)
            values = list(dict.fromkeys(value_of(x) for x in points))
            grid_scores = np.nan_to_num(evaluate(values), nan=-np.inf)
            best = int(np.argmax(grid_scores))
            # The bracket around the best grid value (the grid's points, not the rounded ones).
            i = int(np.searchsorted(points, values[best]))
            low, high = points[max(i - 1, 0)], points[min(i + 1, len(points) - 1)]
        if high > low:
            minimize_scalar(
                negative_mean_score,
                bounds=(low, high),
                method="bounded",
                options={"xatol": xatol, "maxiter": self.max_iter},
            )
        self.n_evaluations_ = len(scores)

    def _check_refitted(self, method):
        check_is_fitted(self)
        if not self.refit:
            raise AttributeError(f"{method} is only available with refit=True.")

    def predict(self, frames, **kwargs):
        """``best_estimator_.predict`` (with its keyword arguments).

        Parameters
        ----------
        frames : array-like
            The query frames (or whatever the estimator's ``predict`` takes).
        **kwargs
            Passed on, e.g. ``return_cov=True``.

        Returns
        -------
        y : ndarray or tuple
            What ``best_estimator_.predict`` returns.
        """
        self._check_refitted("predict")
        return self.best_estimator_.predict(frames, **kwargs)

    @property
    def n_features_in_(self):
        """Features of the demonstrations the best estimator was fitted on."""
        try:
            check_is_fitted(self)
        except NotFittedError as exc:
            raise AttributeError(
                f"{type(self).__name__} has no n_features_in_ before fit."
            ) from exc
        return self.best_estimator_.n_features_in_

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        sub = self.estimator.__sklearn_tags__()
        tags.input_tags = sub.input_tags
        tags.target_tags = sub.target_tags
        return tags
