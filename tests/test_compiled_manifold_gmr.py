"""The compiled GMR on the manifold (``sklearn_tpgmr._compiled.manifold_gmr``) against its NumPy
twin (``_manifold_gmr.gmr_soa`` with ``SKLEARN_TPGMR_NUMBA=0``) and the per-step GMR of
``benchmarks/reference_pose.py``; whole pose predictions with the kernels on and off."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_pose_product import _random_model

from benchmarks.reference_pose import pose_gmr
from sklearn_tpgmr import TPGMR, AlphaTPGMR, _compiled
from sklearn_tpgmr._manifold_gmr import manifold_gmr
from sklearn_tpgmr.datasets import make_pick
from sklearn_tpgmr.manifold import geodesic_angle

numba = pytest.importorskip("numba", reason="numba (the speed extra) is not installed")


def _both(monkeypatch, *args, **kwargs):
    """``manifold_gmr`` by the kernel, then by the NumPy twin."""
    monkeypatch.delenv(_compiled.ENV, raising=False)
    compiled = manifold_gmr(*args, **kwargs)
    monkeypatch.setenv(_compiled.ENV, "0")
    twin = manifold_gmr(*args, **kwargs)
    monkeypatch.delenv(_compiled.ENV)
    return compiled, twin


def _close(compiled, twin, tol=1e-12):
    for c, t in zip(compiled, twin, strict=True):
        if t is None:
            assert c is None
            continue
        assert c.shape == t.shape
        assert np.abs(c - t).max() <= tol * max(1.0, np.abs(t).max())


def _stack(models, per_step=0):
    """The models as a batch ``(B, S, K, ...)``: ``S = 1``, or ``per_step`` steps of slowly
    turning copies (each step its own Gaussians, as moving frames give)."""
    out = {key: np.stack([m[key] for m in models])[:, None] for key in models[0]}
    if per_step:
        turn = Rotation.from_rotvec(np.linspace(0, 0.3, per_step)[:, None] * [0.0, 1.0, 0.0])
        q = out["quats"][:, 0]  # (B, K, 4)
        out["quats"] = np.stack(
            [
                (turn[s] * Rotation.from_quat(q.reshape(-1, 4))).as_quat().reshape(q.shape)
                for s in range(per_step)
            ],
            axis=1,
        )
        shift = np.linspace(0, 0.5, per_step)[None, :, None, None]
        out["means"] = out["means"] + shift * np.r_[0.0, np.ones(out["means"].shape[-1] - 1)]
        out["covariances"] = np.repeat(out["covariances"], per_step, axis=1)
    return out


@pytest.mark.parametrize("K, e", [(1, 3), (3, 1), (5, 4), (7, 2)])
@pytest.mark.parametrize("n_batch", [1, 4])
def test_kernel_is_the_numpy_twin_and_the_per_step_reference(monkeypatch, K, e, n_batch):
    """Mixtures near half a turn (all but the last of the batch) with random quaternion signs,
    stamps beyond the components' range: the kernel's means and covariances are the NumPy
    path's to 1e-12 and the per-step reference's to 1e-10."""
    rng = np.random.default_rng(100 * K + 10 * e + n_batch)
    models = [_random_model(rng, K, e, near_half_turn=i < n_batch - 1) for i in range(n_batch)]
    for m in models:
        m["weights"] = models[0]["weights"]  # one set of weights for the batch
    times = np.linspace(-0.3, 1.3, 41)
    stack = _stack(models)
    args = (np.log(models[0]["weights"]), stack["means"], stack["quats"], stack["covariances"])
    compiled, twin = _both(monkeypatch, *args, times)
    _close(compiled, twin)
    no_cov, _ = _both(monkeypatch, *args, times, return_cov=False)
    assert no_cov[2] is None
    assert np.array_equal(no_cov[0], compiled[0]) and np.array_equal(no_cov[1], compiled[1])
    for b, model in enumerate(models):
        ref_e, ref_q, ref_cov = pose_gmr(model, times)
        assert np.abs(compiled[0][b] - ref_e).max() < 1e-10
        assert geodesic_angle(compiled[1][b], ref_q).max() < 1e-10
        assert np.abs(compiled[2][b] - ref_cov).max() < 1e-10 * np.abs(ref_cov).max()
    # Unit quaternions.
    assert np.abs(np.linalg.norm(compiled[1], axis=-1) - 1.0).max() < 1e-14


def test_kernel_with_gaussians_per_step(monkeypatch):
    """``S = T``: each step with its own components (moving frames); step ``s`` is the
    reference GMR of step ``s``'s mixture at that step's stamp."""
    rng = np.random.default_rng(7)
    models = [_random_model(rng, 3, 3, near_half_turn=i == 0) for i in range(2)]
    for m in models:
        m["weights"] = models[0]["weights"]
    T = 9
    times = np.linspace(0.0, 1.0, T)
    stack = _stack(models, per_step=T)
    args = (np.log(models[0]["weights"]), stack["means"], stack["quats"], stack["covariances"])
    compiled, twin = _both(monkeypatch, *args, times)
    _close(compiled, twin)
    for b in range(2):
        for s in range(T):
            model = {key: stack[key][b, s] for key in ("means", "quats", "covariances")}
            model["weights"] = models[0]["weights"]
            ref_e, ref_q, ref_cov = pose_gmr(model, times[s : s + 1])
            assert np.abs(compiled[0][b, s] - ref_e[0]).max() < 1e-10
            assert geodesic_angle(compiled[1][b, s], ref_q[0]) < 1e-10
            assert np.abs(compiled[2][b, s] - ref_cov[0]).max() < 1e-10 * np.abs(ref_cov).max()


def test_kernel_where_one_newton_step_is_not_enough_and_weights_vanish(monkeypatch):
    """Two components 2.5 rad apart with equal weights cross over mid-way (the steps there need
    more than the first Newton step: the gathered iterations), and stamps far outside the
    components' range give responsibilities that underflow to zero: the NumPy twin's results
    and the reference's."""
    D = 1 + 3 + 3
    cov = np.tile(0.05 * np.eye(D), (2, 1, 1))
    cov[:, 0, 0] = 0.01
    quats = Rotation.from_rotvec([[0.0, 0.0, 0.0], [0.0, 2.5, 0.0]]).as_quat() * [[1.0], [-1.0]]
    model = {
        "weights": np.array([0.5, 0.5]),
        "means": np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0]]),
        "quats": quats,
        "covariances": cov,
    }
    times = np.r_[np.linspace(0.3, 0.7, 21), -40.0, 50.0]
    args = [model[key][None, None] for key in ("means", "quats", "covariances")]
    compiled, twin = _both(monkeypatch, np.log(model["weights"]), *args, times)
    _close(compiled, twin)
    ref_e, ref_q, ref_cov = pose_gmr(model, times)
    assert np.abs(compiled[0][0] - ref_e).max() < 1e-10
    assert geodesic_angle(compiled[1][0], ref_q).max() < 1e-10
    assert np.abs(compiled[2][0] - ref_cov).max() < 1e-10 * np.abs(ref_cov).max()
    assert np.isfinite(compiled[2]).all()


@pytest.fixture(scope="module")
def pick():
    return make_pick(n_demos=6, n_steps=50, random_state=3)


@pytest.mark.parametrize("fusion", ["product", "gmr"])
@pytest.mark.parametrize("estimator", [TPGMR, AlphaTPGMR])
def test_pose_predictions_with_kernels_on_and_off(monkeypatch, pick, fusion, estimator):
    """Fit and predict (1 and 5 queries, static and moving frames, with covariances) with the
    kernels on and with ``SKLEARN_TPGMR_NUMBA=0``: the same to 1e-12."""
    queries = make_pick(n_demos=5, n_steps=50, random_state=4).frames
    moving = np.repeat(queries[:2, None], 50, axis=1)

    def run():
        params = {"gamma": 1.0} if estimator is AlphaTPGMR else {}
        model = estimator(n_components=3, orientation=3, fusion=fusion, **params)
        model.fit(pick.X, pick.frames)
        return [model.predict(f, return_cov=True) for f in (queries[:1], queries, moving)]

    monkeypatch.delenv(_compiled.ENV, raising=False)
    on = run()
    monkeypatch.setenv(_compiled.ENV, "0")
    off = run()
    for (y_on, cov_on), (y_off, cov_off) in zip(on, off, strict=True):
        assert np.abs(y_on - y_off).max() < 1e-12
        assert np.abs(cov_on - cov_off).max() < 1e-12 * np.abs(cov_off).max()
