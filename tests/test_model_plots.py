"""plot_model and plot_frame_weights: written, not blank, drawing what they say."""

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="plotting needs the 'plot' extra (matplotlib)")

from matplotlib.image import imread  # noqa: E402

from sklearn_tpgmr import MPGMM, TPGMM, TPGMR, AlphaTPGMR  # noqa: E402
from sklearn_tpgmr.datasets import make_reaching  # noqa: E402
from sklearn_tpgmr.plotting import plot_frame_weights, plot_model  # noqa: E402


@pytest.fixture(scope="module")
def data():
    return make_reaching(n_demos=4, n_steps=60, random_state=0)


@pytest.fixture(scope="module")
def alpha(data):
    return AlphaTPGMR(3, gamma=-1.0, smoothing_window=5).fit(data.X, data.frames)


def _assert_written_and_not_blank(fig, path):
    fig.savefig(path, dpi=60)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(path)[..., :3]
    assert image.std() > 0.05  # not a single-colour canvas
    saturation = image.max(axis=-1) - image.min(axis=-1)
    assert (saturation > 0.3).mean() > 0.002  # coloured content, not only black text


def test_plot_model_draws_every_component_in_every_frame(alpha, data, tmp_path):
    fig = plot_model(alpha)
    assert len(fig.axes) == 2
    for j, ax in enumerate(fig.axes):
        # one ellipse per component (and the origin marker), centred on the local means
        ellipses = [line for line in ax.lines if len(line.get_xdata()) == 61]
        assert len(ellipses) == 3
        centres = [np.mean(np.c_[e.get_xdata(), e.get_ydata()][:-1], axis=0) for e in ellipses]
        np.testing.assert_allclose(centres, alpha.means_[:, j, 1:], atol=1e-12)
        assert "(m)" in ax.get_xlabel() and f"frame {j}" in ax.get_xlabel()
    _assert_written_and_not_blank(fig, tmp_path / "local.png")
    assert len(plot_model(TPGMM(2).fit(data.X, data.frames)).axes) == 2


def test_plot_model_with_frames_draws_the_fused_model_and_the_tube(alpha, data, tmp_path):
    fig = plot_model(alpha, data.frames[1], length_unit="cm", time_unit="ms")
    assert len(fig.axes) == 3
    ax = fig.axes[-1]
    mean = alpha.predict(data.frames[1:2])[0]
    np.testing.assert_allclose(ax.lines[-1].get_xydata(), mean)  # the reproduction
    assert len(ax.patches) >= 60  # one tube ellipse per step
    labels = ax.get_legend_handles_labels()[1]
    assert "fused components (product)" in labels and "reproduction ± 2 σ" in labels
    assert ax.get_xlabel() == "x1 (cm)" and "ms" in ax.get_title()
    _assert_written_and_not_blank(fig, tmp_path / "fused.png")


def test_plot_model_refuses_what_it_cannot_draw(alpha, data):
    with pytest.raises(TypeError, match="plot_model draws a TP-GMM"):
        plot_model(MPGMM(2).fit(data.X, data.frames))
    with pytest.raises(ValueError, match="one situation's 2 static frames"):
        plot_model(alpha, data.frames)
    with pytest.raises(TypeError, match="needs a regressor"):
        plot_model(TPGMM(2).fit(data.X, data.frames), data.frames[0])


def test_plot_frame_weights(alpha, data, tmp_path):
    fig = plot_frame_weights(alpha, time_unit="s")
    (ax,) = fig.axes
    assert len(ax.lines) == 2
    for j, line in enumerate(ax.lines):
        np.testing.assert_array_equal(line.get_ydata(), alpha.frame_weights_[j])
    assert ax.get_xlabel() == "time (s)" and "α" in ax.get_ylabel()
    _assert_written_and_not_blank(fig, tmp_path / "weights.png")
    uniform = plot_frame_weights(TPGMR(2).fit(data.X, data.frames)).axes[0]
    np.testing.assert_array_equal(uniform.lines[0].get_ydata(), np.full(60, 0.5))
