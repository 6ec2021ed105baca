"""EM's initial parameters for the TP-GMM: PbDlib's time bins, k-means or random
responsibilities (private)."""

import numpy as np
from sklearn.cluster import KMeans

from ._design import QuadraticDesign

__all__ = ["time_bins"]


def _diagonal(reg_covar, D):
    """``reg_covar`` (a float, or per frame and dimension ``(P, D)``) as diagonal matrices."""
    return np.asarray(reg_covar, dtype=float)[..., None] * np.eye(D)


def time_bins(t, n_components):
    """PbDlib's time-based initialisation's bins: K equal bins, ``edge_i <= t < edge_{i+1}``.

    Returns the responsibilities ``(K, N)`` (one-hot) and the counts ``(K,)``; the Euclidean and
    the pose EM both start from them.
    """
    # np.linspace(lo, hi, K + 1)'s own arithmetic, without its Python wrapper (a sixth of this).
    lo, hi = np.minimum.reduce(t), np.maximum.reduce(t)
    edges = np.arange(n_components + 1.0) * ((hi - lo) / n_components) + lo
    edges[-1] = hi
    labels = np.searchsorted(edges, t, side="right") - 1  # the last stamp falls in bin K: no bin
    counts = np.bincount(labels, minlength=n_components + 1)[:n_components]
    if (counts < 2).any():
        raise ValueError(
            f"init_params='time' needs at least 2 points in each of the n_components="
            f"{n_components} time bins; found bin counts {counts.tolist()}. Use fewer components "
            "or more time steps."
        )
    return (labels == np.arange(n_components)[:, None]).astype(float), counts


def _init_time(data, n_components, reg_covar, design=None):
    """PbDlib's time-based initialisation: the :func:`time_bins`' unbiased moments."""
    resp, counts = time_bins(data[:, 0, 0], n_components)
    design = QuadraticDesign(data) if design is None else design
    # Unbiased (N - 1) scatter, as MATLAB's cov().
    _, means, covariances = design.moments(design.sums(resp), ddof=1.0, floor=0.0)
    covariances += _diagonal(reg_covar, data.shape[2])
    return counts / counts.sum(), means, covariances


def _init_resp(data, n_components, init_params, random_state):
    N = data.shape[0]
    if init_params == "kmeans":
        labels = (
            KMeans(n_clusters=n_components, n_init=1, random_state=random_state)
            .fit(data.reshape(N, -1))
            .labels_
        )
        return (labels[:, None] == np.arange(n_components)).astype(float)
    resp = random_state.uniform(size=(N, n_components))
    return resp / resp.sum(axis=1, keepdims=True)
