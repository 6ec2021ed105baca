"""Model selection for trajectory models: a golden-section search over one hyper-parameter, and
trajectory scorers usable as ``scoring=`` anywhere in scikit-learn.

scikit-learn's built-in scorers reject 3-D targets; the scorers here are callables
``scorer(estimator, X, frames)`` that reproduce the demonstrations from their frames and compare.
"""

import numbers
import time

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.stats import rankdata
from sklearn.base import BaseEstimator, MetaEstimatorMixin, _fit_context, clone
from sklearn.model_selection import check_cv, cross_val_score
from sklearn.utils._param_validation import HasMethods, Interval
from sklearn.utils.validation import check_is_fitted

from . import metrics

__all__ = [
    "GoldenSectionSearchCV",
    "make_trajectory_scorer",
    "neg_trajectory_rmse_scorer",
    "neg_mean_euclidean_error_scorer",
    "neg_end_point_error_scorer",
]


class _TrajectoryScorer:
    """``scorer(estimator, X, frames)`` = sign · metric(X, estimator.predict(frames))."""

    def __init__(self, metric, sign, kwargs):
        self.metric = metric
        self.sign = sign
        self.kwargs = kwargs

    def __call__(self, estimator, X, frames):
        return self.sign * float(
            self.metric(np.asarray(X), estimator.predict(frames), **self.kwargs)
        )

    def __repr__(self):
        name = getattr(self.metric, "__name__", repr(self.metric))
        sign = "" if self.sign > 0 else ", greater_is_better=False"
        return f"make_trajectory_scorer({name}{sign})"


def make_trajectory_scorer(metric, *, greater_is_better=False, **kwargs):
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
    return _TrajectoryScorer(metric, 1.0 if greater_is_better else -1.0, kwargs)


#: Negative trajectory RMSE (the default ``score`` of the package's regressors).
neg_trajectory_rmse_scorer = make_trajectory_scorer(metrics.trajectory_rmse)
#: Negative mean Euclidean error (the paper's Table I figure).
neg_mean_euclidean_error_scorer = make_trajectory_scorer(metrics.mean_euclidean_error)


#: Negative end-point error: mean distance of the reproductions' first and last points from
#: the demonstrations' (the paper's "task error").
neg_end_point_error_scorer = make_trajectory_scorer(metrics.end_point_error)


class GoldenSectionSearchCV(MetaEstimatorMixin, BaseEstimator):
    """Bounded golden-section search of one continuous hyper-parameter by cross-validation.

    Maximises the mean cross-validated score over ``bounds`` with Brent's bounded method
    (:func:`scipy.optimize.minimize_scalar` with ``method="bounded"``, the algorithm of MATLAB's
    ``fminbnd``). Each evaluation runs the folds through joblib (``n_jobs``). Where the score is
    not unimodal in the parameter the search finds a local optimum, possibly on a bound; a
    :class:`~sklearn.model_selection.GridSearchCV` over the same interval is the global (and
    costlier) alternative.

    Parameters
    ----------
    estimator : estimator object
        Cloned for every evaluation.
    param_name : str
        Name of the parameter to search (nested names like ``"regressor__gamma"`` work).
    bounds : tuple of float
        ``(low, high)`` search interval.
    scoring : callable, default=None
        ``scorer(estimator, X, y)``; ``None`` uses the estimator's ``score``.
    cv : int, cross-validation generator or iterable, default=None
        As in scikit-learn (``None``: 5-fold); :class:`~sklearn.model_selection.LeaveOneOut` gives
        the paper's protocol.
    xatol : float, default=1e-2
        Absolute tolerance on the parameter.
    max_iter : int, default=50
        Most score evaluations.
    n_jobs : int, default=None
        Folds run in parallel through joblib.
    refit : bool, default=True
        Refit the best value on the whole data.
    verbose : int, default=0
        Print every evaluation when positive.

    Attributes
    ----------
    best_params_ : dict
        ``{param_name: best value}``.
    best_score_ : float
        Mean cross-validated score of the best value.
    best_index_ : int
        Row of ``cv_results_`` with the best value.
    best_estimator_ : estimator
        Refitted on the whole data (when ``refit=True``).
    cv_results_ : dict of ndarray
        One row per evaluated value, in order: ``param_<name>``, ``params``, ``mean_test_score``,
        ``std_test_score``, ``split<k>_test_score``, ``rank_test_score``, ``mean_fit_time``.
    n_splits_ : int
        Number of cross-validation splits.
    n_evaluations_ : int
        Number of values evaluated.
    refit_time_ : float
        Seconds spent refitting the best value.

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
        "estimator": [HasMethods(["fit"])],
        "param_name": [str],
        "bounds": [tuple, list],
        "scoring": [callable, None],
        "cv": ["cv_object"],
        "xatol": [Interval(numbers.Real, 0.0, None, closed="neither")],
        "max_iter": [Interval(numbers.Integral, 1, None, closed="left")],
        "n_jobs": [numbers.Integral, None],
        "refit": ["boolean"],
        "verbose": ["verbose"],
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
        n_jobs=None,
        refit=True,
        verbose=0,
    ):
        self.estimator = estimator
        self.param_name = param_name
        self.bounds = bounds
        self.scoring = scoring
        self.cv = cv
        self.xatol = xatol
        self.max_iter = max_iter
        self.n_jobs = n_jobs
        self.refit = refit
        self.verbose = verbose

    def _check_search(self):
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
        return float(bounds[0]), float(bounds[1])

    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y=None, **fit_params):
        """Search the parameter, then refit the best value on all the data.

        Parameters
        ----------
        X : array-like
            Demonstrations ``(n_demos, n_steps, n_features)`` (or whatever the estimator takes).
        y : array-like, default=None
            The frames ``(n_demos, n_frames, d+1, d+1)`` for the package's regressors.
        **fit_params
            Passed to the estimator's ``fit``.

        Returns
        -------
        self : GoldenSectionSearchCV
        """
        bounds = self._check_search()
        if y is None and self.estimator.__sklearn_tags__().target_tags.required:
            raise ValueError(
                f"{type(self.estimator).__name__} needs y (the frames, passed as fit(X, frames)); "
                "found None."
            )
        cv = check_cv(self.cv, y, classifier=False)
        self.n_splits_ = cv.get_n_splits(X, y)
        values, fold_scores, fit_times = [], [], []

        def negative_mean_score(value):
            estimator = clone(self.estimator).set_params(**{self.param_name: float(value)})
            start = time.perf_counter()
            scores = cross_val_score(
                estimator,
                X,
                y,
                scoring=self.scoring,
                cv=cv,
                n_jobs=self.n_jobs,
                params=fit_params or None,
                error_score="raise",
            )
            values.append(float(value))
            fold_scores.append(scores)
            fit_times.append((time.perf_counter() - start) / len(scores))
            if self.verbose:
                print(f"{self.param_name}={value:.6g}: mean score {scores.mean():.6g}")
            return -float(np.mean(scores))

        minimize_scalar(
            negative_mean_score,
            bounds=bounds,
            method="bounded",
            options={"xatol": self.xatol, "maxiter": self.max_iter},
        )
        self.cv_results_ = self._results(values, np.asarray(fold_scores), fit_times)
        self.n_evaluations_ = len(values)
        self.best_index_ = int(np.argmax(self.cv_results_["mean_test_score"]))
        self.best_score_ = float(self.cv_results_["mean_test_score"][self.best_index_])
        self.best_params_ = {self.param_name: values[self.best_index_]}
        if self.refit:
            start = time.perf_counter()
            self.best_estimator_ = clone(self.estimator).set_params(**self.best_params_)
            self.best_estimator_.fit(X, y, **fit_params)
            self.refit_time_ = time.perf_counter() - start
        return self

    def _results(self, values, scores, fit_times):
        mean = scores.mean(axis=1)
        results = {
            f"param_{self.param_name}": np.asarray(values),
            "params": [{self.param_name: v} for v in values],
            "mean_test_score": mean,
            "std_test_score": scores.std(axis=1),
            "mean_fit_time": np.asarray(fit_times),
        }
        for k in range(scores.shape[1]):
            results[f"split{k}_test_score"] = scores[:, k]
        # Rank 1 is best; ties share the smaller rank, as in GridSearchCV.
        results["rank_test_score"] = rankdata(-mean, method="min").astype(int)
        return results

    def _check_refitted(self, method):
        check_is_fitted(self)
        if not self.refit:
            raise AttributeError(f"{method} is only available with refit=True.")

    def predict(self, *args, **kwargs):
        """``best_estimator_.predict``."""
        self._check_refitted("predict")
        return self.best_estimator_.predict(*args, **kwargs)

    def score(self, X, y=None):
        """Score of ``best_estimator_`` with ``scoring`` (or its own ``score``)."""
        self._check_refitted("score")
        if self.scoring is None:
            return self.best_estimator_.score(X, y)
        return self.scoring(self.best_estimator_, X, y)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        sub = clone(self.estimator).__sklearn_tags__()
        tags.estimator_type = sub.estimator_type
        tags.input_tags = sub.input_tags
        tags.target_tags = sub.target_tags
        return tags
