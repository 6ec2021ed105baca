"""Reader for PbDlib's ``.mat`` demonstration files (``Data01.mat``, ``Data02.mat``)."""

from pathlib import Path

import numpy as np
from scipy.io import loadmat
from sklearn.utils import Bunch

from .._validation import check_demos, check_frames, check_times
from ..frames import from_affine


def _layout_error(path, what):
    return ValueError(
        f"{path} is not a PbDlib demonstration file ({what}); expected a struct array 's' whose "
        "items have 'Data0' (rows t, x1, ..., xd) and 'p' (frames with fields 'A' and 'b'), as in "
        "PbDlib's demos/data/Data01.mat or Data02.mat."
    )


def _numbers(path, value, what):
    """``value`` as a float array, or an error naming the file and the field."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _layout_error(
            path, f"{what} is not numeric (found {type(value).__name__} {str(value)[:40]!r})"
        ) from None


def _read_demos(path):
    """The items of the file's struct array ``s``."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file.")
    try:
        mat = loadmat(path, squeeze_me=True, struct_as_record=False)
    except Exception as exc:  # scipy raises several types for corrupt files
        raise ValueError(f"{path} could not be read as a MATLAB .mat file: {exc}") from None
    if "s" not in mat:
        raise _layout_error(path, f"no variable 's'; found {sorted(k for k in mat if k[0] != '_')}")
    return np.atleast_1d(mat["s"])


def _frame(path, p, d, j, m):
    """One frame ``(A, b)`` of a demonstration as a homogeneous matrix, without the time row."""
    A = np.atleast_2d(_numbers(path, getattr(p, "A", np.nan), f"A of frame {j}"))
    b = np.atleast_1d(_numbers(path, getattr(p, "b", np.nan), f"b of frame {j}"))
    if A.shape == (d + 1, d + 1) and b.shape == (d + 1,):
        A, b = A[1:, 1:], b[1:]  # drop the time row (Data02 layout)
    if A.shape != (d, d) or b.shape != (d,):
        raise _layout_error(path, f"frame {j} of demonstration {m} has A {A.shape} and b {b.shape}")
    return from_affine(A, b)


def _demo_steps(path, demo, m):
    """``Data0`` (rows t, x1, ..., xd) and the frames of demonstration ``m``."""
    if not hasattr(demo, "Data0") or not hasattr(demo, "p"):
        raise _layout_error(path, f"demonstration {m} lacks 'Data0' or 'p'")
    data0 = _numbers(path, demo.Data0, f"Data0 of demonstration {m}")
    if data0.ndim != 2 or data0.shape[0] < 2:
        raise _layout_error(path, f"Data0 of demonstration {m} has shape {data0.shape}")
    d = data0.shape[0] - 1
    return data0, [_frame(path, p, d, j, m) for j, p in enumerate(np.atleast_1d(demo.p))]


def _stack(path, steps):
    """Demonstrations ``(n, T, d)``, frames ``(n, P, d+1, d+1)`` and the first time row."""
    if not steps:
        raise _layout_error(path, "its struct array 's' is empty")
    times = steps[0][0][0]
    if any(data0.shape[1] != times.shape[0] for data0, _ in steps):
        raise _layout_error(path, "demonstrations have different numbers of steps")
    try:
        frames = np.asarray([demo_frames for _, demo_frames in steps])
    except ValueError:
        raise _layout_error(path, "demonstrations have different numbers of frames") from None
    X = np.asarray([data0[1:].T for data0, _ in steps])
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(frames))):
        raise ValueError(f"{path} holds NaN or inf values.")
    return X, frames, times


def load_pbdlib(path):
    """Load a PbDlib reaching data file into demonstrations, frames and time stamps.

    Reads both layouts: ``Data01.mat`` (spatial ``A``, ``b``) and ``Data02.mat`` (``A``, ``b`` with
    a leading time row, ``A[0, 0] = 1``, ``b[0] = 0``).

    Parameters
    ----------
    path : str or path-like
        The ``.mat`` file.

    Returns
    -------
    data : sklearn.utils.Bunch
        ``X`` of shape (n_demos, n_steps, d), ``frames`` of shape (n_demos, n_frames, d+1, d+1)
        (homogeneous, spatial), ``times`` of shape (n_steps,) as stored (0.01 ... 2.00 for PbDlib's
        files), and ``DESCR``.

    Examples
    --------
    PbDlib's own files are not shipped with the package (``load_pbdlib("Data02.mat")`` gives
    ``X`` of shape (4, 200, 2) and frames of shape (4, 2, 3, 3)). A file in the ``Data02``
    layout, written here with scipy, two demonstrations with two frames each:

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from scipy.io import savemat
    >>> from sklearn_tpgmr.datasets import load_pbdlib
    >>> t = np.linspace(0.01, 2.0, 200)
    >>> frame = {"A": np.eye(3), "b": np.zeros(3)}  # time row and column first
    >>> s = np.empty(2, dtype=object)
    >>> for m in range(2):
    ...     s[m] = {"Data0": np.vstack([t, np.cos(t) + m, np.sin(t)]), "p": [frame, frame]}
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     savemat(Path(tmp, "demos.mat"), {"s": s})
    ...     data = load_pbdlib(Path(tmp, "demos.mat"))
    >>> data.X.shape, data.frames.shape, float(data.times[-1])
    ((2, 200, 2), (2, 2, 3, 3), 2.0)
    """
    path = Path(path)
    demos = _read_demos(path)
    steps = [_demo_steps(path, demo, m) for m, demo in enumerate(demos)]
    X, frames, times = _stack(path, steps)
    try:  # what every estimator will require of them, said now with the file's name
        X = check_demos(X, name="the demonstrations (Data0)")
        frames = check_frames(frames, name="the frames (A, b)", n_demos=X.shape[0])
        times = check_times(times, X.shape[1], name="the time row of Data0")
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return Bunch(
        X=X,
        frames=frames,
        times=times,
        DESCR=f"PbDlib demonstrations from {path.name}: {X.shape[0]} demos, {X.shape[1]} steps, "
        f"{X.shape[2]} features, {frames.shape[1]} frames.",
    )
