"""Unit quaternions as a Riemannian manifold: exp/log maps, parallel transport, Fréchet means.

Conventions (pinned by ``tests/test_manifold.py``):

- quaternions in scipy's order ``(x, y, z, w)``; ``q`` and ``-q`` are the same orientation, and
  every map below gives the same result for both;
- tangent vectors at an orientation ``μ`` are in the body frame and in rotation-vector units
  (radians of rotation, as :meth:`scipy.spatial.transform.Rotation.as_rotvec`):
  ``Log_μ(q) = rotvec(μ⁻¹ ⊗ q)`` and ``Exp_μ(u) = μ ⊗ exp(u)``. PbDlib's S^3 maps use half the
  angle, so their covariances are a quarter of ours;
- parallel transport from ``μ1`` to ``μ2 = μ1 ⊗ exp(w)`` (the bi-invariant metric of SO(3), the
  same as the round metric of S^3) rotates a body-frame vector by ``exp(-w / 2)``.

Every function works on arrays with any leading batch axes (queries, steps, components, frames);
the Gauss–Newton mean runs a small fixed number of vectorised iterations, never a loop over data.
"""

import numpy as np

__all__ = [
    "quat_multiply",
    "quat_inverse",
    "log_map",
    "exp_map",
    "transport_matrix",
    "frechet_mean",
    "canonical_sign",
    "continuous_sign",
    "geodesic_angle",
    "polar_rotation",
]

# Below this rotation angle (radians) the maps use their Taylor series (the closed forms divide
# 0 by 0 at the identity).
_SMALL = 1e-6
# Gauss–Newton means stop when the largest step is below this (radians), or after _MAX_ITER.
FRECHET_TOL = 1e-12
_MAX_ITER = 20


def quat_multiply(p, q):
    """Hamilton products ``p ⊗ q`` of quaternions ``(x, y, z, w)``, broadcast over leading axes.

    ``p ⊗ q`` is the rotation ``q`` followed by ``p`` (scipy's ``Rotation(p) * Rotation(q)``).

    Parameters
    ----------
    p, q : array-like of shape (..., 4)

    Returns
    -------
    pq : ndarray of shape (..., 4)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.manifold import quat_multiply
    >>> z90 = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    >>> quat_multiply(z90, z90).round(12)                   # 180 degrees about z
    array([0., 0., 1., 0.])
    """
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ],
        axis=-1,
    )


def quat_inverse(q):
    """Inverses (conjugates) of unit quaternions ``(x, y, z, w)``.

    Parameters
    ----------
    q : array-like of shape (..., 4)

    Returns
    -------
    q_inv : ndarray of shape (..., 4)

    Examples
    --------
    >>> from sklearn_tpgmr.manifold import quat_inverse
    >>> quat_inverse([0.0, 0.6, 0.0, 0.8])
    array([-0. , -0.6, -0. ,  0.8])
    """
    q = np.array(q, dtype=float)
    q[..., :3] *= -1.0
    return q


def _rotvec(r):
    """Rotation vectors of quaternions ``r`` (any sign): the angle in ``[0, π]``."""
    v, w = r[..., :3], r[..., 3]
    sign = np.where(w < 0, -1.0, 1.0)  # the hemisphere w >= 0: q and -q alike
    w = np.abs(w)
    s = np.sqrt(np.einsum("...i,...i->...", v, v))
    small = s < _SMALL
    with np.errstate(divide="ignore", invalid="ignore"):
        # 2 atan2(s, w) / s, and its series 2 / w (1 - s^2 / (3 w^2)) near the identity.
        factor = np.where(
            small, 2.0 / w * (1.0 - s * s / (3.0 * w * w)), 2.0 * np.arctan2(s, w) / s
        )
    return v * (sign * factor)[..., None]


def _exp(u):
    """Quaternions ``exp(u)`` of rotation vectors ``u``, ``(..., 4)`` with ``w >= 0``."""
    u = np.asarray(u, dtype=float)
    theta = np.sqrt(np.einsum("...i,...i->...", u, u))
    half = 0.5 * theta
    small = theta < _SMALL
    with np.errstate(divide="ignore", invalid="ignore"):
        # sin(θ/2) / θ, and its series 1/2 - θ^2 / 48 near 0.
        factor = np.where(small, 0.5 - theta * theta / 48.0, np.sin(half) / theta)
    return np.concatenate([u * factor[..., None], np.cos(half)[..., None]], axis=-1)


def log_map(base, q):
    """Body-frame tangent vectors ``Log_base(q) = rotvec(base⁻¹ ⊗ q)``, in radians.

    The same for ``q`` and ``-q`` and for ``base`` and ``-base``; the angle is in ``[0, π]``.

    Parameters
    ----------
    base : array-like of shape (..., 4)
        Unit quaternions where the tangent spaces are taken.
    q : array-like of shape (..., 4)
        Unit quaternions to map (broadcast against ``base``).

    Returns
    -------
    u : ndarray of shape (..., 3)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.manifold import log_map
    >>> z90 = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    >>> (log_map([0.0, 0.0, 0.0, 1.0], -z90) / np.pi).round(12) + 0.0
    array([0. , 0. , 0.5])
    """
    return _rotvec(quat_multiply(quat_inverse(base), q))


def exp_map(base, u):
    """Points ``Exp_base(u) = base ⊗ exp(u)`` of body-frame tangent vectors ``u`` (radians).

    Parameters
    ----------
    base : array-like of shape (..., 4)
        Unit quaternions.
    u : array-like of shape (..., 3)
        Tangent vectors at ``base`` (broadcast against it).

    Returns
    -------
    q : ndarray of shape (..., 4)
        Unit quaternions on the side of ``base``'s sign.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.manifold import exp_map, log_map
    >>> base = np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9])
    >>> u = np.array([0.3, 0.2, -1.0])
    >>> np.allclose(log_map(base, exp_map(base, u)), u)
    True
    """
    return quat_multiply(base, _exp(u))


def _rotation_matrix(u):
    """Rotation matrices ``(..., 3, 3)`` of rotation vectors ``u`` (Rodrigues' formula)."""
    theta2 = np.einsum("...i,...i->...", u, u)
    theta = np.sqrt(theta2)
    small = theta < _SMALL
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(small, 1.0 - theta2 / 6.0, np.sin(theta) / theta)
        b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(theta)) / theta2)
    x, y, z = np.moveaxis(u, -1, 0)
    zero = np.zeros_like(x)
    K = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=-1).reshape(u.shape + (3,))
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def transport_matrix(source, target):
    """Parallel transport of body-frame tangent vectors from ``source`` to ``target``.

    Along the geodesic from ``source`` to ``target = source ⊗ exp(w)`` the transport is the
    rotation ``exp(-w / 2)``: a vector ``v`` at ``source`` becomes ``Γ v`` at ``target`` and a
    covariance ``S`` becomes ``Γ S Γᵀ``. It preserves norms and is the identity when the two
    points coincide.

    Parameters
    ----------
    source, target : array-like of shape (..., 4)
        Unit quaternions (either sign).

    Returns
    -------
    gamma : ndarray of shape (..., 3, 3)
        Orthogonal matrices.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.manifold import transport_matrix
    >>> source = np.array([0.0, 0.0, 0.0, 1.0])
    >>> target = np.array([0.0, 0.0, np.sin(0.5), np.cos(0.5)])   # 1 rad about z
    >>> v = np.array([0.0, 0.0, 0.2])                              # along the geodesic
    >>> transport_matrix(source, target) @ v
    array([0. , 0. , 0.2])
    """
    return _rotation_matrix(-0.5 * log_map(source, target))


def frechet_mean(q, weights=None, *, axis=0, init=None, tol=FRECHET_TOL, max_iter=_MAX_ITER):
    """Weighted Fréchet (Karcher) means of unit quaternions, by Riemannian Newton steps.

    Gauss–Newton's step ``Σ_n w_n Log_μ(q_n) / Σ_n w_n`` (POSE.md) solved against the exact
    Hessian of ``½ Σ_n w_n d(μ, q_n)²`` on SO(3), ``Σ_n w_n [a_n I + (1 - a_n) û_n û_nᵀ]`` with
    ``a = (θ/2) cot(θ/2)`` for ``u_n = θ û_n``: the same fixed point, reached in a few
    iterations (quadratic convergence) where plain Gauss–Newton needs a dozen for spread data.
    ``μ ← μ ⊗ exp(step)`` runs on the whole batch until the largest step is below ``tol``
    radians or ``max_iter`` iterations have run, starting from ``init`` or from the heaviest
    point.

    Parameters
    ----------
    q : array-like of shape (..., n, ..., 4)
        Unit quaternions (either sign); the mean runs over ``axis``.
    weights : array-like broadcastable to ``q.shape[:-1]``, default=None
        Non-negative weights (``None``: equal), with a positive sum along ``axis``.
    axis : int, default=0
        The axis of the points (counted on ``q.shape[:-1]``).
    init : array-like of shape (..., 4), default=None
        Starting points, the shape of the result.
    tol : float, default=1e-12
        Largest step (radians) at convergence.
    max_iter : int, default=20
        Most iterations.

    Returns
    -------
    mean : ndarray of shape ``q.shape[:-1]`` without ``axis``, plus (4,)

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from sklearn_tpgmr.manifold import frechet_mean
    >>> q = Rotation.from_rotvec([[0.0, 0.0, 0.2], [0.0, 0.0, 0.6]]).as_quat()
    >>> q[1] *= -1                                   # the sign does not matter
    >>> Rotation.from_quat(frechet_mean(q)).as_rotvec().round(12) + 0.0
    array([0. , 0. , 0.4])
    """
    q = np.asarray(q, dtype=float)
    axis = axis % (q.ndim - 1)
    w = np.ones(q.shape[:-1]) if weights is None else np.asarray(weights, dtype=float)
    shape = np.broadcast_shapes(q.shape[:-1], w.shape)
    q, w = np.broadcast_to(q, shape + (4,)), np.broadcast_to(w, shape)
    total = w.sum(axis=axis, keepdims=True)
    if not (total > 0).all():
        raise ValueError("frechet_mean needs weights with a positive sum along axis.")
    # The points' axis last but one (weights: last), so that the sums are matrix products.
    q, w = np.moveaxis(q, axis, -2), np.moveaxis(w / total, axis, -1)
    if init is None:
        mu = np.take_along_axis(q, np.argmax(w, axis=-1)[..., None, None], axis=-2)
    else:
        mu = np.asarray(init, dtype=float)[..., None, :]
    for _ in range(max_iter):
        u = log_map(mu, q)  # (..., n, 3)
        gradient = np.matmul(w[..., None, :], u)[..., 0, :]
        step = _solve_sym3(_karcher_hessian(u, w), gradient)[..., None, :]
        mu = exp_map(mu, step)
        if not np.abs(step).max(initial=0.0) > tol:
            break
    return mu[..., 0, :]


def _solve_sym3(H, g):
    """``H⁻¹ g`` for symmetric positive-definite 3 x 3 matrices, by the adjugate (element-wise:
    a batched LAPACK call costs about a microsecond per tiny system)."""
    a, b, c = H[..., 0, 0], H[..., 1, 1], H[..., 2, 2]
    d, e, f = H[..., 0, 1], H[..., 1, 2], H[..., 0, 2]
    A, B, C = b * c - e * e, a * c - f * f, a * b - d * d
    D, E, F = f * e - d * c, d * f - a * e, d * e - b * f  # cofactors (0,1), (1,2), (0,2)
    det = a * A + d * D + f * F
    x, y, z = g[..., 0], g[..., 1], g[..., 2]
    return (
        np.stack([A * x + D * y + F * z, D * x + B * y + E * z, F * x + E * y + C * z], -1)
        / det[..., None]
    )


def _karcher_hessian(u, w):
    """``Σ_n w_n [a_n I + b_n u_n u_nᵀ]``, ``a = (θ/2) cot(θ/2)``, ``b = (1 - a) / θ²``.

    ``u`` ``(..., n, 3)``, ``w`` ``(..., n)``.
    """
    theta2 = np.einsum("...i,...i->...", u, u)
    half = 0.5 * np.sqrt(theta2)
    small = theta2 < 1e-8
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(small, 1.0 - theta2 / 12.0, half / np.tan(half))
        b = np.where(small, 1.0 / 12.0 + theta2 / 720.0, (1.0 - a) / theta2)
    a = np.maximum(a, 0.1)  # at half a turn from a point the curvature term vanishes
    H = np.matmul(np.swapaxes(u * (w * b)[..., None], -1, -2), u)
    H += (w * a).sum(axis=-1)[..., None, None] * np.eye(3)
    return H


def canonical_sign(q):
    """Quaternions with ``w >= 0`` (the representative scipy's ``canonical=True`` picks).

    Parameters
    ----------
    q : array-like of shape (..., 4)

    Returns
    -------
    q : ndarray of shape (..., 4)

    Examples
    --------
    >>> from sklearn_tpgmr.manifold import canonical_sign
    >>> canonical_sign([0.0, 0.6, 0.0, -0.8])
    array([-0. , -0.6, -0. ,  0.8])
    """
    q = np.asarray(q, dtype=float)
    x, y, z, w = np.moveaxis(q, -1, 0)
    # scipy's rule: w >= 0, and for w == 0 the first non-zero of x, y, z positive.
    first = np.where(x != 0, x, np.where(y != 0, y, z))
    flip = (w < 0) | ((w == 0) & (first < 0))
    return np.where(flip[..., None], -q, q)


def continuous_sign(q, axis=-2):
    """Quaternion sequences with a sign continuous along ``axis``: ``q_t · q_{t-1} >= 0``.

    The first element of each sequence is :func:`canonical_sign`; every later one takes the
    sign that puts it on the side of its predecessor, so the result depends only on the
    orientations, not on the signs of the input.

    Parameters
    ----------
    q : array-like of shape (..., n_steps, ..., 4)
    axis : int, default=-2
        The sequence axis (counted on ``q``).

    Returns
    -------
    q : ndarray, shape of ``q``

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from sklearn_tpgmr.manifold import continuous_sign
    >>> q = Rotation.from_rotvec(np.linspace(3.0, 3.3, 4)[:, None] * [0, 0, 1]).as_quat()
    >>> continuous_sign(q)[:, 3].round(3)                 # through 180 degrees, no jump
    array([ 0.071,  0.021, -0.029, -0.079])
    """
    q = np.moveaxis(np.asarray(q, dtype=float), axis, 0)
    if q.shape[0] == 0:
        return np.moveaxis(q.copy(), 0, axis)
    # signs[0]: the first element's to canonical_sign; signs[t]: a flip where q_t · q_{t-1} < 0,
    # so that the running product of the signs is each element's.
    signs = np.empty(q.shape[:-1])
    w = q[0, ..., 3]
    if (w != 0).all():
        signs[0] = np.copysign(1.0, w)
    else:
        signs[0] = np.where(np.einsum("...i,...i->...", canonical_sign(q[0]), q[0]) < 0, -1.0, 1.0)
    dots = np.einsum("t...i,t...i->t...", q[1:], q[:-1])
    np.copyto(signs[1:], np.where(dots < 0, -1.0, 1.0))
    np.cumprod(signs, axis=0, out=signs)
    return np.moveaxis(q * signs[..., None], 0, axis)


def geodesic_angle(q1, q2):
    """Angles (radians, in ``[0, π]``) of the rotations between orientations: ``|Log_q1(q2)|``.

    Parameters
    ----------
    q1, q2 : array-like of shape (..., 4)
        Unit quaternions (either sign), broadcast against each other.

    Returns
    -------
    angle : ndarray of shape (...)

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_tpgmr.manifold import geodesic_angle
    >>> q = np.array([0.0, 0.0, np.sin(0.5), np.cos(0.5)])        # 1 rad about z
    >>> float(geodesic_angle([0.0, 0.0, 0.0, 1.0], -q).round(12))
    1.0
    """
    r = quat_multiply(quat_inverse(q1), q2)
    s = np.sqrt(np.einsum("...i,...i->...", r[..., :3], r[..., :3]))
    return 2.0 * np.arctan2(s, np.abs(r[..., 3]))


def polar_rotation(A):
    """Rotation quaternions of the polar factors of 3 x 3 matrices (their nearest rotations).

    ``A = R S`` with ``R`` a rotation and ``S`` symmetric positive definite; a frame's scale acts
    on positions only, its rotation ``R`` on orientations.

    Parameters
    ----------
    A : array-like of shape (..., 3, 3)
        Invertible matrices with a positive determinant.

    Returns
    -------
    q : ndarray of shape (..., 4)
        Unit quaternions ``(x, y, z, w)``, ``w >= 0``.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from sklearn_tpgmr.manifold import polar_rotation
    >>> R = Rotation.from_rotvec([0.0, 0.0, 0.5])
    >>> q = polar_rotation(R.as_matrix() @ np.diag([2.0, 3.0, 0.5]))   # scale on the right
    >>> bool(np.allclose(q, R.as_quat()))      # w > 0 already for this rotation
    True
    """
    A = np.asarray(A, dtype=float)
    if not (np.linalg.det(A) > 0).all():
        raise ValueError(
            "a frame's position block must have a positive determinant (a rotation times a "
            "scale) to rotate orientations; found a reflection or a singular matrix."
        )
    G = np.swapaxes(A, -1, -2) @ A
    if np.abs(G - _EYE3).max(initial=0.0) <= _ORTHONORMAL:
        # The usual frame: a rotation up to rounding, A = R (I + E) with |E| <= 5e-9. One
        # Newton-Schulz step A (3 I - AᵀA) / 2 = R (I - 3 E² / 2 + ...) is R to 4e-17, what
        # the SVD's U Vᵀ gives at ten times the cost.
        R = A @ (_EYE3_15 - 0.5 * G)
    else:
        U, _, Vt = np.linalg.svd(A)
        R = U @ Vt
    return _rotation_quaternions(R.reshape(-1, 3, 3)).reshape(A.shape[:-2] + (4,))


# Below this max |AᵀA - I| a frame's position block is taken as a rotation (polar_rotation).
_ORTHONORMAL = 1e-8
_EYE3, _EYE3_15 = np.eye(3), 1.5 * np.eye(3)

# Shepperd's method, as scipy's Rotation.from_matrix: the quaternion from whichever of
# [R00, R11, R22, trace] is largest (no cancellation), unnormalised. Each of the four candidates'
# entries (rows 4 c .. 4 c + 3, x y z w) and the four decision values (rows 16..19) is linear in
# f = [1, R00, R01, R02, R10, R11, R12, R20, R21, R22]: all of them one matrix product f @ Wᵀ.
_SHEPPERD = np.array(
    [
        [1, 1, 0, 0, 0, -1, 0, 0, 0, -1],  # R00 largest: 1 + R00 - R11 - R22
        [0, 0, 1, 0, 1, 0, 0, 0, 0, 0],  # R01 + R10
        [0, 0, 0, 1, 0, 0, 0, 1, 0, 0],  # R02 + R20
        [0, 0, 0, 0, 0, 0, -1, 0, 1, 0],  # R21 - R12
        [0, 0, 1, 0, 1, 0, 0, 0, 0, 0],  # R11 largest: R01 + R10
        [1, -1, 0, 0, 0, 1, 0, 0, 0, -1],  # 1 - R00 + R11 - R22
        [0, 0, 0, 0, 0, 0, 1, 0, 1, 0],  # R12 + R21
        [0, 0, 0, 1, 0, 0, 0, -1, 0, 0],  # R02 - R20
        [0, 0, 0, 1, 0, 0, 0, 1, 0, 0],  # R22 largest: R02 + R20
        [0, 0, 0, 0, 0, 0, 1, 0, 1, 0],  # R12 + R21
        [1, -1, 0, 0, 0, -1, 0, 0, 0, 1],  # 1 - R00 - R11 + R22
        [0, 0, -1, 0, 1, 0, 0, 0, 0, 0],  # R10 - R01
        [0, 0, 0, 0, 0, 0, -1, 0, 1, 0],  # trace largest: R21 - R12
        [0, 0, 0, 1, 0, 0, 0, -1, 0, 0],  # R02 - R20
        [0, 0, -1, 0, 1, 0, 0, 0, 0, 0],  # R10 - R01
        [1, 1, 0, 0, 0, 1, 0, 0, 0, 1],  # 1 + trace
        [0, 1, 0, 0, 0, 0, 0, 0, 0, 0],  # decision: R00
        [0, 0, 0, 0, 0, 1, 0, 0, 0, 0],  # R11
        [0, 0, 0, 0, 0, 0, 0, 0, 0, 1],  # R22
        [0, 1, 0, 0, 0, 1, 0, 0, 0, 1],  # trace
    ],
    dtype=float,
).T
_SHEPPERD.flags.writeable = False


def _rotation_quaternions(R):
    """Unit quaternions ``(n, 4)`` (``w >= 0``, :func:`canonical_sign`'s representative) of
    rotation matrices ``R`` ``(n, 3, 3)``, by Shepperd's method (``_SHEPPERD``): what
    ``Rotation.from_matrix(R).as_quat(canonical=True)`` gives, in a handful of array calls."""
    n = R.shape[0]
    f = np.empty((n, 10))
    f[:, 0] = 1.0
    f[:, 1:] = R.reshape(n, 9)
    out = f @ _SHEPPERD
    q = out[:, :16].reshape(n, 4, 4)[np.arange(n), np.argmax(out[:, 16:], axis=1)]
    w = q[:, 3:]
    if not w.all():
        return canonical_sign(q / np.sqrt(np.einsum("ni,ni->n", q, q))[:, None])
    # normalised, on the side w > 0
    q /= np.copysign(np.sqrt(np.einsum("ni,ni->n", q, q))[:, None], w)
    return q
