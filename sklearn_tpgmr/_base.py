"""What every trajectory model of the package shares: 3-D input tags, the score, chunked predict."""

import numpy as np
from joblib import Parallel, delayed, effective_n_jobs
from sklearn.base import RegressorMixin
from sklearn.utils.validation import check_is_fitted

from ._validation import check_demos, check_frames
from .metrics import trajectory_rmse


def check_fitted_input(model, X, frames, *, fitted="was fitted on", needs="the likelihood"):
    """Demonstrations and frames checked against a fitted model: features, frames, time steps.

    What ``score``, ``score_samples``, ``bic`` and ``aic`` all need: ``X`` with the model's
    features sampled at its ``times_``, and frames matching both. Returns ``(X, frames)``.
    """
    check_is_fitted(model)
    X = check_demos(X, n_features=model.n_features_in_)
    if X.shape[1] != model.times_.shape[0]:
        raise ValueError(
            f"X has {X.shape[1]} steps, but the model {fitted} {model.times_.shape[0]} (its "
            f"times_); {needs} needs demonstrations sampled at the fitted time stamps."
        )
    frames = check_frames(
        frames,
        n_demos=X.shape[0],
        n_steps=X.shape[1],
        n_features=model.n_features_in_,
        n_frames=model.n_frames_in_,
    )
    return X, frames


class DemonstrationTagsMixin:
    """Tags of estimators fitted on 3-D demonstrations with the frames passed where ``y`` goes."""

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        tags.target_tags.required = True
        return tags


class TrajectoryRegressorMixin(DemonstrationTagsMixin, RegressorMixin):
    """``score`` as minus the trajectory RMSE of the reproductions (the paper's protocol)."""

    def score(self, X, frames):
        """Negative trajectory RMSE of the reproductions for the demonstrations' own frames.

        ``sqrt`` of the mean over steps of the squared Euclidean error, averaged over
        demonstrations; larger is better, so ``cross_val_score(model, X, frames,
        cv=LeaveOneOut())`` runs the paper's leave-one-out protocol. A pose model
        (``orientation`` set) scores its positions alone,
        ``-position_rmse(X, self.predict(frames))`` (:func:`~sklearn_tpgmr.metrics.position_rmse`),
        so that metres are never added to radians; its orientation error is
        :func:`~sklearn_tpgmr.metrics.orientation_error`.

        Parameters
        ----------
        X : array-like of shape (n_demos, n_steps, n_features)
            Demonstrations sampled at the fitted time stamps ``times_``.
        frames : array-like of shape (n_demos, n_frames, n_features + 1, n_features + 1)
            Their frames (or time-varying frames).

        Returns
        -------
        score : float
            ``-trajectory_rmse(X, self.predict(frames))``.
        """
        X, frames = check_fitted_input(self, X, frames, fitted="reproduces", needs="score")
        if getattr(self, "orientation", None) is not None:
            from ._pose_model import pose_score  # a pose model: positions only

            return pose_score(self, X, frames)
        return -trajectory_rmse(X, self.predict(frames))


def reproduce_in_chunks(run, n_queries, step, n_jobs, out_shape, return_cov, cov_dim=None):
    """Call ``run(start)`` on query chunks ``[start, start + step)`` and assemble the results.

    ``run`` returns ``(mean, cov)`` for its chunk; chunks run through joblib threads when
    ``n_jobs`` asks for more than one (``None`` keeps them in this process, even inside a joblib
    context: they are too fine-grained to send to other workers), their results copied into
    the output as they arrive (never a list of them all). ``cov_dim``: the size of the
    covariances when it is not the states' (a pose model's tangent space).
    """
    starts = range(0, n_queries, step)
    if n_jobs is None or effective_n_jobs(n_jobs) == 1:
        parts = map(run, starts)
    else:
        parallel = Parallel(n_jobs=n_jobs, prefer="threads", return_as="generator")
        parts = parallel(delayed(run)(i) for i in starts)
    n_steps, d = out_shape
    mean = np.empty((n_queries, n_steps, d))
    e = d if cov_dim is None else cov_dim
    cov = np.empty((n_queries, n_steps, e, e)) if return_cov else None
    for start, (m, c) in zip(starts, parts, strict=True):
        mean[start : start + step] = m
        if return_cov:
            cov[start : start + step] = c
    return mean, cov
