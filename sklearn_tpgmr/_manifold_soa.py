"""Unit quaternions entry by entry: the hot-path maps of the pose reproduction (private).

The reproduction maps millions of quaternions per call. With the components as the leading axis
(``q[0..3]`` = x, y, z, w of every quaternion, any batch shape after it) each map is a few dozen
element-wise operations over the whole batch, with no small trailing axes and no einsum: the
layout of :mod:`sklearn_tpgmr._gaussian`'s unrolled algebra. Conventions are
:mod:`sklearn_tpgmr.manifold`'s (body-frame tangent vectors in rotation-vector units);
``tests/test_manifold.py`` ties every map to scipy's rotations and to
``benchmarks/reference_pose.py``.
"""

import numpy as np

from .manifold import _MAX_ITER, FRECHET_TOL

# q -> μ ⊗ q and q -> μ⁻¹ ⊗ q (unit μ) as 4 x 4 matrices: entry [i, j] is
# sign[i, j] * μ[_INDEX[i, j]].
_INDEX = np.array([[3, 2, 1, 0], [2, 3, 0, 1], [1, 0, 3, 2], [0, 1, 2, 3]])
_LEFT_SIGN = np.array([[1, -1, 1, 1], [1, 1, -1, 1], [-1, 1, 1, 1], [-1, -1, -1, 1]])
_INV_LEFT_SIGN = np.array([[1, 1, -1, -1], [-1, 1, 1, -1], [1, -1, 1, -1], [1, 1, 1, 1]])


def left_matrix(mu, inverse=False):
    """The ``(4, 4, ...)`` matrices of the left products ``q -> μ ⊗ q`` (``inverse``:
    ``q -> μ⁻¹ ⊗ q``, for unit ``μ``) of quaternions ``mu`` ``(4, ...)``, ``(x, y, z, w)``
    order: a quaternion product as one contraction."""
    sign = _INV_LEFT_SIGN if inverse else _LEFT_SIGN
    return mu[_INDEX] * sign.reshape(sign.shape + (1,) * (mu.ndim - 1)).astype(float)


def quat_multiply(p, q):
    """``p ⊗ q`` with components first: ``(4, ...)`` arrays (or sequences of four arrays)."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return np.stack(
        [
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ]
    )


def relative_rotation(base, q, canonical=True):
    """``base⁻¹ ⊗ q`` with components first ``(4, ...)``, on the hemisphere ``w >= 0`` unless
    ``canonical`` is false."""
    bx, by, bz, bw = base
    qx, qy, qz, qw = q
    w = bw * qw + bx * qx + by * qy + bz * qz
    r = np.stack(
        [
            bw * qx - bx * qw - by * qz + bz * qy,
            bw * qy + bx * qz - by * qw - bz * qx,
            bw * qz - bx * qy + by * qx - bz * qw,
            w,
        ]
    )
    if canonical:
        np.negative(r, out=r, where=w < 0)  # q and -q: the same relative rotation
    return r


def rotation_vectors(r):
    """Rotation vectors ``(3, ...)`` of quaternions ``r`` with ``w >= 0``, and their half-angles.

    ``2 atan2(s, w) / s`` loses no precision as ``s -> 0`` (atan2 is accurate there); at
    ``s == 0`` exactly the vector part is zero, so any finite factor gives the right result.
    """
    v = r[:3]
    s = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    half = np.arctan2(s, r[3])
    return v * (2.0 * half / np.maximum(s, 1e-300)), half, s


def exp_quat(u):
    """Quaternions ``exp(u) = (sin(θ/2) u / θ, cos(θ/2))`` ``(4, ...)`` of rotation vectors ``u``
    ``(3, ...)``, ``θ = |u|``."""
    theta = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    half = 0.5 * theta
    factor = np.sin(half) / np.maximum(theta, 1e-300)  # u = 0: any factor (see rotation_vectors)
    return np.concatenate([u * factor, np.cos(half)[None]])


def rotate_half(r, x):
    """``R x`` for ``R = exp(u / 2)``, ``u`` the rotation vector of ``r`` (``w >= 0``): the
    transport of :func:`transport_matrix` without its trigonometry.

    With ``r = (v, w)``: ``exp(u / 2) = (v, 1 + w) / sqrt(2 (1 + w))``, whose matrix is
    ``I + [v]x + [v]x² / (1 + w)``, so ``R x = x + v × x + v × (v × x) / (1 + w)``. ``x``
    ``(3, ...)`` broadcasts against ``r[0]``.
    """
    t = np.empty(x.shape[1:])
    c = cross_into(r, x, np.empty_like(x), t)
    d = cross_into(r, c, np.empty_like(x), t)
    d /= 1.0 + r[3]
    d += c
    d += x
    return d


def cross_into(a, b, out, t):
    """``out = a × b`` for ``(3, ...)`` arrays, ``t`` a scratch entry."""
    np.multiply(a[1], b[2], out=out[0])
    out[0] -= np.multiply(a[2], b[1], out=t)
    np.multiply(a[2], b[0], out=out[1])
    out[1] -= np.multiply(a[0], b[2], out=t)
    np.multiply(a[0], b[1], out=out[2])
    out[2] -= np.multiply(a[1], b[0], out=t)
    return out


def half_matrix(r):
    """The matrices ``(3, 3, ...)`` of :func:`rotate_half`: ``I + [v]x + [v]x² / (1 + w)``, into
    one buffer."""
    x, y, z, w = r
    c = 1.0 / (1.0 + w)
    out = np.empty((3, 3) + w.shape)
    xc, yc, zc = x * c, y * c, z * c
    xx, yy, zz = x * xc, y * yc, z * zc
    np.subtract(1.0, yy, out=out[0, 0])
    out[0, 0] -= zz
    np.subtract(1.0, xx, out=out[1, 1])
    out[1, 1] -= zz
    np.subtract(1.0, xx, out=out[2, 2])
    out[2, 2] -= yy
    for (i, j), p, k in (((0, 1), x * yc, z), ((0, 2), x * zc, y), ((1, 2), y * zc, x)):
        if (i, j) == (0, 2):
            np.add(p, k, out=out[i, j])
            np.subtract(p, k, out=out[j, i])
        else:
            np.subtract(p, k, out=out[i, j])
            np.add(p, k, out=out[j, i])
    return out


def frechet_mean(q, w, tol=FRECHET_TOL, max_iter=_MAX_ITER):
    """:func:`~sklearn_tpgmr.manifold.frechet_mean` with components first: unit quaternions
    ``q`` ``(4, n, ...)``, weights ``w`` ``(n, ...)`` summing to one over the points' axis
    ``n``; returns ``(4, ...)``.

    Newton's method from a start that one Newton step usually finishes: the chordal mean
    (:func:`chordal_mean`, within ``O(θ³)`` of the answer for points spread by ``θ``) reweighted
    once towards the Fréchet mean (:func:`reweighted_mean`). The error left after a Newton step
    ``s`` is about ``C |s|²``, with ``C`` at most 0.12 measured (steps below 1e-3, 2 to 8
    points spread by up to 2 rad), so a mean whose first step is at most ``sqrt(tol)`` is taken
    as within ``tol`` (``tests/test_pose_product.py`` checks it against the reference). The
    others (none of the pick task's GMR steps; 17 % from the chordal mean alone) iterate on,
    gathered, under :func:`steps_converged`'s rule.
    """
    n, batch = q.shape[1], q.shape[2:]
    q = q.reshape(4, n, -1)
    w = w.reshape(n, -1)
    mu, step = _newton_step(reweighted_mean(chordal_mean(q, w), q, w), q, w)
    largest = np.abs(step).max(axis=0)
    left = np.flatnonzero(largest > np.sqrt(tol))
    if left.size and max_iter > 1:
        q_left, w_left, mu_left = q[:, :, left], w[:, left], mu[:, left]
        previous = largest[left].max()
        for _ in range(max_iter - 1):
            mu_left, step = _newton_step(mu_left, q_left, w_left)
            largest = np.abs(step).max(initial=0.0)
            if steps_converged(largest, previous, tol):
                break
            previous = largest
        mu[:, left] = mu_left
    return mu.reshape((4,) + batch)


def chordal_mean(q, w):
    """The normalised weighted sum of unit quaternions ``q`` ``(4, n, ...)``, each signed to
    agree with the running sum before it is added (``q`` and ``-q`` alike): ``(4, ...)``.

    Its condition ``Σ_n w_n sin(θ_n / 2) t_n = 0`` (``t_n`` the unit tangent at the mean towards
    ``q_n`` on S^3) is the Fréchet mean's with ``sin(θ/2)`` for ``θ/2``: the two means agree to
    third order in the spread. The running sum's norm never falls (a point is added on its
    side), so it stays at least the largest weight.
    """
    acc = w[0] * q[:, 0]
    for k in range(1, q.shape[1]):
        qk = q[:, k]
        dot = acc[0] * qk[0] + acc[1] * qk[1] + acc[2] * qk[2] + acc[3] * qk[3]
        acc += np.copysign(w[k], dot) * qk
    return acc / np.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2] + acc[3] * acc[3])


def reweighted_mean(c, q, w):
    """One step of the fixed-point iteration of the Fréchet mean from ``c`` ``(4, ...)``:
    ``Σ_n w_n (α_n / sin α_n) q_n`` normalised, ``α_n`` the angle on S^3 from ``c`` to the
    nearer of ``±q_n`` (half the rotation angle), each ``q_n`` on ``c``'s side.

    The Fréchet condition ``Σ w α t = 0`` (``t`` the unit tangents towards the points) with
    ``q = cos α μ + sin α t`` says that the mean is this weighted sum's direction; the weights
    move with ``c`` at second order in ``α``, so a step from the chordal mean leaves a small
    fraction of its error (on the pick task's GMR, 2e-4 rad at most before, 4e-7 after).
    ``α / sin α`` needs no precision near 1 (it is ``1 + α² / 6``); ``tiny / tiny`` is its limit.
    """
    dot = np.einsum("in,ikn->kn", c, q)
    cos = np.minimum(np.abs(dot), 1.0)
    ratio = (np.arccos(cos) + 1e-300) / (np.sqrt(1.0 - cos * cos) + 1e-300)
    acc = np.einsum("kn,ikn->in", np.copysign(w * ratio, dot), q)
    return acc / np.sqrt(np.einsum("in,in->n", acc, acc))


def _newton_step(mu, q, w):
    """One Newton step of the weighted Fréchet mean from ``mu`` ``(4, ...)``: the new estimate
    and the step ``(3, ...)``.

    ``r = μ⁻¹ ⊗ q`` as one contraction with the matrix of left products by ``μ⁻¹``; the log map
    ``u = 2 atan2(s, |r_w|) / s · sign(r_w) v`` of :func:`rotation_vectors` (its sign on the
    factor); the Hessian ``Σ w (a I + (1 - a) n nᵀ)``, ``a = (θ/2) cot(θ/2)`` from the log map's
    own half-angle (``half · |r_w| / s``, bounded below: at half a turn from a point the
    curvature term vanishes) and ``n = v / s``. Written without branches: ``(1 - a) / s²``
    carries an absolute error of ``eps`` into ``v vᵀ``, and ``0 / tiny`` is the limit at ``s = 0``.
    """
    r = np.einsum("ijn,jkn->ikn", left_matrix(mu, inverse=True), q)  # (4, n, N)
    v, rw = r[:3], r[3]
    s2 = np.einsum("ikn,ikn->kn", v, v)
    s = np.sqrt(s2)
    w_abs = np.abs(rw)
    half = np.arctan2(s, w_abs)
    f = np.maximum(s, 1e-300)  # w · 2 half / s · sign(r_w): the log map's factor, weighted
    np.divide(half, f, out=f)
    f *= 2.0
    np.copysign(f, rw, out=f)
    f *= w
    grad = np.einsum("kn,ikn->in", f, v)
    a = half + 1e-300  # (half + tiny) |r_w| / (s + tiny): 1 at s = 0
    a *= w_abs
    s += 1e-300
    a /= s
    np.maximum(a, 0.1, out=a)
    c = np.subtract(1.0, a, out=s)  # w (1 - a) / s²
    c *= w
    s2 += 1e-300
    c /= s2
    H = np.einsum("kn,ikn,jkn->ijn", c, v, v)
    diag = np.einsum("kn,kn->n", w, a)
    step = solve_sym3([[H[0, 0]], [H[1, 0], H[1, 1]], [H[2, 0], H[2, 1], H[2, 2]]], diag, grad)
    return quat_multiply(mu, exp_quat(step)), step


def steps_converged(largest, previous, tol=FRECHET_TOL):
    """The stopping rule of the batched Newton iterations, on the largest step (radians).

    Stop when it is below ``tol``, or when the steps contract (ratio ``ρ`` to the previous
    largest step at most 1/2) and the distance to the fixed point that this linear rate
    implies, ``ρ / (1 - ρ)`` times the last step, is below ``tol``.
    """
    if not largest > tol:
        return True
    if previous is None:
        return False
    rho = largest / previous
    return bool(rho <= 0.5 and largest * rho / (1.0 - rho) <= tol)


def solve_sym3(H, diag, g):
    """``(H + diag I)⁻¹ g`` by the adjugate, ``H`` as its lower triangle ``H[i][j]`` (j <= i)."""
    a, b, c = H[0][0] + diag, H[1][1] + diag, H[2][2] + diag
    d, e, f = H[1][0], H[2][1], H[2][0]
    A, B, C = b * c - e * e, a * c - f * f, a * b - d * d
    D, E, F = f * e - d * c, d * f - a * e, d * e - b * f
    inv_det = 1.0 / (a * A + d * D + f * F)
    x, y, z = g
    return np.stack([A * x + D * y + F * z, D * x + B * y + E * z, F * x + E * y + C * z]) * inv_det
