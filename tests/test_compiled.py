"""The switch of the optional compiled kernels (``sklearn_tpgmr._compiled``)."""

import numpy as np
import pytest

from sklearn_tpgmr import _compiled


def test_the_environment_variable_switches_compiled_kernels_off(monkeypatch):
    monkeypatch.setenv(_compiled.ENV, "0")
    assert not _compiled.enabled()
    assert _compiled.load("anything") is None


def test_without_numba_nothing_is_loaded(monkeypatch):
    monkeypatch.delenv(_compiled.ENV, raising=False)
    monkeypatch.setattr(_compiled, "_numba_installed", lambda: False)
    assert not _compiled.enabled()
    assert _compiled.load("anything") is None


def test_jit_compiles_with_numpy_floating_point_semantics():
    pytest.importorskip("numba", reason="numba (the speed extra) is not installed")

    def ratio(x, y):
        out = np.empty_like(x)
        for i in range(x.size):
            out[i] = x[i] / y[i]
        return out

    compiled = _compiled.jit(ratio)
    x, y = np.array([1.0, -1.0, 0.0, 3.0]), np.array([0.0, 0.0, 0.0, 2.0])
    with np.errstate(divide="ignore", invalid="ignore"):
        expected = x / y
    np.testing.assert_array_equal(compiled(x, y), expected)


def test_helper_runs_inside_a_kernel_on_its_arrays_and_cannot_allocate():
    numba = pytest.importorskip("numba", reason="numba (the speed extra) is not installed")

    def scale_into(x, factor, out):
        for i in range(x.size):
            out[i] = x[i] / factor

    scale = _compiled.helper(scale_into)

    def twice_scaled(x, factor):
        out, again = np.empty_like(x), np.empty_like(x)
        scale(x, factor, out)  # arrays the kernel allocated, passed uncounted
        scale(out, factor, again)
        return again

    x = np.array([1.0, -2.0, 0.0, 3.0])
    np.testing.assert_array_equal(_compiled.jit(twice_scaled)(x, 2.0), x / 4.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.testing.assert_array_equal(_compiled.jit(twice_scaled)(x, 0.0), x / 0.0 / 0.0)

    def allocates(x):
        return np.empty_like(x)

    with pytest.raises(numba.core.errors.TypingError):
        _compiled.helper(allocates)(x)


def test_helper_compiles_counted_where_numba_lacks_the_private_switch(monkeypatch):
    pytest.importorskip("numba", reason="numba (the speed extra) is not installed")
    monkeypatch.setattr(_compiled, "_uncounted", lambda: {})

    def ratio(x, y, out):
        for i in range(x.size):
            out[i] = x[i] / y

    x, out = np.array([1.0, -2.0, 4.0]), np.empty(3)
    _compiled.helper(ratio)(x, 2.0, out)
    np.testing.assert_array_equal(out, x / 2.0)
