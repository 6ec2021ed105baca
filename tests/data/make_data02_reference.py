"""Write ``data02_reference.npz``: the package's outputs on PbDlib's Data02, frozen.

Made ONCE with the code of commit 4b801e1 (before the EM driver was shared and the hot paths of
issue 19 were rewritten): ``git archive 4b801e1 sklearn_tpgmr | tar -x -C /tmp/old`` then
``PYTHONPATH=/tmp/old python tests/data/make_data02_reference.py``.
``tests/test_data02_reference.py`` checks that today's code gives the same numbers to 1e-12
(MPGMM: to twice its own round-off spread, see :func:`spreads`).
Rerunning this script with newer code would only freeze the newer code: do not, unless a change
of results is intended and documented.
"""

import warnings
from pathlib import Path

import numpy as np
import sklearn

from sklearn_tpgmr import MPGMM, TPGMM, TPGMR, AlphaTPGMR
from sklearn_tpgmr.datasets import load_pbdlib
from sklearn_tpgmr.frames import from_pose, planar_rotation

HERE = Path(__file__).resolve().parent
DATA02 = HERE.parents[2] / "shared" / "data" / "pbdlib" / "Data02.mat"
TIMES = 1e-3 * np.arange(1, 201)
# The frozen αTP-GMR outputs are those of the paper's γ search (fminbnd alone), the only one
# commit 4b801e1 had; since issue 14 the default search starts with a coarse grid (an intended,
# documented change of results), and gamma_grid=0 is the frozen search.
PAPER_SEARCH = {"gamma_grid": 0} if "gamma_grid" in AlphaTPGMR().get_params() else {}


def queries(frames):
    """The demonstrations' own frames and three new ones (fixed seed)."""
    rng = np.random.default_rng(11)
    angles = rng.uniform(-np.pi, np.pi, (3, 2))
    new = from_pose(rng.uniform(-1, 1, (3, 2, 2)), planar_rotation(angles))
    return np.concatenate([frames, new])


def small_mpgmm_case():
    """Four frames in 3-D with orientations: 49 task parameters (the M-step's Gram matrix)."""
    rng = np.random.default_rng(5)
    n, T, d, P = 6, 30, 3, 4
    A = np.linalg.qr(rng.standard_normal((n * P, d, d)))[0].reshape(n, P, d, d)
    frames = from_pose(rng.uniform(-1, 1, (n, P, d)), A)
    t = np.linspace(0, 1, T)
    X = (frames[:, -1, None, :d, d] * t[None, :, None]) + 0.3 * np.sin(
        3 * t[None, :, None] + np.arange(d)
    )
    X = X + 0.01 * rng.standard_normal(X.shape)
    return X, frames


def compute(path=DATA02, order=None, gammas=None):
    """Every frozen output, by name, from the code imported now.

    ``order`` (a callable permuting indices) reorders the demonstrations MPGMM is fitted on:
    the same fit, summed in another order (see :func:`spreads`). ``gammas`` (the frozen
    ``alpha_*_gamma_`` and ``loo_alpha_gamma``) fixes AlphaTPGMR's γ instead of searching it:
    the search resolves γ only to its ``xatol`` (a round-off change of the cost moves its
    optimum by ~1e-8), so the outputs that follow from γ are compared at the frozen γ.
    """
    order = order or (lambda idx: idx)
    gammas = gammas or {}
    data = load_pbdlib(path)
    X, F = data.X, data.frames
    Q = queries(F)
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for fusion in ("product", "gmr"):
            m = TPGMR(times=TIMES, fusion=fusion).fit(X, F)
            for key in ("weights_", "means_", "covariances_", "lower_bounds_"):
                out[f"tpgmr_{fusion}_{key}"] = getattr(m, key)
            out[f"tpgmr_{fusion}_mean"], out[f"tpgmr_{fusion}_cov"] = m.predict(Q, return_cov=True)
            out[f"tpgmr_{fusion}_one"] = m.predict(Q[:1])
            out[f"tpgmr_{fusion}_one_mean"], out[f"tpgmr_{fusion}_one_cov"] = m.predict(
                Q[:1], return_cov=True
            )
            a = AlphaTPGMR(times=TIMES, fusion=fusion, **PAPER_SEARCH).fit(X, F)
            out[f"alpha_{fusion}_gamma_"] = np.asarray(a.gamma_)
            if f"alpha_{fusion}_gamma_" in gammas:
                gamma = float(gammas[f"alpha_{fusion}_gamma_"])
                a = AlphaTPGMR(times=TIMES, fusion=fusion, gamma=gamma).fit(X, F)
            out[f"alpha_{fusion}_mean"], out[f"alpha_{fusion}_cov"] = a.predict(Q, return_cov=True)
            out[f"alpha_{fusion}_one"] = a.predict(Q[:1])
        for init in ("kmeans", "random"):
            g = TPGMM(n_components=3, times=TIMES, init_params=init, random_state=0).fit(X, F)
            for key in ("weights_", "means_", "covariances_", "lower_bounds_"):
                out[f"tpgmm_{init}_{key}"] = getattr(g, key)
        for tp in ("position_orientation", "position"):
            idx = order(np.arange(X.shape[0]))
            p = MPGMM(times=TIMES, task_parameters=tp).fit(X[idx], F[idx])
            for key in ("weights_", "centers_coef_", "covariances_", "lower_bounds_"):
                out[f"mpgmm_{tp}_{key}"] = getattr(p, key)
            out[f"mpgmm_{tp}_mean"], out[f"mpgmm_{tp}_cov"] = p.predict(Q, return_cov=True)
        # Leave-one-out reproductions (the paper's protocol, the README's figures).
        fold_gammas = []
        for name, model in (
            ("tpgmr", TPGMR(times=TIMES)),
            ("alpha", AlphaTPGMR(times=TIMES, **PAPER_SEARCH)),
            ("mpgmm", MPGMM(times=TIMES)),
        ):
            loo = []
            for i in range(X.shape[0]):
                keep = np.flatnonzero(np.arange(X.shape[0]) != i)
                if name == "mpgmm":
                    keep = order(keep)
                if name == "alpha" and "loo_alpha_gamma" in gammas:
                    model.set_params(gamma=float(gammas["loo_alpha_gamma"][i]))
                model.fit(X[keep], F[keep])
                if name == "alpha":
                    fold_gammas.append(model.gamma_)
                loo.append(model.predict(F[i : i + 1])[0])
            out[f"loo_{name}"] = np.stack(loo)
        out["loo_alpha_gamma"] = np.asarray(fold_gammas)
        Xs, Fs = small_mpgmm_case()
        idx = order(np.arange(Xs.shape[0]))
        Xs, Fs = Xs[idx], Fs[idx]
        # tol < 0 (refused by parameter validation, skipped here) runs exactly max_iter steps
        with sklearn.config_context(skip_parameter_validation=True):
            p = MPGMM(n_components=3, max_iter=30, tol=-1e300).fit(Xs, Fs)
        for key in ("weights_", "centers_coef_", "covariances_", "lower_bounds_"):
            out[f"small_mpgmm_{key}"] = getattr(p, key)
    return out


def spreads(out):
    """MPGMM's own round-off: how far its outputs move when the demonstrations are reordered.

    Its ridge regression (condition number ~ ||Gram|| / reg_covar) amplifies round-off, and EM
    carries it over ~100 iterations, so that reordering the same sums moves its outputs by up to
    ~1e-8 (relative to each array's scale); the test holds MPGMM to twice the largest spread of
    two reorderings (reversed, rotated by one) of the code that wrote the file.
    """
    moved = [compute(order=lambda i: i[::-1]), compute(order=lambda i: np.roll(i, 1))]
    result = {}
    for key in out:
        if "mpgmm" in key:
            scale = max(1.0, float(np.abs(out[key]).max()))
            result["spread_" + key] = np.asarray(
                max(float(np.abs(m[key] - out[key]).max()) for m in moved) / scale
            )
    return result


def main():
    out = compute()
    out.update(spreads(out))
    np.savez_compressed(HERE / "data02_reference.npz", **out)
    print(f"wrote {len(out)} arrays")


if __name__ == "__main__":
    main()
