"""Figures of a fitted model: its components in every frame, the fused model and reproduction
for given frames, and the frame weights over time (re-exported by :mod:`sklearn_tpgmr.plotting`).
"""

import numpy as np
from sklearn.utils.validation import check_is_fitted

from ._criteria import moved_components
from ._validation import check_frames

__all__ = ["plot_model", "plot_frame_weights"]

FRAME_COLORS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:olive")


def _ellipse(ax, mean, cov, n_std, **kwargs):
    """The ``n_std`` contour of ``N(mean, cov)`` (2-D) as a closed line."""
    w, V = np.linalg.eigh(cov)
    angle = np.linspace(0.0, 2.0 * np.pi, 61)
    circle = np.stack([np.cos(angle), np.sin(angle)])
    points = mean[:, None] + n_std * (V * np.sqrt(np.clip(w, 0.0, None))) @ circle
    return ax.plot(*points, **kwargs)


def _frame_axes(ax, frame, color, size):
    """A frame's origin and its two first axes (the columns of A, scaled to ``size``)."""
    A, b = frame[:2, :2], frame[:2, -1]
    for column, style in zip(A.T, ("-", ":"), strict=True):
        tip = b + size * column / np.linalg.norm(column)
        ax.plot(*np.stack([b, tip]).T, style, color=color, lw=2.0)
    ax.plot(*b, "o", color=color, ms=4)


def _check_model(model):
    check_is_fitted(model)
    if not hasattr(model, "means_") or model.means_.ndim != 3:
        raise TypeError(
            "plot_model draws a TP-GMM: TPGMM, TPGMR, AlphaTPGMR or a fitted search around "
            f"one; found {type(model).__name__}."
        )
    if model.n_features_in_ < 2:
        raise ValueError(f"plot_model needs 2-D positions or more; found {model.n_features_in_}.")


def _check_situation(model, frames):
    """One situation's static frames as ``(1, P, d+1, d+1)``, for a regressor."""
    P, d = model.n_frames_in_, model.n_features_in_
    frames = np.asarray(frames, dtype=float)
    frames = check_frames(frames[None] if frames.ndim == 3 else frames, n_features=d)
    if frames.shape[0] != 1 or frames.ndim != 4 or frames.shape[1] != P:
        raise ValueError(
            f"frames must be one situation's {P} static frames, ({P}, {d + 1}, {d + 1}); "
            f"found shape {frames.shape}."
        )
    if not hasattr(model, "predict"):
        raise TypeError(f"the fused panel needs a regressor; {type(model).__name__} has none.")
    return frames


def plot_model(model, frames=None, *, n_std=2.0, length_unit="m", time_unit="s", fig=None):
    """Each component's covariance in every frame and, for given frames, the fused model.

    The picture of TP-GMM papers: one panel per frame with the components' ellipses over the
    first two local coordinates (``n_std`` standard deviations). With ``frames`` (one
    situation), a last panel in global coordinates shows every component moved by each frame
    (thin, in the frame's colour), their product (thick black; weighted by the model's frame
    weights at the component's time centre, P·α for αTP-GMR) and the reproduction with its
    ±``n_std`` σ tube (the union of the per-step ellipses of ``predict(return_cov=True)``).

    Parameters
    ----------
    model : TPGMM, TPGMR or AlphaTPGMR
        Fitted (a fitted search's ``best_estimator_`` works too).
    frames : array-like of shape (n_frames, d + 1, d + 1) or (1, n_frames, d + 1, d + 1)
        One situation's frames, or None for the local panels only. The fused panel and the
        reproduction need a regressor (TPGMR, AlphaTPGMR).
    n_std : float, default=2.0
        Standard deviations of the ellipses and of the tube.
    length_unit, time_unit : str, default="m", "s"
        Units of the positions and of the time stamps, for the axis labels.
    fig : matplotlib.figure.Figure, default=None
        An empty figure to draw into (``plt.figure()`` to show it with pyplot); None makes a
        new one without pyplot.

    Returns
    -------
    fig : matplotlib.figure.Figure

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.plotting import plot_model
    >>> data = make_reaching(random_state=0)
    >>> model = TPGMR(3).fit(data.X, data.frames)
    >>> len(plot_model(model).axes), len(plot_model(model, data.frames[0]).axes)
    (2, 3)
    """
    from .plotting import _figure

    _check_model(model)
    K, P, _ = model.means_.shape
    if frames is not None:
        frames = _check_situation(model, frames)
    n_panels = P + (frames is not None)
    if fig is None:
        fig = _figure(figsize=(4.2 * n_panels, 4.2), layout="constrained")
    else:
        fig.set_size_inches(4.2 * n_panels, 4.2)
        fig.set_layout_engine("constrained")
    axes = np.atleast_1d(fig.subplots(1, n_panels))
    for j in range(P):
        ax = axes[j]
        for k in range(K):
            mean, cov = model.means_[k, j, 1:3], model.covariances_[k, j, 1:3, 1:3]
            label = f"component k ({n_std:g} σ), numbered" if k == 0 else None
            _ellipse(ax, mean, cov, n_std, color=FRAME_COLORS[j % 6], lw=1.5, label=label)
            ax.annotate(str(k), mean, ha="center", va="center", fontsize=8)
        ax.plot(0.0, 0.0, "+", color="k", ms=10, label=f"frame {j}'s origin")
        ax.legend(fontsize=7, loc="best")
        ax.set_title(f"frame {j}: components ({n_std:g} σ)")
        ax.set_xlabel(f"local x1 in frame {j} ({length_unit})")
        ax.set_ylabel(f"local x2 in frame {j} ({length_unit})")
        ax.set_aspect("equal", adjustable="datalim")
    if frames is not None:
        _fused_panel(axes[-1], model, frames, n_std, length_unit, time_unit)
    return fig


def _fused_panel(ax, model, frames, n_std, length_unit, time_unit):
    K, P, _ = model.means_.shape
    centres = model.means_[:, 0, 0]  # each component's time mean (the same in every frame)
    weights = model._step_weights(np.asarray(centres))  # (K or 1, P), or None
    if weights is not None:
        weights = np.broadcast_to(weights, (K, P))[None, None]
    moved_means, moved_covs, mean, cov = moved_components(
        model.means_, model.covariances_, frames, weights
    )
    y, y_cov = model.predict(frames, return_cov=True)
    # The tube: every step's ellipse, filled.
    for t in range(y.shape[1]):
        w, V = np.linalg.eigh(y_cov[0, t, :2, :2])
        angle = np.linspace(0.0, 2.0 * np.pi, 25)
        ring = y[0, t, :2, None] + n_std * (V * np.sqrt(np.clip(w, 0.0, None))) @ np.stack(
            [np.cos(angle), np.sin(angle)]
        )
        ax.fill(*ring, color="0.85", lw=0, zorder=0)
    ax.fill([], [], color="0.85", label=f"reproduction ± {n_std:g} σ")
    for j in range(P):
        for k in range(K):
            _ellipse(
                ax, moved_means[0, 0, k, j, 1:3], moved_covs[0, 0, k, j, 1:3, 1:3], n_std,
                color=FRAME_COLORS[j % 6], lw=0.8, alpha=0.7,
                label=f"components seen from frame {j}" if k == 0 else None,
            )  # fmt: skip
        _frame_axes(ax, frames[0, j], FRAME_COLORS[j % 6], 0.1 * np.ptp(y[0, :, :2], axis=0).max())
    for k in range(K):
        _ellipse(
            ax, mean[0, 0, k, 1:3], cov[0, 0, k, 1:3, 1:3], n_std, color="k", lw=2.0,
            label="fused components (product)" if k == 0 else None,
        )  # fmt: skip
    ax.plot(*y[0, :, :2].T, color="tab:orange", lw=2.0, label="reproduction (mean)")
    t0, t1 = model.times_[0], model.times_[-1]
    ax.set_title(f"fused model and reproduction\n(time {t0:g} to {t1:g} {time_unit})")
    ax.set_xlabel(f"x1 ({length_unit})")
    ax.set_ylabel(f"x2 ({length_unit})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7, loc="best")


def plot_frame_weights(model, *, time_unit="s", ax=None):
    """The frame weights α over time (each step's weights sum to 1).

    Parameters
    ----------
    model : AlphaTPGMR or TPGMR
        Fitted; TPGMR's weights are uniform, ``1 / n_frames``.
    time_unit : str, default="s"
        Unit of the time stamps, for the axis label.
    ax : matplotlib.axes.Axes, default=None
        Where to draw; None makes a new figure.

    Returns
    -------
    fig : matplotlib.figure.Figure

    Examples
    --------
    >>> from sklearn_tpgmr import AlphaTPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.plotting import plot_frame_weights
    >>> data = make_reaching(random_state=0)
    >>> fig = plot_frame_weights(AlphaTPGMR(gamma=-1.0).fit(data.X, data.frames))
    >>> len(fig.axes[0].lines)  # one line per frame
    2
    """
    from .plotting import _figure

    check_is_fitted(model)
    P, T = model.n_frames_in_, model.times_.shape[0]
    alpha = getattr(model, "frame_weights_", np.full((P, T), 1.0 / P))
    if ax is None:
        fig = _figure(figsize=(7.0, 3.5), layout="constrained")
        ax = fig.subplots()
    else:
        fig = ax.figure
    for j in range(P):
        ax.plot(model.times_, alpha[j], color=FRAME_COLORS[j % 6], lw=1.8, label=f"frame {j}")
    gamma = getattr(model, "gamma_", None)
    ax.set_title("frame weights" + (f" (γ = {gamma:.3g})" if gamma is not None else ""))
    ax.set_xlabel(f"time ({time_unit})")
    ax.set_ylabel("frame weight α (dimensionless)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend()
    return fig
