"""Predict's fast check of planar frames, compiled: the twin of
``_fusion._planar_checked_inverse`` and of the value checks before it
(``ReproductionMixin._check_query_frames``), in one pass over the frames instead of about fifteen
NumPy calls.

The inverses come from the same quadratic forms of the frame's entries as the NumPy twin's
(``_fusion._planar_forms``), each a product or a difference of two products, so they are
bit-identical to it whichever route the frames take.
"""

from . import jit

__all__ = ["planar_checked_inverse"]


@jit
def planar_checked_inverse(frames, max_abs, limit, B, c):
    """Predict's fast check of planar frames ``(N, 3, 3)`` with their inverses written to ``B``
    ``(N, 2, 2)`` and ``c`` ``(N, 2)``: every entry within ``max_abs`` (NaN fails), last rows
    exactly ``[0, 0, 1]``, ``||A||_F^2 < limit |det A|`` (``_fusion._planar_checked_inverse``,
    the same quadratic forms); False when a frame fails (``check_frames`` gives the verdict)."""
    for n in range(frames.shape[0]):
        f = frames[n]
        for i in range(3):
            for j in range(3):
                if not abs(f[i, j]) <= max_abs:
                    return False
        if f[2, 0] != 0.0 or f[2, 1] != 0.0 or f[2, 2] != 1.0:
            return False
        a00, a01, b0, a10, a11, b1 = f[0, 0], f[0, 1], f[0, 2], f[1, 0], f[1, 1], f[1, 2]
        det = a00 * a11 - a01 * a10
        norm2 = a00 * a00 + a01 * a01 + a10 * a10 + a11 * a11
        if not norm2 < limit * abs(det):
            return False
        B[n, 0, 0] = a11 / det
        B[n, 0, 1] = -a01 / det
        B[n, 1, 0] = -a10 / det
        B[n, 1, 1] = a00 / det
        c[n, 0] = (a11 * b0 - a01 * b1) / det
        c[n, 1] = (a00 * b1 - a10 * b0) / det
    return True
