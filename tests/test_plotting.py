"""Figures: every reaching figure is written, is a real PNG and is not blank."""

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="plotting needs the 'plot' extra (matplotlib)")

from matplotlib.figure import Figure  # noqa: E402
from matplotlib.image import imread  # noqa: E402

from sklearn_tpgmr.experiments import reproduce_reaching  # noqa: E402
from sklearn_tpgmr.plotting import (  # noqa: E402
    plot_alpha_vs_gamma,
    plot_demonstrations,
    plot_grid_maps,
    save_reaching_figures,
)

FIGURES = (
    "demonstrations",
    "loo_reproductions",
    "grid_maps",
    "grid_samples",
    "generalisation",
    "alpha_vs_gamma",
)


@pytest.fixture(scope="module")
def results():
    return reproduce_reaching(quick=True)


@pytest.fixture(scope="module")
def written(results, tmp_path_factory):
    return save_reaching_figures(results, tmp_path_factory.mktemp("figures"), dpi=60)


def test_every_figure_is_written(written):
    assert sorted(written) == sorted(FIGURES)
    for path in written.values():
        assert path.suffix == ".png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("name", FIGURES)
def test_figure_is_not_blank(written, name):
    image = imread(written[name])[..., :3]
    assert image.shape[0] > 150 and image.shape[1] > 250
    # A blank or single-colour canvas has (nearly) zero variance; plotted lines, markers and
    # heat maps give plenty.
    assert image.std() > 0.05
    # Coloured content (frames, methods, heat maps), not only black text on white.
    saturation = image.max(axis=-1) - image.min(axis=-1)
    assert (saturation > 0.3).mean() > 0.002


def test_grid_maps_have_three_rows_per_method(results):
    fig = plot_grid_maps(results["table_ii"], results["demos"]["X"])
    assert isinstance(fig, Figure)
    images = [ax for ax in fig.axes if ax.images]
    assert len(images) == 3 * len(results["table_ii"]["methods"])
    # One shared colour scale per row: the same limits across a row's panels.
    first_row = images[: len(results["table_ii"]["methods"])]
    limits = {ax.images[0].get_clim() for ax in first_row}
    assert len(limits) == 1


def test_alpha_figure_draws_two_lines_per_gamma_and_the_fitted_weights(results):
    fig = plot_alpha_vs_gamma(results["alpha_vs_gamma"])
    (ax,) = fig.axes
    n_gammas = len(results["alpha_vs_gamma"]["gammas"])
    assert len(ax.lines) == 2 * n_gammas + 2
    np.testing.assert_allclose(
        ax.lines[-2].get_ydata(), results["alpha_vs_gamma"]["fitted_alpha"][0]
    )


def test_demonstration_figure_shows_global_and_both_local_views(results):
    demos = results["demos"]
    fig = plot_demonstrations(demos["X"], demos["frames"], demos["pocket_directions"])
    assert len(fig.axes) == 3
    n_demos = demos["X"].shape[0]
    assert all(len(ax.lines) >= n_demos for ax in fig.axes)
