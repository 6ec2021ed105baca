"""Numpydoc entries that several estimators share, written once.

A docstring names a shared entry by a line holding only ``{name}`` (at the indentation of the
parameters); :func:`fill_doc` replaces it with the entry, re-indented. Other braces in the
docstring (maths, sets of options) are left alone.
"""

import re
import textwrap

PARAMETERS = {
    "n_components": """
n_components : int, default=3
    Number of mixture components ``K``.
""",
    "times": """
times : array-like of shape (n_steps,), default=None
    Time stamps of the demonstrations' steps; ``None`` means ``np.linspace(0, 1, n_steps)``.
    (PbDlib's reaching demo uses ``1e-3 * np.arange(1, 201)``.)
""",
    "reg_covar_init": """
reg_covar_init : float, default=None
    Added to the diagonals of the initial covariances instead, when given (``None``:
    ``reg_covar``), in the same units. PbDlib regularises its time-based initialisation
    with 1e-4 and its EM with 1e-8 (the authors' αTP-GMR demo):
    ``reg_covar_init=1e-4, reg_covar=1e-8`` reproduces it.
""",
    "tol": """
tol : float, default=1e-5
    EM stops when the average log-likelihood improves by less than ``tol`` (after 5
    iterations, as PbDlib).
""",
    "max_iter": """
max_iter : int, default=100
    Most EM iterations.
""",
    "random_state": """
random_state : int, RandomState instance or None, default=None
    Seeds ``"kmeans"`` and ``"random"`` initialisation.
""",
    "batch_size": """
batch_size : int or "auto", default="auto"
    Queries reproduced together by ``predict``. ``"auto"`` sizes the chunks so that their
    temporary arrays stay within a few megabytes (about the CPU cache, where the
    reproduction runs fastest); memory then grows only with the output. Results do not
    depend on it.
""",
    "n_jobs": """
n_jobs : int, default=None
    Parallel jobs over the chunks of queries in ``predict`` (joblib, threads by default;
    ``joblib.parallel_config`` selects another backend); ``-1`` uses all processors.
    ``None`` means 1 even inside a joblib context: the chunks are too fine-grained to be
    sent to other workers, e.g. from within tasks that already run on a Dask cluster.
""",
}

_FIELD = re.compile(r"^( *)\{(\w+)\}$", re.MULTILINE)


def fill_doc(obj):
    """Replace each ``{name}`` line of ``obj.__doc__`` by the shared entry; return ``obj``.

    Raises ``KeyError`` naming the field when a docstring asks for an entry that does not exist.
    """

    def entry(match):
        indent, name = match.groups()
        if name not in PARAMETERS:
            raise KeyError(f"{obj.__qualname__}'s docstring asks for an unknown entry {{{name}}}.")
        return textwrap.indent(PARAMETERS[name].strip("\n"), indent)

    if obj.__doc__:
        obj.__doc__ = _FIELD.sub(entry, obj.__doc__)
    return obj
