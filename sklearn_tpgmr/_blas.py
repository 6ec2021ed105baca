"""One single-thread BLAS limit at a time, set and restored by the same thread, so none can leak.

threadpoolctl's limits are process-wide: each saves the thread counts it finds and restores them
on exit. Overlapping fits in threads (GridSearchCV's threading backend, Dask threads) that each
took their own limit restored them in the wrong order and left BLAS single-threaded for the rest
of the process; and OpenBLAS may ignore a count restored from another thread than the one that
set the limit. So the first fit to enter takes the limit and restores it itself when it leaves;
fits entering meanwhile run under it and take none.
"""

import contextlib
import functools
import threading

from threadpoolctl import ThreadpoolController

_lock = threading.Lock()
_holder = {"thread": None}


@functools.lru_cache(maxsize=1)
def _controller():
    return ThreadpoolController()


@contextlib.contextmanager
def single_thread_blas():
    """Run the block with one BLAS thread, unless another thread's block already set that.

    The limit is process-wide by nature: while it holds, every BLAS call in the process is
    single-threaded. A block that did not take it may finish with more threads than one once
    the holder's block ends, which changes its speed only.
    """
    with _lock:
        limiter = None
        if _holder["thread"] is None:
            _holder["thread"] = threading.get_ident()
            limiter = _controller().limit(limits=1, user_api="blas")
    try:
        yield
    finally:
        if limiter is not None:
            with _lock:
                limiter.restore_original_limits()
                _holder["thread"] = None
