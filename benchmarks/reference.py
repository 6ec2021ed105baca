"""A plain, per-step reference implementation of TP-GMM EM, TP-GMR, αTP-GMR and mPGMM.

This is the textbook algorithm written the way PbDlib's MATLAB demos and most course code write
it: explicit loops over queries, time steps, components and frames, covariance form throughout
(move each local Gaussian by its frame, invert covariances, multiply Gaussians, partition the
covariance to condition on time). Only the EM sums over the data points are vectorised (as in
PbDlib's ``EM_tensorGMM.m``); looping over points too would make the large benchmark case take
hours.

It exists for two reasons and lives in ``benchmarks/`` only:

- the benchmark reports every figure as a ratio to it, run in the same process on the same
  machine;
- ``tests/test_fast_path.py`` checks that the package's batched fast path gives the same numbers
  to 1e-10.

Nothing here is tuned; clarity over speed. Settings follow the package's defaults and its
documented decisions (PbDlib's time-based initialisation and stopping rule, log-space E-step,
``reg_covar`` on every covariance and, for ``fusion="gmr"``, on each frame's GMR output; frame
weights scale precisions; αTP-GMR's weights enter as ``P · α``).
"""

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.special import logsumexp

__all__ = [
    "to_local",
    "fit_tpgmm",
    "fit_tpgmr",
    "reproduce",
    "predict",
    "relevance_covariances",
    "frame_weights",
    "trajectory_cost",
    "fit_alpha_tpgmr",
    "fit_mpgmm",
    "predict_mpgmm",
]

_MIN_ITER = 5
_LOG_2PI = np.log(2.0 * np.pi)


# -- small helpers -----------------------------------------------------------------------------
def _split(F):
    d = F.shape[-1] - 1
    return F[:d, :d], F[:d, d]


def _log_gauss(x, mean, cov):
    """Log-density of N(mean, cov) at the rows of ``x`` (N, D) -- the textbook formula."""
    diff = x - mean
    sign, logdet = np.linalg.slogdet(cov)
    maha = np.sum(diff * np.linalg.solve(cov, diff.T).T, axis=1)
    return -0.5 * (mean.shape[0] * _LOG_2PI + logdet + maha)


def _product(means, covs, weights):
    """Product of Gaussians with precisions scaled by weights, in covariance form."""
    lam = sum(w * np.linalg.inv(S) for w, S in zip(weights, covs, strict=True))
    cov = np.linalg.inv(lam)
    info = sum(w * np.linalg.inv(S) @ m for w, m, S in zip(weights, means, covs, strict=True))
    cov = 0.5 * (cov + cov.T)
    return cov @ info, cov


def _gmr_step(priors, means, covs, t):
    """GMR of the spatial dimensions on time (dimension 0) at one time stamp, component by
    component. Returns the moment-matched mean (d,) and covariance (d, d)."""
    K = len(priors)
    log_h = np.empty(K)
    mu, sig = [], []
    for k in range(K):
        m, S = means[k], covs[k]
        log_h[k] = np.log(priors[k]) - 0.5 * (
            _LOG_2PI + np.log(S[0, 0]) + (t - m[0]) ** 2 / S[0, 0]
        )
        mu.append(m[1:] + S[1:, 0] / S[0, 0] * (t - m[0]))
        sig.append(S[1:, 1:] - np.outer(S[1:, 0], S[0, 1:]) / S[0, 0])
    h = np.exp(log_h - logsumexp(log_h))
    mean = sum(h[k] * mu[k] for k in range(K))
    cov = sum(h[k] * (sig[k] + np.outer(mu[k] - mean, mu[k] - mean)) for k in range(K))
    return mean, 0.5 * (cov + cov.T)


# -- TP-GMM EM -----------------------------------------------------------------------------------
def to_local(X, frames):
    """Demonstrations in every frame, point by point: ``(n_demos, n_steps, P, d)``."""
    n, T, d = X.shape
    P = frames.shape[-3]
    out = np.empty((n, T, P, d))
    for m in range(n):
        for t in range(T):
            for j in range(P):
                F = frames[m, j] if frames.ndim == 4 else frames[m, t, j]
                A, b = _split(F)
                out[m, t, j] = np.linalg.solve(A, X[m, t] - b)
    return out


def fit_tpgmm(
    X, frames, times, n_components=3, reg_covar=1e-4, tol=1e-5, max_iter=100, reg_covar_init=None
):
    """EM for a TP-GMM with PbDlib's time-based initialisation and stopping rule.

    ``reg_covar_init`` regularises the initial covariances (None: ``reg_covar``; PbDlib's
    ``init_tensorGMM_timeBased`` adds 1e-4 whatever its EM uses).

    Returns a dict with ``weights`` (K,), ``means`` (K, P, D), ``covariances`` (K, P, D, D),
    ``n_iter``, ``local`` (the local data, (n, T, P, d)).
    """
    local = to_local(X, frames)
    n, T, P, d = local.shape
    D = d + 1
    K = n_components
    # data[j] : (N, D) -- [t, local x] for frame j
    data = [
        np.column_stack([np.tile(times, n), local[:, :, j].reshape(n * T, d)]) for j in range(P)
    ]
    N = n * T
    t = data[0][:, 0]

    # Time-based initialisation: K equal bins, edge_i <= t < edge_{i+1}; unbiased covariance.
    edges = np.linspace(t.min(), t.max(), K + 1)
    priors = np.empty(K)
    means = np.empty((K, P, D))
    covs = np.empty((K, P, D, D))
    for k in range(K):
        idx = (t >= edges[k]) & (t < edges[k + 1])
        priors[k] = idx.sum()
        for j in range(P):
            means[k, j] = data[j][idx].mean(axis=0)
            init_reg = reg_covar if reg_covar_init is None else reg_covar_init
            covs[k, j] = np.cov(data[j][idx].T) + init_reg * np.eye(D)
    priors /= priors.sum()

    lls = []
    for it in range(1, max_iter + 1):
        # E-step in log space.
        log_prob = np.empty((N, K))
        for k in range(K):
            log_prob[:, k] = np.log(priors[k])
            for j in range(P):
                log_prob[:, k] += _log_gauss(data[j], means[k, j], covs[k, j])
        log_norm = logsumexp(log_prob, axis=1)
        resp = np.exp(log_prob - log_norm[:, None])
        # M-step, component by component and frame by frame.
        for k in range(K):
            r = resp[:, k]
            nk = r.sum() + 10 * np.finfo(float).eps
            priors[k] = nk / N
            for j in range(P):
                mu = r @ data[j] / nk
                diff = data[j] - mu
                S = (r[:, None] * diff).T @ diff / nk
                means[k, j] = mu
                covs[k, j] = 0.5 * (S + S.T) + reg_covar * np.eye(D)
        lls.append(np.mean(log_norm))
        if it > _MIN_ITER and lls[-1] - lls[-2] < tol:
            break
    return {
        "weights": priors,
        "means": means,
        "covariances": covs,
        "n_iter": it,
        "local": local,
        "times": np.asarray(times, dtype=float),
        "reg_covar": reg_covar,
    }


def fit_tpgmr(X, frames, times, n_components=3, reg_covar=1e-4, fusion="product", **kw):
    """A TP-GMR model: the TP-GMM plus the fusion order."""
    model = fit_tpgmm(X, frames, times, n_components, reg_covar, **kw)
    model["fusion"] = fusion
    return model


# -- reproduction ----------------------------------------------------------------------------------
def reproduce(model, frames, times=None, weights=None):
    """One trajectory for one situation, step by step.

    Parameters
    ----------
    model : dict from :func:`fit_tpgmr`
    frames : ndarray of shape (P, d+1, d+1) or (T, P, d+1, d+1)
    times : ndarray of shape (T,), default=None (the model's time stamps)
    weights : ndarray of shape (T, P) or (P,), default=None
        Precision scales of the frames (``None``: plain product).

    Returns
    -------
    mean : ndarray of shape (T, d)
    cov : ndarray of shape (T, d, d)
    """
    times = model["times"] if times is None else times
    pri, mus, covs = model["weights"], model["means"], model["covariances"]
    K, P, D = mus.shape
    d = D - 1
    T = len(times)
    if weights is None:
        weights = np.ones(P)
    weights = np.asarray(weights, dtype=float)
    static = frames.ndim == 3 and weights.ndim == 1

    def frame_at(step, j):
        return frames[j] if frames.ndim == 3 else frames[step, j]

    def weights_at(step):
        return weights if weights.ndim == 1 else weights[step]

    out_mean = np.empty((T, d))
    out_cov = np.empty((T, d, d))
    if model["fusion"] == "product":
        fused = None
        for n, t in enumerate(times):
            if fused is None or not static:
                fused = []
                for k in range(K):
                    moved_m, moved_S = [], []
                    for j in range(P):
                        A, b = _split(frame_at(n, j))
                        A_t = np.eye(D)
                        A_t[1:, 1:] = A
                        b_t = np.concatenate([[0.0], b])
                        moved_m.append(A_t @ mus[k, j] + b_t)
                        moved_S.append(A_t @ covs[k, j] @ A_t.T)
                    fused.append(_product(moved_m, moved_S, weights_at(n)))
            out_mean[n], out_cov[n] = _gmr_step(
                pri, [f[0] for f in fused], [f[1] for f in fused], t
            )
        return out_mean, out_cov
    # fusion == "gmr": GMR in every frame, move each step's Gaussian, then the product.
    reg = model["reg_covar"]
    for n, t in enumerate(times):
        moved_m, moved_S = [], []
        for j in range(P):
            m_loc, S_loc = _gmr_step(pri, mus[:, j], covs[:, j], t)
            S_loc = S_loc + reg * np.eye(d)
            A, b = _split(frame_at(n, j))
            moved_m.append(A @ m_loc + b)
            moved_S.append(A @ S_loc @ A.T)
        out_mean[n], out_cov[n] = _product(moved_m, moved_S, weights_at(n))
    return out_mean, out_cov


def predict(model, frames, times=None, weights=None):
    """Reproductions for many situations, one query after another: ``(Q, T, d)`` and covs."""
    results = [reproduce(model, F, times, weights) for F in frames]
    return np.stack([r[0] for r in results]), np.stack([r[1] for r in results])


# -- αTP-GMR ------------------------------------------------------------------------------------
def relevance_covariances(local, reg=1e-2):
    """Per step and frame, the ML covariance of the demos' local coordinates: (P, T, d, d)."""
    n, T, P, d = local.shape
    out = np.empty((P, T, d, d))
    for j in range(P):
        for t in range(T):
            out[j, t] = np.cov(local[:, t, j].T, bias=True).reshape(d, d) + reg * np.eye(d)
    return out


def log_relevance(covs, measure="det"):
    """``log m(Σ)`` step by step: log-determinant or log spectral norm, (P, T)."""
    P, T = covs.shape[:2]
    out = np.empty((P, T))
    for j in range(P):
        for t in range(T):
            S = covs[j, t]
            out[j, t] = np.log(np.linalg.det(S) if measure == "det" else np.linalg.norm(S, 2))
    return out


def frame_weights(log_m, gamma, window=1):
    """α of eq. (7) per step (softmax of γ log m), then the centred moving average: (P, T)."""
    P, T = log_m.shape
    alpha = np.empty((P, T))
    for t in range(T):
        z = gamma * log_m[:, t]
        e = np.exp(z - z.max())
        alpha[:, t] = e / e.sum()
    if window == 1:
        return alpha
    half = window // 2
    smooth = np.empty_like(alpha)
    for t in range(T):
        lo, hi = max(0, t - half), min(T, t + half + 1)
        smooth[:, t] = alpha[:, lo:hi].mean(axis=1)
        smooth[:, t] /= smooth[:, t].sum()
    return smooth


def step_weights(model, times=None):
    """``P · α`` at the model's (or other, interpolated) time stamps, (T, P)."""
    alpha = model["alpha"]
    if times is not None:
        alpha = np.stack([np.interp(times, model["times"], a) for a in alpha])
        alpha = alpha / alpha.sum(axis=0, keepdims=True)
    return alpha.shape[0] * alpha.T


def trajectory_cost(X, means, covs, weighting="covariance", normalize=True):
    """Eq. (8)-(10), demo by demo and step by step (spectral norms)."""
    total = 0.0
    for m in range(X.shape[0]):
        errs, norms = [], []
        for n in range(X.shape[1]):
            e = X[m, n] - means[m, n]
            errs.append(e @ e)
            eig = np.linalg.eigvalsh(covs[m, n])
            norms.append(eig[-1] if weighting == "covariance" else 1.0 / eig[0])
        errs, norms = np.array(errs), np.array(norms)
        if weighting == "none":
            total += errs.sum()
            continue
        sigma = norms / norms.sum() if normalize else norms
        total += np.sum(sigma * errs)
    return total


def fit_alpha_tpgmr(
    X,
    frames,
    times,
    gamma="auto",
    n_components=3,
    reg_covar=1e-4,
    fusion="product",
    relevance="det",
    relevance_reg=1e-2,
    smoothing_window=11,
    cost_weighting="covariance",
    normalize_cost=True,
    gamma_bounds=(-125.0, 0.0),
    xatol=1e-4,
    gamma_grid=0,
    **kw,
):
    """αTP-GMR: TP-GMR, frame relevance per step, and γ (given, or by golden-section search
    of the reproduction cost, each evaluation reproducing every demo step by step).

    ``gamma_grid > 0`` (bounds ``(low, 0)`` only): first the cost at ``0`` and at
    ``gamma_grid - 1`` values of ``-|γ|`` log-spaced from ``1e-3`` to ``-low``, then the
    bounded search between the best one's neighbours; γ is the best value evaluated."""
    model = fit_tpgmr(X, frames, times, n_components, reg_covar, fusion, **kw)
    covs = relevance_covariances(model["local"], relevance_reg)
    log_m = log_relevance(covs, relevance)
    P = frames.shape[-3]
    if gamma == "auto":

        def cost(g):
            w = P * frame_weights(log_m, g, smoothing_window).T
            mean, cov = predict(model, frames, None, w)
            return trajectory_cost(X, mean, cov, cost_weighting, normalize_cost)

        if not gamma_grid:
            res = minimize_scalar(
                cost, bounds=gamma_bounds, method="bounded", options={"xatol": xatol}
            )
            gamma = float(res.x)
        else:
            low, high = gamma_bounds
            assert high == 0.0, "the reference's grid covers bounds (low, 0) only"
            grid = np.append(-np.geomspace(-low, 1e-3, gamma_grid - 1), 0.0)  # increasing
            costs = [cost(g) for g in grid]
            i = int(np.argmin(costs))
            bracket = (grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)])
            res = minimize_scalar(cost, bounds=bracket, method="bounded", options={"xatol": xatol})
            gamma = float(res.x) if res.fun < costs[i] else float(grid[i])
    model["gamma"] = float(gamma)
    model["alpha"] = frame_weights(log_m, gamma, smoothing_window)
    return model


# -- mPGMM -----------------------------------------------------------------------------------------
def task_parameters(F, kind="position_orientation"):
    """Ω of one situation: per frame b then (optionally) A column by column, then 1."""
    parts = []
    for j in range(F.shape[0]):
        A, b = _split(F[j])
        parts.append(b)
        if kind == "position_orientation":
            parts.extend(A[:, c] for c in range(A.shape[1]))
    return np.concatenate(parts + [np.ones(1)])


def fit_mpgmm(X, frames, times, n_components=3, reg_covar=1e-4, tol=1e-5, max_iter=100):
    """Parametric GMM (centres ``Z_k Ω``) by EM, initialised from a time-based GMM."""
    n, T, d = X.shape
    D = d + 1
    K = n_components
    xi = np.column_stack([np.tile(times, n), X.reshape(n * T, d)])
    omega = np.repeat(np.stack([task_parameters(F) for F in frames]), T, axis=0)
    N, L = omega.shape
    gmm = fit_tpgmm(
        X,
        np.broadcast_to(np.eye(D), (n, 1, D, D)),
        times,
        K,
        reg_covar,
        tol,
        max_iter,
    )
    priors = gmm["weights"].copy()
    coef = np.zeros((K, D, L))
    coef[:, :, -1] = gmm["means"][:, 0]
    covs = gmm["covariances"][:, 0].copy()
    lls = []
    for it in range(1, max_iter + 1):
        log_prob = np.empty((N, K))
        for k in range(K):
            centres = omega @ coef[k].T
            diff = xi - centres
            sign, logdet = np.linalg.slogdet(covs[k])
            maha = np.sum(diff * np.linalg.solve(covs[k], diff.T).T, axis=1)
            log_prob[:, k] = np.log(priors[k]) - 0.5 * (D * _LOG_2PI + logdet + maha)
        log_norm = logsumexp(log_prob, axis=1)
        resp = np.exp(log_prob - log_norm[:, None])
        for k in range(K):
            r = resp[:, k]
            nk = r.sum() + 10 * np.finfo(float).eps
            priors[k] = nk / N
            cross = (r[:, None] * xi).T @ omega
            gram = (r[:, None] * omega).T @ omega + reg_covar * np.eye(L)
            coef[k] = cross @ np.linalg.pinv(0.5 * (gram + gram.T), rtol=1e-12, hermitian=True)
            diff = xi - omega @ coef[k].T
            S = (r[:, None] * diff).T @ diff / nk
            covs[k] = 0.5 * (S + S.T) + reg_covar * np.eye(D)
        lls.append(np.mean(log_norm))
        if it > _MIN_ITER and lls[-1] - lls[-2] < tol:
            break
    return {"weights": priors, "coef": coef, "covariances": covs, "times": times, "n_iter": it}


def predict_mpgmm(model, frames, times=None):
    """GMR on time with the centres ``Z_k Ω*``, query by query and step by step."""
    times = model["times"] if times is None else times
    K = len(model["weights"])
    means, covs = [], []
    for F in frames:
        omega = task_parameters(F)
        centres = [model["coef"][k] @ omega for k in range(K)]
        steps = [_gmr_step(model["weights"], centres, model["covariances"], t) for t in times]
        means.append(np.stack([s[0] for s in steps]))
        covs.append(np.stack([s[1] for s in steps]))
    return np.stack(means), np.stack(covs)
