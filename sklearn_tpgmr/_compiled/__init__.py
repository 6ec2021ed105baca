"""Compiled kernels (Numba), optional: the ``speed`` extra (private).

Some paths are bound by the cost of NumPy calls on tiny arrays (one query) or by the number of
element-wise passes over many small cells (the pose model's Newton iterations), below what any
arrangement of array calls reaches. Each module of this package holds one such path as loops
compiled by Numba, the twin of a NumPy path elsewhere in the package, which stays the reference:
the tests tie the two together, and the NumPy path runs wherever Numba is absent.

A caller asks :func:`load` for a kernel module and runs its NumPy path when it gets ``None``:
Numba is not installed, or the environment variable ``SKLEARN_TPGMR_NUMBA`` is ``0``. Numba is
imported on first use, not with the package (importing it takes a few tenths of a second).
Kernels compile on their first call and are cached on disk (``cache=True``), so a process after
the first loads them in milliseconds; they release the GIL, so ``n_jobs`` threads run them in
parallel.
"""

import functools
import importlib
import importlib.util
import os

__all__ = ["ENV", "enabled", "helper", "jit", "load"]

ENV = "SKLEARN_TPGMR_NUMBA"


@functools.cache
def _numba_installed():
    return importlib.util.find_spec("numba") is not None


def enabled():
    """Whether compiled kernels run: Numba installed and not switched off by :data:`ENV`."""
    return os.environ.get(ENV, "1") != "0" and _numba_installed()


def load(name):
    """The kernel module ``name`` of this package, or ``None`` where they do not run."""
    return _module(name) if enabled() else None


@functools.cache
def _module(name):
    # Cached: one query asks twice per call, and import_module's lookup costs a microsecond.
    return importlib.import_module(f"{__name__}.{name}")


def jit(function):
    """Compile ``function`` with Numba as the kernels here are: no Python objects, cached on
    disk, without the GIL, and NumPy's floating-point semantics (a division by zero gives an
    infinity or a NaN, as in the NumPy twin, rather than raising)."""
    import numba

    return numba.njit(cache=True, nogil=True, error_model="numpy")(function)


def helper(function):
    """Compile ``function`` as :func:`jit` does, without Numba's reference counting: for the small
    helpers a kernel calls per cell, on arrays the kernel owns. Each array passed to a counted
    call costs two atomic counts; on the pose product's ~40 per cell and iteration they were a
    fifth of the kernel's time. Such a helper cannot allocate (Numba refuses to compile one that
    does). ``_nrt`` is a private option of Numba's: a Numba without it compiles the helpers as
    :func:`jit` does, counted."""
    import numba

    return numba.njit(cache=True, nogil=True, error_model="numpy", **_uncounted())(function)


def _uncounted():
    """The option that turns reference counting off, where this Numba has it."""
    try:
        from numba.core.cpu import CPUTargetOptions
    except ImportError:
        return {}
    return {"_nrt": False} if hasattr(CPUTargetOptions, "_nrt") else {}
