"""Benchmark suite: ``python -m benchmarks [--quick] [--cases 1,4] [--output PATH]``.

Every case is timed several times (median and spread), its peak memory is measured with
``tracemalloc`` in a separate run (NumPy reports its buffers to it), and the plain per-step
reference implementation of ``benchmarks/reference.py`` runs the same work in the same process,
so every figure comes with a ratio to it. Where the reference would take minutes it runs on a
subset of the queries and its time is scaled linearly (marked ``~`` in the table). The 10,000
query case also measures the peak resident memory of a fresh subprocess.

Cases (reaching data: d = 2, P = 2, K = 3, 200 steps, unless stated):

1. fit TPGMR on 4 demonstrations;
2. fit AlphaTPGMR with ``gamma="auto"``;
3. predict one query (latency), TPGMR and AlphaTPGMR; with ``return_cov=True`` in both fusion
   orders (3c, 3d: the target is the ratio to the mean alone, shown as ``measured/target``);
4. predict 10,000 queries in one call (throughput, peak memory), and 1,000 (4c);
5. the paper's leave-one-out (PbDlib's ``Data02.mat`` when present) for TPGMR, AlphaTPGMR and
   MPGMM;
6. large: 100 demonstrations x 1,000 steps, d = 7, P = 3, K = 8: fit, and 1,000 predictions;
7. the speed-up of ``n_jobs=2``, and a Dask ``LocalCluster``, on the horticulture experiment
   (``benchmarks/parallel.py``);
8. linear quadratic tracking of 1,000 reproductions, both solution routes (rows LQ1, LQ2;
   ``benchmarks/tracking.py``);
9. one EM iteration on Data02 and on 20 demonstrations x 1,000 steps, d = 3, P = 3, K = 8.

Each row also shows ``vs prev``: the previous run's median (read from the results file this run
replaces) over this one's.

New cases are functions registered with :func:`case`; ``--cases`` selects them by id.
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import textwrap
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:  # run from anywhere: the reference lives beside this file
    sys.path.insert(0, str(ROOT))

from benchmarks import reference as R  # noqa: E402
from sklearn_tpgmr import MPGMM, TPGMR, AlphaTPGMR  # noqa: E402
from sklearn_tpgmr.datasets import load_pbdlib, make_reaching  # noqa: E402
from sklearn_tpgmr.frames import from_pose  # noqa: E402
from sklearn_tpgmr.metrics import trajectory_rmse  # noqa: E402

DATA02 = ROOT.parent / "shared" / "data" / "pbdlib" / "Data02.mat"
PBDLIB_TIMES = 1e-3 * np.arange(1, 201)

# Targets on a 2-core machine, in seconds (medians); peak memory in MB: issue 7's, tightened by
# issue 19's (fit, one query, 10,000 queries, the γ search, the EM iteration).
TARGETS = {
    "1": 1.2e-3,
    "2": 15e-3,
    "3a": 40e-6,
    "3b": 60e-6,
    "4a": 60e-3,
    "4b": 0.5,
    "4c": 8e-3,
    "6a": 30.0,
    "9a": 50e-6,
    "9b": 5e-3,
}
PEAK_TARGET_MB = {"4a": 500.0, "4b": 500.0}
# Targets on a ratio instead of a time: predict with return_cov=True over the same call without
# (one query), issue 19.
RATIO_TARGETS = {"3c": 1.4, "3d": 1.4}

CASES = []


def case(func):
    """Register a benchmark case: ``func(config) -> list of result rows``."""
    CASES.append(func)
    return func


# -- measuring ---------------------------------------------------------------------------------
def timed(fn, repeats, warmup=1):
    """Wall-clock seconds of ``repeats`` calls after ``warmup`` unmeasured ones."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def peak_mb(fn):
    """Peak memory traced (NumPy buffers included) during one call, in MB."""
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        fn()
        return (tracemalloc.get_traced_memory()[1] - base) / 2**20
    finally:
        tracemalloc.stop()


def row(
    case_id, what, times, peak=None, ref=None, ref_note="", note="", data="reaching", ratio=None
):
    """One result: median, spread, peak memory, reference time and the ratio.

    ``ratio``: for a case whose target is a ratio (``RATIO_TARGETS``), the measured one.
    """
    med = statistics.median(times)
    q = np.percentile(times, [25, 75]) if len(times) > 1 else (times[0], times[0])
    ref_med = None if ref is None else statistics.median(ref)
    target = TARGETS.get(case_id)
    peak_target = PEAK_TARGET_MB.get(case_id)
    ratio_target = RATIO_TARGETS.get(case_id)
    met = None
    if target is not None:
        met = bool(med <= target) and (peak_target is None or (peak or 0) <= peak_target)
    if ratio_target is not None:
        met = ratio is not None and bool(ratio <= ratio_target)
    return {
        "case": case_id,
        "what": what,
        "data": data,
        "runs": len(times),
        "median_s": med,
        "iqr_s": float(q[1] - q[0]),
        "min_s": min(times),
        "max_s": max(times),
        "peak_mb": peak,
        "reference_s": ref_med,
        "reference_note": ref_note,
        "speedup": None if ref_med is None else ref_med / med,
        "target_s": target,
        "peak_target_mb": peak_target,
        "ratio": ratio,
        "ratio_target": ratio_target,
        "met": met,
        "note": note,
    }


# -- data ----------------------------------------------------------------------------------------
def reaching():
    d = make_reaching(n_demos=4, n_steps=200, random_state=0)
    return d.X, d.frames, d.times


def reaching_queries(n, goal, seed=0):
    """``n`` situations like the demonstrations': start pose in a box, the goal fixed."""
    rng = np.random.default_rng(seed)
    start = from_pose(rng.uniform([-0.2, -0.2], [1.0, 1.0], (n, 2)), rng.uniform(-np.pi, np.pi, n))
    return np.stack([start, np.broadcast_to(goal, start.shape)], axis=1)


def random_frames(rng, n, P, d, scale=(0.5, 1.5)):
    Q = np.linalg.qr(rng.standard_normal((n * P, d, d)))[0]
    A = Q * rng.uniform(*scale, (n * P, 1, 1))
    b = rng.uniform(-1.0, 1.0, (n * P, d))
    F = np.zeros((n * P, d + 1, d + 1))
    F[:, :d, :d], F[:, :d, d], F[:, d, d] = A, b, 1.0
    return F.reshape(n, P, d + 1, d + 1)


def large_demos(n_demos=100, n_steps=1000, d=7, P=3, seed=0):
    """Demonstrations that follow a smooth local curve in frame j during the j-th part of time."""
    rng = np.random.default_rng(seed)
    frames = random_frames(rng, n_demos, P, d)
    t = np.linspace(0.0, 1.0, n_steps)
    k = np.arange(1, d + 1)
    curves = np.stack([0.3 * np.sin(np.pi * np.outer(t, k) + j) for j in range(P)])  # (P,T,d)
    A, b = frames[..., :d, :d], frames[..., :d, d]
    seen = np.einsum("mjab,jtb->mtja", A, curves) + b[:, None]  # (n, T, P, d)
    centres = (np.arange(P) + 0.5) / P
    s = np.exp(-0.5 * ((t[:, None] - centres) / (0.5 / P)) ** 2)
    s /= s.sum(axis=1, keepdims=True)  # (T, P), a partition of unity over time
    X = np.einsum("tj,mtja->mta", s, seen) + 0.01 * rng.standard_normal((n_demos, n_steps, d))
    return X, frames, t


# -- cases ---------------------------------------------------------------------------------------
@case
def fit_tpgmr(cfg):
    X, F, times = reaching()
    times_ = timed(lambda: TPGMR().fit(X, F), cfg["repeats"])
    ref = timed(lambda: R.fit_tpgmr(X, F, times), cfg["ref_repeats"], warmup=0)
    peak = peak_mb(lambda: TPGMR().fit(X, F))
    return [row("1", "fit TPGMR, 4 demos", times_, peak, ref)]


@case
def fit_alpha(cfg):
    X, F, times = reaching()
    model = AlphaTPGMR().fit(X, F)
    times_ = timed(lambda: AlphaTPGMR().fit(X, F), max(3, cfg["repeats"] // 4))
    ref = timed(lambda: R.fit_alpha_tpgmr(X, F, times), 1, warmup=0)
    peak = peak_mb(lambda: AlphaTPGMR().fit(X, F))
    note = f"{len(model.gamma_search_['gamma'])} cost evaluations, gamma_={model.gamma_:.4f}"
    return [row("2", 'fit AlphaTPGMR, gamma="auto"', times_, peak, ref, note=note)]


@case
def predict_one(cfg):
    X, F, times = reaching()
    q = reaching_queries(1, F[0, 1], seed=1)
    out = []
    for cid, cls, kw in (("3a", TPGMR, {}), ("3b", AlphaTPGMR, {})):
        model = cls(**kw).fit(X, F)
        times_ = timed(lambda model=model: model.predict(q), cfg["repeats"] * 20, warmup=20)
        if cls is TPGMR:
            ref_model, w = R.fit_tpgmr(X, F, times), None
        else:
            ref_model = R.fit_alpha_tpgmr(X, F, times, gamma=model.gamma_)
            w = R.step_weights(ref_model)
        ref = timed(lambda m=ref_model, w=w: R.predict(m, q, None, w), cfg["ref_repeats"])
        peak = peak_mb(lambda model=model: model.predict(q))
        out.append(row(cid, f"predict 1 query, {cls.__name__}", times_, peak, ref))
    # return_cov=True against the same call without, in both fusion orders (a ratio target);
    # mean-only and with-covariance calls alternate so that both see the same machine.
    for cid, fusion in (("3c", "product"), ("3d", "gmr")):
        model = TPGMR(fusion=fusion).fit(X, F)
        mean_only, with_cov = [], []
        for _ in range(cfg["repeats"]):
            mean_only += timed(lambda model=model: model.predict(q), 20, warmup=5)
            with_cov += timed(lambda model=model: model.predict(q, return_cov=True), 20, warmup=5)
        ratio = statistics.median(with_cov) / statistics.median(mean_only)
        ref_model = R.fit_tpgmr(X, F, times, fusion=fusion)
        ref = timed(lambda m=ref_model: R.predict(m, q), cfg["ref_repeats"])
        peak = peak_mb(lambda model=model: model.predict(q, return_cov=True))
        note = (
            f"return_cov=True {ratio:.2f}x the mean alone "
            f"({statistics.median(mean_only) * 1e6:.0f} us; target 1.4x)"
        )
        what = f"1 query + cov, TPGMR {fusion}"
        out.append(row(cid, what, with_cov, peak, ref, note=note, ratio=ratio))
    return out


def _rss_of_predict(cls_name, n):
    """Peak resident memory (MB) of a fresh process during one ``predict`` of ``n`` queries."""
    code = textwrap.dedent(
        f"""
        import resource, sys
        sys.path.insert(0, {str(ROOT)!r})
        from benchmarks.__main__ import reaching, reaching_queries
        from sklearn_tpgmr import {cls_name}
        X, F, _ = reaching()
        model = {cls_name}().fit(X, F)
        q = reaching_queries({n}, F[0, 1])
        model.predict(q[:10])
        def status(key):
            for line in open("/proc/self/status"):
                if line.startswith(key):
                    return int(line.split()[1]) / 1024
        before = status("VmRSS")
        try:
            # Reset the high-water mark, so that the peak is this call's, not that of what ran
            # before it (compiling the kernels takes a few hundred MB).
            with open("/proc/self/clear_refs", "w") as f:
                f.write("5")
            reset = True
        except OSError:
            reset = False
        model.predict(q)
        if reset:
            peak = status("VmHWM")
        else:
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(before, peak)
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    before, peak = float(out[0]), float(out[1])
    return peak - before, peak


@case
def predict_many(cfg):
    X, F, times = reaching()
    n = 10_000
    q = reaching_queries(n, F[0, 1], seed=2)
    n_ref = cfg["ref_queries"]
    out = []
    # A thousand queries: between the latency of case 3 and the throughput of 4a.
    model = TPGMR().fit(X, F)
    q1000 = q[:1000]
    times_ = timed(lambda: model.predict(q1000), cfg["repeats"] * 2)
    ref_model = R.fit_tpgmr(X, F, times)
    ref = [t * 1000 / n_ref for t in timed(lambda: R.predict(ref_model, q[:n_ref]), 1, warmup=0)]
    peak = peak_mb(lambda: model.predict(q1000))
    ref_note = f"~{n_ref} queries x {1000 // n_ref}"
    out.append(row("4c", "predict 1,000 queries, TPGMR", times_, peak, ref, ref_note=ref_note))
    for cid, cls in (("4a", TPGMR), ("4b", AlphaTPGMR)):
        model = cls().fit(X, F)
        times_ = timed(lambda model=model: model.predict(q), cfg["repeats"] // 2 + 1)
        if cls is TPGMR:
            ref_model, w = R.fit_tpgmr(X, F, times), None
        else:
            ref_model = R.fit_alpha_tpgmr(X, F, times, gamma=model.gamma_)
            w = R.step_weights(ref_model)
        ref = timed(lambda m=ref_model, w=w: R.predict(m, q[:n_ref], None, w), 1, warmup=0)
        ref = [t * n / n_ref for t in ref]
        peak = peak_mb(lambda model=model: model.predict(q))
        rss_delta, rss_peak = _rss_of_predict(cls.__name__, n)
        note = f"RSS +{rss_delta:.0f} MB during the call (process peak {rss_peak:.0f} MB)"
        out.append(
            row(
                cid,
                f"predict 10,000 queries, {cls.__name__}",
                times_,
                max(peak, rss_delta),
                ref,
                ref_note=f"~{n_ref} queries x {n // n_ref}",
                note=note,
            )
        )
    return out


def _loo(make_model, X, F):
    errors = []
    for i in range(X.shape[0]):
        keep = np.arange(X.shape[0]) != i
        model = make_model().fit(X[keep], F[keep])
        errors.append(trajectory_rmse(X[i : i + 1], model.predict(F[i : i + 1])))
    return float(np.mean(errors))


def _loo_reference(kind, X, F, times, folds=None):
    errors = []
    for i in range(X.shape[0] if folds is None else folds):
        keep = np.arange(X.shape[0]) != i
        if kind == "TPGMR":
            m = R.fit_tpgmr(X[keep], F[keep], times)
            y = R.predict(m, F[i : i + 1])[0]
        elif kind == "AlphaTPGMR":
            m = R.fit_alpha_tpgmr(X[keep], F[keep], times)
            y = R.predict(m, F[i : i + 1], None, R.step_weights(m))[0]
        else:
            m = R.fit_mpgmm(X[keep], F[keep], times)
            y = R.predict_mpgmm(m, F[i : i + 1])[0]
        errors.append(np.sqrt(np.mean(np.sum((X[i] - y[0]) ** 2, axis=-1))))
    return float(np.mean(errors))


@case
def leave_one_out(cfg):
    if DATA02.is_file():
        d = load_pbdlib(DATA02)
        X, F, times, data = d.X, d.frames, PBDLIB_TIMES, "Data02"
    else:
        (X, F, times), data = reaching(), "reaching"
    out = []
    for cid, cls in (("5a", TPGMR), ("5b", AlphaTPGMR), ("5c", MPGMM)):
        rmse = _loo(lambda cls=cls: cls(times=times), X, F)
        times_ = timed(lambda cls=cls: _loo(lambda: cls(times=times), X, F), cfg["loo_repeats"])
        ref_rmse = []
        folds = cfg["loo_ref_folds"] or X.shape[0]
        ref = timed(
            lambda n=cls.__name__, out=ref_rmse, k=folds: out.append(
                _loo_reference(n, X, F, times, k)
            ),
            1,
            warmup=0,
        )
        ref = [t * X.shape[0] / folds for t in ref]
        ref_note = "" if folds == X.shape[0] else f"~{folds} of {X.shape[0]} folds"
        peak = peak_mb(lambda cls=cls: _loo(lambda: cls(times=times), X, F))
        note = f"LOO RMSE {rmse:.4f} (reference {ref_rmse[-1]:.4f}"
        note += ")" if folds == X.shape[0] else f" on its {folds} fold(s))"
        out.append(
            row(
                cid,
                f"leave-one-out, {cls.__name__}",
                times_,
                peak,
                ref,
                ref_note=ref_note,
                note=note,
                data=data,
            )
        )
    return out


@case
def large(cfg):
    n_demos, n_steps = cfg["large_shape"]
    X, F, times = large_demos(n_demos, n_steps)
    data = f"{n_demos}x{n_steps}, d=7, P=3, K=8"
    model = TPGMR(n_components=8, times=times)
    fit_times = timed(lambda: model.fit(X, F), cfg["large_repeats"], warmup=0)
    n_iter = model.n_iter_
    # The reference runs exactly as many EM iterations (its cost is linear in the demonstrations:
    # --quick times it on some of them and scales).
    n_ref_demos = cfg["large_ref_demos"] or n_demos
    ref_fit = timed(
        lambda: R.fit_tpgmr(
            X[:n_ref_demos], F[:n_ref_demos], times, n_components=8, max_iter=n_iter, tol=-np.inf
        ),
        1,
        warmup=0,
    )
    ref_fit = [t * n_demos / n_ref_demos for t in ref_fit]
    ref_fit_note = f"~{n_ref_demos} demos x {n_demos // n_ref_demos}"
    if n_ref_demos == n_demos:
        ref_fit_note = ""
    fit_peak = peak_mb(lambda: TPGMR(n_components=8, times=times).fit(X, F))
    rng = np.random.default_rng(3)
    q = random_frames(rng, 1000, 3, 7)
    pred_times = timed(lambda: model.predict(q), cfg["large_repeats"])
    ref_model = R.fit_tpgmr(X[:2], F[:2], times, n_components=8, max_iter=6)
    n_ref = 2
    ref_pred = [t * 1000 / n_ref for t in timed(lambda: R.predict(ref_model, q[:n_ref]), 1)]
    pred_peak = peak_mb(lambda: model.predict(q))
    return [
        row(
            "6a",
            "large: fit TPGMR",
            fit_times,
            fit_peak,
            ref_fit,
            ref_note=ref_fit_note,
            note=f"{n_iter} EM iterations",
            data=data,
        ),
        row(
            "6b",
            "large: predict 1,000 queries",
            pred_times,
            pred_peak,
            ref_pred,
            ref_note=f"~{n_ref} queries x {1000 // n_ref}",
            data=data,
        ),
    ]


@case
def parallel(cfg):
    from benchmarks.parallel import horticulture_speedup

    return horticulture_speedup(cfg, row)


@case
def tracking(cfg):
    from benchmarks.tracking import tracking_cases

    return tracking_cases(cfg, row, timed, peak_mb)


def _per_iteration(fit, few, many, repeats):
    """Seconds per EM iteration: the difference of the median fits running ``many`` and ``few``
    iterations (the initialisation and set-up cancel), over ``many - few``."""
    a = statistics.median(timed(lambda: fit(few), repeats))
    b = statistics.median(timed(lambda: fit(many), repeats))
    return [(b - a) / (many - few)]


@case
def em_iteration(cfg):
    """Cost of one EM iteration: Data02 (or the reaching data) and a larger case."""
    from sklearn_tpgmr.mixture import fit_tpgmm, local_data

    if DATA02.is_file():
        d = load_pbdlib(DATA02)
        small, name = (d.X, d.frames, PBDLIB_TIMES), "Data02"
    else:
        small, name = reaching(), "reaching"
    cases = (
        ("9a", f"EM iteration, {name} (K = 3)", small, 3, (10, 60), (2, 6), name),
        (
            "9b",
            "EM iteration, 20x1000, d=3, P=3, K=8",
            large_demos(20, 1000, d=3, P=3),
            8,
            (4, 14),
            (1, 4),  # the reference's set-up varies by more than one of its iterations
            "20x1000, d=3, P=3, K=8",
        ),
    )
    out = []
    for cid, what, (X, F, times), K, (few, many), (rfew, rmany), data in cases:
        local = local_data(X, F, times)

        def fit(n, local=local, K=K):
            # tol < 0 never stops early: exactly n iterations (below parameter validation).
            fit_tpgmm(
                local,
                n_components=K,
                init_params="time",
                reg_covar=1e-4,
                tol=-1.0,
                max_iter=n,
                random_state=0,
            )

        def ref(n, X=X, F=F, times=times, K=K):
            R.fit_tpgmm(X, F, times, n_components=K, tol=-1.0, max_iter=n)

        repeats = max(3, cfg["repeats"] if cid == "9a" else cfg["large_repeats"] * 3)
        per = _per_iteration(fit, few, many, repeats)
        ref_per = _per_iteration(ref, rfew, rmany, max(3, cfg["ref_repeats"]))
        note = f"median fits of {many} and {few} iterations, difference per iteration"
        out.append(row(cid, what, per, ref=ref_per, note=note, data=data))
    return out


@case
def pose(cfg):
    from benchmarks.pose import pose_cases

    return pose_cases(cfg, row, timed, peak_mb)


# -- machine and report --------------------------------------------------------------------------
def _compiled_kernels():
    """Numba's version where the package's compiled kernels run, else why they do not."""
    from sklearn_tpgmr import _compiled

    if not _compiled.enabled():
        return f"off (numba not installed, or {_compiled.ENV}=0): NumPy paths"
    import numba

    return f"numba {numba.__version__}"


def machine():
    cpu = platform.processor()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from threadpoolctl import threadpool_info

        blas = [
            {k: v for k, v in info.items() if k in ("internal_api", "version", "architecture")}
            | {"num_threads": info.get("num_threads")}
            for info in threadpool_info()
        ]
    except ImportError:
        blas = "threadpoolctl not installed"
    import scipy
    import sklearn

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
        "blas": blas,
        "compiled_kernels": _compiled_kernels(),
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "platform": platform.platform(),
    }


def _fmt_time(s):
    if s is None:
        return "-"
    if s < 1e-3:
        return f"{s * 1e6:.0f} us"
    if s < 1:
        return f"{s * 1e3:.1f} ms"
    return f"{s:.2f} s"


def print_table(rows, info, previous=None):
    """The results; ``previous`` maps case ids to the medians of the last run (``vs prev`` is
    previous / now: above 1 is faster than last time)."""
    previous = previous or {}
    print(f"\nMachine: {info['cpu']}, {info['cores']} cores; Python {info['python']}, ", end="")
    print(f"NumPy {info['numpy']}, SciPy {info['scipy']}, scikit-learn {info['scikit-learn']}")
    for b in info["blas"] if isinstance(info["blas"], list) else []:
        print(
            f"BLAS: {b.get('internal_api')} {b.get('version')} ({b.get('architecture')}, "
            f"{b.get('num_threads')} threads); OPENBLAS_CORETYPE={info['OPENBLAS_CORETYPE']}"
        )
    print(f"Compiled kernels: {info['compiled_kernels']}")
    print(f"Load average at start: {info['load_average']}\n")
    head = (
        f"{'case':5} {'what':36} {'median':>9} {'IQR':>9} {'peak MB':>8} "
        f"{'reference':>10} {'speed-up':>9} {'target':>9} {'met':>4} {'vs prev':>8}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        ref = _fmt_time(r["reference_s"])
        if r["reference_note"]:
            ref = "~" + ref
        speed = "-" if r["speedup"] is None else f"{r['speedup']:.0f}x"
        met = "" if r["met"] is None else ("yes" if r["met"] else "NO")
        peak = "-" if r["peak_mb"] is None else f"{r['peak_mb']:.1f}"
        prev = previous.get(r["case"])
        prev = "-" if not prev or not r["median_s"] else f"{prev / r['median_s']:.2f}x"
        target = _fmt_time(r["target_s"])
        if r.get("ratio_target") is not None:  # a ratio target: the measured ratio beside it
            ratio = "-" if r.get("ratio") is None else f"{r['ratio']:.2f}"
            target = f"{ratio}/{r['ratio_target']:.1f}x"
        print(
            f"{r['case']:5} {r['what'][:36]:36} {_fmt_time(r['median_s']):>9} "
            f"{_fmt_time(r['iqr_s']):>9} {peak:>8} {ref:>10} {speed:>9} "
            f"{target:>9} {met:>4} {prev:>8}"
        )
    notes = [r for r in rows if r["note"] or r["reference_note"]]
    if notes:
        print()
    for r in notes:
        extra = "; ".join(
            x for x in (r["note"], r["reference_note"] and "reference " + r["reference_note"]) if x
        )
        print(f"  {r['case']}: {extra}")


def _previous_medians(path):
    """Case id -> median of the results file this run is about to replace (if any)."""
    try:
        results = json.loads(Path(path).read_text())["results"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return {r["case"]: r["median_s"] for r in results if r.get("median_s")}


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--quick", action="store_true", help="fewer runs (under 2 minutes)")
    parser.add_argument("--cases", default="", help="comma-separated case numbers, e.g. 1,4")
    parser.add_argument("--output", default=None, help="JSON file (default: benchmarks/)")
    args = parser.parse_args(argv)
    cfg = {
        "repeats": 20,
        "ref_repeats": 3,
        "ref_queries": 20,
        "loo_repeats": 5,
        "large_shape": (100, 1000),
        "large_repeats": 3,
        "large_ref_demos": None,
        "loo_ref_folds": None,
        "parallel_repeats": 3,
    }
    if args.quick:
        cfg.update(repeats=8, ref_repeats=1, ref_queries=4, loo_repeats=2, large_repeats=1)
        cfg.update(large_ref_demos=10, loo_ref_folds=1)
        cfg.update(parallel_repeats=1)
    wanted = {c.strip() for c in args.cases.split(",") if c.strip()}
    info = machine()
    rows = []
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # e.g. EM convergence warnings of the reference's folds
        for number, func in enumerate(CASES, start=1):
            if wanted and str(number) not in wanted:
                continue
            start = time.perf_counter()
            new = func(cfg)
            rows.extend(new)
            took = time.perf_counter() - start
            print(f"case {number} ({func.__name__}): {took:.1f} s", flush=True)
    info["load_average_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    info["wall_time_s"] = time.perf_counter() - t0
    suffix = "-quick" if args.quick else ""
    path = Path(args.output) if args.output else HERE / f"results{suffix}.json"
    print_table(rows, info, _previous_medians(path))
    print(f"\nTotal {info['wall_time_s']:.0f} s; load average at the end", info["load_average_end"])
    path.write_text(json.dumps({"machine": info, "config": cfg, "results": rows}, indent=2))
    print(f"Wrote {path}")


if __name__ == "__main__":
    main()
