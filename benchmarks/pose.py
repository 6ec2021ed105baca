"""Benchmark cases P1-P3: the pose model (``orientation=3``) on the generated pick task.

The data are :func:`~sklearn_tpgmr.datasets.make_pick`'s: 10 demonstrations of 200 steps,
state ``[position, quaternion, hand]`` (8 columns), two frames (start and object, with
rotations), 5 components.

- ``P1``: fit :class:`~sklearn_tpgmr.TPGMR` (EM on the manifold; no target). The reference is
  the per-step Riemannian GMM of ``benchmarks/reference_pose.py`` on one frame of the same data
  (the same EM on half the frames: a lower bound of what a per-step TP-GMM would take).
- ``P2``: ``predict`` of 1 query, both fusion orders (target 1 ms on 2 cores). The reference is
  the per-step GMR of ``reference_pose.py`` for one frame.
- ``P3``: ``predict`` of 10,000 queries (target 2 s on 2 cores); peak memory of 1,000; also
  with ``n_jobs=2`` (the chunks of queries on two threads).
"""

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.datasets import make_pick

from .reference_pose import fit_pose_gmm, pose_gmr

__all__ = ["pose_cases"]

TARGETS = {"P2": 1e-3, "P3": 2.0}
_K = 5


def _data():
    return make_pick(n_demos=10, n_steps=200, random_state=0)


def _single_frame(demos):
    """The demonstrations' ``[t, e]`` and orientations in the object frame alone."""
    from sklearn_tpgmr._pose_em import PoseLayout, local_poses

    data, q = local_poses(demos.X, demos.frames[:, 1:], demos.times, PoseLayout(3, 8))
    return data[:, 0], q[:, 0]


def pose_cases(cfg, row, timed, peak_mb):
    """Rows of the pose cases (``cfg`` as the benchmark's)."""
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    warnings.simplefilter("ignore", ConvergenceWarning)
    demos = _data()
    X, F = demos.X, demos.frames
    data, quats = _single_frame(demos)
    out = []
    fit = timed(
        lambda: TPGMR(n_components=_K, orientation=3).fit(X, F), max(1, cfg["repeats"] // 7), 0
    )
    ref = timed(lambda: fit_pose_gmm(data, quats, n_components=_K), 1, warmup=0)
    model = TPGMR(n_components=_K, orientation=3).fit(X, F)
    note = f"{model.n_iter_} EM iterations; reference: one frame, {len(ref)} run"
    out.append(
        row(
            "P1",
            "fit pose TPGMR, 10 demos x 200 steps",
            fit,
            None,
            ref,
            note=note,
            data="make_pick",
        )
    )
    ref_model = fit_pose_gmm(data, quats, n_components=_K)
    ref_1 = timed(lambda: pose_gmr(ref_model, demos.times), 1, warmup=0)
    queries = make_pick(n_demos=10_000, n_steps=10, random_state=2).frames
    for fusion in ("product", "gmr"):
        model = TPGMR(n_components=_K, orientation=3, fusion=fusion).fit(X, F)
        one = timed(lambda m=model: m.predict(queries[:1]), cfg["repeats"] * 5, warmup=5)
        out.append(
            row(
                "P2",
                f"predict 1 query, pose TPGMR {fusion}",
                one,
                None,
                ref_1,
                ref_note="per-step GMR, one frame",
                data="make_pick",
            )
        )
        # Seconds to minutes per call on a busy machine: few runs, no warm-up; the peak memory
        # of a tenth of the queries. Then both cores: the query chunks on two threads (they
        # gain only while NumPy's calls, not the Python between them, hold the time).
        for n_jobs, label in ((None, ""), (2, ", n_jobs=2")):
            model.set_params(n_jobs=n_jobs)
            many = timed(lambda m=model: m.predict(queries), max(1, cfg["repeats"] // 7), 0)
            peak = peak_mb(lambda m=model: m.predict(queries[:1000])) if n_jobs is None else None
            out.append(
                row(
                    "P3",
                    f"predict 10,000 queries, pose TPGMR {fusion}{label}",
                    many,
                    peak,
                    [t * 10_000 for t in ref_1],
                    ref_note="per-step GMR x 10,000",
                    data="make_pick",
                )
            )
    for r in out:
        target = TARGETS.get(r["case"])
        if target is not None:
            r["target_s"], r["met"] = target, bool(r["median_s"] <= target)
    return out
