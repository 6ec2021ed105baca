"""Every figure reads on its own: labelled axes, a legend where styles carry meaning, no clipping.

The walker checks each figure that a plotting function of the package returns and each figure
that a gallery example draws (run here with the non-interactive Agg backend):

- every axes has an x and a y label (a colour bar: its label; axes sharing an axis: one of
  them), unless it is switched off (``ax.axis("off")``, e.g. an image panel);
- an axes drawing two or more styles of lines or markers has a legend (its own or the
  figure's);
- no visible text (titles, labels, tick labels, legends, annotations) extends beyond the figure.
"""

import runpy
from pathlib import Path

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib", reason="figures need the 'plot' extra")
matplotlib.use("Agg")

from matplotlib import pyplot as plt  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.collections import PathCollection  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.text import Text  # noqa: E402

from sklearn_tpgmr import plotting  # noqa: E402

# Before Matplotlib 3.11 the tight box of a 3-D axes counts its hidden 2-D spines at made-up
# positions (seen: x = 2946 px in a 1300 px figure), so the clipping check of 3-D axes runs at
# 3.11 and later only; their labels and legends are checked at every version.
_OLD_MPL_3D_BBOX = tuple(int(v) for v in matplotlib.__version__.split(".")[:2]) < (3, 11)

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("plot_*.py"))


def _is_colorbar(ax):
    return hasattr(ax, "_colorbar") or ax.get_label() == "<colorbar>"


def _styles(ax):
    """Distinct (colour, marker, line style) of the data drawn on an axes, legend-worthy ones."""
    styles = set()
    for line in ax.get_lines():
        if not line.get_visible() or len(np.atleast_1d(line.get_xdata())) == 0:
            continue
        styles.add((to_hex(line.get_color()), str(line.get_marker()), line.get_linestyle()))
    for coll in ax.collections:
        if isinstance(coll, PathCollection) and coll.get_visible() and coll.get_array() is None:
            face = coll.get_facecolor()
            styles.add((to_hex(face[0]) if len(face) else "none", "scatter", ""))
    return styles


def _has_legend(ax):
    """A legend on the axes, on the figure, or on an axes it shares x or y with (one per row)."""
    siblings = ax.get_shared_x_axes().get_siblings(ax) + ax.get_shared_y_axes().get_siblings(ax)
    return bool(ax.figure.legends) or any(a.get_legend() is not None for a in siblings)


def figure_problems(fig, name):
    """What a reader would miss in ``fig``: a list of messages (empty when it reads well)."""
    problems = []
    for k, ax in enumerate(fig.axes):
        where = f"{name} axes {k} ({ax.get_title() or ax.get_label()!r})"
        if not ax.axison:
            continue  # deliberately bare
        if _is_colorbar(ax):
            if not (ax.get_ylabel() or ax.get_xlabel()):
                problems.append(f"{where}: colour bar without a label")
            continue
        # Shared axes may label only the outer row / column.
        if not any(a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax)):
            problems.append(f"{where}: no x label")
        if not any(a.get_ylabel() for a in ax.get_shared_y_axes().get_siblings(ax)):
            problems.append(f"{where}: no y label")
        styles = _styles(ax)
        if len(styles) > 1 and not _has_legend(ax):
            problems.append(f"{where}: {len(styles)} line/marker styles and no legend")
    if not hasattr(fig.canvas, "get_renderer"):  # a Figure built without pyplot
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox

    def outside(extent):
        return (
            extent.x0 < box.x0 - 1
            or extent.y0 < box.y0 - 1
            or extent.x1 > box.x1 + 1
            or extent.y1 > box.y1 + 1
        )

    # Tick labels: those matplotlib draws, i.e. inside each axes' tight box.
    ticks = set()
    for k, ax in enumerate(fig.axes):
        for axis in (ax.xaxis, ax.yaxis):
            ticks.update(id(t) for t in axis.get_ticklabels(which="both"))
        if ax.name == "3d" and _OLD_MPL_3D_BBOX:
            continue
        if ax.get_visible() and outside(ax.get_tightbbox(renderer)):
            problems.append(f"{name} axes {k} ({ax.get_title()!r}): clipped at the edge")
    for text in fig.findobj(Text):
        if id(text) in ticks or not text.get_visible() or not text.get_text().strip():
            continue
        if outside(text.get_window_extent(renderer)):
            problems.append(f"{name}: text {text.get_text()[:40]!r} is clipped at the edge")
    return problems


# -- the package's plotting functions -------------------------------------------------------
@pytest.fixture(scope="module")
def reaching():
    from sklearn_tpgmr.experiments import reproduce_reaching

    return reproduce_reaching(quick=True)


@pytest.fixture(scope="module")
def horticulture():
    from sklearn_tpgmr.datasets import make_horticulture
    from sklearn_tpgmr.experiments.horticulture import run_horticulture

    study = make_horticulture(n_participants=2, random_state=0)
    return study, run_horticulture(study, n_steps=50)


def _reaching_figures(r):
    X, frames = r["demos"]["X"], r["demos"]["frames"]
    pockets = r["demos"]["pocket_directions"]
    loo = r["table_i"][r["settings"]["grid"]]
    reproductions = {name: row["reproductions"] for name, row in loo.items()}
    return {
        "plot_demonstrations": plotting.plot_demonstrations(X, frames, pockets),
        "plot_reproductions": plotting.plot_reproductions(
            X, frames, reproductions, pockets, errors={n: "error 0.1 ± 0.01" for n in loo}
        ),
        "plot_grid_maps": plotting.plot_grid_maps(r["table_ii"], X),
        "plot_grid_samples": plotting.plot_grid_samples(r["table_ii"], pockets),
        "plot_generalisation": plotting.plot_generalisation(r["generalisation"], pockets),
        "plot_alpha_vs_gamma": plotting.plot_alpha_vs_gamma(r["alpha_vs_gamma"]),
    }


def test_every_plotting_function_is_walked(reaching, horticulture):
    study, results = horticulture
    figures = _reaching_figures(reaching)
    figures["plot_grasp_errors"] = plotting.plot_grasp_errors(study, results, [0, 1])
    public = {name for name in plotting.__all__ if name.startswith("plot_")}
    extra = _other_plots()
    figures.update({name: make() for name, make in extra.items()})
    assert public <= set(figures), sorted(public - set(figures))
    problems = [p for name, fig in figures.items() for p in figure_problems(fig, name)]
    assert not problems, "\n".join(problems)


def _other_plots():
    """Plotting functions beyond the experiments' (model views), on a small fitted model."""
    makers = {}
    if not hasattr(plotting, "plot_model") and not hasattr(plotting, "plot_frame_weights"):
        return makers
    from conftest import make_demos

    from sklearn_tpgmr import AlphaTPGMR

    X, F = make_demos(4, 30)
    model = AlphaTPGMR(3, gamma=-1.0).fit(X, F)
    if hasattr(plotting, "plot_model"):
        makers["plot_model"] = lambda: plotting.plot_model(model, F[0])
    if hasattr(plotting, "plot_frame_weights"):
        makers["plot_frame_weights"] = lambda: plotting.plot_frame_weights(model)
    return makers


# -- the gallery ----------------------------------------------------------------------------
@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
def test_gallery_example_figures(example, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # examples may write files
    plt.close("all")
    monkeypatch.setattr(plt, "show", lambda *a, **k: None)
    runpy.run_path(str(example), run_name="__main__")
    figures = [plt.figure(n) for n in plt.get_fignums()]
    assert figures, f"{example.name} draws no figure"
    problems = [p for i, fig in enumerate(figures) for p in figure_problems(fig, f"figure {i}")]
    plt.close("all")
    assert not problems, "\n".join(problems)
