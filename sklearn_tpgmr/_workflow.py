"""``python -m sklearn_tpgmr fit`` and ``predict``: from robot logs to a model file to replays.

``fit`` reads recordings (a folder, or files), the object poses of every recording (a CSV:
``recording,object,x,y,z[,qx,qy,qz,qw]``), fits a model behind the Sawyer adapter and writes it
with :func:`sklearn_tpgmr.persistence.dump`; ``--state quaternion`` holds the orientation as a
unit quaternion (the adapter's ``state="quaternion"``) and fits a pose model on it
(``orientation=3``), which the objects' orientations turn. ``predict`` loads it with
:func:`~sklearn_tpgmr.persistence.load`, reads new object poses (one situation per value of the
``recording`` column) and writes one replay CSV per situation, and a PNG preview, checked
against the demonstrated workspace. Bad input ends both with one line ``error: ...`` and exit
status 2, and leaves no file or folder behind.
"""

import argparse
import csv
import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

# What a recording folder may hold: CSV logs, ROS 1 bags, ROS 2 bags (folders with a
# metadata.yaml). ``NAME.hand.csv`` is the hand-signal log of recording ``NAME``.
_HAND_SUFFIX = ".hand.csv"
_UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
_METHODS = {"tpgmr": "TP-GMR", "alpha": "αTP-GMR", "mpgmm": "mPGMM"}
_QUATERNION = ("qx", "qy", "qz", "qw")


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


def _say(message):
    print(message, file=sys.stderr, flush=True)


# -- inputs -------------------------------------------------------------------------------------
def _recording_name(path):
    name = path.name
    for suffix in (".csv", ".bag", ".db3", ".mcap"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def _recordings(sources):
    """``{name: recording}`` of the command line's files and folders, in order."""
    found = {}
    for source in map(Path, sources):
        if not source.exists():
            raise UsageError(f"{source}: no such file or folder.")
        if source.is_dir() and not (source / "metadata.yaml").is_file():
            items = sorted(
                p
                for p in source.iterdir()
                if (p.suffix in (".csv", ".bag") and not p.name.endswith(_HAND_SUFFIX))
                or (p.is_dir() and (p / "metadata.yaml").is_file())
            )
            if not items:
                raise UsageError(f"{source}: a folder without recordings (.csv, .bag, ROS 2 bags).")
        else:
            items = [source]
        for item in items:
            name = _recording_name(item)
            if name in found:
                raise UsageError(f"{item}: a second recording named {name!r}.")
            hand = item.with_name(name + _HAND_SUFFIX)
            found[name] = (str(item), str(hand)) if hand.is_file() else str(item)
    return found


def _float(text, where):
    if text is None or not str(text).strip():
        raise UsageError(f"{where}: the value is missing.")
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{where}: {text!r} is not a number.") from None
    if not np.isfinite(value):
        raise UsageError(f"{where}: {text!r} is not a finite number.")
    return value


def _object_rows(path):
    """``[(line, row dict)]`` of an object-pose CSV, its columns checked."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{path}: no such file.")
    with open(path, newline="", encoding="utf-8-sig") as handle:
        rows = [(k + 2, r) for k, r in enumerate(csv.DictReader(handle))]
    header = [] if not rows else list(rows[0][1])
    missing = [c for c in ("recording", "object", "x", "y", "z") if c not in header]
    if not rows or missing:
        raise UsageError(
            f"{path}: an object-pose CSV needs the columns recording,object,x,y,z (and "
            "optionally qx,qy,qz,qw); "
            + (f"missing {', '.join(missing)}." if rows else "it has no rows.")
        )
    return rows, all(c in header for c in _QUATERNION)


def _object_pose(row, where, oriented):
    p = np.array([_float(row[c], f"{where}, column {c!r}") for c in "xyz"])
    if not oriented:
        return p, None
    q = np.array([_float(row[c], f"{where}, column {c!r}") for c in _QUATERNION])
    if np.linalg.norm(q) < 1e-6:
        raise UsageError(f"{where}: the quaternion is zero.")
    return p, q


def read_object_poses(path):
    """``({recording: {object: (position (3,), quaternion (4,) or None)}}, object names)``."""
    rows, oriented = _object_rows(path)
    poses, objects = {}, []
    for line, row in rows:
        where = f"{path}, line {line}"
        name, obj = row["recording"].strip(), row["object"].strip()
        if obj in poses.setdefault(name, {}):
            raise UsageError(f"{where}: object {obj!r} of {name!r} given twice.")
        poses[name][obj] = _object_pose(row, where, oriented)
        if obj not in objects:
            objects.append(obj)
    absent = {n: [o for o in objects if o not in objs] for n, objs in poses.items()}
    absent = {n: objs for n, objs in absent.items() if objs}
    if absent:
        said = "; ".join(f"{n!r} lacks the pose of {', '.join(o)}" for n, o in absent.items())
        raise UsageError(f"{path}: every recording needs the same objects: {said}.")
    return poses, objects


def _oriented(poses, note=False):
    """Whether the object poses include orientations (the quaternion columns); with ``note``,
    say so when they do not (a pose model then learns orientations in the world frame)."""
    oriented = all(q is not None for objs in poses.values() for _, q in objs.values())
    if note and not oriented:
        _say(
            "[fit] note: --objects has no qx,qy,qz,qw columns: the frames do not turn the "
            "orientation, which is learnt in the world frame"
        )
    return oriented


def _frames(adapter, poses, names, objects):
    positions = np.array([[poses[n][o][0] for o in objects] for n in names])
    quats = [[poses[n][o][1] for o in objects] for n in names]
    if any(q is None for row in quats for q in row):
        return adapter.frames_from_pose(positions)
    return adapter.frames_from_pose(positions, np.array(quats))


# -- fit ----------------------------------------------------------------------------------------
# The first quaternion column of the adapter's state="quaternion": [x, y, z, qx, qy, qz, qw, hand].
_ORIENTATION = 3


def _model(args):
    from . import MPGMM, TPGMR, AlphaTPGMR

    # The pose model for quaternion states, the Euclidean one for rotation vectors.
    orientation = _ORIENTATION if args.state == "quaternion" else None
    if args.method == "mpgmm":
        if orientation is not None:
            raise UsageError(
                "--state quaternion needs a pose model: mPGMM is Euclidean only; use --method "
                "tpgmr or alpha, or --state rotvec with mpgmm."
            )
        return MPGMM(n_components=args.n_components, random_state=0)
    if args.method == "tpgmr":
        return TPGMR(n_components=args.n_components, fusion=args.fusion, orientation=orientation)
    gamma = "auto" if args.gamma == "auto" else _float(args.gamma, "--gamma")
    return AlphaTPGMR(
        n_components=args.n_components, fusion=args.fusion, gamma=gamma, orientation=orientation
    )


def _adapter(args):
    from .adapters import SawyerTrajectoryAdapter

    return SawyerTrajectoryAdapter(
        n_steps=args.n_steps,
        hand=None if args.hand == "none" else args.hand,
        hand_topic=args.hand_topic,
        position_scale=_UNITS[args.units],
        trim=args.trim,
        trim_speed=args.trim_speed,
        align=None if args.align == "none" else args.align,
        state=args.state,
    )


def _leave_one_out(model, recordings, frames, units):
    """Leave-one-out errors of each recording, printed: the position RMSE and, for quaternion
    states, the mean geodesic orientation error (never added to the positions)."""
    from sklearn.base import clone

    from .metrics import orientation_error, position_rmse

    quaternion = model.transformer.state == "quaternion"
    errors, angles = [], []
    for k in range(len(recordings)):
        _say(f"[fit] leave-one-out {k + 1}/{len(recordings)} ...")
        keep = [j for j in range(len(recordings)) if j != k]
        fitted = clone(model).fit([recordings[j] for j in keep], frames[keep])
        truth = fitted.transformer_.transform([recordings[k]])
        predicted = fitted.predict_states(frames[[k]])
        errors.append(position_rmse(truth, predicted))
        if quaternion:
            q = tuple(range(_ORIENTATION, _ORIENTATION + 4))
            angles.append(orientation_error(truth, predicted, columns=q, degrees=True))
    for name, values in ((f"position RMSE ({units})", errors), ("orientation error (°)", angles)):
        if values:
            print(
                f"Leave-one-out {name}: mean {np.mean(values):.3f}, per recording "
                + ", ".join(f"{e:.3f}" for e in values)
            )


def _write_model(model, out):
    """``dump`` to a temporary name, moved into place when complete."""
    from .persistence import dump

    tmp = out.with_name(f".{out.name}.tmp")
    try:
        dump(model, tmp)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)


def run_fit(args):
    from .compose import TransformedTrajectoryRegressor

    start = time.perf_counter()
    out = Path(args.out)
    if out.exists() and not args.force:
        raise UsageError(f"--out: {out} exists; pass --force to replace it.")
    if out.is_dir():
        raise UsageError(f"--out: {out} is a folder; give the model file's name.")
    regressor = _model(args)  # the options are checked before any reading
    found = _recordings(args.recordings)
    poses, objects = read_object_poses(args.objects)
    unposed = [n for n in found if n not in poses]
    if unposed:
        raise UsageError(f"--objects: no object poses for recording(s) {', '.join(unposed)}.")
    names = list(found)
    _say(f"[fit] {len(names)} recordings, frames {', '.join(objects)}; reading ...")
    adapter = _adapter(args)
    recordings = [found[n] for n in names]
    frames = _frames(adapter, poses, names, objects)
    oriented = _oriented(poses, note=args.state == "quaternion")
    model = TransformedTrajectoryRegressor(regressor, adapter)
    _say(f"[fit] fitting {_METHODS[args.method]} (K = {args.n_components}) ...")
    model.fit(recordings, frames)
    model.frame_names_ = list(objects)  # predict's object poses are put in this order
    model.frames_oriented_ = oriented  # predict then needs the new objects' orientations
    if args.loo:
        _leave_one_out(model, recordings, frames, args.units)
    _write_model(model, out)
    held = "quaternions" if args.state == "quaternion" else "rotation vectors"
    print(
        f"Model: {out}  ({_METHODS[args.method]}, {len(names)} recordings, frames "
        f"{', '.join(objects)}, states in {args.units}, orientations as {held})"
    )
    _say(f"[fit] done in {time.perf_counter() - start:.1f} s")
    return 0


# -- predict ------------------------------------------------------------------------------------
def _start(text):
    values = [_float(v, "--start") for v in text.split(",")]
    if len(values) not in (3, 7):
        raise UsageError(f"--start: give x,y,z or x,y,z,qx,qy,qz,qw; found {len(values)} values.")
    return np.array(values)


def _preview(poses, names, frames_xyz, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, side) = plt.subplots(1, 2, figsize=(10, 4.2))
    for pose, name in zip(poses, names, strict=True):
        (line,) = top.plot(pose[:, 1], pose[:, 2], lw=1.5, label=name)
        side.plot(pose[:, 1], pose[:, 3], lw=1.5, color=line.get_color())
    top.plot(*frames_xyz[..., :2].reshape(-1, 2).T, "k^", ms=6, label="objects")
    side.plot(frames_xyz[..., 0].ravel(), frames_xyz[..., 2].ravel(), "k^", ms=6)
    top.set(title="from above", xlabel="x (m)", ylabel="y (m)", aspect="equal")
    side.set(title="from the side", xlabel="x (m)", ylabel="z (m)")
    top.legend(fontsize="small", loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _load_model(path):
    from .persistence import load

    if not Path(path).is_file():
        raise UsageError(f"{path}: no such model file.")
    try:
        model = load(path)
    except Exception as exc:  # skops, zip and untrusted-type errors: say which file
        raise UsageError(f"{path}: not a model file this package can load ({exc}).") from None
    if getattr(model, "frame_names_", None) is None:
        raise UsageError(f"{path}: not written by 'python -m sklearn_tpgmr fit'.")
    return model


def _write_outputs(adapter, states, names, origins, args, folder):
    """Replay CSVs (and the preview) into ``folder``; the workspace warnings printed."""
    start = None if args.start is None else _start(args.start)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        poses = adapter.inverse_transform(
            states,
            path=[folder / f"{n}.csv" for n in names],
            start=start,
            blend_steps=args.blend_steps,
        )
    for w in caught:
        _say(f"warning: {w.message}")
    if not args.no_preview:
        _preview(poses, names, origins, folder / "preview.png")


def _move_into_place(tmp, out):
    if out.is_dir():  # --force
        shutil.rmtree(out)
    elif out.exists():
        out.unlink()
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(tmp, out)


def _new_object_poses(model, path):
    """The new object poses of ``path``, checked against what the model was fitted on."""
    poses, given = read_object_poses(path)
    extra = [o for o in given if o not in model.frame_names_]
    if extra:
        raise UsageError(f"--objects: the model knows no object {', '.join(extra)}.")
    if getattr(model, "frames_oriented_", False) and not _oriented(poses):
        # Identity frames would silently hold every object at the world's orientation.
        raise UsageError(
            f"--objects: {path} has no qx,qy,qz,qw columns, but the model was fitted on object "
            "orientations; give the new objects' orientations too."
        )
    return poses


def run_predict(args):
    start = time.perf_counter()
    out = Path(args.out)
    if out.exists() and not args.force:
        raise UsageError(f"--out: {out} exists; pass --force to replace it.")
    if args.start is not None:
        _start(args.start)  # checked before any work
    model = _load_model(args.model)
    objects = model.frame_names_
    poses = _new_object_poses(model, args.objects)
    adapter = model.transformer_
    adapter.set_params(
        hand_output=args.hand_output,
        workspace="raise" if args.strict else "warn",
        table_height=args.table_height,
    )
    names = list(poses)
    _say(f"[predict] {len(names)} situations, frames {', '.join(objects)} ...")
    states = model.predict_states(_frames(adapter, poses, names, objects))
    origins = np.array([[poses[n][o][0] for o in objects] for n in names])
    # Everything is written to a temporary folder, moved into place when complete.
    parent = out.parent if out.parent.is_dir() else None
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    try:
        _write_outputs(adapter, states, names, origins, args, tmp)
        _move_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    for n in names:
        print(f"Replay: {out / (n + '.csv')}")
    if not args.no_preview:
        print(f"Preview: {out / 'preview.png'}")
    _say(f"[predict] done in {time.perf_counter() - start:.1f} s")
    return 0


# -- the parsers -----------------------------------------------------------------------------------
def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1; found {value}")
    return value


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a positive number; found {text}")
    return value


def _one_line_errors(parser):
    """Make a parser report bad arguments as one line (``prog: error: ...``), exit status 2."""

    def error(message):
        print(f"{parser.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)

    parser.error = error
    return parser


def add_parsers(commands):
    """Add the ``fit`` and ``predict`` subcommands to the command line's subparsers."""
    fmt = argparse.ArgumentDefaultsHelpFormatter
    fit = _one_line_errors(
        commands.add_parser(
            "fit",
            help="fit a model on robot recordings and object poses; write a model file",
            description="Fit a model on recordings and the object poses of each, and write it "
            "as a skops file. A folder of recordings holds NAME.csv (rostopic echo -p or plain "
            "CSV), NAME.bag or ROS 2 bag folders; NAME.hand.csv is the hand-signal log of NAME.",
            formatter_class=fmt,
        )
    )
    fit.add_argument("recordings", nargs="+", help="recording files or folders of them")
    fit.add_argument(
        "--objects",
        required=True,
        metavar="CSV",
        help="object poses per recording: recording,object,x,y,z[,qx,qy,qz,qw] (metres)",
    )
    fit.add_argument("--out", required=True, metavar="FILE", help="the model file (.skops)")
    fit.add_argument("--method", choices=sorted(_METHODS), default="alpha", help="the model")
    fit.add_argument("--n-components", type=_positive_int, default=5, metavar="K", help="K")
    fit.add_argument(
        "--gamma", default="auto", help="αTP-GMR's γ, or auto (the paper's cost chooses it)"
    )
    fit.add_argument("--fusion", choices=["gmr", "product"], default="gmr", help="fusion order")
    fit.add_argument("--n-steps", type=_positive_int, default=200, help="steps per trajectory")
    fit.add_argument("--units", choices=sorted(_UNITS), default="cm", help="the states' unit")
    fit.add_argument(
        "--state",
        choices=["rotvec", "quaternion"],
        default="rotvec",
        help="orientation as rotation vectors, or quaternions (a pose model)",
    )
    fit.add_argument("--hand", default="hand", help="hand column, or none (no gripper)")
    fit.add_argument("--hand-topic", default=None, help="bags: the hand-signal topic")
    fit.add_argument("--trim", action="store_true", help="cut stationary starts and ends")
    fit.add_argument("--trim-speed", type=_positive_float, default=0.01, help="m/s")
    fit.add_argument("--align", choices=["none", "dtw"], default="none", help="time alignment")
    fit.add_argument("--loo", action="store_true", help="print the leave-one-out error")
    fit.add_argument("--force", action="store_true", help="replace an existing --out")
    predict = _one_line_errors(
        commands.add_parser(
            "predict",
            help="replay CSVs (and a preview) for new object poses from a model file",
            description="Generate a trajectory per situation (one value of the 'recording' "
            "column of --objects) and write it as a replay CSV time,x,y,z,qx,qy,qz,qw,hand, "
            "with preview.png, to --out; positions outside the demonstrated workspace warn (or "
            "fail with --strict).",
            formatter_class=fmt,
        )
    )
    predict.add_argument("model", help="a model file written by fit")
    predict.add_argument("--objects", required=True, metavar="CSV", help="new object poses")
    predict.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    predict.add_argument(
        "--hand-output",
        choices=["clip", "threshold", "raw"],
        default="threshold",
        help="the hand column: 0/1 command, clipped signal, or raw",
    )
    predict.add_argument("--start", default=None, help="current pose x,y,z[,qx,qy,qz,qw] (m)")
    predict.add_argument(
        "--blend-steps", type=_positive_int, default=None, help="steps to blend --start over"
    )
    predict.add_argument("--table-height", type=float, default=None, help="table plane z (m)")
    predict.add_argument("--strict", action="store_true", help="fail outside the workspace")
    predict.add_argument("--no-preview", action="store_true", help="no preview.png")
    predict.add_argument("--force", action="store_true", help="replace an existing --out")


def run(args):
    """Run ``fit`` or ``predict``; bad input is one line on stderr and exit status 2."""
    try:
        return {"fit": run_fit, "predict": run_predict}[args.command](args)
    except UsageError as exc:
        _say(f"error: {exc}")
    except (OSError, ValueError, TypeError, ImportError) as exc:  # the readers name the file
        _say(f"error: {exc}")
    return 2
