"""What a generated trajectory needs before a robot replays it (private).

The hand command clipped or thresholded, the start blended onto the robot's current pose, the
workspace check, and the replay CSV: fixed precisions that a controller reads (µm positions,
1e-9 quaternions), files written only where nothing would be lost.
"""

import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from sklearn.utils import Bunch

from ._raw import fail, is_path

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


def replay_files(path, n, *, protected=(), overwrite=False):
    """The files ``n`` trajectories go to, refusing to lose anything without ``overwrite``."""
    if is_path(path):
        target = Path(path)
        if target.suffix == ".csv" and n == 1:
            files = [target]
        elif target.suffix == ".csv":
            raise ValueError(
                f"path is one file ({target}) for {n} trajectories; give a directory or a list "
                "of file names."
            )
        else:
            files = [target / f"demo_{m:03d}.csv" for m in range(n)]
    else:
        files = [Path(p) for p in path]
        if len(files) != n:
            raise ValueError(f"path lists {len(files)} files for {n} trajectories.")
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
