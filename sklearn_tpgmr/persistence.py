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
scikit-learn and NumPy that wrote them (record them beside the file).
"""

import zipfile
from pathlib import Path

__all__ = ["trusted_types", "dump", "load"]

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


def dump(model, file):
    """Write a fitted model to a skops file (:func:`skops.io.dump`).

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
    _skops_io().dump(model, file)


def load(file, *, trusted=()):
    """Read a skops model file, trusting only the package's types (and ``trusted``).

    Parameters
    ----------
    file : str or path-like
        A file written by :func:`dump` or :func:`skops.io.dump`.
    trusted : sequence of str, default=()
        More type names to trust, e.g. a custom metric of your own used as ``scoring``. Read
        :func:`skops.io.get_untrusted_types` of the file before adding anything.

    Returns
    -------
    model : estimator

    Raises
    ------
    skops.io.exceptions.UntrustedTypesFoundException
        The file needs a type outside :func:`trusted_types` and ``trusted``: nothing from it
        was run. The message lists those types.
    FileNotFoundError
        No such file.
    ValueError
        The file is not a skops file (skops files are zip archives).

    See Also
    --------
    trusted_types : the list trusted.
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
    if isinstance(trusted, str):
        raise TypeError(f"trusted must be a sequence of type names; found the string {trusted!r}.")
    path = Path(file)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file.")
    try:
        return sio.load(path, trusted=trusted_types() + list(trusted))
    except zipfile.BadZipFile:
        raise ValueError(
            f"{path} is not a skops file (not a zip archive); a pickle or joblib file must not be "
            "loaded unless you wrote it yourself."
        ) from None
