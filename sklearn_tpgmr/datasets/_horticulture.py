"""A simulated horticultural sorting study with a Sawyer arm (paper section V-C).

The paper's real-world data (36 novices, 3 demonstrations each, picking plants from a 10 x 10
tray and dropping them in a bucket) was never published. This generator produces a stand-in with
the same structure, in the Sawyer recording layout the adapter reads, and with the weaknesses of
novice teaching the paper describes: each participant's demonstrations bunch up in parts of the
tray, speed is uneven, the wrist orientation wanders and the sensors are noisy.
"""

import json
import numbers
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation
from sklearn.utils import Bunch, check_random_state

from .._compat import canonical_quaternions
from .._validation import check_positive_int
from ..adapters.recordings import PLAIN_COLUMNS, write_recording

__all__ = ["make_horticulture", "load_horticulture"]

# Geometry in the Sawyer base frame (metres). Tray rows run along x, columns along y.
_TRAY_CENTRE = np.array([0.70, 0.10, -0.05])  # top of the pots at the tray's centre
_TRAY_PITCH = 0.045  # cell spacing of a 100-cell tray
_TRAY_SHAPE = (10, 10)
_BUCKET = np.array([0.30, -0.55, -0.15])  # centre of the bucket's rim
_HOME = np.array([0.45, 0.20, 0.30])
_HOME_QUAT = np.array([0.0, 1.0, 0.0, 0.0])  # gripper pointing down (pi about y)

# Participants' styles: how their three demonstrations cover the tray.
_STYLES = ("clustered", "two-groups", "spread")
_STYLE_P = (0.45, 0.35, 0.20)

# Nominal phase durations (s): to pre-grasp, descend, grasp dwell, lift, transfer, place dwell,
# retreat. The hand closes half-way through the grasp dwell and opens half-way through the place
# dwell.
_PHASES = np.array([2.5, 1.2, 0.8, 1.0, 2.5, 0.6, 0.5])


def _tray():
    i, j = np.meshgrid(np.arange(_TRAY_SHAPE[0]), np.arange(_TRAY_SHAPE[1]), indexing="ij")
    offsets = np.stack(
        [
            (i - (_TRAY_SHAPE[0] - 1) / 2) * _TRAY_PITCH,
            (j - (_TRAY_SHAPE[1] - 1) / 2) * _TRAY_PITCH,
            np.zeros(i.shape),
        ],
        axis=-1,
    )
    return (_TRAY_CENTRE + offsets).reshape(-1, 3)


def _cells_near(rng, centre, k, radius=1):
    """``k`` distinct tray cells within ``radius`` rows/columns of ``centre`` (grown if needed)."""
    rows, cols = _TRAY_SHAPE
    while True:
        r0, r1 = max(centre[0] - radius, 0), min(centre[0] + radius, rows - 1)
        c0, c1 = max(centre[1] - radius, 0), min(centre[1] + radius, cols - 1)
        cells = [r * cols + c for r in range(r0, r1 + 1) for c in range(c0, c1 + 1)]
        if len(cells) >= k:
            return list(rng.choice(cells, size=k, replace=False))
        radius += 1


def _choose_plants(rng, style, n_repeats):
    rows, cols = _TRAY_SHAPE
    if style == "spread":
        return list(rng.choice(rows * cols, size=n_repeats, replace=False))
    if style == "clustered":
        centre = (rng.integers(rows), rng.integers(cols))
        return _cells_near(rng, centre, n_repeats)
    # two groups at opposite ends of the tray (the paper's Fig. 6: top and bottom portions)
    along = rng.integers(2)  # split along rows or along columns
    size = (rows, cols)[along]
    lo, hi = rng.integers(0, 2), rng.integers(size - 2, size)
    across = (cols, rows)[along]
    o1 = rng.integers(across)
    o2 = int(np.clip(o1 + rng.integers(-2, 3), 0, across - 1))
    ends = [(lo, o1), (hi, o2)] if along == 0 else [(o1, lo), (o2, hi)]
    first = int(np.ceil(n_repeats / 2))
    picks = _cells_near(rng, ends[0], first) + _cells_near(rng, ends[1], n_repeats - first)
    return [int(c) for c in rng.permutation(picks)]


def _min_jerk(s):
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def _smooth_noise(rng, n, dims, std, width):
    """Gaussian-smoothed white noise ``(n, dims)`` with standard deviation ``std`` (expected)."""
    if std == 0:
        return np.zeros((n, dims))
    width = max(width, 1.0)
    pad = int(np.ceil(4 * width))  # filter a longer stretch: no edge effects in the kept part
    w = gaussian_filter1d(rng.standard_normal((n + 2 * pad, dims)), width, axis=0)[pad : pad + n]
    # smoothing unit white noise with a Gaussian of width s leaves variance 1 / (2 sqrt(pi) s)
    return std * np.sqrt(2.0 * np.sqrt(np.pi) * width) * w


def _demo(rng, plant, p, rate, sensor_noise, orientation_noise):
    """One recording ``(n_samples, 9)`` for the plant at ``plant`` and participant style ``p``."""
    up = np.array([0.0, 0.0, 1.0])
    grasp = plant + p["grasp_offset"] + rng.normal(0.0, 0.003, 3) * [1, 1, 0.5]
    grasp[2] = plant[2] + p["grasp_height"] + rng.normal(0.0, 0.003)
    lift = grasp + up * p["lift_height"] + rng.normal(0.0, 0.01, 3)
    place = _BUCKET + p["place_offset"] + up * p["place_height"] + rng.normal(0.0, 0.02, 3)
    via = np.stack(  # phase k runs from via[k] to via[k + 1]
        [
            _HOME + rng.normal(0.0, 0.002, 3),
            grasp + up * p["approach_height"] + rng.normal(0.0, 0.012, 3) * [1, 1, 0.3],
            grasp,
            grasp,  # grasp dwell
            lift,
            place,
            place,  # place dwell
            place + up * 0.03 + rng.normal(0.0, 0.005, 3),  # retreat
        ]
    )
    # Uneven speed: each phase's duration scaled by the participant's pace and a random factor.
    durations = _PHASES * p["pace"] * np.exp(rng.normal(0.0, 0.3, _PHASES.shape[0]))
    edges = np.concatenate([[0.0], np.cumsum(durations)])
    total = edges[-1]
    n = int(np.floor(total * rate)) + 1
    t = (np.arange(n) + rng.uniform(-0.2, 0.2, n)) / rate
    t[0] = 0.0
    t = np.clip(t, 0.0, total)  # still strictly increasing: the jitter is under half a period
    phase = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, _PHASES.shape[0] - 1)
    tau = np.clip((t - edges[phase]) / durations[phase], 0.0, 1.0)
    # Hesitant, uneven progress within each phase: a random monotone warp of the phase's time.
    warp = rng.uniform(-0.8, 0.8, _PHASES.shape[0])[phase]
    tau = tau - warp * np.sin(2 * np.pi * tau) / (2 * np.pi)
    s = _min_jerk(tau)[:, None]
    pos = via[phase] + s * (via[phase + 1] - via[phase])
    # Curved free-space moves: a sideways bow on the approach, an arc up over the transfer.
    bow = np.sin(np.pi * tau)[:, None]
    pos += np.where((phase == 0)[:, None], bow * p["approach_bow"], 0.0)
    pos += np.where(
        (phase == 4)[:, None], bow * (p["transfer_arc"] + rng.normal(0.0, 0.02, 3)), 0.0
    )
    # A novice's hand wobble (smooth, a few mm): none at the home pose (the arm starts there,
    # still), damped while holding still at the grasp.
    settle = np.minimum(t / 0.5, 1.0)[:, None]
    wobble = _smooth_noise(rng, n, 3, p["wobble"], 0.4 * rate) * settle
    still = ((phase == 2) | ((phase == 1) & (tau > 0.8)))[:, None]
    pos += np.where(still, 0.2, 1.0) * wobble
    # Orientation: pointing down, turned about the vertical as the task goes, tilted by the
    # participant's habit and a wandering wrist.
    yaw_via = np.array(
        [
            0.0,
            p["yaw_grasp"],
            p["yaw_grasp"],
            p["yaw_grasp"],
            p["yaw_grasp"],
            p["yaw_place"],
            p["yaw_place"],
            p["yaw_place"],
        ]
    )
    yaw = yaw_via[phase] + s[:, 0] * (yaw_via[phase + 1] - yaw_via[phase])
    tilt = (p["tilt"] + _smooth_noise(rng, n, 2, orientation_noise, 0.5 * rate)) * settle
    wrist = Rotation.from_rotvec(np.column_stack([tilt, np.zeros(n)]))
    rot = Rotation.from_euler("z", yaw[:, None]) * wrist * Rotation.from_quat(_HOME_QUAT)
    # Sensor noise on the measured pose.
    pos = pos + rng.normal(0.0, sensor_noise, pos.shape)
    rot = Rotation.from_rotvec(rng.normal(0.0, np.radians(0.1), (n, 3))) * rot
    quat = canonical_quaternions(rot)  # as a controller reports it: w >= 0, so signs flip
    closes = edges[2] + 0.5 * durations[2]
    opens = edges[5] + 0.5 * durations[5]
    hand = ((t >= closes) & (t < opens)).astype(float)
    return np.column_stack([t, pos, quat, hand])


def _participant(rng):
    style = _STYLES[rng.choice(len(_STYLES), p=_STYLE_P)]
    return style, dict(
        grasp_offset=np.append(rng.normal(0.0, 0.006, 2), 0.0),
        grasp_height=rng.uniform(0.015, 0.04),
        approach_height=rng.uniform(0.06, 0.15),
        lift_height=rng.uniform(0.12, 0.25),
        place_height=rng.uniform(0.10, 0.25),
        place_offset=np.append(rng.normal(0.0, 0.03, 2), 0.0),
        approach_bow=np.append(rng.normal(0.0, 0.03, 2), rng.uniform(0.0, 0.05)),
        transfer_arc=np.array([0.0, 0.0, rng.uniform(0.0, 0.08)]),
        yaw_grasp=np.radians(rng.normal(0.0, 20.0)),
        yaw_place=np.radians(rng.normal(-45.0, 20.0)),
        tilt=np.radians(rng.normal(0.0, 4.0, 2)),
        pace=rng.uniform(0.7, 1.5),
        wobble=rng.uniform(0.002, 0.006),
    )


def _check_nonneg(value, name):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not value >= 0:
        raise ValueError(f"{name} must be a float >= 0; found {value!r}.")
    return float(value)


def make_horticulture(
    n_participants=36,
    n_repeats=3,
    random_state=None,
    *,
    directory=None,
    overwrite=False,
    rate=100.0,
    sensor_noise=0.0005,
    orientation_noise=3.0,
):
    """Generate a simulated horticultural sorting study: novices teaching a Sawyer arm.

    A stand-in for the paper's unpublished real-world data set (Sena et al. 2019, section V-C):
    ``n_participants`` novices each give ``n_repeats`` kinesthetic demonstrations of picking a
    plant from a 10 x 10 tray and dropping it in a bucket. Every demonstration starts at the home
    pose (gripper pointing down), moves to a point above the plant, descends, closes the hand,
    lifts, moves to above the bucket and opens the hand, then retreats a little.

    Novice behaviour:

    - coverage: each participant's plants are ``"clustered"`` (all in one 3 x 3 patch of the
      tray), in ``"two-groups"`` at opposite ends of the tray, or ``"spread"`` over it
      (probabilities 0.45, 0.35, 0.2), so that many demonstration sets leave most of the tray
      unseen;
    - a personal way of doing the task: approach, lift and drop heights, a consistent grasp
      offset from the plant, wrist yaw at the grasp and over the bucket, a tilt habit, a pace;
    - uneven speed: phase durations vary (log-normal, 30 %) and progress within a phase is
      randomly time-warped; curved, wobbly free-space moves;
    - orientation noise (a wandering wrist, ``orientation_noise`` degrees) and sensor noise on
      the logged pose (``sensor_noise`` metres, 0.1 degree);
    - the logged quaternions have ``w >= 0`` as a controller reports them, so with the gripper
      pointing down (rotation angle near π) their sign flips often.

    Parameters
    ----------
    n_participants : int, default=36
        Number of participants (the paper had 36).
    n_repeats : int, default=3
        Demonstrations per participant (the paper had 3), at most 9.
    random_state : int, RandomState instance or None, default=None
        Seeds everything; an int gives the same study every call.
    directory : str or path-like, default=None
        Also write the study there: ``participant_XX/demo_Y.csv`` (plain CSV ``time,x,y,z,qx,
        qy,qz,qw,hand``) and ``study.json`` (layout, targets, styles, file names), readable by
        :func:`load_horticulture`. A directory already holding a study (its ``study.json``) is
        refused unless ``overwrite=True``.
    overwrite : bool, default=False
        Replace the study in ``directory``: its manifest and the recordings it lists.
    rate : float, default=100.0
        Sampling rate of the recordings (Hz), with 20 % jitter on the time stamps.
    sensor_noise : float, default=0.0005
        Standard deviation (m) of white noise on the logged positions.
    orientation_noise : float, default=3.0
        Standard deviation (degrees) of the smooth wandering of the wrist's tilt.

    Returns
    -------
    study : sklearn.utils.Bunch
        - ``recordings``: list (n_participants) of lists (n_repeats) of arrays
          (n_samples_i, 9), columns ``time`` (s, from 0), ``x, y, z`` (m), ``qx, qy, qz, qw``,
          ``hand`` (0 open, 1 closed): what
          :class:`~sklearn_tpgmr.adapters.SawyerTrajectoryAdapter` reads;
        - ``targets``: (n_participants, n_repeats, 3), the demonstrated plants' positions;
        - ``target_index``: (n_participants, n_repeats), their indices into ``tray``;
        - ``tray``: (100, 3) plant positions (row-major, rows along x); ``bucket``: (3,) centre
          of the bucket's rim; ``home``: (3,) start position; ``home_orientation``: (4,)
          quaternion;
        - ``style``: list of each participant's coverage style;
        - ``columns``: the recordings' column names; ``files``: the written CSVs (nested like
          ``recordings``) or None; ``DESCR``.

    See Also
    --------
    load_horticulture : read a study written to a directory (or real data in that layout).
    sklearn_tpgmr.adapters.SawyerTrajectoryAdapter : recordings to states, frames, critical points.

    Examples
    --------
    >>> from sklearn_tpgmr.datasets import make_horticulture
    >>> study = make_horticulture(n_participants=2, random_state=0)
    >>> len(study.recordings), len(study.recordings[0]), study.recordings[0][0].shape[1]
    (2, 3, 9)
    >>> study.targets.shape, study.tray.shape
    ((2, 3, 3), (100, 3))
    """
    n_participants = check_positive_int(n_participants, "n_participants")
    n_repeats = check_positive_int(n_repeats, "n_repeats")
    if n_repeats > 9:
        raise ValueError(f"n_repeats must be at most 9 (one 3 x 3 patch); found {n_repeats}.")
    if isinstance(rate, bool) or not isinstance(rate, numbers.Real) or not rate >= 5:
        raise ValueError(f"rate must be a float >= 5 (Hz); found {rate!r}.")
    _check_target(directory, overwrite)
    sensor_noise = _check_nonneg(sensor_noise, "sensor_noise")
    orientation_noise = np.radians(_check_nonneg(orientation_noise, "orientation_noise"))
    rng = check_random_state(random_state)
    gen = np.random.default_rng(rng.randint(2**32 - 1, dtype=np.int64))

    tray = _tray()
    recordings, index, styles = [], [], []
    for _ in range(n_participants):
        style, p = _participant(gen)
        cells = _choose_plants(gen, style, n_repeats)
        recordings.append(
            [_demo(gen, tray[c], p, float(rate), sensor_noise, orientation_noise) for c in cells]
        )
        index.append(cells)
        styles.append(style)
    index = np.array(index, dtype=int)
    study = Bunch(
        recordings=recordings,
        targets=tray[index],
        target_index=index,
        tray=tray,
        bucket=_BUCKET.copy(),
        home=_HOME.copy(),
        home_orientation=_HOME_QUAT.copy(),
        style=styles,
        columns=PLAIN_COLUMNS,
        files=None,
        DESCR=(
            "Simulated horticultural sorting study (sklearn_tpgmr.datasets.make_horticulture): "
            f"{n_participants} participants x {n_repeats} demonstrations at {rate:g} Hz; 10 x 10 "
            f"tray ({_TRAY_PITCH * 100:g} cm pitch), bucket, home pose pointing down; styles "
            f"{ {s: styles.count(s) for s in _STYLES} }."
        ),
    )
    if directory is not None:
        study.files = _write_study(study, Path(directory))
    return study


def _check_target(directory, overwrite):
    """Refuse, before any work, to write over a study unless ``overwrite``."""
    if directory is not None and not overwrite and (Path(directory) / "study.json").exists():
        raise FileExistsError(
            f"{Path(directory) / 'study.json'} exists: {directory} already holds a study. Pass "
            "overwrite=True to replace it, or choose another directory."
        )


def _write_study(study, directory):
    directory.mkdir(parents=True, exist_ok=True)
    files, demos = [], []
    for i, recs in enumerate(study.recordings):
        row = []
        for r, rec in enumerate(recs):
            rel = Path(f"participant_{i:02d}") / f"demo_{r}.csv"
            write_recording(directory / rel, rec)
            row.append(directory / rel)
            demos.append(
                dict(
                    participant=i,
                    repeat=r,
                    file=rel.as_posix(),
                    target=study.targets[i, r].tolist(),
                    target_index=int(study.target_index[i, r]),
                )
            )
        files.append(row)
    manifest = dict(
        description=study.DESCR,
        columns=list(study.columns),
        tray=study.tray.tolist(),
        bucket=study.bucket.tolist(),
        home=study.home.tolist(),
        home_orientation=study.home_orientation.tolist(),
        style=study.style,
        demos=demos,
    )
    (directory / "study.json").write_text(json.dumps(manifest, indent=1))
    return files


def _check_layout(path, demos):
    """The study's (n_participants, n_repeats), if the entries can fill that table.

    Checked before the tables are allocated, so that a manifest naming participant 300,000,000
    fails at once instead of allocating gigabytes.
    """
    try:
        indices = np.array([(int(d["participant"]), int(d["repeat"])) for d in demos])
    except KeyError as exc:
        raise ValueError(
            f"{path}: a demonstration entry lacks the key {exc.args[0]!r} (each needs "
            "'participant', 'repeat', 'file' and 'target')."
        ) from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise ValueError(f"{path}: a demonstration entry is malformed ({exc}).") from None
    if indices.min() < 0:
        raise ValueError(
            f"{path}: participant and repeat indices must be >= 0; found {indices.min()}."
        )
    n_participants, n_repeats = (int(n) + 1 for n in indices.max(axis=0))
    if n_participants * n_repeats > len(demos):
        raise ValueError(
            f"{path}: the entries name participants up to {n_participants - 1} and repeats up to "
            f"{n_repeats - 1}, a {n_participants} x {n_repeats} study, but list only "
            f"{len(demos)} demonstrations."
        )
    return n_participants, n_repeats


def load_horticulture(directory):
    """Read a study written by :func:`make_horticulture` (or real data laid out the same way).

    ``study.json`` holds the layout (``tray`` positions, ``bucket``, ``home``) and one entry per
    demonstration (``participant``, ``repeat``, ``file`` relative to the directory, ``target``
    position, optional ``target_index``). A ``file`` may be anything the Sawyer adapter reads: a
    plain or ``rostopic echo -p`` CSV, a bag, or a pair ``[endpoint_csv, hand_csv]``.

    Parameters
    ----------
    directory : str or path-like

    Returns
    -------
    study : sklearn.utils.Bunch
        As :func:`make_horticulture`'s, except that ``recordings`` holds the files' paths
        (strings, or tuples for pairs) for the adapter to read.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np
    >>> from sklearn_tpgmr.adapters import read_recording
    >>> from sklearn_tpgmr.datasets import load_horticulture, make_horticulture
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     made = make_horticulture(n_participants=2, random_state=0, directory=tmp)
    ...     study = load_horticulture(tmp)
    ...     first = read_recording(study.recordings[0][0])
    >>> len(study.recordings), len(study.recordings[0]), study.style == made.style
    (2, 3, True)
    >>> np.allclose(first, made.recordings[0][0]), np.array_equal(study.targets, made.targets)
    (True, True)
    """
    directory = Path(directory)
    path = directory / "study.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (is {directory} a study directory?).")
    try:
        manifest = json.loads(path.read_text())
        demos = manifest["demos"]
        tray, bucket, home = (
            np.asarray(manifest[k], dtype=float) for k in ("tray", "bucket", "home")
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a study manifest ({exc!r}).") from None
    if not isinstance(demos, list) or not demos:
        raise ValueError(f"{path}: 'demos' must be a non-empty list of demonstration entries.")
    n_participants, n_repeats = _check_layout(path, demos)
    try:
        recordings = [[None] * n_repeats for _ in range(n_participants)]
        targets = np.full((n_participants, n_repeats, 3), np.nan)
        index = np.full((n_participants, n_repeats), -1)
        for d in demos:
            i, r = int(d["participant"]), int(d["repeat"])
            f = d["file"]
            recordings[i][r] = (
                tuple(str(directory / x) for x in f) if isinstance(f, list) else str(directory / f)
            )
            targets[i, r] = d["target"]
            index[i, r] = int(d.get("target_index", -1))
    except KeyError as exc:
        raise ValueError(
            f"{path}: a demonstration entry lacks the key {exc.args[0]!r} (each needs "
            "'participant', 'repeat', 'file' and 'target')."
        ) from None
    except (ValueError, TypeError, IndexError, AttributeError) as exc:
        raise ValueError(f"{path}: a demonstration entry is malformed ({exc}).") from None
    missing = [
        (i, r) for i in range(n_participants) for r in range(n_repeats) if recordings[i][r] is None
    ]
    if missing:
        raise ValueError(f"{path}: no demonstration for (participant, repeat) {missing[:5]}.")
    return Bunch(
        recordings=recordings,
        targets=targets,
        target_index=index,
        tray=tray,
        bucket=bucket,
        home=home,
        home_orientation=np.asarray(manifest.get("home_orientation", _HOME_QUAT), dtype=float),
        style=manifest.get("style", ["unknown"] * n_participants),
        columns=tuple(manifest.get("columns", PLAIN_COLUMNS)),
        files=recordings,
        DESCR=manifest.get("description", f"Horticulture study read from {directory}."),
    )
