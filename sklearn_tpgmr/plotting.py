"""Figures of the paper's experiments (matplotlib, the ``plot`` extra).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (no GUI backend,
no global state); :func:`save_reaching_figures` writes all of them as PNG from the results of
:func:`sklearn_tpgmr.experiments.reproduce_reaching`. Start frames are drawn in red and goal
frames in blue, as pockets open where the demonstrations leave / enter them (the paper's
markers).
"""

from pathlib import Path

import numpy as np

from ._model_plots import plot_frame_weights, plot_model  # a fitted model's figures
from .frames import split

__all__ = [
    "plot_demonstrations",
    "plot_reproductions",
    "plot_grid_maps",
    "plot_grid_samples",
    "plot_generalisation",
    "plot_alpha_vs_gamma",
    "save_reaching_figures",
    "plot_grasp_errors",
    "save_horticulture_figures",
    # a fitted model's figures
    "plot_model",
    "plot_frame_weights",
]

START_COLOR, GOAL_COLOR = "tab:red", "tab:blue"
METHOD_COLORS = ("tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
INSTALL_HINT = 'figures need matplotlib: pip install "sklearn-tpgmr[plot]"'


def _figure(**kwargs):
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # the optional dependency is missing
        raise ImportError(INSTALL_HINT) from exc
    return Figure(**kwargs)


def _draw_pocket(ax, frame, direction, color, size):
    """A U-shaped marker at the frame's origin, open along ``A @ direction``, plus its dot."""
    A, b = split(frame)
    u = A @ direction
    u = u / np.linalg.norm(u)
    w = np.array([-u[1], u[0]])
    corners = np.array(
        [0.5 * w + 0.6 * u, 0.5 * w - 0.4 * u, -0.5 * w - 0.4 * u, -0.5 * w + 0.6 * u]
    )
    ax.plot(*(b + size * corners).T, color=color, lw=2.0, solid_capstyle="round", zorder=4)
    ax.plot(*b, "o", color=color, ms=3, zorder=5)


def _draw_frames(ax, frames, pockets, size, *, frame_indices=(0, -1)):
    """Pockets of the start (red) and goal (blue) frames of every situation in ``frames``."""
    frames = np.asarray(frames).reshape((-1,) + np.shape(frames)[-3:])
    for situation in frames:
        for j, color, d in zip(frame_indices, (START_COLOR, GOAL_COLOR), pockets, strict=True):
            _draw_pocket(ax, situation[j], d, color, size)


def _frame_handles():
    """Legend entries for the frames' pockets: start (red) and goal (blue)."""
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], color=START_COLOR, marker="o", ms=3, lw=2.0, label="start frame"),
        Line2D([], [], color=GOAL_COLOR, marker="o", ms=3, lw=2.0, label="goal frame"),
    ]


def _label_plane(ax, prefix=""):
    """Axis labels of a plane drawn in metres: ``x (m)``, ``y (m)`` (``prefix`` e.g. "local")."""
    ax.set_xlabel(f"{prefix} x (m)".strip())
    ax.set_ylabel(f"{prefix} y (m)".strip())


def _legend(ax, *, extra=(), **kwargs):
    """The axes' labelled artists, then the frames' entries."""
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=[*handles, *extra, *_frame_handles()], fontsize=8, **kwargs)


def _demo_colors(n):
    """Distinct colours for demonstrations, avoiding the frames' red and blue."""
    from matplotlib import colormaps

    return colormaps["Dark2"](np.arange(n) % 8)


def _marker_size(X):
    X = np.asarray(X)
    return 0.06 * float(np.ptp(X.reshape(-1, X.shape[-1]), axis=0).max())


def plot_demonstrations(X, frames, pockets):
    """Demonstrations with their frames, and the same data seen from each frame.

    Parameters
    ----------
    X : ndarray of shape (n_demos, n_steps, 2)
    frames : ndarray of shape (n_demos, n_frames, 3, 3)
    pockets : ndarray of shape (2, 2)
        Local exit / entry directions of the start and goal frames
        (:func:`sklearn_tpgmr.experiments.pocket_directions`).

    Returns
    -------
    fig : matplotlib.figure.Figure

    Examples
    --------
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import pocket_directions
    >>> from sklearn_tpgmr.plotting import plot_demonstrations
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> pockets = pocket_directions(data.X, data.frames)
    >>> fig = plot_demonstrations(data.X, data.frames, pockets)
    >>> len(fig.axes), len(fig.axes[1].lines)  # three panels; in each frame's: 3 demos + origin
    (3, 4)
    """
    from .frames import to_local

    fig = _figure(figsize=(13, 4.4), layout="constrained")
    axes = fig.subplots(1, 3)
    size = _marker_size(X)
    colors = _demo_colors(len(X))
    for m, demo in enumerate(X):
        axes[0].plot(*demo.T, color=colors[m], lw=1.4)
        axes[0].annotate(str(m + 1), demo[0], textcoords="offset points", xytext=(4, 4), size=8)
    _draw_frames(axes[0], frames, pockets, size)
    axes[0].set_title("Demonstrations (numbered)")
    _label_plane(axes[0])
    _legend(axes[0], loc="best")
    local = to_local(X, frames)
    for ax, j, name, color in (
        (axes[1], 0, "start", START_COLOR),
        (axes[2], -1, "goal", GOAL_COLOR),
    ):
        for demo, c in zip(local[:, :, j], colors, strict=True):
            ax.plot(*demo.T, color=c, lw=1.2)
        ax.plot(0, 0, "o", color=color, label=f"{name} frame's origin")
        ax.set_title(f"In the {name} frame's coordinates")
        _label_plane(ax, "local")
        ax.legend(loc="best", fontsize=8)
    for ax in axes:
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    return fig


def plot_reproductions(X, frames, reproductions, pockets, *, errors=None):
    """Leave-one-out reproductions (colour) of every demonstration (grey), one panel per method.

    Parameters
    ----------
    X : ndarray of shape (n_demos, n_steps, 2)
    frames : ndarray of shape (n_demos, n_frames, 3, 3)
    reproductions : dict of str to ndarray of shape (n_demos, n_steps, 2)
        Each method's reproduction of every demonstration from a model fitted without it.
    pockets : ndarray of shape (2, 2)
    errors : dict of str to str, default=None
        A figure to print under each method's title.

    Returns
    -------
    fig : matplotlib.figure.Figure

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR, AlphaTPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import leave_one_out, pocket_directions
    >>> from sklearn_tpgmr.plotting import plot_reproductions
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> table = leave_one_out(data.X, data.frames, {"TP-GMR": TPGMR(), "αTP-GMR": AlphaTPGMR()})
    >>> reproductions = {name: row["reproductions"] for name, row in table.items()}
    >>> pockets = pocket_directions(data.X, data.frames)
    >>> fig = plot_reproductions(data.X, data.frames, reproductions, pockets)
    >>> len(fig.axes)  # one panel per method
    2
    >>> [text.get_text() for text in fig.axes[0].get_legend().get_texts()]
    ['demonstration', 'reproduction (left out)', 'start frame', 'goal frame']
    """
    names = list(reproductions)
    fig = _figure(figsize=(4.3 * len(names), 4.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(names), sharex=True, sharey=True))
    size = _marker_size(X)
    flat = np.asarray(X).reshape(-1, 2)
    margin = 0.3 * np.ptp(flat, axis=0).max()
    lo, hi = flat.min(axis=0) - margin, flat.max(axis=0) + margin
    for ax, name, color in zip(axes, names, METHOD_COLORS, strict=False):
        for m, (demo, rep) in enumerate(zip(X, reproductions[name], strict=True)):
            ax.plot(
                *demo.T, color="0.5", lw=1.0, ls="--", label="demonstration" if m == 0 else None
            )
            ax.plot(
                *rep.T, color=color, lw=1.6, label="reproduction (left out)" if m == 0 else None
            )
        _draw_frames(ax, frames, pockets, size)
        title = name if errors is None else f"{name}\n{errors[name]}"
        if np.any((reproductions[name] < lo) | (reproductions[name] > hi)):
            title += " (clipped)"
        ax.set_title(title)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
        _label_plane(ax)
        _legend(ax, loc="best")
    # Frame the demonstrations: a reproduction that flies off must not shrink the others.
    axes[0].set_xlim(lo[0], hi[0])
    axes[0].set_ylim(lo[1], hi[1])
    fig.suptitle("Leave-one-out: each demonstration reproduced by a model fitted on the others")
    return fig


_MAPS = (
    ("path_length", "path length (m)", None),
    ("end_point_error", "end-point error (m, log scale)", "log"),
    ("constraint_error", "constraint error (points)", None),
)


def plot_grid_maps(grid, X=None):
    """Heat maps of the extrapolation grid: one row per criterion, one column per method.

    Each row shares one colour scale so that the methods compare at a glance (the end-point
    error on a log scale). White dots: the demonstrations' starts; blue square: the goal.

    Parameters
    ----------
    grid : dict
        Output of :func:`sklearn_tpgmr.experiments.extrapolation_grid`.
    X : ndarray of shape (n_demos, n_steps, 2), default=None
        Demonstrations, to mark their start points.

    Returns
    -------
    fig : matplotlib.figure.Figure

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR, AlphaTPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import extrapolation_grid
    >>> from sklearn_tpgmr.plotting import plot_grid_maps
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> methods = {"TP-GMR": TPGMR(), "αTP-GMR": AlphaTPGMR()}
    >>> grid = extrapolation_grid(data.X, data.frames, methods, n_points=3)
    >>> fig = plot_grid_maps(grid, data.X)
    >>> len(fig.axes)  # 3 criteria x 2 methods, and a colour bar per criterion
    9
    >>> fig.axes[0].images[0].get_array().shape  # one cell per grid point
    (3, 3)
    """
    from matplotlib.colors import LogNorm, Normalize

    names = list(grid["methods"])
    fig = _figure(figsize=(3.9 * len(names) + 1.2, 10.5), layout="constrained")
    axes = np.atleast_2d(fig.subplots(len(_MAPS), len(names), sharex=True, sharey=True))
    if len(names) == 1:
        axes = axes.T
    x, y = grid["x"], grid["y"]
    step = (x[1] - x[0]) / 2 if len(x) > 1 else 0.5
    extent = (x[0] - step, x[-1] + step, y[0] - step, y[-1] + step)
    goal = split(grid["frames"][0, -1])[1]
    for r, (key, label, scale) in enumerate(_MAPS):
        maps = [grid["methods"][n][key] for n in names]
        lo, hi = min(float(m.min()) for m in maps), max(float(m.max()) for m in maps)
        if scale == "log":
            norm = LogNorm(vmin=max(lo, 1e-3), vmax=max(hi, 2e-3))
        else:
            norm = Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1)
        for c, name in enumerate(names):
            ax = axes[r, c]
            image = ax.imshow(
                np.maximum(maps[c], 1e-3) if scale == "log" else maps[c],
                origin="lower",
                extent=extent,
                norm=norm,
                cmap="viridis",
                interpolation="nearest",
            )
            if X is not None:
                ax.plot(
                    *np.asarray(X)[:, 0].T,
                    "o",
                    color="white",
                    mec="black",
                    ms=4,
                    label="demonstrated start",
                )
            ax.plot(*goal, "s", color=GOAL_COLOR, mec="white", ms=6, label="goal")
            m = grid["methods"][name]
            ax.set_title(f"{name}: {label.split(' (')[0]}\nmean {m[key + '_mean']:.3g}", fontsize=9)
            ax.set_xlabel("start x (m)")
            ax.set_ylabel("start y (m)")
        fig.colorbar(image, ax=axes[r, :].tolist(), label=label, shrink=0.9)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=9)
    fig.suptitle(
        "Extrapolation grid: the start frame at each cell (demo-like orientation), goal fixed"
    )
    return fig


def plot_grid_samples(grid, pockets, *, n_side=5):
    """A few grid trajectories per method with their frames (a thinned, evenly spaced subset).

    Parameters
    ----------
    grid : dict
        Output of :func:`sklearn_tpgmr.experiments.extrapolation_grid` (with trajectories).
    pockets : ndarray of shape (2, 2)
    n_side : int, default=5
        Cells per side of the subset.

    Returns
    -------
    fig : matplotlib.figure.Figure

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import extrapolation_grid, pocket_directions
    >>> from sklearn_tpgmr.plotting import plot_grid_samples
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> grid = extrapolation_grid(data.X, data.frames, {"TP-GMR": TPGMR()}, n_points=5)
    >>> pockets = pocket_directions(data.X, data.frames)
    >>> fig = plot_grid_samples(grid, pockets, n_side=2)
    >>> trajectories = [line for line in fig.axes[0].lines if len(line.get_xydata()) == 50]
    >>> len(fig.axes), len(trajectories)  # 2 x 2 of the 5 x 5 cells
    (1, 4)
    """
    names = list(grid["methods"])
    n = len(grid["x"])
    pick = np.unique(np.linspace(0, n - 1, min(n_side, n)).round().astype(int))
    idx = (pick[:, None] * n + pick[None, :]).ravel()
    fig = _figure(figsize=(4.5 * len(names), 5.2), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(names), sharex=True, sharey=True))
    size = 0.03 * float(grid["x"][-1] - grid["x"][0])
    for ax, name in zip(axes, names, strict=True):
        traj = grid["methods"][name]["trajectories"][idx]
        for k, t in enumerate(traj):
            ax.plot(*t.T, color="0.2", lw=0.9, label="reproduction" if k == 0 else None)
        _draw_frames(ax, grid["frames"][idx], pockets, size)
        ax.set_title(f"{name}: sample of grid trajectories")
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
        _label_plane(ax)
        _legend(ax, loc="best")
    fig.suptitle("Grid trajectories: each should leave its red frame and enter the blue goal")
    return fig


def plot_generalisation(result, pockets):
    """Fig. 6: every method's trajectory for each rotated-frame test, with the frames.

    Parameters
    ----------
    result : dict
        Output of :func:`sklearn_tpgmr.experiments.generalisation_tests`.
    pockets : ndarray of shape (2, 2)

    Returns
    -------
    fig : matplotlib.figure.Figure

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import generalisation_tests, pocket_directions
    >>> from sklearn_tpgmr.plotting import plot_generalisation
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> result = generalisation_tests(data.X, data.frames, {"TP-GMR": TPGMR()})
    >>> fig = plot_generalisation(result, pocket_directions(data.X, data.frames))
    >>> [ax.get_title() for ax in fig.axes]
    ['goal rotated 120°', 'goal rotated 240°', 'goal 90°, start 270°']
    """
    names = result["names"]
    methods = list(result["methods"])
    fig = _figure(figsize=(4.5 * len(names), 4.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(names)))
    all_traj = np.concatenate([result["methods"][m]["trajectories"] for m in methods])
    size = 0.6 * _marker_size(all_traj)
    for i, (ax, test) in enumerate(zip(axes, names, strict=True)):
        for m, color in zip(methods, METHOD_COLORS, strict=False):
            row = result["methods"][m]
            s, e = row["constraint_error_per_box"][i]
            ax.plot(*row["trajectories"][i].T, color=color, lw=1.8, label=f"{m} (boxes {s}+{e})")
        _draw_frames(ax, result["frames"][i], pockets, size)
        ax.set_title(test)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        _label_plane(ax)
        _legend(ax, loc="best", title="constraint error", title_fontsize=8)
    fig.suptitle(
        "Generalisation: trajectories must leave the red frame and enter the blue one along "
        "their pockets"
    )
    return fig


def plot_alpha_vs_gamma(result):
    """Fig. 4: frame weights over time, start frame red and goal frame blue, one shade per γ.

    Parameters
    ----------
    result : dict
        Output of :func:`sklearn_tpgmr.experiments.alpha_vs_gamma`.

    Returns
    -------
    fig : matplotlib.figure.Figure

    Examples
    --------
    >>> from sklearn_tpgmr import AlphaTPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import alpha_vs_gamma
    >>> from sklearn_tpgmr.plotting import plot_alpha_vs_gamma
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> result = alpha_vs_gamma(data.X, data.frames, AlphaTPGMR(), gammas=[0.0, -2.0])
    >>> fig = plot_alpha_vs_gamma(result)
    >>> len(fig.axes), len(fig.axes[0].lines)  # two frames per γ, and the fitted γ's two
    (1, 6)
    """
    from matplotlib.colors import to_rgb

    fig = _figure(figsize=(9.5, 4.5), layout="constrained")
    ax = fig.subplots()
    t = result["times"]
    gammas = result["gammas"]
    shades = np.linspace(0.3, 1.0, len(gammas))
    for g, a, shade in zip(gammas, result["alpha"], shades, strict=True):
        for j, base in ((0, START_COLOR), (-1, GOAL_COLOR)):
            color = 1 - shade * (1 - np.asarray(to_rgb(base)))  # lighter for small |γ|
            ax.plot(t, a[j], color=color, lw=1.4, label=f"γ = {g:g}" if j == 0 else None)
    ax.plot(
        t,
        result["fitted_alpha"][0],
        "k--",
        lw=1.2,
        label=f"fitted γ = {result['fitted_gamma']:.3g}",
    )
    ax.plot(t, result["fitted_alpha"][-1], "k--", lw=1.2)
    ax.set_xlabel("time")
    ax.set_ylabel("frame weight α")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(
        "Frame weights: start frame (red) hands over to goal frame (blue); steeper as |γ| grows"
    )
    return fig


def save_reaching_figures(results, out_dir, *, dpi=110):
    """Write every reaching figure as PNG into ``out_dir``.

    Parameters
    ----------
    results : dict
        Output of :func:`sklearn_tpgmr.experiments.reproduce_reaching`.
    out_dir : str or path-like
        Created if missing.
    dpi : int, default=110

    Returns
    -------
    paths : dict of str to pathlib.Path
        Figure name to file.

    Examples
    --------
    >>> import tempfile
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import reproduce_reaching
    >>> from sklearn_tpgmr.plotting import save_reaching_figures
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> results = reproduce_reaching(data, quick=True)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     paths = save_reaching_figures(results, tmp, dpi=20)
    ...     written = sorted(path.name for path in paths.values() if path.is_file())
    >>> for name in written:
    ...     print(name)
    alpha_vs_gamma.png
    demonstrations.png
    generalisation.png
    grid_maps.png
    grid_samples.png
    loo_reproductions.png
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    demos = results["demos"]
    X, frames, pockets = demos["X"], demos["frames"], demos["pocket_directions"]
    reversed_ = results["data"]["reversed_for_grid"]
    loo = results["table_i"][results["settings"]["grid"]]
    reproductions = {
        name: (row["reproductions"][:, ::-1] if reversed_ else row["reproductions"])
        for name, row in loo.items()
    }
    errors = {
        name: f"mean Euclidean error {row['mean_euclidean_error_mean']:.3f} "
        f"± {row['mean_euclidean_error_std']:.3f}"
        for name, row in loo.items()
    }
    figures = {
        "demonstrations": plot_demonstrations(X, frames, pockets),
        "loo_reproductions": plot_reproductions(X, frames, reproductions, pockets, errors=errors),
        "grid_maps": plot_grid_maps(results["table_ii"], X),
        "grid_samples": plot_grid_samples(results["table_ii"], pockets),
        "generalisation": plot_generalisation(results["generalisation"], pockets),
        "alpha_vs_gamma": plot_alpha_vs_gamma(results["alpha_vs_gamma"]),
    }
    paths = {}
    for name, fig in figures.items():
        paths[name] = out_dir / f"{name}.png"
        fig.savefig(paths[name], dpi=dpi)
    return paths


def plot_grasp_errors(study, results, participants):
    """Grab error per plant of the tray for chosen participants (the paper's Fig. 6 grids).

    Parameters
    ----------
    study : sklearn.utils.Bunch
        The horticulture study (``tray``, ``targets``).
    results : dict
        Output of :func:`sklearn_tpgmr.experiments.horticulture.run_horticulture`.
    participants : sequence of int
        One row per participant; one column per method.

    Returns
    -------
    fig : matplotlib.figure.Figure

    Examples
    --------
    >>> from sklearn_tpgmr.datasets import make_horticulture
    >>> from sklearn_tpgmr.experiments.horticulture import run_horticulture
    >>> from sklearn_tpgmr.plotting import plot_grasp_errors
    >>> study = make_horticulture(n_participants=2, random_state=0)
    >>> results = run_horticulture(study, n_steps=50)
    >>> fig = plot_grasp_errors(study, results, [0, 1])
    >>> len(fig.axes)  # 2 participants x 2 methods, and the colour bar
    5
    >>> len(fig.axes[0].collections[0].get_offsets())  # one dot per plant of the tray
    100
    """
    from matplotlib.colors import LogNorm

    methods = results["methods"]
    grab = {m: results["errors"][m][..., 1] for m in methods}
    finite = np.concatenate([g[np.isfinite(g)] for g in grab.values()])
    norm = LogNorm(max(finite.min(), 1e-2), finite.max())
    rows = len(participants)
    fig = _figure(figsize=(4.2 * len(methods) + 1.0, 3.8 * rows), layout="constrained")
    axes = np.atleast_2d(fig.subplots(rows, len(methods), sharex=True, sharey=True, squeeze=False))
    tray = np.asarray(study.tray)
    for r, p in enumerate(participants):
        for c, m in enumerate(methods):
            ax = axes[r, c]
            error = grab[m][p]
            missing = ~np.isfinite(error)
            points = ax.scatter(
                *tray[~missing, :2].T, c=error[~missing], cmap="magma_r", norm=norm, s=60
            )
            if missing.any():
                ax.scatter(
                    *tray[missing, :2].T, marker="x", color="0.5", s=30, label="hand never closes"
                )
            ax.plot(
                *np.asarray(study.targets[p])[:, :2].T,
                "o",
                mfc="none",
                mec="tab:cyan",
                ms=13,
                mew=2.5,
                label="demonstrated plants",
            )
            median = np.nanmedian(error)
            ax.set(
                title=f"participant {p}: {m}, median {median:.2f} {results['units']}",
                aspect="equal",
                xlabel="x (m)",
                ylabel="y (m)",
            )
    axes[0, 0].legend(loc="upper left", fontsize="small", framealpha=0.9)
    fig.colorbar(points, ax=axes, label=f"grab error ({results['units']})")
    return fig


def save_horticulture_figures(study, results, out_dir, *, dpi=110):
    """Write the grab-error grids (best, median and worst TP-GMR participants) as PNG.

    Parameters
    ----------
    study : sklearn.utils.Bunch
    results : dict
        Output of :func:`sklearn_tpgmr.experiments.horticulture.run_horticulture`.
    out_dir : str or path-like
    dpi : int, default=110

    Returns
    -------
    paths : dict of str to pathlib.Path

    Examples
    --------
    >>> import tempfile
    >>> from sklearn_tpgmr.datasets import make_horticulture
    >>> from sklearn_tpgmr.experiments.horticulture import run_horticulture
    >>> from sklearn_tpgmr.plotting import save_horticulture_figures
    >>> study = make_horticulture(n_participants=1, random_state=0)
    >>> results = run_horticulture(study, n_steps=50)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     paths = save_horticulture_figures(study, results, tmp, dpi=20)
    ...     print(paths["grasp_errors"].name, paths["grasp_errors"].is_file())
    grasp_errors.png True
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    first = results["methods"][0]
    medians = np.nanmedian(results["errors"][first][..., 1], axis=1)
    order = np.argsort(medians)
    chosen = sorted({int(order[0]), int(order[len(order) // 2]), int(order[-1])})
    path = out_dir / "grasp_errors.png"
    plot_grasp_errors(study, results, chosen).savefig(path, dpi=dpi)
    return {"grasp_errors": path}
