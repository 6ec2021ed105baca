"""A plain, per-step Riemannian GMM / GMR on poses ``[t, e, q]``: the pose model's reference.

The textbook algorithms of Zeestraten et al. (RA-L 2017) and Calinon (RAM 2020) written out
with explicit loops over components, Gauss–Newton iterations and time steps, on scipy's
:class:`~scipy.spatial.transform.Rotation` for every exp / log map (so nothing of the package's
``manifold.py`` is used). Conventions are the package's documented ones: body-frame tangent
vectors in rotation-vector units, ``Log_μ(q) = (R(μ)⁻¹ R(q)).as_rotvec()``; PbDlib's time-based
initialisation and stopping rule; ``reg_covar`` on every covariance; GMR's components each
conditioned in their own tangent space and combined by a weighted Fréchet mean.

With a single frame at the identity, ``TPGMR(orientation=...)`` with either fusion order is
exactly this GMM and GMR (``tests/test_pose.py`` checks it to 1e-8); the benchmark reports the
pose model's speed against it.
"""

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.special import logsumexp

__all__ = ["fit_pose_gmm", "pose_gmr", "pose_product", "frechet"]

_MIN_ITER = 5
_LOG_2PI = np.log(2.0 * np.pi)


def _log(mu, q):
    """Body-frame tangent vectors of rotations ``q`` at the rotation ``mu`` (rotation vectors)."""
    return (mu.inv() * q).as_rotvec()


def _exp(mu, u):
    return mu * Rotation.from_rotvec(u)


def frechet(q, w, start, tol=1e-12, max_iter=20):
    """Weighted Fréchet mean of the rotations ``q``, Gauss–Newton from ``start``."""
    mu = start
    w = w / w.sum()
    for _ in range(max_iter):
        step = w @ _log(mu, q)
        mu = _exp(mu, step)
        if np.abs(step).max() <= tol:
            break
    return mu


def _tangent(data, q, mean, mu_q):
    """``[t - μ_t, e - μ_e, Log_μ(q)]`` of every point, ``(N, D)``."""
    return np.column_stack([data - mean, _log(mu_q, q)])


def _log_gauss(u, cov):
    sign, logdet = np.linalg.slogdet(cov)
    maha = np.sum(u * np.linalg.solve(cov, u.T).T, axis=1)
    return -0.5 * (u.shape[1] * _LOG_2PI + logdet + maha)


def fit_pose_gmm(data, quats, n_components=3, reg_covar=1e-4, tol=1e-5, max_iter=100):
    """EM for a GMM on ``[t, e]`` (``data``, ``(N, 1 + e)``) and orientations (``quats``).

    Returns a dict: ``weights`` (K,), ``means`` (K, 1 + e), ``quats`` (K, 4), ``covariances``
    (K, D, D) over ``[t, e, ω]``, ``n_iter``.
    """
    N, De = data.shape
    D = De + 3
    K = n_components
    rot = Rotation.from_quat(quats)
    t = data[:, 0]
    edges = np.linspace(t.min(), t.max(), K + 1)
    priors, means, mus, covs = np.empty(K), np.empty((K, De)), [], np.empty((K, D, D))
    for k in range(K):
        idx = np.flatnonzero((t >= edges[k]) & (t < edges[k + 1]))
        priors[k] = idx.size
        means[k] = data[idx].mean(axis=0)
        mus.append(frechet(rot[idx], np.ones(idx.size), rot[idx[0]]))
        u = _tangent(data[idx], rot[idx], means[k], mus[k])
        covs[k] = u.T @ u / (idx.size - 1) + reg_covar * np.eye(D)
    priors /= priors.sum()
    lls = []
    for it in range(1, max_iter + 1):
        log_prob = np.empty((N, K))
        for k in range(K):
            u = _tangent(data, rot, means[k], mus[k])
            log_prob[:, k] = np.log(priors[k]) + _log_gauss(u, covs[k])
        log_norm = logsumexp(log_prob, axis=1)
        resp = np.exp(log_prob - log_norm[:, None])
        for k in range(K):
            r = resp[:, k]
            nk = r.sum() + 10 * np.finfo(float).eps
            priors[k] = nk / N
            means[k] = r @ data / nk
            mus[k] = frechet(rot, r, mus[k])
            u = _tangent(data, rot, means[k], mus[k])
            S = (r[:, None] * u).T @ u / nk
            covs[k] = 0.5 * (S + S.T) + reg_covar * np.eye(D)
        lls.append(np.mean(log_norm))
        if it > _MIN_ITER and lls[-1] - lls[-2] < tol:
            break
    return {
        "weights": priors,
        "means": means,
        "quats": np.stack([m.as_quat() for m in mus]),
        "covariances": covs,
        "n_iter": it,
    }


def pose_gmr(model, times, reg_out=None):
    """GMR of ``[e, q]`` on time, step by step; means ``(T, e)``, ``(T, 4)``, covariances.

    ``reg_out`` (D - 1,), when given, is added to the diagonal of each output covariance (as the
    ``"gmr"`` fusion does before its product; with one frame the product is that Gaussian).
    """
    priors, means, covs = model["weights"], model["means"], model["covariances"]
    mus = [Rotation.from_quat(q) for q in model["quats"]]
    K, De = means.shape
    e = De - 1
    out_e, out_q, out_cov = [], [], []
    for t in times:
        log_h = np.empty(K)
        pts_e, pts_q, conds = [], [], []
        for k in range(K):
            S = covs[k]
            log_h[k] = np.log(priors[k]) - 0.5 * (
                _LOG_2PI + np.log(S[0, 0]) + (t - means[k, 0]) ** 2 / S[0, 0]
            )
            delta = S[1:, 0] / S[0, 0] * (t - means[k, 0])
            pts_e.append(means[k, 1:] + delta[:e])
            pts_q.append(_exp(mus[k], delta[e:]))
            conds.append(S[1:, 1:] - np.outer(S[1:, 0], S[0, 1:]) / S[0, 0])
        h = np.exp(log_h - logsumexp(log_h))
        mean_e = sum(h[k] * pts_e[k] for k in range(K))
        q = Rotation.concatenate(pts_q)
        mean_q = frechet(q, h, q[int(np.argmax(h))])
        cov = np.zeros((De + 2, De + 2))
        for k in range(K):
            # Transport from the component's point to the mean: rotation exp(-w / 2), w the
            # body-frame vector from the one to the other.
            w = _log(pts_q[k], mean_q)
            G = np.eye(De + 2)
            G[e:, e:] = Rotation.from_rotvec(-0.5 * w).as_matrix()
            dev = np.concatenate([pts_e[k] - mean_e, _log(mean_q, pts_q[k])])
            cov += h[k] * (G @ conds[k] @ G.T + np.outer(dev, dev))
        cov = 0.5 * (cov + cov.T)
        if reg_out is not None:
            cov = cov + np.diag(reg_out)
        out_e.append(mean_e)
        out_q.append(mean_q.as_quat())
        out_cov.append(cov)
    return np.array(out_e), np.array(out_q), np.array(out_cov)


def _product_system(means_e, rots, lam_p, mu_e, mu):
    """Transported precision and gradient of one cell's product at the estimate ``mu_e, mu``."""
    a = means_e.shape[1]
    lam, eta = np.zeros((a + 3, a + 3)), np.zeros(a + 3)
    for p in range(len(lam_p)):
        u = np.concatenate([means_e[p] - mu_e, _log(mu, rots[p])])
        transport = np.eye(a + 3)
        transport[a:, a:] = Rotation.from_rotvec(-0.5 * _log(rots[p], mu)).as_matrix()
        lam += transport @ lam_p[p] @ transport.T
        eta += transport @ lam_p[p] @ u
    return lam, eta


def pose_product(means_e, quats, precisions, weights=None, tol=1e-12, max_iter=50):
    """Products of Gaussians on ``R^a × S^3``, one cell at a time: ``(N, a)``, ``(N, 4)``, cov.

    ``means_e`` ``(N, P, a)``, ``quats`` ``(N, P, 4)``, ``precisions`` ``(N, P, a + 3, a + 3)``
    (each in the tangent space at its factor's mean), ``weights`` ``(N, P)`` scaling them.
    Gauss-Newton in the tangent space at the running estimate (Zeestraten et al.): each factor's
    precision parallel-transported there from its mean (along the geodesic from ``m`` to ``μ``,
    the body-frame rotation ``exp(-Log_m(μ) / 2)``), steps until the largest is below ``tol``,
    from the factor with the most precise (weighted) orientation. The covariance is the inverse
    of the transported precision at the result.
    """
    N, P, a = means_e.shape
    out_e, out_q, out_cov = np.empty((N, a)), np.empty((N, 4)), np.empty((N, a + 3, a + 3))
    for n in range(N):
        w = np.ones(P) if weights is None else weights[n]
        rots = Rotation.from_quat(quats[n])
        lam_p = [w[p] * precisions[n, p] for p in range(P)]
        start = int(np.argmax([np.linalg.det(lam[a:, a:]) for lam in lam_p]))
        mu_e, mu = means_e[n, start].copy(), rots[start]
        for _ in range(max_iter):
            lam, eta = _product_system(means_e[n], rots, lam_p, mu_e, mu)
            step = np.linalg.solve(lam, eta)
            mu_e, mu = mu_e + step[:a], _exp(mu, step[a:])
            if np.abs(step).max() <= tol:
                break
        lam = _product_system(means_e[n], rots, lam_p, mu_e, mu)[0]
        out_e[n], out_q[n], out_cov[n] = mu_e, mu.as_quat(), np.linalg.inv(lam)
    return out_e, out_q, out_cov
