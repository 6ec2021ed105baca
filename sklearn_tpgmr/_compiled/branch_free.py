"""Elementary functions as branch-free arithmetic, for the compiled loops over cells (private).

There is no vector ``arctan2``, ``sin`` or ``cos`` here (Numba vectorises the C library's only
with Intel's SVML, not installed): a loop over cells that calls them runs one cell at a time.
These are Cephes' (Moshier) range reductions and rational functions with selects in place of
branches, so that such a loop vectorises, each within an ulp or two of the C library's
(tests/test_compiled_pose_product.py), on the ranges their callers use.
"""

import numpy as np

from . import helper

# Cephes' arctangent (Moshier), ``atan(t) = t + t³ P(t²) / Q(t²)`` for ``|t| <= 0.66``.
_ATAN_P = (
    -8.750608600031904122785e-1,
    -1.615753718733365076637e1,
    -7.500855792314704667340e1,
    -1.228866684490136173410e2,
    -6.485021904942025371773e1,
)
_ATAN_Q = (
    2.485846490142306297962e1,
    1.650270098316988542046e2,
    4.328810604912902668951e2,
    4.853903996359136964868e2,
    1.945506571482613964425e2,
)
_MOREBITS = 6.123233995736765886130e-17  # π/2 - float(π/2)
_TAN_3PI_8 = 2.41421356237309504880


@helper
def half_angle(s, w):
    """``arctan2(s, w)`` for ``s, w >= 0`` to an ulp, branch-free so that a loop over cells
    vectorises (the C library's in its place: the pose product 13 % slower): ``t = s / w``
    reduced to ``|t| <= 0.66`` by ``atan t = π/2 - atan(1 / t)`` and
    ``π/4 + atan((t - 1) / (t + 1))`` (Cephes' ``atan``). A NaN stays a NaN."""
    large = s > _TAN_3PI_8 * w
    small = s <= 0.66 * w
    num = -w if large else (s if small else s - w)
    den = s if large else (w if small else s + w)
    base = np.pi / 2 if large else (0.0 if small else np.pi / 4)
    extra = _MOREBITS if large else (0.0 if small else 0.5 * _MOREBITS)
    t = num / (den if den > 0 else 1.0)  # s = w = 0: t = 0, the angle 0
    z = t * t
    p = (((_ATAN_P[0] * z + _ATAN_P[1]) * z + _ATAN_P[2]) * z + _ATAN_P[3]) * z + _ATAN_P[4]
    q = ((((z + _ATAN_Q[0]) * z + _ATAN_Q[1]) * z + _ATAN_Q[2]) * z + _ATAN_Q[3]) * z
    q += _ATAN_Q[4]
    return base + ((t * (z * p / q) + t) + extra)


# Cephes' sine and cosine (Moshier) on [-π/4, π/4]: x + x³ P(x²) and 1 - x²/2 + x⁴ Q(x²), after
# x - jπ/4 in three parts (exact for the x below).
_SIN_P = (
    1.58962301576546568060e-10,
    -2.50507477628578072866e-8,
    2.75573136213857245213e-6,
    -1.98412698295895385996e-4,
    8.33333333332211858878e-3,
    -1.66666666666666307295e-1,
)
_COS_Q = (
    -1.13585365213876817300e-11,
    2.08757008419747316778e-9,
    -2.75573141792967388112e-7,
    2.48015872888517045348e-5,
    -1.38888888888730564116e-3,
    4.16666666666665929218e-2,
)
_PI_4 = (7.85398125648498535156e-1, 3.77489470793079817668e-8, 2.69515142907905952645e-15)
SIN_COS_RANGE = 1e5  # beyond (or NaN): the C library's


@helper
def sin_cos(x):
    """``(sin x, cos x)`` for ``0 <= x <= 1e5`` to two ulps (or 2.3e-16 absolute where one
    crosses zero), branch-free so that a loop over cells vectorises (the C library's in its
    place: the pose product 4 % slower): ``x`` reduced by the even multiple ``j`` of π/4
    nearest, the octant picking the polynomial and the sign (Cephes' ``sin`` and ``cos``)."""
    x = x if x <= SIN_COS_RANGE else 0.0  # (the caller's; no NaN to convert to an integer)
    y = np.floor(x / 7.85398163397448309616e-1)
    j = int(y)
    odd = j & 1
    j, y = (j + odd) & 7, y + odd
    z = ((x - y * _PI_4[0]) - y * _PI_4[1]) - y * _PI_4[2]
    zz = z * z
    ps = ((((_SIN_P[0] * zz + _SIN_P[1]) * zz + _SIN_P[2]) * zz + _SIN_P[3]) * zz + _SIN_P[4]) * zz
    ps = z + z * zz * (ps + _SIN_P[5])
    pc = ((((_COS_Q[0] * zz + _COS_Q[1]) * zz + _COS_Q[2]) * zz + _COS_Q[3]) * zz + _COS_Q[4]) * zz
    pc = (1.0 - 0.5 * zz) + zz * zz * (pc + _COS_Q[5])
    swap = j == 2 or j == 6  # the octants where sine and cosine trade polynomials
    sin = pc if swap else ps
    cos = ps if swap else pc
    return (-sin if j >= 4 else sin), (-cos if j == 2 or j == 4 else cos)
