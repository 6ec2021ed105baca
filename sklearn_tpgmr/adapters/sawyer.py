"""The Sawyer adapter: recordings <-> fixed-length state trajectories, and task frames.

:class:`SawyerTrajectoryAdapter` turns a set of recordings (see
:mod:`sklearn_tpgmr.adapters.recordings` for the sources it reads) into the state trajectories the
estimators take, ``(n_demos, n_steps, 7)`` with columns ``[x, y, z, rx, ry, rz, hand]``
(position, rotation vector, hand; time is not a column, the estimators add it), and turns
generated state trajectories back into poses a robot can replay.
"""

import numbers
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ..frames import from_pose
from ..metrics import critical_points
from ..preprocessing import interpolate_rows
from ._bags import ENDPOINT_TOPIC
from ._raw import is_path
from .recordings import load_recording, write_recording
from .rotations import continuous_rotvec, quaternions_from_rotvec

# Headers of the optional velocity columns of a replay file, after the nine pose columns.
_VELOCITY_COLUMNS = ("vx", "vy", "vz")

__all__ = ["SawyerTrajectoryAdapter"]


class SawyerTrajectoryAdapter(TransformerMixin, BaseEstimator):
    """Sawyer end-effector recordings <-> fixed-length state trajectories.

    ``transform`` reads each recording (file, bag or array; see
    :func:`~sklearn_tpgmr.adapters.read_recording`), drops the rows with ``valid == false``,
    normalises its time to ``[0, 1]`` and resamples it at ``n_steps`` equally spaced instants:
    positions and hand signal by linear interpolation, orientations by spherical linear
    interpolation (:class:`scipy.spatial.transform.Slerp`). Orientations become rotation vectors
    kept continuous along each trajectory and across the recordings (see
    :func:`~sklearn_tpgmr.adapters.rotations.continuous_rotvec`), which is what the Gaussian models
    need: the paper's state ``[position, axis-angle, hand]`` (Sena et al. 2019, section V-C).
    ``inverse_transform`` turns states back into poses (positions, quaternions, hand) for replay.

    Parameters
    ----------
    n_steps : int, default=200
        Steps per state trajectory.
    hand : str, default="hand"
        Name of the hand-signal column in CSV logs (and of the last output feature).
    hand_join : {"previous", "linear", "nearest"}, default="previous"
        How a separate hand log (second CSV or bag topic) is sampled at the end-effector's time
        stamps; ``"previous"`` holds the last command, right for an open/close signal.
    hand_threshold : float, default=0.5
        Hand signal above which the hand is closed (for :meth:`critical_points`).
    time_column : str, default="%time"
        Time column of ``rostopic echo -p`` logs (``"%time"`` or ``"field.header.stamp"``,
        both nanoseconds); plain CSVs always use ``time`` (seconds).
    topic : str, default="/robot/limb/right/endpoint_state"
        Bag topic of the ``intera_core_msgs/EndpointState`` messages.
    hand_topic : str, default=None
        Bag topic of the hand signal (any message with a numeric ``data`` field).
    position_scale : float, default=1.0
        Factor from the recordings' position unit (metres for Sawyer logs) to the state's, e.g.
        100 for centimetres; frames from :meth:`frames_for` use the same unit, and
        ``inverse_transform`` divides it out again.
    orientation_reference : "mean", array-like of shape (4,) or None, default="mean"
        Orientation (quaternion ``x, y, z, w``) whose rotation vector the first step of every
        trajectory is brought near, so that all demonstrations land on the same side of the π
        wrap; ``"mean"`` learns it in ``fit`` (the mean orientation of all samples), ``None``
        uses scipy's rotation vectors (angle ``<= π``) for the first steps.
    duration : float, default=None
        Duration (seconds) given to the poses of ``inverse_transform``; ``None`` uses the
        median duration of the fitted recordings.

    Attributes
    ----------
    reference_rotvec_ : ndarray of shape (3,) or None
        Rotation vector of the orientation reference.
    durations_ : ndarray of shape (n_recordings,)
        Duration in seconds of each fitted recording (first to last valid sample).
    duration_ : float
        Duration used by ``inverse_transform``.

    See Also
    --------
    sklearn_tpgmr.compose.TransformedTrajectoryRegressor : this adapter in front of a model.
    sklearn_tpgmr.preprocessing.resample_demos : the same resampling for plain arrays.
    sklearn_tpgmr.adapters.read_recording : one recording in the plain column layout.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
    >>> t = np.linspace(0.0, 2.0, 50)
    >>> rec = np.column_stack([t, 0.5 + 0.1 * t, 0 * t, 0.2 + 0 * t,      # x, y, z
    ...                        0 * t, 1 + 0 * t, 0 * t, 0 * t,           # pointing down
    ...                        (t > 1).astype(float)])                   # hand closes at 1 s
    >>> adapter = SawyerTrajectoryAdapter(n_steps=100)
    >>> states = adapter.fit_transform([rec, rec])
    >>> states.shape, adapter.get_feature_names_out().tolist()
    ((2, 100, 7), ['x', 'y', 'z', 'rx', 'ry', 'rz', 'hand'])
    >>> adapter.inverse_transform(states).shape      # time, x, y, z, qx, qy, qz, qw, hand
    (2, 100, 9)
    """

    _parameter_constraints: dict = {
        "n_steps": [Interval(numbers.Integral, 2, None, closed="left")],
        "hand": [str],
        "hand_join": [StrOptions({"previous", "linear", "nearest"})],
        "hand_threshold": [Interval(numbers.Real, None, None, closed="neither")],
        "time_column": [str],
        "topic": [str],
        "hand_topic": [str, None],
        "position_scale": [Interval(numbers.Real, 0.0, None, closed="neither")],
        "orientation_reference": [StrOptions({"mean"}), "array-like", None],
        "duration": [Interval(numbers.Real, 0.0, None, closed="neither"), None],
    }

    def __init__(
        self,
        n_steps=200,
        hand="hand",
        *,
        hand_join="previous",
        hand_threshold=0.5,
        time_column="%time",
        topic=ENDPOINT_TOPIC,
        hand_topic=None,
        position_scale=1.0,
        orientation_reference="mean",
        duration=None,
    ):
        self.n_steps = n_steps
        self.hand = hand
        self.hand_join = hand_join
        self.hand_threshold = hand_threshold
        self.time_column = time_column
        self.topic = topic
        self.hand_topic = hand_topic
        self.position_scale = position_scale
        self.orientation_reference = orientation_reference
        self.duration = duration

    # -- reading and resampling --------------------------------------------------------------
    def _read(self, X):
        """Validated recordings, one Bunch (time, position, quaternion, hand) each."""
        if is_path(X) or isinstance(X, dict):
            raise ValueError(
                "X must be a sequence of recordings (a list of files, bags, arrays or dicts, or "
                f"an array of shape (n_recordings, n_samples, 9)); found a single "
                f"{type(X).__name__}: wrap it in a list."
            )
        if isinstance(X, np.ndarray) and X.dtype != object and X.ndim != 3:
            raise ValueError(
                "X must be a sequence of recordings or an array of shape (n_recordings, "
                f"n_samples, 9); found an array of shape {X.shape}."
                + (" A single recording needs a leading axis: X[None]." if X.ndim == 2 else "")
            )
        try:
            n = len(X)
        except TypeError:
            raise TypeError(
                f"X must be a sequence of recordings; found {type(X).__name__}."
            ) from None
        if n == 0:
            raise ValueError("X must hold at least one recording; found none.")
        params = self.get_params()
        return [load_recording(X[m], m, params) for m in range(n)]

    def _resample(self, recordings):
        """Positions ``(n, T, 3)``, quaternions ``(n, T, 4)`` and hand ``(n, T)`` on the grid."""
        grid = np.linspace(0.0, 1.0, self.n_steps)
        pos, quat, hand = [], [], []
        for r in recordings:  # one interpolation per recording
            u = r.time / r.time[-1]
            pos.append(interpolate_rows(u, r.position, grid))
            hand.append(interpolate_rows(u, r.hand, grid))
            quat.append(Slerp(u, Rotation.from_quat(r.quaternion))(grid).as_quat())
        return np.stack(pos), np.stack(quat), np.stack(hand)

    def _fit(self, recordings):
        self.durations_ = np.array([r.time[-1] for r in recordings])
        self.duration_ = float(
            np.median(self.durations_) if self.duration is None else self.duration
        )
        ref = self.orientation_reference
        if ref is None:
            self.reference_rotvec_ = None
        elif isinstance(ref, str):  # "mean"
            quats = np.concatenate([r.quaternion for r in recordings])
            self.reference_rotvec_ = Rotation.from_quat(quats).mean().as_rotvec()
        else:
            q = np.asarray(ref, dtype=float)
            if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-6:
                raise ValueError(
                    "orientation_reference must be 'mean', None or a quaternion (x, y, z, w) of "
                    f"shape (4,); found {ref!r}."
                )
            self.reference_rotvec_ = Rotation.from_quat(q).as_rotvec()
        return self

    def _states(self, recordings):
        pos, quat, hand = self._resample(recordings)
        rotvec = continuous_rotvec(quat, self.reference_rotvec_)
        return np.concatenate([pos * self.position_scale, rotvec, hand[..., None]], axis=-1)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Learn the orientation reference and the recordings' durations.

        Parameters
        ----------
        X : sequence of recordings
            Files (``rostopic echo -p`` CSV, plain CSV, ROS bag), ``(endpoint_csv,
            hand_csv)`` pairs, arrays ``(n_samples, 9)`` or dicts; or an array
            ``(n_recordings, n_samples, 9)``.
        y : None
            Ignored.

        Returns
        -------
        self : SawyerTrajectoryAdapter
        """
        return self._fit(self._read(X))

    @_fit_context(prefer_skip_nested_validation=True)
    def fit_transform(self, X, y=None):
        """Fit and transform, reading every recording once.

        Parameters
        ----------
        X : sequence of recordings
        y : None
            Ignored.

        Returns
        -------
        states : ndarray of shape (n_recordings, n_steps, 7)
        """
        recordings = self._read(X)
        return self._fit(recordings)._states(recordings)

    def transform(self, X):
        """Resample recordings into state trajectories ``[x, y, z, rx, ry, rz, hand]``.

        Parameters
        ----------
        X : sequence of recordings
            As for :meth:`fit`.

        Returns
        -------
        states : ndarray of shape (n_recordings, n_steps, 7)
            Positions (times ``position_scale``), continuous rotation vectors (radians) and the
            hand signal at ``n_steps`` equally spaced instants of normalised time.
        """
        check_is_fitted(self)
        return self._states(self._read(X))

    def resample(self, X):
        """Recordings resampled to ``n_steps``, in the plain pose layout (no rotation vectors).

        What ``inverse_transform(transform(X))`` gives back: use it to compare a round trip.

        Parameters
        ----------
        X : sequence of recordings

        Returns
        -------
        poses : ndarray of shape (n_recordings, n_steps, 9)
            ``time`` (normalised time times each recording's own duration), positions in the
            recordings' unit, Slerp-interpolated quaternions, hand.
        """
        recordings = self._read(X)
        pos, quat, hand = self._resample(recordings)
        grid = np.linspace(0.0, 1.0, self.n_steps)
        t = grid[None, :] * np.array([r.time[-1] for r in recordings])[:, None]
        return np.concatenate([t[..., None], pos, quat, hand[..., None]], axis=-1)

    def inverse_transform(self, X, *, path=None, velocities=None):
        """Turn state trajectories back into poses, optionally written as plain CSVs.

        Parameters
        ----------
        X : array-like of shape (n_trajectories, n_steps, 7) or (n_steps, 7)
            State trajectories, e.g. a model's ``predict`` output.
        path : str, path-like or sequence of them, default=None
            Where to write the poses as plain CSVs (``time,x,y,z,qx,qy,qz,qw,hand``, ready to
            replay): a directory (files ``demo_000.csv``, ...) or one file name per trajectory.
        velocities : array-like of shape (n_trajectories, n_steps, 3) or (n_steps, 3), default=None
            Linear velocities of the positions, written as three more columns ``vx, vy, vz``: in
            the states' position unit per second of the poses' time
            (``np.linspace(0, duration_, n_steps)``), e.g. the velocities of a
            :class:`~sklearn_tpgmr.control.LQTracker` plan over those time stamps. Divided by
            ``position_scale`` like the positions.

        Returns
        -------
        poses : ndarray of shape (n_trajectories, n_steps, 9) or (n_steps, 9)
            ``time`` (``np.linspace(0, duration_, n_steps)``), positions in the recordings' unit,
            unit quaternions ``(x, y, z, w)`` (sign-continuous, first with ``w >= 0``), hand;
            12 columns with ``velocities``, the last three ``vx, vy, vz``.
        """
        check_is_fitted(self)
        S = np.asarray(X, dtype=float)
        single = S.ndim == 2
        if single:
            S = S[None]
        if S.ndim != 3 or S.shape[-1] != 7:
            raise ValueError(
                "X must be state trajectories of shape (n_trajectories, n_steps, 7) "
                f"[x, y, z, rx, ry, rz, hand]; found shape {np.shape(X)}."
            )
        if not np.all(np.isfinite(S)):
            raise ValueError("X must be finite; found NaN or inf.")
        n, T, _ = S.shape
        t = np.broadcast_to(np.linspace(0.0, self.duration_, T)[None, :, None], (n, T, 1))
        poses = np.concatenate(
            [t, S[..., :3] / self.position_scale, quaternions_from_rotvec(S[..., 3:6]), S[..., 6:]],
            axis=-1,
        )
        if velocities is not None:
            poses = np.concatenate([poses, self._velocities(velocities, S.shape)], axis=-1)
        if path is not None:
            self._write(poses, path)
        return poses[0] if single else poses

    def _velocities(self, velocities, shape):
        V = np.asarray(velocities, dtype=float)
        V = V[None] if V.ndim == 2 else V
        if V.shape != shape[:2] + (3,):
            raise ValueError(
                f"velocities must have shape {shape[:2] + (3,)} (vx, vy, vz of every step of X); "
                f"found {np.shape(velocities)}."
            )
        if not np.all(np.isfinite(V)):
            raise ValueError("velocities must be finite; found NaN or inf.")
        return V / self.position_scale

    def _write(self, poses, path):
        if is_path(path):
            directory = Path(path)
            if directory.suffix == ".csv" and poses.shape[0] == 1:
                files = [directory]
            else:
                files = [directory / f"demo_{m:03d}.csv" for m in range(poses.shape[0])]
        else:
            files = [Path(p) for p in path]
            if len(files) != poses.shape[0]:
                raise ValueError(
                    f"path lists {len(files)} files for {poses.shape[0]} trajectories."
                )
        for file, pose in zip(files, poses, strict=True):
            write_recording(
                file, pose, hand=self.hand, extra=_VELOCITY_COLUMNS[: pose.shape[-1] - 9]
            )
        return files

    def get_feature_names_out(self, input_features=None):
        """Names of the state features: ``x, y, z, rx, ry, rz`` and the hand column's name.

        Parameters
        ----------
        input_features : None
            Ignored (recordings have no feature names to pass through).

        Returns
        -------
        names : ndarray of str, shape (7,)
        """
        return np.asarray(["x", "y", "z", "rx", "ry", "rz", self.hand], dtype=object)

    # -- task frames and evaluation ----------------------------------------------------------
    def frames_for(self, targets, *fixed):
        """Task frames for the paper's Sawyer set-up: ``A = I``, ``b = [p, 0, 0, 0, 0]``.

        Parameters
        ----------
        targets : array-like of shape (n, 3) or (n, k, 3)
            Positions that change per demonstration or query, e.g. plant positions (in the
            recordings' unit).
        *fixed : array-like of shape (3,) or (n, 3)
            More frame positions, e.g. the bucket and the start (home) position; each adds one
            frame after the targets'.

        Returns
        -------
        frames : ndarray of shape (n, P, 8, 8)
            Homogeneous frames over the state ``[x, y, z, rx, ry, rz, hand]``: identity
            orientation, origin at the position (scaled by ``position_scale``), zero offset on
            the orientation and hand.

        Examples
        --------
        >>> import numpy as np
        >>> from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
        >>> plants = np.array([[0.6, 0.0, 0.0], [0.7, 0.1, 0.0]])
        >>> F = SawyerTrajectoryAdapter().frames_for(plants, [0.3, -0.5, 0.1], [0.45, 0.15, 0.3])
        >>> F.shape, F[1, 0, :3, 7].tolist()
        ((2, 3, 8, 8), [0.7, 0.1, 0.0])
        """
        t = np.asarray(targets, dtype=float)
        if t.ndim == 1:
            t = t[None]
        if t.ndim == 2:
            t = t[:, None, :]
        if t.ndim != 3 or t.shape[-1] != 3:
            raise ValueError(f"targets must have shape (n, 3) or (n, k, 3); found {t.shape}.")
        parts = [t]
        for j, f in enumerate(fixed):
            f = np.asarray(f, dtype=float)
            if f.shape not in ((3,), (t.shape[0], 3)):
                raise ValueError(
                    f"fixed position {j} must have shape (3,) or ({t.shape[0]}, 3); found "
                    f"{f.shape}."
                )
            parts.append(np.broadcast_to(f, (t.shape[0], 3))[:, None, :])
        positions = np.concatenate(parts, axis=1) * self.position_scale
        if not np.all(np.isfinite(positions)):
            raise ValueError("frame positions must be finite; found NaN or inf.")
        return from_pose(positions, n_extra_dims=4)

    def critical_points(self, trajectories):
        """Start, grab and place points at ``hand_threshold``.

        See :func:`~sklearn_tpgmr.metrics.critical_points`.

        Parameters
        ----------
        trajectories : array-like of shape (..., n_steps, 7) or (..., n_steps, 9)
            States or poses.

        Returns
        -------
        points : sklearn.utils.Bunch
            ``position`` (..., 3, 3), ``index`` (..., 3), ``found`` (..., 3), ``names``.
        """
        return critical_points(trajectories, threshold=self.hand_threshold)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        tags.input_tags.string = True
        return tags
