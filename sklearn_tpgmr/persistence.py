"""Saving fitted models and loading them safely.

A fitted estimator of this package holds only NumPy arrays and plain Python values, so every
persistence route of scikit-learn round-trips it exactly. They differ in what loading a file may
do.

.. danger::

   **Never unpickle a file you did not write yourself or cannot verify.** ``pickle.load``,
   ``joblib.load`` and anything built on them (``pandas.read_pickle``, ``numpy.load`` with
   ``allow_pickle=True``) run whatever code the file asks for while loading it: a model file from
   a shared drive, an e-mail or a web page can take over the computer that loads it, and here
   that is the computer that drives the robot. Checking the file's type or name does not help;
   only a cryptographic hash recorded when *you* wrote the file does.

`skops <https://skops.readthedocs.io>`__ stores a model in a format that is not executed: its
loader rebuilds only the types it is told to trust, refuses a file that needs any other, and
never calls code named by the file. :func:`trusted_types` is the list of this package's types a
model file legitimately contains; :func:`load` passes exactly that list (plus what you add), so a
tampered file that asks for ``os.system``, ``builtins.eval`` or another package's class is
refused with :class:`skops.io.exceptions.UntrustedTypesFoundException` before anything from it
runs. skops is an optional dependency (``pip install skops``, or the package's ``test`` extra).

Pickled and skops files are tied to versions: load them with the versions of ``sklearn_tpgmr``,
scikit-learn and NumPy that wrote them. :func:`dump` records them in the file and :func:`load`
warns when the file comes from another version of ``sklearn_tpgmr``.

:func:`load` also inspects the archive before skops reads any of it (sizes, compression ratios,
repeated references to one array, the types ``schema.json`` names), so that a small file that
would expand to gigabytes is refused in milliseconds; see its ``max_bytes`` and ``max_ratio``.
"""

import io
import json
import numbers
import pickle
import warnings
import zipfile
import zlib
from pathlib import Path

import numpy as np

from . import __version__, _archive

__all__ = ["trusted_types", "dump", "load", "MAX_BYTES", "MAX_RATIO"]

# The package's types that a fitted model file may contain. Written out by hand, not discovered:
# an allow-list for loading untrusted files must say exactly what it allows.
_ESTIMATORS = (
    "sklearn_tpgmr.mixture.TPGMM",
    "sklearn_tpgmr.regression.TPGMR",
    "sklearn_tpgmr.regression.AlphaTPGMR",
    "sklearn_tpgmr.pgmm.MPGMM",
    "sklearn_tpgmr.model_selection.GoldenSectionSearchCV",
    "sklearn_tpgmr.compose.TransformedTrajectoryRegressor",
    "sklearn_tpgmr.adapters.sawyer.SawyerTrajectoryAdapter",
)
# A GoldenSectionSearchCV keeps its ``scoring``: the package's scorers and the metrics they call.
_SCORING = (
    "sklearn_tpgmr.model_selection._EstimatorScore",
    "sklearn_tpgmr.model_selection._TrajectoryScorer",
    "sklearn_tpgmr.metrics.trajectory_rmse",
    "sklearn_tpgmr.metrics.mean_euclidean_error",
    "sklearn_tpgmr.metrics.end_point_error",
)
# ... and its ``cv``: scikit-learn's splitters, which hold only their parameters (skops does not
# trust them by default).
_CV_SPLITTERS = (
    "sklearn.model_selection._split.GroupKFold",
    "sklearn.model_selection._split.KFold",
    "sklearn.model_selection._split.LeaveOneGroupOut",
    "sklearn.model_selection._split.LeaveOneOut",
    "sklearn.model_selection._split.LeavePGroupsOut",
    "sklearn.model_selection._split.LeavePOut",
    "sklearn.model_selection._split.RepeatedKFold",
    "sklearn.model_selection._split.ShuffleSplit",
    "sklearn.model_selection._split.GroupShuffleSplit",
    "sklearn.model_selection._split.TimeSeriesSplit",
)


def trusted_types(*, cv_splitters=True):
    """The types a model file written by this package may contain, to pass as ``trusted=``.

    The package's estimators (:class:`~sklearn_tpgmr.TPGMM`, :class:`~sklearn_tpgmr.TPGMR`,
    :class:`~sklearn_tpgmr.AlphaTPGMR`, :class:`~sklearn_tpgmr.MPGMM`,
    :class:`~sklearn_tpgmr.model_selection.GoldenSectionSearchCV`,
    :class:`~sklearn_tpgmr.TransformedTrajectoryRegressor`,
    :class:`~sklearn_tpgmr.SawyerTrajectoryAdapter`), its trajectory scorers and the metrics
    they call, and (``cv_splitters=True``) scikit-learn's cross-validation splitters that a
    fitted search keeps as its ``cv``. NumPy arrays and Python's plain types are trusted by skops
    already. None of these types runs code when skops rebuilds it.

    Parameters
    ----------
    cv_splitters : bool, default=True
        Include scikit-learn's splitters (``KFold``, ``LeaveOneOut``, ...).

    Returns
    -------
    types : list of str
        Fully qualified type names, as :func:`skops.io.get_untrusted_types` reports them.

    See Also
    --------
    load : :func:`skops.io.load` with this list.

    Examples
    --------
    >>> from sklearn_tpgmr.persistence import trusted_types
    >>> "sklearn_tpgmr.regression.AlphaTPGMR" in trusted_types()
    True
    >>> any(name.startswith("builtins.") or name.startswith("os.") for name in trusted_types())
    False
    """
    return list(_ESTIMATORS + _SCORING + (_CV_SPLITTERS if cv_splitters else ()))


def _skops_io():
    try:
        import skops.io
    except ImportError:
        raise ImportError(
            "saving and loading models safely needs skops: pip install skops (or the package's "
            "'test' extra)."
        ) from None
    return skops.io


# What the package's objects hold besides its own types: plain containers and values, NumPy
# arrays and scalars, the masked arrays of a search's cv_results_, a RandomState given as
# random_state. Unlike skops' defaults, no functions (NumPy and SciPy ufuncs) and no other
# estimators: a file naming one is refused.
_PLAIN_TYPES = frozenset(
    [f"builtins.{t}" for t in ("dict", "list", "tuple", "str", "int", "float", "bool")]
    # Named from the types: MaskedArray's module is numpy.ma.core before NumPy 2, numpy.ma after.
    + [
        f"{t.__module__}.{t.__name__}"
        for t in (np.ndarray, np.ma.MaskedArray, np.random.RandomState)
    ]
    + sorted(
        {
            f"{t.__module__}.{t.__name__}"
            for t in np.sctypeDict.values()
            if t.__module__ == "numpy" and np.dtype(t).kind in "biufc"
        }
    )
)
#: Default of :func:`load`'s ``max_bytes``: 256 MiB, far above any fitted model of the package.
MAX_BYTES = 2**28
#: Default of :func:`load`'s ``max_ratio``: skops stores arrays uncompressed (ratio 1).
MAX_RATIO = 100.0
# The zip member recording the versions that wrote the file; skops ignores it.
_VERSIONS_MEMBER = "sklearn_tpgmr.json"


def _versions():
    import sklearn

    return {
        "sklearn_tpgmr": __version__,
        "scikit-learn": sklearn.__version__,
        "numpy": np.__version__,
    }


def dump(model, file):
    """Write a fitted model to a skops file (:func:`skops.io.dump`), with the versions.

    The archive also holds ``sklearn_tpgmr.json``, the versions of ``sklearn_tpgmr``,
    scikit-learn and NumPy that wrote it, which :func:`load` compares with the running ones.

    Parameters
    ----------
    model : estimator
        Any estimator of the package, fitted or not.
    file : str, path-like or binary file object
        Where to write; ``.skops`` is the usual suffix.

    See Also
    --------
    load : read it back, trusting only the package's types.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.persistence import dump, load
    >>> data = make_reaching(random_state=0)
    >>> model = TPGMR(n_components=3).fit(data.X, data.frames)
    >>> path = Path(tempfile.mkdtemp()) / "reaching.skops"
    >>> dump(model, path)
    >>> bool((load(path).predict(data.frames) == model.predict(data.frames)).all())
    True
    """
    buffer = io.BytesIO(_skops_io().dumps(model))
    with zipfile.ZipFile(buffer, "a") as archive:
        archive.writestr(_VERSIONS_MEMBER, json.dumps(_versions()))
    if hasattr(file, "write"):
        file.write(buffer.getvalue())
    else:
        Path(file).write_bytes(buffer.getvalue())


def _trusted_names(trusted):
    if trusted is None:
        return []
    if isinstance(trusted, (str, bytes)):
        raise TypeError(f"trusted must be a sequence of type names; found the string {trusted!r}.")
    try:
        items = list(trusted)
    except TypeError:
        raise TypeError(
            f"trusted must be a sequence of type names; found {type(trusted).__name__}."
        ) from None
    names = []
    for item in items:
        if isinstance(item, type) or callable(item):
            name = getattr(item, "__qualname__", item.__name__)
            # NumPy < 2's ufuncs have no __module__: found in sys.modules, as skops finds it.
            module = getattr(item, "__module__", None) or pickle.whichmodule(item, name)
            names.append(f"{module}.{name}")
        elif isinstance(item, str):
            names.append(item)
        else:
            raise TypeError(
                f"trusted must hold type names (str) or types; found {item!r} "
                f"({type(item).__name__})."
            )
    return names


def _check_limit(value, name, minimum):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not value >= minimum:
        raise ValueError(f"{name} must be a number >= {minimum}; found {value!r}.")


def _open(file):
    """A binary handle on ``file`` (opened here for a path) and a name for messages."""
    if hasattr(file, "read") and hasattr(file, "seek"):
        return file, getattr(file, "name", "the file object"), False
    if hasattr(file, "read"):
        raise TypeError(
            "file must be a path or a seekable binary file object (zip archives are "
            "read from their end); found an unseekable stream."
        )
    path = Path(file)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a directory, not a skops file.")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file.")
    return open(path, "rb"), str(path), True


def _check_versions(archive, name):
    """Warn when the versions :func:`dump` recorded are not the running ones."""
    if _VERSIONS_MEMBER not in archive.namelist():
        return  # written by skops.io.dump directly: nothing recorded to compare
    try:
        written = json.loads(archive.read(_VERSIONS_MEMBER))
    except ValueError:
        written = None
    if not isinstance(written, dict):
        written = {}  # an unreadable record counts as an unknown version
    if written.get("sklearn_tpgmr") != __version__:
        warnings.warn(
            f"{name} was written by sklearn_tpgmr {written.get('sklearn_tpgmr')} (scikit-learn "
            f"{written.get('scikit-learn')}) and is loaded by sklearn_tpgmr {__version__} "
            f"(scikit-learn {_versions()['scikit-learn']}): the fitted state may not mean the "
            "same; refit, or load it with the version that wrote it.",
            UserWarning,
            stacklevel=3,
        )


def load(file, *, trusted=(), max_bytes=MAX_BYTES, max_ratio=MAX_RATIO):
    """Read a skops model file, trusting only the package's types (and ``trusted``).

    Before skops reads anything, the archive is inspected: its size, the number of members, each
    member's compression ratio, the bytes its arrays expand to (each reference to an array
    counted, since each is read again), every array's header against its size, and the types
    named in ``schema.json`` against :func:`trusted_types`, the plain types the package's
    objects hold (containers, numbers, strings, NumPy arrays and scalars) and ``trusted``.
    Functions skops trusts by default (NumPy and SciPy ufuncs) and other packages' estimators
    are not trusted unless named in ``trusted``.

    Parameters
    ----------
    file : str, path-like or seekable binary file object
        A file written by :func:`dump` or :func:`skops.io.dump`.
    trusted : sequence of str or type, default=()
        More types to trust, e.g. a custom metric of your own used as ``scoring``. Read
        :func:`skops.io.get_untrusted_types` of the file before adding anything. ``None`` is
        the same as ``()``.
    max_bytes : int, default=MAX_BYTES
        Refuse a file larger than this, or whose ``schema.json`` and arrays expand to more
        (256 MiB by default; a fitted model of the package needs kilobytes to megabytes).
    max_ratio : float, default=MAX_RATIO
        Refuse a member over 1 MiB compressed more than this many times (skops stores arrays
        uncompressed; compressed zeros expand about 1000 times).

    Returns
    -------
    model : estimator

    Raises
    ------
    skops.io.exceptions.UntrustedTypesFoundException
        The file needs a type outside the allow-list and ``trusted``: nothing from it was read
        or run. The message lists those types.
    FileNotFoundError, IsADirectoryError
        No such file; a directory.
    ValueError
        The file breaks one of the limits, is not a skops file (skops files are zip archives),
        is truncated or damaged, or its ``schema.json`` is missing or not valid JSON. The
        message names the file and the problem.

    Warns
    -----
    UserWarning
        The file was written by another version of ``sklearn_tpgmr`` (:func:`dump` records it);
        the message names both versions. Files written by :func:`skops.io.dump` record none.

    See Also
    --------
    trusted_types : the package's types trusted.
    dump : write a model.

    Examples
    --------
    >>> import tempfile
    >>> from argparse import Namespace
    >>> from pathlib import Path
    >>> from skops.io.exceptions import UntrustedTypesFoundException
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.persistence import dump, load
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> model = TPGMR().fit(data.X, data.frames)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     dump(model, Path(tmp, "model.skops"))
    ...     loaded = load(Path(tmp, "model.skops"))
    >>> bool((loaded.predict(data.frames) == model.predict(data.frames)).all())
    True

    A file holding a type outside the allow-list is refused unless that type is trusted:

    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     dump({"model": model, "run": Namespace(gamma=-1.0)}, Path(tmp, "bundle.skops"))
    ...     try:
    ...         load(Path(tmp, "bundle.skops"))
    ...     except UntrustedTypesFoundException:
    ...         print("refused")
    ...     bundle = load(Path(tmp, "bundle.skops"), trusted=["argparse.Namespace"])
    refused
    >>> bundle["run"]
    Namespace(gamma=-1.0)
    """
    sio = _skops_io()
    names = _trusted_names(trusted)
    _check_limit(max_bytes, "max_bytes", 1)
    _check_limit(max_ratio, "max_ratio", 1)
    handle, name, owned = _open(file)
    try:
        _archive.check_directory(handle, name, max_bytes)
        allowed = set(trusted_types()) | _PLAIN_TYPES | set(names)
        with _archive.open_archive(handle, name) as archive:
            _archive.inspect(
                archive, name, allowed=allowed, max_bytes=max_bytes, max_ratio=max_ratio
            )
            _check_versions(archive, name)
        handle.seek(0)  # skops reads the handle inspected: the file cannot be swapped in between
        return sio.load(handle, trusted=sorted(allowed))
    except (zipfile.BadZipFile, zlib.error, EOFError, KeyError) as exc:
        # e.g. a CRC mismatch: the directory is intact but a member's bytes are not
        raise ValueError(f"{name} is a damaged skops file ({exc!r}).") from None
    finally:
        if owned:
            handle.close()
