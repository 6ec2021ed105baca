"""The Sawyer adapter: recordings <-> fixed-length state trajectories, and task frames.

:class:`SawyerTrajectoryAdapter` turns a set of recordings (see
:mod:`sklearn_tpgmr.adapters.recordings` for the sources it reads) into the state trajectories the
estimators take, ``(n_demos, n_steps, 7)`` with columns ``[x, y, z, rx, ry, rz, hand]``
(position, rotation vector, hand; time is not a column, the estimators add it), and turns
generated state trajectories back into poses a robot can replay.
"""

import numbers

import numpy as np
from scipy.spatial.transform import Rotation, Slerp
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context
from sklearn.utils import Bunch
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ..frames import from_pose
from ..manifold import continuous_sign
from ..metrics import critical_points
from ..preprocessing import interpolate_rows
from ._align import dtw_grids, medoid, moving_span
from ._bags import ENDPOINT_TOPIC
from ._raw import is_path
from ._replay import ReplayMixin
from .recordings import read_many
from .rotations import continuous_rotvec

__all__ = ["SawyerTrajectoryAdapter"]


# auto_wrap_output_keys=None: scikit-learn's DataFrame output cannot hold 3-D states (set_output).
class SawyerTrajectoryAdapter(
    ReplayMixin, TransformerMixin, BaseEstimator, auto_wrap_output_keys=None
):
    """Sawyer end-effector recordings <-> fixed-length state trajectories.

    ``transform`` reads each recording (file, bag, DataFrame or array; see
    :func:`~sklearn_tpgmr.adapters.read_recording`), drops the rows with ``valid == false``,
    optionally cuts the idle start and end (``trim``), normalises its time to ``[0, 1]`` and
    resamples it at ``n_steps`` instants — equally spaced, or aligned with a reference
    demonstration by dynamic time warping (``align="dtw"``): positions and hand signal by linear
    interpolation, orientations by spherical linear interpolation
    (:class:`scipy.spatial.transform.Slerp`). Orientations become rotation vectors kept
    continuous along each trajectory and across the recordings (see
    :func:`~sklearn_tpgmr.adapters.rotations.continuous_rotvec`), which is what the Gaussian models
    need: the paper's state ``[position, axis-angle, hand]`` (Sena et al. 2019, section V-C).
    ``inverse_transform`` turns states back into poses (positions, quaternions, hand) for replay,
    with the hand command clipped or thresholded and the positions checked against the
    demonstrated workspace.

    Parameters
    ----------
    n_steps : int, default=200
        Steps per state trajectory.
    hand : str or None, default="hand"
        Name of the hand-signal column in CSV logs (and of the last output feature); ``None``
        for recordings without a gripper: the state is ``[x, y, z, rx, ry, rz]``.
    hand_join : {"previous", "linear", "nearest"}, default="previous"
        How a separate hand log (second CSV or bag topic) is sampled at the end-effector's time
        stamps; ``"previous"`` holds the last command, right for an open/close signal.
    hand_initial : "opposite", "first" or float, default="opposite"
        The hand before a separate log's first message (see
        :func:`~sklearn_tpgmr.adapters.read_recording`): by default the opposite of that first
        change, for gripper topics that publish only on change.
    hand_threshold : float, default=0.5
        Hand signal above which the hand is closed (for :meth:`critical_points` and
        ``hand_output="threshold"``).
    hand_output : {"clip", "threshold", "raw"}, default="clip"
        The hand column of ``inverse_transform``: the regressed signal clipped to the range the
        demonstrations span, the command (that range's top above ``hand_threshold``, its bottom
        below), or untouched.
    time_column : str, default="%time"
        Time column of ``rostopic echo -p`` logs (``"%time"`` or ``"field.header.stamp"``,
        both nanoseconds); plain CSVs always use ``time`` (seconds).
    topic : str, default="/robot/limb/right/endpoint_state"
        Bag topic of the ``intera_core_msgs/EndpointState`` messages.
    hand_topic : str, default=None
        Bag topic of the hand signal (any message with a numeric or boolean ``data`` field).
    position_scale : float, default=1.0
        Factor from the recordings' position unit (metres for Sawyer logs) to the state's, e.g.
        100 for centimetres. Every frame builder of the adapter (:meth:`frames_for`,
        :meth:`frames_from_pose`) uses the same unit, and ``inverse_transform`` divides it out.
    orientation_reference : "mean", array-like of shape (4,) or None, default="mean"
        Orientation (quaternion ``x, y, z, w``) whose rotation vector the first step of every
        trajectory is brought near, so that all demonstrations land on the same side of the π
        wrap; ``"mean"`` learns it in ``fit`` (the mean orientation of all samples), ``None``
        uses scipy's rotation vectors (angle ``<= π``) for the first steps.
    duration : float, default=None
        Duration (seconds) given to the poses of ``inverse_transform``; ``None`` uses the
        median duration of the fitted recordings.
    trim : bool, default=False
        Cut each recording's stationary start and end: the samples before the end-effector
        first moves faster than ``trim_speed`` and after it last does (never past a hand
        change). A wait before moving otherwise stretches that demonstration's normalised time
        alone and shifts where its grasp falls.
    trim_speed : float, default=0.01
        Speed (recording units per second: 1 cm/s for metre logs) above which the arm counts
        as moving, measured over ``trim_window``.
    trim_window : float, default=0.2
        Time window (seconds) over which the speed is measured, averaging out sensor noise.
    align : {"dtw"} or None, default=None
        ``"dtw"`` samples each recording at the instants that align its positions with a
        reference demonstration (the one nearest all others, learnt in ``fit``) by dynamic time
        warping; the hand signal and orientation follow the same instants.
    workspace : {"warn", "raise", "ignore"}, default="warn"
        What ``inverse_transform`` does when a generated position leaves the demonstrated
        workspace (see :meth:`check_workspace`).
    workspace_margin : float, default=0.05
        How far (recording units: 5 cm for metre logs) positions may go beyond the bounding box
        of the demonstrated positions.
    table_height : float, default=None
        Height ``z`` (recording units) of a table plane no position may go below.
    state : {"rotvec", "quaternion"}, default="rotvec"
        How the states hold the orientation: rotation vectors (the paper's state) or unit
        quaternions ``(x, y, z, w)`` in columns 3-6, one more feature (the pose model's;
        ``orientation_reference`` only matters for ``"rotvec"``).

    Attributes
    ----------
    reference_rotvec_ : ndarray of shape (3,) or None
        Rotation vector of the orientation reference.
    durations_ : ndarray of shape (n_recordings,)
        Duration in seconds of each fitted recording (first to last valid sample, after
        trimming).
    duration_ : float
        Duration used by ``inverse_transform``.
    workspace_low_, workspace_high_ : ndarray of shape (3,)
        Bounding box of the demonstrated positions (recording units).
    hand_range_ : ndarray of shape (2,) or None
        Lowest and highest demonstrated hand value.
    alignment_reference_ : ndarray of shape (n_steps, 3) or None
        Positions of the reference demonstration of ``align="dtw"``.
    source_files_ : list of str
        The fitted recordings' files, which ``inverse_transform`` never overwrites.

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
        "hand": [str, None],
        "hand_join": [StrOptions({"previous", "linear", "nearest"})],
        "hand_initial": [
            StrOptions({"opposite", "first"}),
            Interval(numbers.Real, None, None, closed="neither"),
        ],
        "hand_threshold": [Interval(numbers.Real, None, None, closed="neither")],
        "hand_output": [StrOptions({"clip", "threshold", "raw"})],
        "time_column": [str],
        "topic": [str],
        "hand_topic": [str, None],
        "position_scale": [Interval(numbers.Real, 0.0, None, closed="neither")],
        "orientation_reference": [StrOptions({"mean"}), "array-like", None],
        "duration": [Interval(numbers.Real, 0.0, None, closed="neither"), None],
        "trim": ["boolean"],
        "trim_speed": [Interval(numbers.Real, 0.0, None, closed="neither")],
        "trim_window": [Interval(numbers.Real, 0.0, None, closed="neither")],
        "align": [StrOptions({"dtw"}), None],
        "workspace": [StrOptions({"warn", "raise", "ignore"})],
        "workspace_margin": [Interval(numbers.Real, 0.0, None, closed="left")],
        "table_height": [Interval(numbers.Real, None, None, closed="neither"), None],
        "state": [StrOptions({"rotvec", "quaternion"})],
    }

    def __init__(
        self,
        n_steps=200,
        hand="hand",
        *,
        hand_join="previous",
        hand_initial="opposite",
        hand_threshold=0.5,
        hand_output="clip",
        time_column="%time",
        topic=ENDPOINT_TOPIC,
        hand_topic=None,
        position_scale=1.0,
        orientation_reference="mean",
        duration=None,
        trim=False,
        trim_speed=0.01,
        trim_window=0.2,
        align=None,
        workspace="warn",
        workspace_margin=0.05,
        table_height=None,
        state="rotvec",
    ):
        self.n_steps = n_steps
        self.hand = hand
        self.hand_join = hand_join
        self.hand_initial = hand_initial
        self.hand_threshold = hand_threshold
        self.hand_output = hand_output
        self.time_column = time_column
        self.topic = topic
        self.hand_topic = hand_topic
        self.position_scale = position_scale
        self.orientation_reference = orientation_reference
        self.duration = duration
        self.trim = trim
        self.trim_speed = trim_speed
        self.trim_window = trim_window
        self.align = align
        self.workspace = workspace
        self.workspace_margin = workspace_margin
        self.table_height = table_height
        self.state = state

    # -- reading and resampling --------------------------------------------------------------
    @property
    def _n_features(self):
        # Position (3), orientation (3 rotation-vector or 4 quaternion columns), hand (0 or 1).
        return 6 + (self.state == "quaternion") + (self.hand is not None)

    def _read(self, X):
        """Validated recordings, one Bunch (time, position, quaternion, hand) each, trimmed."""
        recordings = read_many(X, self.get_params())
        if self.trim:
            recordings = [self._trimmed(r) for r in recordings]
        return recordings

    def _trimmed(self, r):
        start, stop = moving_span(
            r.time, r.position, r.hand, speed=self.trim_speed, window=self.trim_window
        )
        keep = slice(start, stop + 1)
        hand = None if r.hand is None else r.hand[keep]
        return Bunch(
            source=r.source,
            time=r.time[keep] - r.time[start],
            position=r.position[keep],
            quaternion=r.quaternion[keep],
            hand=hand,
        )

    def _sample(self, recordings, grids):
        """Positions ``(n, T, 3)``, quaternions ``(n, T, 4)``, hand ``(n, T)`` at the grids."""
        pos, quat, hand = [], [], []
        for r, grid in zip(recordings, grids, strict=True):  # one interpolation per recording
            u = r.time / r.time[-1]
            pos.append(interpolate_rows(u, r.position, grid))
            quat.append(Slerp(u, Rotation.from_quat(r.quaternion))(grid).as_quat())
            if r.hand is not None:
                hand.append(interpolate_rows(u, r.hand, grid))
        return np.stack(pos), np.stack(quat), (np.stack(hand) if hand else None)

    def _resample(self, recordings):
        uniform = np.linspace(0.0, 1.0, self.n_steps)
        grids = [uniform] * len(recordings)
        if getattr(self, "alignment_reference_", None) is not None:
            pos = self._sample(recordings, grids)[0]
            grids = list(dtw_grids(self.alignment_reference_, pos)[0])
        return self._sample(recordings, grids)

    def _fit(self, recordings, X):
        self.durations_ = np.array([r.time[-1] for r in recordings])
        self.duration_ = float(
            np.median(self.durations_) if self.duration is None else self.duration
        )
        self.reference_rotvec_ = self._reference_rotvec(recordings)
        positions = np.concatenate([r.position for r in recordings])
        self.workspace_low_, self.workspace_high_ = positions.min(axis=0), positions.max(axis=0)
        hands = [r.hand for r in recordings if r.hand is not None]
        self.hand_range_ = (
            np.array([min(h.min() for h in hands), max(h.max() for h in hands)]) if hands else None
        )
        self.alignment_reference_ = None
        if self.align == "dtw":
            uniform = np.linspace(0.0, 1.0, self.n_steps)
            pos = self._sample(recordings, [uniform] * len(recordings))[0]
            self.alignment_reference_ = pos[medoid(pos)]
        self.source_files_ = _files_of(X)
        return self

    def _reference_rotvec(self, recordings):
        ref = self.orientation_reference
        if ref is None:
            return None
        if isinstance(ref, str):  # "mean"
            quats = np.concatenate([r.quaternion for r in recordings])
            return Rotation.from_quat(quats).mean().as_rotvec()
        q = np.asarray(ref, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-6:
            raise ValueError(
                "orientation_reference must be 'mean', None or a quaternion (x, y, z, w) of "
                f"shape (4,); found {ref!r}."
            )
        return Rotation.from_quat(q).as_rotvec()

    def _states(self, recordings):
        pos, quat, hand = self._resample(recordings)
        if self.state == "quaternion":
            orientation = continuous_sign(quat, axis=-2)
        else:
            orientation = continuous_rotvec(quat, self.reference_rotvec_)
        parts = [pos * self.position_scale, orientation]
        parts += [] if hand is None else [hand[..., None]]
        return np.concatenate(parts, axis=-1)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Learn the orientation reference, durations, workspace and hand range.

        Parameters
        ----------
        X : sequence of recordings
            Files (``rostopic echo -p`` CSV, plain CSV, ROS bag), pandas DataFrames of a log,
            ``(endpoint, hand_log)`` pairs, arrays ``(n_samples, 9)`` or dicts; or an array
            ``(n_recordings, n_samples, 9)``.
        y : None
            Ignored.

        Returns
        -------
        self : SawyerTrajectoryAdapter
        """
        return self._fit(self._read(X), X)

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
        return self._fit(recordings, X)._states(recordings)

    def transform(self, X):
        """Resample recordings into state trajectories ``[x, y, z, rx, ry, rz, hand]``.

        Parameters
        ----------
        X : sequence of recordings
            As for :meth:`fit`.

        Returns
        -------
        states : ndarray of shape (n_recordings, n_steps, 7), or (..., 6) when ``hand=None``
            Positions (times ``position_scale``), continuous rotation vectors (radians) and the
            hand signal at ``n_steps`` instants of normalised time.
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
        poses : ndarray of shape (n_recordings, n_steps, 9), or (..., 8) when ``hand=None``
            ``time`` (normalised time times each recording's own duration), positions in the
            recordings' unit, Slerp-interpolated quaternions, hand.
        """
        recordings = self._read(X)
        pos, quat, hand = self._resample(recordings)
        grid = np.linspace(0.0, 1.0, self.n_steps)
        t = grid[None, :] * np.array([r.time[-1] for r in recordings])[:, None]
        parts = [t[..., None], pos, quat] + ([] if hand is None else [hand[..., None]])
        return np.concatenate(parts, axis=-1)

    def get_feature_names_out(self, input_features=None):
        """Names of the state features: ``x, y, z, rx, ry, rz`` and the hand column's name.

        Parameters
        ----------
        input_features : None
            Ignored (recordings have no feature names to pass through).

        Returns
        -------
        names : ndarray of str, shape (7,), or (6,) when ``hand=None``
        """
        quaternion = self.state == "quaternion"
        orientation = ["qx", "qy", "qz", "qw"] if quaternion else ["rx", "ry", "rz"]
        names = ["x", "y", "z", *orientation] + ([] if self.hand is None else [self.hand])
        return np.asarray(names, dtype=object)

    def score_features(self):
        """Indices of the state features a score compares: the positions and the hand.

        The rotation vectors (radians) are left out, so that a score never adds them to
        positions (metres, or centimetres with ``position_scale=100``);
        :meth:`~sklearn_tpgmr.compose.TransformedTrajectoryRegressor.score` uses these.

        Returns
        -------
        indices : ndarray of int, shape (4,), or (3,) when ``hand=None``
        """
        return np.array([0, 1, 2] + ([] if self.hand is None else [self._n_features - 1]))

    def set_output(self, *, transform=None):
        """Refuse DataFrame output: states are 3-D, ``(n_recordings, n_steps, n_features)``.

        Parameters
        ----------
        transform : {"default", None}
            ``"default"`` and ``None`` keep NumPy output; ``"pandas"`` and ``"polars"`` are
            refused, since a DataFrame holds a 2-D table.

        Returns
        -------
        self : SawyerTrajectoryAdapter
        """
        if transform not in (None, "default"):
            raise ValueError(
                f"set_output(transform={transform!r}) is not supported: the adapter returns 3-D "
                "state trajectories (n_recordings, n_steps, n_features), which a DataFrame "
                "cannot hold. Keep NumPy output and build a table yourself, e.g. "
                "pd.DataFrame(states.reshape(-1, states.shape[-1]), "
                "columns=adapter.get_feature_names_out())."
            )
        return self

    # -- task frames and evaluation ----------------------------------------------------------
    def frames_from_pose(self, position, orientation=None):
        """Task frames at object poses, in the state's unit (positions times ``position_scale``).

        The one way to give frames an orientation that keeps frames and states in the same
        unit; :func:`sklearn_tpgmr.frames.from_pose` knows nothing of ``position_scale``.

        Parameters
        ----------
        position : array-like of shape (..., 3)
            Frame origins in the recordings' unit.
        orientation : array-like of shape (..., 4), scipy Rotation or None, default=None
            Frame orientations as quaternions ``(x, y, z, w)`` (or a Rotation); ``None`` for
            identity. They rotate the position block; orientation and hand stay unchanged.

        Returns
        -------
        frames : ndarray of shape (..., 8, 8), or (..., 7, 7) when ``hand=None``

        Examples
        --------
        >>> import numpy as np
        >>> from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
        >>> adapter = SawyerTrajectoryAdapter(position_scale=100.0)   # states in cm
        >>> quarter_turn = [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]        # about z
        >>> F = adapter.frames_from_pose([0.6, 0.1, 0.0], quarter_turn)
        >>> F[:3, 7].round(6).tolist(), F[:2, :2].round(6).tolist()
        ([60.0, 10.0, 0.0], [[0.0, -1.0], [1.0, 0.0]])
        """
        p = np.asarray(position, dtype=float)
        if p.ndim < 1 or p.shape[-1] != 3:
            raise ValueError(f"position must have shape (..., 3); found {p.shape}.")
        if not np.all(np.isfinite(p)):
            raise ValueError("frame positions must be finite; found NaN or inf.")
        rotation = None
        if orientation is not None:
            if not hasattr(orientation, "as_matrix"):
                q = np.asarray(orientation, dtype=float)
                if q.shape[-1:] != (4,) or not np.all(np.isfinite(q)):
                    raise ValueError(
                        f"orientation must be quaternions (x, y, z, w) of shape (..., 4); found "
                        f"{q.shape}."
                    )
                if np.any(np.linalg.norm(q, axis=-1) < 1e-6):
                    raise ValueError("orientation holds a zero quaternion.")
                orientation = Rotation.from_quat(q.reshape(-1, 4))
            rotation = orientation.as_matrix().reshape(p.shape[:-1] + (3, 3))
        return from_pose(p * self.position_scale, rotation, n_extra_dims=self._n_features - 3)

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
            the orientation and hand (``(n, P, 7, 7)`` when ``hand=None``).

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
        return self.frames_from_pose(np.concatenate(parts, axis=1))

    def critical_points(self, trajectories):
        """Start, grab and place points at ``hand_threshold``.

        See :func:`~sklearn_tpgmr.metrics.critical_points` (with this adapter's ``state``).

        Parameters
        ----------
        trajectories : array-like of shape (..., n_steps, 7 or 8) or (..., n_steps, 9)
            States (8 columns with ``state="quaternion"``) or poses.

        Returns
        -------
        points : sklearn.utils.Bunch
            ``position`` (..., 3, 3), ``orientation`` (..., 3, 4), ``index`` (..., 3),
            ``found`` (..., 3), ``names``.
        """
        if self.hand is None:
            raise ValueError(
                "critical_points needs the hand signal (grab and place are where it crosses "
                "hand_threshold); this adapter reads recordings without a gripper (hand=None)."
            )
        return critical_points(trajectories, threshold=self.hand_threshold, state=self.state)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False
        tags.input_tags.three_d_array = True
        tags.input_tags.string = True
        return tags


def _files_of(X):
    """The files among the recordings of ``X`` (also the logs of pairs), as strings."""
    items = [] if is_path(X) or isinstance(X, dict) else list(X)  # X as read_many took it
    files = []
    for item in items:
        for part in item if isinstance(item, tuple) else (item,):
            if is_path(part):
                files.append(str(part))
    return files
