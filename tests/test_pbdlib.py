"""PbDlib's reaching data: the reader, and the leave-one-out figures PbDlib and the authors get.

The data tests read ``../shared/data/pbdlib/Data02.mat`` beside the repository and are skipped
when it is absent; the reader's layout tests write their own small ``.mat`` files.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.io import savemat
from sklearn.model_selection import LeaveOneOut, cross_val_score

from sklearn_tpgmr import TPGMR
from sklearn_tpgmr.datasets import load_pbdlib
from sklearn_tpgmr.metrics import mean_euclidean_error

# -- the reference figures --------------------------------------------------------------------


def test_data02_layout(data02):
    assert data02.X.shape == (4, 200, 2)
    assert data02.frames.shape == (4, 2, 3, 3)
    assert_allclose(data02.times, 0.01 * np.arange(1, 201), rtol=1e-12)
    assert_array_equal(data02.frames[..., 2, :], np.broadcast_to([0.0, 0.0, 1.0], (4, 2, 3)))
    # Frame 0 is the fixed one at (-0.8, -0.8) where every demonstration starts.
    assert_allclose(data02.frames[:, 0, :2, 2], -0.8, rtol=1e-12)
    assert_allclose(data02.X[:, 0], data02.frames[:, 0, :2, 2], atol=0.1)


def test_data01_holds_the_same_demonstrations(pbdlib_path):
    data01 = pbdlib_path.with_name("Data01.mat")
    if not data01.is_file():
        pytest.skip(f"{data01} is absent")
    a, b = load_pbdlib(data01), load_pbdlib(pbdlib_path)
    assert_array_equal(a.X, b.X)
    assert_array_equal(a.frames, b.frames)
    assert_array_equal(a.times, b.times)


@pytest.mark.parametrize("fusion, pbdlib_rmse", [("gmr", 0.3122), ("product", 0.3032)])
def test_leave_one_out_rmse_matches_pbdlib(data02, fusion, pbdlib_rmse):
    # PbDlib's demo_TPGMR01 settings: time scaled by 0.1, K = 3, regulariser 1e-4, time init.
    model = TPGMR(3, times=0.1 * data02.times, fusion=fusion, reg_covar=1e-4, init_params="time")
    scores = cross_val_score(model, data02.X, data02.frames, cv=LeaveOneOut())
    assert scores.shape == (4,)
    assert -scores.mean() == pytest.approx(pbdlib_rmse, abs=0.002)


def _neg_mean_euclidean_error(estimator, X, frames):
    return -mean_euclidean_error(X, estimator.predict(frames))


def test_leave_one_out_error_matches_the_papers_tp_gmr_figure(data02):
    # The authors' code: time unscaled, EM regulariser 1e-8, GMR per frame then the product.
    # Its mean Euclidean error is the paper's Table I "RMSE" for TP-GMR, 0.279 +/- 0.146.
    model = TPGMR(3, times=data02.times, fusion="gmr", reg_covar=1e-8)
    errors = -cross_val_score(
        model, data02.X, data02.frames, cv=LeaveOneOut(), scoring=_neg_mean_euclidean_error
    )
    assert errors.mean() == pytest.approx(0.2788, abs=0.002)
    assert errors.std(ddof=1) == pytest.approx(0.1463, abs=0.002)


# -- the reader, on files written here --------------------------------------------------------


def write_mat(path, X, A, b, times):
    """A PbDlib-style struct array ``s``: ``Data0`` (rows t, x) and frames ``p(j).A, b``."""
    s = np.zeros(len(X), dtype=[("Data0", "O"), ("p", "O")])
    for n in range(len(X)):
        p = np.zeros(A.shape[1], dtype=[("A", "O"), ("b", "O")])
        for j in range(A.shape[1]):
            p[j]["A"], p[j]["b"] = A[n, j], b[n, j]
        s[n]["Data0"] = np.vstack([times, X[n].T])
        s[n]["p"] = p
    savemat(path, {"s": s})
    return path


@pytest.fixture
def layout():
    rng = np.random.default_rng(0)
    X = rng.standard_normal((3, 6, 2))
    A = rng.standard_normal((3, 2, 2, 2)) + 2 * np.eye(2)
    b = rng.standard_normal((3, 2, 2))
    return X, A, b, 0.01 * np.arange(1, 7)


def test_reads_the_data01_layout(tmp_path, layout):
    X, A, b, times = layout
    data = load_pbdlib(write_mat(tmp_path / "d1.mat", X, A, b, times))
    assert_array_equal(data.X, X)
    assert_array_equal(data.frames[..., :2, :2], A)
    assert_array_equal(data.frames[..., :2, 2], b)
    assert_array_equal(data.times, times)
    assert "3 demos, 6 steps, 2 features, 2 frames" in data.DESCR


def test_reads_the_data02_layout_with_a_time_row(tmp_path, layout):
    X, A, b, times = layout
    A_t = np.zeros((3, 2, 3, 3))
    A_t[..., 0, 0] = 1.0
    A_t[..., 1:, 1:] = A
    b_t = np.concatenate([np.zeros((3, 2, 1)), b], axis=-1)
    data2 = load_pbdlib(write_mat(tmp_path / "d2.mat", X, A_t, b_t, times))
    data1 = load_pbdlib(write_mat(tmp_path / "d1.mat", X, A, b, times))
    assert_array_equal(data2.frames, data1.frames)
    assert_array_equal(data2.X, data1.X)


def test_rejects_files_of_another_layout(tmp_path, layout):
    X, A, b, times = layout
    savemat(tmp_path / "other.mat", {"demos": np.zeros((2, 3))})
    with pytest.raises(ValueError, match=r"not a PbDlib demonstration file \(no variable 's'"):
        load_pbdlib(tmp_path / "other.mat")
    savemat(tmp_path / "nofields.mat", {"s": np.zeros(2, dtype=[("Data", "O")])})
    with pytest.raises(ValueError, match="lacks 'Data0' or 'p'"):
        load_pbdlib(tmp_path / "nofields.mat")
    bad_frames = write_mat(tmp_path / "frames.mat", X, A[..., :1], b, times)
    with pytest.raises(ValueError, match="frame 0 of demonstration 0 has A"):
        load_pbdlib(bad_frames)
    (tmp_path / "text.mat").write_text("not a mat file")
    with pytest.raises(ValueError, match="could not be read as a MATLAB .mat file"):
        load_pbdlib(tmp_path / "text.mat")
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_pbdlib(tmp_path / "missing.mat")


def test_rejects_non_finite_values(tmp_path, layout):
    X, A, b, times = layout
    X = X.copy()
    X[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        load_pbdlib(write_mat(tmp_path / "nan.mat", X, A, b, times))
