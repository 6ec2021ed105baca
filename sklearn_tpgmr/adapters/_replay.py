"""What a generated trajectory needs before a robot replays it (private).

The hand command clipped or thresholded, the start blended onto the robot's current pose, the
workspace check, and the replay CSV: fixed precisions that a controller reads (µm positions,
1e-9 quaternions), files written only where nothing would be lost.
"""

import numbers
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from sklearn.utils import Bunch
from sklearn.utils.validation import check_is_fitted

from ..manifold import continuous_sign
from ._raw import fail, is_path
from .rotations import quaternions_from_rotvec

#: Columns of the replay CSV and their formats: time in ns, positions in µm (for metres),
#: quaternions to 1e-9, the hand to 1e-6 (or the 0 / 1 command when thresholded), velocities
#: in µm/s.
REPLAY_FORMATS = {
    "time": "%.9f",
    "position": "%.6f",
    "quaternion": "%.9f",
    "hand": "%.6f",
    "velocity": "%.6f",
}


def hand_command(hand, how, low, high, threshold):
    """The hand signal as replayed: ``"raw"``, ``"clip"`` to ``[low, high]``, or ``"threshold"``
    (``high`` above ``threshold``, else ``low``)."""
    if how == "clip":
        return np.clip(hand, low, high)
    if how == "threshold":
        return np.where(hand > threshold, high, low)
    return hand


def blend_start(position, quaternion, start, n_blend):
    """Trajectories moved to begin at ``start``, the offset fading out over ``n_blend`` steps.

    The offset between the start pose and each trajectory's first pose is added in full at the
    first step and faded with a raised cosine to nothing at step ``n_blend``: positions by
    adding the offset, orientations by applying the fraction of the correcting rotation
    (``(R_start R_0^-1)^w``).
    """
    T = position.shape[-2]
    k = np.arange(T)
    w = np.where(k < n_blend, 0.5 * (1 + np.cos(np.pi * k / max(n_blend, 1))), 0.0)
    position = position + w[None, :, None] * (start[:3] - position[:, :1])
    if start.shape[0] == 7:
        n = quaternion.shape[0]
        first = Rotation.from_quat(quaternion[:, 0])
        correction = (Rotation.from_quat(start[3:]) * first.inv()).as_rotvec()  # (n, 3)
        partial = Rotation.from_rotvec((w[None, :, None] * correction[:, None]).reshape(-1, 3))
        rotated = partial * Rotation.from_quat(quaternion.reshape(-1, 4))
        quaternion = rotated.as_quat().reshape(n, T, 4)
    return position, quaternion


def workspace_excursions(position, low, high, table_height):
    """Per trajectory, the first step outside the box ``[low, high]`` (or below the table).

    Returns
    -------
    report : Bunch
        ``outside`` (n,) bool, ``step`` (n,) first step outside (-1 if none), ``excursion``
        (n,) the largest distance outside over the trajectory, ``axis`` (n,) the coordinate
        ("x", "y", "z" or "table") of that largest excursion.
    """
    below = low - position
    above = position - high
    out = np.maximum(np.maximum(below, above), 0.0)  # (n, T, 3)
    names = ["x", "y", "z"]
    if table_height is not None:
        out = np.concatenate([out, np.maximum(table_height - position[..., 2:3], 0.0)], axis=-1)
        names.append("table")
    any_out = np.any(out > 0, axis=-1)  # (n, T)
    worst = out.reshape(out.shape[0], -1).argmax(axis=1)
    return Bunch(
        outside=any_out.any(axis=1),
        step=np.where(any_out.any(axis=1), any_out.argmax(axis=1), -1),
        excursion=out.reshape(out.shape[0], -1).max(axis=1),
        axis=np.asarray(names)[worst % len(names)],
        worst_step=worst // len(names),
    )


def workspace_message(report, margin, table_height):
    bad = np.flatnonzero(report.outside)
    shown = "; ".join(
        f"trajectory {m}: from step {report.step[m]}, {report.excursion[m]:.4g} beyond the "
        + ("table plane" if report.axis[m] == "table" else f"box in {report.axis[m]}")
        + f" at step {report.worst_step[m]}"
        for m in bad[:5]
    )
    table = "" if table_height is None else f" and above the table at z = {table_height:g}"
    return (
        f"{bad.size} of {report.outside.size} generated trajectories leave the workspace (the "
        f"demonstrated positions' bounding box grown by {margin:g}{table}): {shown}"
        + ("; ..." if bad.size > 5 else ".")
    )


def _destinations(path, n):
    """The file of each of ``n`` trajectories: ``path`` itself (one ``.csv``), files
    ``demo_000.csv``, ... in the directory ``path``, or the files ``path`` lists."""
    if not is_path(path):
        files = [Path(p) for p in path]
        if len(files) != n:
            raise ValueError(f"path lists {len(files)} files for {n} trajectories.")
        return files
    target = Path(path)
    if target.suffix != ".csv":
        return [target / f"demo_{m:03d}.csv" for m in range(n)]
    if n != 1:
        raise ValueError(
            f"path is one file ({target}) for {n} trajectories; give a directory or a list "
            "of file names."
        )
    return [target]


def replay_files(path, n, *, protected=(), overwrite=False):
    """The files ``n`` trajectories go to, refusing to lose anything without ``overwrite``."""
    files = _destinations(path, n)
    resolved = [f.resolve() for f in files]
    if len(set(resolved)) != len(resolved):
        dup = next(f for k, f in enumerate(files) if resolved[k] in resolved[:k])
        raise ValueError(f"path names {dup} more than once: one trajectory would be lost.")
    inputs = {Path(p).resolve() for p in protected}
    for f, r in zip(files, resolved, strict=True):
        if r in inputs:
            raise ValueError(f"path {f} is one of the fitted recordings; it is never overwritten.")
        if r.exists() and not overwrite:
            raise ValueError(f"path {f} exists; pass overwrite=True to replace it.")
    return files


def write_replay(files, columns):
    """Write one CSV per trajectory; ``columns`` = ``[(name, values (n, T), fmt), ...]``.

    Each file is written next to its destination and renamed into place, so that an
    interrupted write leaves no half-written replay file behind.
    """
    header = ",".join(name for name, _, _ in columns)
    fmt = [f for _, _, f in columns]
    for m, file in enumerate(files):
        file.parent.mkdir(parents=True, exist_ok=True)
        table = np.column_stack([values[m] for _, values, _ in columns])
        handle, tmp = tempfile.mkstemp(dir=file.parent, prefix=f".{file.name}.", suffix=".tmp")
        try:
            with os.fdopen(handle, "w") as out:
                np.savetxt(out, table, delimiter=",", header=header, comments="", fmt=fmt)
            os.replace(tmp, file)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    return files


def warn_or_raise(message, strict, source="inverse_transform"):
    if strict:
        raise fail(source, message)
    warnings.warn(f"{source}: {message}", stacklevel=4)


class ReplayMixin:
    """The way back to the robot of :class:`~sklearn_tpgmr.adapters.SawyerTrajectoryAdapter`:
    states to poses (``inverse_transform``), the workspace check, the replay files."""

    def _check_states(self, X):
        S = np.asarray(X, dtype=float)
        single = S.ndim == 2
        S = S[None] if single else S
        names = f"[{', '.join(self.get_feature_names_out())}]"
        if S.ndim != 3 or S.shape[-1] != self._n_features:
            raise ValueError(
                f"X must be state trajectories of shape (n_trajectories, n_steps, "
                f"{self._n_features}) {names}; found shape {np.shape(X)}."
            )
        if not np.all(np.isfinite(S)):
            raise ValueError("X must be finite; found NaN or inf.")
        if self.state == "quaternion" and not (np.linalg.norm(S[..., 3:7], axis=-1) > 1e-6).all():
            raise ValueError("X holds a zero quaternion (columns 3-6); found norm 0.")
        return S, single

    def _check_start(self, start, blend_steps, n_steps):
        start = np.asarray(start, dtype=float).reshape(-1)
        if start.shape not in ((3,), (7,)) or not np.all(np.isfinite(start)):
            raise ValueError(
                "start must be the robot's current pose, a position (3,) or a position and a "
                f"quaternion x, y, z, w (7,), finite; found {start.shape}."
            )
        if start.shape == (7,) and np.linalg.norm(start[3:]) < 1e-6:
            raise ValueError("start's quaternion must not be zero.")
        n_blend = max(n_steps // 10, 1) if blend_steps is None else blend_steps
        if isinstance(n_blend, bool) or not isinstance(n_blend, numbers.Integral) or n_blend < 1:
            raise ValueError(f"blend_steps must be an int >= 1; found {blend_steps!r}.")
        return start, int(n_blend)

    def inverse_transform(
        self, X, *, path=None, velocities=None, start=None, blend_steps=None, overwrite=False
    ):
        """Turn state trajectories back into poses, optionally written as replay CSVs.

        Parameters
        ----------
        X : array-like of shape (n_trajectories, n_steps, 7) or (n_steps, 7)
            State trajectories, e.g. a model's ``predict`` output.
        path : str, path-like or sequence of them, default=None
            Where to write the poses as plain CSVs (``time,x,y,z,qx,qy,qz,qw,hand``, ready to
            replay, at fixed precisions: ns, µm for metre logs, 1e-9 for quaternions): a
            directory (files ``demo_000.csv``, ...) or one file name per trajectory.
        velocities : array-like of shape (n_trajectories, n_steps, 3) or (n_steps, 3), default=None
            Linear velocities of the positions, written as three more columns ``vx, vy, vz``: in
            the states' position unit per second of the poses' time
            (``np.linspace(0, duration_, n_steps)``), e.g. the velocities of a
            :class:`~sklearn_tpgmr.control.LQTracker` plan over those time stamps. Divided by
            ``position_scale`` like the positions.
        start : array-like of shape (3,) or (7,), default=None
            The robot's current pose (position, or position and quaternion ``x, y, z, w``, in
            the recordings' unit): each trajectory is moved to start there, the offset fading
            out over ``blend_steps``, so that the replay does not begin with a jump.
        blend_steps : int, default=None
            Steps over which ``start``'s offset fades out; ``None`` is a tenth of the steps.
        overwrite : bool, default=False
            Replace existing files at ``path``. Two trajectories are never written to one file,
            and a fitted recording is never overwritten.

        Returns
        -------
        poses : ndarray of shape (n_trajectories, n_steps, 9) or (n_steps, 9)
            ``time`` (``np.linspace(0, duration_, n_steps)``), positions in the recordings' unit,
            unit quaternions ``(x, y, z, w)`` (sign-continuous, first with ``w >= 0``), hand as
            ``hand_output`` says; without the hand column when ``hand=None``; three more
            columns ``vx, vy, vz`` with ``velocities``.

        Warns
        -----
        UserWarning
            When a position leaves the workspace (``workspace="warn"``; ``"raise"`` raises a
            ``ValueError`` instead), naming the trajectory, the step and the excursion.
        """
        check_is_fitted(self)
        S, single = self._check_states(X)
        n, T, _ = S.shape
        files = None
        if path is not None:  # refused before any work, so nothing is half written
            files = replay_files(path, n, protected=self.source_files_, overwrite=overwrite)
        position = S[..., :3] / self.position_scale
        pose_state = self.state == "quaternion"  # unit quaternions in columns 3-6
        if pose_state:
            q = S[..., 3:7]
            quaternion = continuous_sign(q / np.linalg.norm(q, axis=-1, keepdims=True), axis=-2)
        else:
            quaternion = quaternions_from_rotvec(S[..., 3:6])
        if start is not None:
            start, n_blend = self._check_start(start, blend_steps, T)
            position, quaternion = blend_start(position, quaternion, start, n_blend)
            if pose_state:
                quaternion = continuous_sign(quaternion, axis=-2)
            else:
                quaternion = quaternions_from_rotvec(
                    Rotation.from_quat(quaternion.reshape(-1, 4)).as_rotvec().reshape(n, T, 3)
                )
        t = np.broadcast_to(np.linspace(0.0, self.duration_, T), (n, T))
        columns = {"time": t[..., None], "position": position, "quaternion": quaternion}
        if self.hand is not None:
            low, high = self.hand_range_
            columns["hand"] = hand_command(
                S[..., self._n_features - 1 :], self.hand_output, low, high, self.hand_threshold
            )
        if velocities is not None:
            columns["velocity"] = self._velocities(velocities, S.shape)
        if self.workspace != "ignore":
            self.check_workspace(position, strict=self.workspace == "raise")
        poses = np.concatenate(list(columns.values()), axis=-1)
        if files is not None:
            write_replay(files, self._replay_columns(columns))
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

    def _replay_columns(self, columns):
        """``[(name, values (n, T), fmt), ...]`` of the replay CSV, in the plain layout."""
        names = {
            "time": ["time"],
            "position": ["x", "y", "z"],
            "quaternion": ["qx", "qy", "qz", "qw"],
            "hand": [self.hand],
            "velocity": ["vx", "vy", "vz"],
        }
        out = []
        for kind, values in columns.items():
            fmt = REPLAY_FORMATS[kind]
            if kind == "hand" and self.hand_output == "threshold":
                fmt = "%.9g"  # the command's levels, as they are
            out += [(name, values[..., k], fmt) for k, name in enumerate(names[kind])]
        return out

    def check_workspace(self, positions, *, strict=False):
        """Check generated positions against the demonstrated workspace.

        The workspace is the bounding box of every demonstrated position grown by
        ``workspace_margin`` on each side, and, with ``table_height``, the half-space above the
        table plane.

        Parameters
        ----------
        positions : array-like of shape (n_trajectories, n_steps, 3) or (n_steps, 3)
            Positions in the recordings' unit (the ``x, y, z`` columns of ``inverse_transform``).
        strict : bool, default=False
            Raise instead of warning.

        Returns
        -------
        report : sklearn.utils.Bunch
            ``outside`` (n,) whether each trajectory leaves the workspace, ``step`` the first
            step outside (-1 if none), ``excursion`` the largest distance outside, ``axis`` its
            coordinate (``"x"``, ``"y"``, ``"z"`` or ``"table"``), ``worst_step`` where.

        Raises
        ------
        ValueError
            With ``strict=True``, when a trajectory leaves the workspace.
        """
        check_is_fitted(self)
        p = np.asarray(positions, dtype=float)
        p = p[None] if p.ndim == 2 else p
        if p.ndim != 3 or p.shape[-1] != 3:
            raise ValueError(
                "positions must have shape (n_trajectories, n_steps, 3); found "
                f"{np.shape(positions)}."
            )
        margin = self.workspace_margin
        report = workspace_excursions(
            p, self.workspace_low_ - margin, self.workspace_high_ + margin, self.table_height
        )
        if report.outside.any():
            message = workspace_message(report, margin, self.table_height)
            warn_or_raise(message, strict)
        return report
