"""Benchmark case 7: the speed-up of ``n_jobs=2`` on this machine, and the same run on Dask.

The workload is the horticulture experiment at the paper's size
(:func:`~sklearn_tpgmr.experiments.horticulture.run_horticulture` on the simulated study of 36
participants x 3 demonstrations, 100 plants each): one task per participant, each fitting TP-GMR
and αTP-GMR and reproducing the 100 plants. It runs

- ``7a``: serially (``n_jobs=1``), NumPy's BLAS with its default threads;
- ``7b``: serially with BLAS limited to one thread (``threadpoolctl``), as in each worker below:
  it separates the gain of running participants in parallel from BLAS's own threading;
- ``7c``: with ``n_jobs=2`` (joblib's default ``loky`` backend, two worker processes, which joblib
  limits to one BLAS thread each);
- ``7d``: with ``n_jobs=-1`` under ``joblib.parallel_config(backend="dask")`` on a
  ``distributed.LocalCluster`` of two single-threaded worker processes on loopback (skipped when
  ``distributed`` is not installed).

The runs alternate (7a, 7b, 7c, 7d, 7a, ...) so that a change of the machine's load
during the case affects them alike; the first run of each is a warm-up (it starts the worker
processes and imports the package in them) and is not counted. Every parallel run is checked to
give the serial errors exactly (the note says so). The speed-up is the ratio of the medians,
serial / parallel. The serial rows also report the CPU seconds of the process (all its threads):
7b's is the work itself; 7a's exceeds it by what BLAS's threads spend waiting for each other.
"""

import contextlib
import importlib.util
import logging
import os
import statistics
import time

import joblib
import numpy as np
from threadpoolctl import threadpool_limits

from sklearn_tpgmr.datasets import make_horticulture
from sklearn_tpgmr.experiments.horticulture import run_horticulture

__all__ = ["horticulture_speedup", "local_dask_client"]


def _same(a, b):
    return all(np.array_equal(a["errors"][m], b["errors"][m], equal_nan=True) for m in a["errors"])


@contextlib.contextmanager
def local_dask_client(n_workers=2):
    """A LocalCluster of single-threaded worker processes on loopback; yields its client.

    Shared with ``tests/test_dask.py``; needs ``distributed`` (import it, or skip, first).
    """
    import distributed

    cluster = distributed.LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    try:
        client = distributed.Client(cluster, timeout="60s")
        try:
            client.wait_for_workers(n_workers, timeout=60)
            yield client
        finally:
            client.close(timeout=30)
    finally:
        cluster.close(timeout=30)


def _serial_one_blas_thread(study):
    with threadpool_limits(limits=1, user_api="blas"):
        return run_horticulture(study, n_jobs=1)


def horticulture_speedup(cfg, row):
    """Rows ``7a``-``7d`` (serial, serial on one BLAS thread, ``n_jobs=2``, Dask).

    Parameters
    ----------
    cfg : dict
        The benchmark configuration; ``cfg["parallel_repeats"]`` timed runs of each variant.
    row : callable
        ``benchmarks.__main__.row``, which formats a result.
    """
    study = make_horticulture(random_state=0)
    n = len(study.recordings)
    repeats = cfg["parallel_repeats"]
    variants = {
        "serial": lambda: run_horticulture(study, n_jobs=1),
        "serial, 1 BLAS thread": lambda: _serial_one_blas_thread(study),
        "n_jobs=2": lambda: run_horticulture(study, n_jobs=2),
    }
    stack = contextlib.ExitStack()
    if importlib.util.find_spec("distributed") is not None:
        stack.enter_context(local_dask_client())

        def on_dask():
            with joblib.parallel_config(backend="dask"):
                return run_horticulture(study, n_jobs=-1)

        variants["dask"] = on_dask
    load_start = os.getloadavg()
    times = {name: [] for name in variants}
    cpu = {name: [] for name in variants}  # this process's CPU seconds (all its threads)
    same = {name: True for name in variants}
    reference = None
    with stack:
        for i in range(repeats + 1):  # run 0 is the warm-up
            for name, run in variants.items():
                start, start_cpu = time.perf_counter(), time.process_time()
                result = run()
                took, took_cpu = time.perf_counter() - start, time.process_time() - start_cpu
                if reference is None:
                    reference = result
                same[name] &= _same(reference, result)
                if i > 0:
                    times[name].append(took)
                    cpu[name].append(took_cpu)
    load_end = os.getloadavg()
    serial = statistics.median(times["serial"])
    serial_1 = statistics.median(times["serial, 1 BLAS thread"])
    load = f"load average {load_start[0]:.1f} -> {load_end[0]:.1f} on {os.cpu_count()} cores"
    data = f"horticulture, {n} participants"
    work = f"CPU {statistics.median(cpu['serial']):.2f} s"
    rows = [row("7a", "horticulture, n_jobs=1", times["serial"], note=f"{work}; {load}", data=data)]
    for cid, name, what in (
        ("7b", "serial, 1 BLAS thread", "horticulture, n_jobs=1, 1 BLAS thread"),
        ("7c", "n_jobs=2", "horticulture, n_jobs=2 (loky)"),
        ("7d", "dask", "horticulture, Dask LocalCluster(2)"),
    ):
        if name not in times:
            continue
        median = statistics.median(times[name])
        verdict = "the serial errors exactly" if same[name] else "ERRORS DIFFER from serial"
        note = f"{serial / median:.2f}x 7a"
        if cid == "7b":
            note = f"CPU {statistics.median(cpu[name]):.2f} s; " + note
        else:
            note += f", {serial_1 / median:.2f}x 7b"
        note += f" (ratios of medians); {verdict}"
        rows.append(row(cid, what, times[name], note=note, data=data))
    return rows
