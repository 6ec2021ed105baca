"""A trajectory model behind a recording adapter: fit on raw recordings, predict robot poses."""

from sklearn.base import BaseEstimator, RegressorMixin, _fit_context, clone
from sklearn.utils._param_validation import HasMethods
from sklearn.utils.validation import check_is_fitted

from .metrics import trajectory_rmse

__all__ = ["TransformedTrajectoryRegressor"]


class TransformedTrajectoryRegressor(RegressorMixin, BaseEstimator):
    """Fit a trajectory regressor on recordings turned into states by a transformer.

    ``fit(recordings, frames)`` fits a clone of ``transformer`` on the recordings, transforms
    them into state trajectories and fits a clone of ``regressor`` on those and the frames;
    ``predict(frames)`` runs the regressor and maps its trajectories back through the
    transformer's ``inverse_transform`` (for the Sawyer adapter, poses
    ``[time, x, y, z, qx, qy, qz, qw, hand]``). Both are ordinary parameters, so
    ``GridSearchCV`` can tune ``regressor__n_components`` or ``regressor__gamma`` and
    ``cross_val_score`` can run leave-one-out on a list of recordings.

    Parameters
    ----------
    regressor : estimator
        A trajectory model with ``fit(X, frames)``, ``predict(frames)`` and ``score(X, frames)``
        on states ``(n_demos, n_steps, n_features)``, e.g. :class:`~sklearn_tpgmr.TPGMR` or
        :class:`~sklearn_tpgmr.AlphaTPGMR`.
    transformer : transformer
        Maps recordings to states and back (``fit``, ``transform``, ``inverse_transform``),
        e.g. :class:`~sklearn_tpgmr.adapters.SawyerTrajectoryAdapter`.

    Attributes
    ----------
    regressor_ : estimator
        The fitted clone of ``regressor``.
    transformer_ : transformer
        The fitted clone of ``transformer``.

    See Also
    --------
    sklearn.compose.TransformedTargetRegressor : the same idea for a transformed target.

    Notes
    -----
    Recordings may be any sequence the transformer reads (a list of files, bags or arrays of
    different lengths, or one 3-D array). scikit-learn's model selection splits them with
    ``_safe_indexing``, which keeps a list a list (``[X[i] for i in indices]``) and indexes an
    array along axis 0, so both work; the frames are split along axis 0 alongside.

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR, SawyerTrajectoryAdapter, TransformedTrajectoryRegressor
    >>> from sklearn_tpgmr.datasets import make_horticulture
    >>> study = make_horticulture(n_participants=1, random_state=0)
    >>> adapter = SawyerTrajectoryAdapter(n_steps=100, position_scale=100.0)
    >>> frames = adapter.frames_for(study.targets[0], study.bucket, study.home)
    >>> model = TransformedTrajectoryRegressor(TPGMR(n_components=4), adapter)
    >>> model.fit(study.recordings[0], frames).predict(frames).shape
    (3, 100, 9)
    """

    _parameter_constraints: dict = {
        "regressor": [HasMethods(["fit", "predict"])],
        "transformer": [HasMethods(["fit", "transform", "inverse_transform"])],
    }

    def __init__(self, regressor, transformer):
        self.regressor = regressor
        self.transformer = transformer

    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, frames, **fit_params):
        """Fit the transformer on the recordings, then the regressor on their states.

        Parameters
        ----------
        X : sequence of recordings or array-like
            What the transformer reads, one entry per demonstration.
        frames : array-like of shape (n_demos, n_frames, d + 1, d + 1)
            Task frames of the demonstrations (``d`` = the transformer's number of state
            features).
        **fit_params : dict
            Passed to the regressor's ``fit``.

        Returns
        -------
        self : TransformedTrajectoryRegressor
        """
        if getattr(self.transformer, "state", None) == "quaternion" and (
            getattr(self.regressor, "orientation", None) is None
        ):
            raise ValueError(
                "the transformer emits quaternion states (state='quaternion'), which only a pose "
                f"model takes: set orientation=3 on the regressor; {type(self.regressor).__name__}"
                " has none set (MPGMM is Euclidean only: give it state='rotvec')."
            )
        self.transformer_ = clone(self.transformer)
        if hasattr(self.transformer_, "fit_transform"):
            states = self.transformer_.fit_transform(X)
        else:  # pragma: no cover - every sklearn transformer has fit_transform
            states = self.transformer_.fit(X).transform(X)
        self.regressor_ = clone(self.regressor).fit(states, frames, **fit_params)
        return self

    def transform(self, X):
        """States of recordings, by the fitted transformer (what the regressor was fitted on).

        Parameters
        ----------
        X : sequence of recordings

        Returns
        -------
        states : ndarray of shape (n_demos, n_steps, n_features)
        """
        check_is_fitted(self)
        return self.transformer_.transform(X)

    def predict_states(self, frames, **predict_params):
        """The regressor's trajectories for new frames, in state space (no inverse transform).

        Parameters
        ----------
        frames : array-like of shape (n_queries, n_frames, d + 1, d + 1)
        **predict_params : dict
            Passed to the regressor's ``predict`` (e.g. ``frame_weights``).

        Returns
        -------
        states : ndarray of shape (n_queries, n_steps, n_features)
        """
        check_is_fitted(self)
        return self.regressor_.predict(frames, **predict_params)

    def predict(self, frames, *, return_cov=False, **predict_params):
        """Poses for new frames: the regressor's trajectories through ``inverse_transform``.

        Parameters
        ----------
        frames : array-like of shape (n_queries, n_frames, d + 1, d + 1)
        return_cov : bool, default=False
            Also return the regressor's covariances (in state space, untransformed).
        **predict_params : dict
            Passed to the regressor's ``predict``.

        Returns
        -------
        poses : ndarray
            ``transformer_.inverse_transform`` of the trajectories; for the Sawyer adapter of
            shape (n_queries, n_steps, 9).
        cov : ndarray of shape (n_queries, n_steps, n_features, n_features)
            Only when ``return_cov=True``.
        """
        check_is_fitted(self)
        if return_cov:
            states, cov = self.regressor_.predict(frames, return_cov=True, **predict_params)
            return self.transformer_.inverse_transform(states), cov
        return self.transformer_.inverse_transform(
            self.regressor_.predict(frames, **predict_params)
        )

    def score(self, X, frames):
        """Minus the RMSE of the recordings' states against their reproductions.

        When the transformer names the features a score should compare (``score_features()``:
        for the Sawyer adapter the positions and the hand, never the rotation vectors, whose
        radians do not add to centimetres), the negative trajectory RMSE over those; otherwise
        the regressor's own score of the states (for :class:`~sklearn_tpgmr.TPGMR` the negative
        trajectory RMSE over every feature). Larger is better, so ``cross_val_score`` and
        ``GridSearchCV`` work without a scorer.

        Parameters
        ----------
        X : sequence of recordings
        frames : array-like of shape (n_demos, n_frames, d + 1, d + 1)

        Returns
        -------
        score : float
        """
        check_is_fitted(self)
        states = self.transformer_.transform(X)
        features = getattr(self.transformer_, "score_features", None)
        if features is None:
            return self.regressor_.score(states, frames)
        keep = features()
        predicted = self.regressor_.predict(frames)
        return -trajectory_rmse(states[..., keep], predicted[..., keep])

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        tags.input_tags.string = True
        tags.target_tags.required = True
        return tags
