"""GMR with time in and a pose out, one step at a time: the compiled twin of
:func:`sklearn_tpgmr._manifold_gmr.gmr_soa` (private).

The NumPy path spends its time in the dozens of element-wise passes of the weighted Fréchet mean
over a few thousand small cells; here each cell (one step of one batch entry) runs the same
arithmetic in registers, in the same order: the responsibilities in log space, each component's
conditional on its great circle, the chordal mean reweighted once, one Newton step, the cells
whose step exceeds ``sqrt(tol)`` iterated on together under
:func:`~sklearn_tpgmr._manifold_soa.steps_converged`'s rule, then the covariances.
Quaternions are ``(x, y, z, w)`` tuples; the per-cell helpers allocate nothing.
"""

import math

import numpy as np

from . import jit

_LOG_2PI = math.log(2.0 * math.pi)
# manifold._SMALL: below this angle the maps use their Taylor series.
_SMALL = 1e-6


@jit
def quat_mul(p, q):
    """``p ⊗ q``, :func:`~sklearn_tpgmr._manifold_soa.quat_multiply`'s terms."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return (
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
        pw * qw - px * qx - py * qy - pz * qz,
    )


@jit
def log_map(base, q):
    """``Log_base(q)``, :func:`sklearn_tpgmr.manifold.log_map` (its series below ``_SMALL``)."""
    r = quat_mul((-base[0], -base[1], -base[2], base[3]), q)
    sign = -1.0 if r[3] < 0 else 1.0
    w = abs(r[3])
    s = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    if s < _SMALL:
        factor = 2.0 / w * (1.0 - s * s / (3.0 * w * w))
    else:
        factor = 2.0 * math.atan2(s, w) / s
    f = sign * factor
    return (r[0] * f, r[1] * f, r[2] * f)


@jit
def rodrigues(u, R):
    """``R = exp([u]x)`` ``(3, 3)``, :func:`sklearn_tpgmr.manifold._rotation_matrix`'s terms."""
    theta2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
    theta = math.sqrt(theta2)
    if theta < _SMALL:
        a, b = 1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta2
    x, y, z = u
    K = ((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0))
    for i in range(3):
        for j in range(3):
            KK = K[i][0] * K[0][j] + K[i][1] * K[1][j] + K[i][2] * K[2][j]
            R[i, j] = (1.0 if i == j else 0.0) + a * K[i][j] + b * KK


@jit
def chordal_mean(q, w):
    """The normalised weighted sum of ``q`` ``(K, 4)``, each on the running sum's side."""
    a0, a1, a2, a3 = w[0] * q[0, 0], w[0] * q[0, 1], w[0] * q[0, 2], w[0] * q[0, 3]
    for k in range(1, q.shape[0]):
        dot = a0 * q[k, 0] + a1 * q[k, 1] + a2 * q[k, 2] + a3 * q[k, 3]
        wk = math.copysign(w[k], dot)
        a0, a1, a2, a3 = a0 + wk * q[k, 0], a1 + wk * q[k, 1], a2 + wk * q[k, 2], a3 + wk * q[k, 3]
    norm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    return (a0 / norm, a1 / norm, a2 / norm, a3 / norm)


@jit
def reweighted_mean(c, q, w):
    """One fixed-point step from ``c``: ``Σ w (α / sin α) q`` normalised, ``q`` on ``c``'s side
    (:func:`~sklearn_tpgmr._manifold_soa.reweighted_mean`)."""
    a0 = a1 = a2 = a3 = 0.0
    for k in range(q.shape[0]):
        dot = c[0] * q[k, 0] + c[1] * q[k, 1] + c[2] * q[k, 2] + c[3] * q[k, 3]
        cos = min(abs(dot), 1.0)
        ratio = (math.acos(cos) + 1e-300) / (math.sqrt(1.0 - cos * cos) + 1e-300)
        f = math.copysign(w[k] * ratio, dot)
        a0, a1, a2, a3 = a0 + f * q[k, 0], a1 + f * q[k, 1], a2 + f * q[k, 2], a3 + f * q[k, 3]
    norm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    return (a0 / norm, a1 / norm, a2 / norm, a3 / norm)


@jit
def solve_sym3(h00, h10, h11, h20, h21, h22, diag, x, y, z):
    """``(H + diag I)⁻¹ g`` by the adjugate, ``H`` by its lower triangle
    (:func:`~sklearn_tpgmr._manifold_soa.solve_sym3`)."""
    a, b, c = h00 + diag, h11 + diag, h22 + diag
    d, e, f = h10, h21, h20
    A, B, C = b * c - e * e, a * c - f * f, a * b - d * d
    D, E, F = f * e - d * c, d * f - a * e, d * e - b * f
    inv_det = 1.0 / (a * A + d * D + f * F)
    return (
        (A * x + D * y + F * z) * inv_det,
        (D * x + B * y + E * z) * inv_det,
        (F * x + E * y + C * z) * inv_det,
    )


@jit
def newton_step(mu, q, w):
    """One Newton step of the weighted Fréchet mean of ``q`` ``(K, 4)`` from ``mu``: the new
    estimate and the largest ``|step|`` entry (``_manifold_soa._newton_step``'s arithmetic)."""
    m0, m1, m2, m3 = mu
    g0 = g1 = g2 = diag = 0.0
    h00 = h10 = h11 = h20 = h21 = h22 = 0.0
    for k in range(q.shape[0]):
        # r = μ⁻¹ ⊗ q_k, as _manifold_soa.left_matrix(μ, inverse=True) has it
        q0, q1, q2, q3 = q[k, 0], q[k, 1], q[k, 2], q[k, 3]
        r0 = m3 * q0 + m2 * q1 - m1 * q2 - m0 * q3
        r1 = -m2 * q0 + m3 * q1 + m0 * q2 - m1 * q3
        r2 = m1 * q0 - m0 * q1 + m3 * q2 - m2 * q3
        rw = m0 * q0 + m1 * q1 + m2 * q2 + m3 * q3
        s2 = r0 * r0 + r1 * r1 + r2 * r2
        s = math.sqrt(s2)
        w_abs = abs(rw)
        half = math.atan2(s, w_abs)
        f = half / max(s, 1e-300) * 2.0
        f = math.copysign(f, rw) * w[k]
        g0, g1, g2 = g0 + f * r0, g1 + f * r1, g2 + f * r2
        a = max((half + 1e-300) * w_abs / (s + 1e-300), 0.1)
        c = (1.0 - a) * w[k] / (s2 + 1e-300)
        h00, h10, h11 = h00 + c * r0 * r0, h10 + c * r1 * r0, h11 + c * r1 * r1
        h20, h21, h22 = h20 + c * r2 * r0, h21 + c * r2 * r1, h22 + c * r2 * r2
        diag += w[k] * a
    u0, u1, u2 = solve_sym3(h00, h10, h11, h20, h21, h22, diag, g0, g1, g2)
    theta = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    half = 0.5 * theta
    factor = math.sin(half) / max(theta, 1e-300)
    new = quat_mul(mu, (u0 * factor, u1 * factor, u2 * factor, math.cos(half)))
    return new, max(abs(u0), abs(u1), abs(u2))


@jit
def components(log_weights, mq, cov, n, s, scratch):
    """What the steps take from the components of batch entry ``n`` at their step ``s``, into
    ``scratch``: per component ``log π - log(2π s_tt) / 2``, ``-1 / (2 s_tt)``, ``|g_ω| / 4``
    ``(K,)``, the great circles' second points ``ν`` ``(K, 4)`` and the gains ``g`` ``(K, d)``.
    Once for all steps when the components do not vary with time."""
    const, scale, quarter, nu, gain = scratch
    K, d = gain.shape
    e = d - 3
    for k in range(K):
        s_tt = cov[0, 0, k, n, s]
        const[k] = log_weights[k] - 0.5 * (_LOG_2PI + math.log(s_tt))
        scale[k] = -0.5 / s_tt
        for i in range(d):
            gain[k, i] = cov[1 + i, 0, k, n, s] / s_tt
        x, y, z = gain[k, e], gain[k, e + 1], gain[k, e + 2]
        norm = math.sqrt(x * x + y * y + z * z)
        quarter[k] = 0.25 * norm
        safe = max(norm, 1e-300)
        mu = (mq[0, k, n, s], mq[1, k, n, s], mq[2, k, n, s], mq[3, k, n, s])
        nu[k, 0], nu[k, 1], nu[k, 2], nu[k, 3] = quat_mul(mu, (x / safe, y / safe, z / safe, 0.0))


@jit
def conditional_covariances(cov, n, s, gain, within):
    """``within`` ``(K, d, d)``: the components' covariances given time, ``Σ_xx - g Σ_tx``."""
    K, d = gain.shape
    for k in range(K):
        for i in range(d):
            for j in range(d):
                within[k, i, j] = cov[1 + i, 1 + j, k, n, s] - gain[k, i] * cov[0, 1 + j, k, n, s]


@jit
def conditionals(me, mq, t, n, s, scratch, h, dt, points, out_e):
    """Step ``t`` of batch entry ``n`` (``s`` its components' step, ``scratch`` theirs from
    :func:`components`): the responsibilities ``h`` and offsets ``dt`` ``(K,)``, the
    conditional orientations ``points`` ``(K, 4)`` and the Euclidean output ``out_e``
    (``_manifold_gmr``'s ``_responsibilities``, ``_great_circles`` and ``_weighted_lines``)."""
    const, scale, quarter, nu, gain = scratch
    K, e = me.shape[1], me.shape[0] - 1
    top = -np.inf
    for k in range(K):
        dt[k] = t - me[0, k, n, s]
        h[k] = dt[k] * dt[k] * scale[k] + const[k]
        top = max(top, h[k])
    total = 0.0
    for k in range(K):
        h[k] = math.exp(h[k] - top)
        total += h[k]
    for k in range(K):
        h[k] /= total
        # cos and sin of |g| dt / 2 from τ = tan(|g| dt / 4), as the NumPy twin.
        tau = math.tan(quarter[k] * dt[k])
        c = 2.0 / (tau * tau + 1.0)
        sin, cos = tau * c, c - 1.0
        for i in range(4):
            points[k, i] = mq[i, k, n, s] * cos + nu[k, i] * sin
    for j in range(e):
        mean = slope = 0.0
        for k in range(K):
            mean += h[k] * me[1 + j, k, n, s]
            slope += h[k] * dt[k] * gain[k, j]
        out_e[j] = mean + slope


@jit
def gmr_cov(me, n, s, gain, within, h, dt, points, mean_e, mean_q, scratch, out):
    """The output covariance ``out`` ``(d, d)`` of one step: each component's conditional
    transported to the mean plus its deviation's outer product, weighted by ``h``, symmetrised
    (``gain`` and ``within`` from :func:`components` and :func:`conditional_covariances`;
    ``scratch``: a conditional ``(d, d)``, a deviation ``(d,)``, two ``(3, 3)``)."""
    rot, dev, R, RM = scratch
    K, e, d = me.shape[1], me.shape[0] - 1, gain.shape[1]
    q = (mean_q[0], mean_q[1], mean_q[2], mean_q[3])
    for i in range(d):
        for j in range(d):
            out[i, j] = 0.0
    for k in range(K):
        p = (points[k, 0], points[k, 1], points[k, 2], points[k, 3])
        u = log_map(p, q)  # the transport from the point to the mean is exp(-u / 2)
        rodrigues((-0.5 * u[0], -0.5 * u[1], -0.5 * u[2]), R)
        for i in range(d):
            for j in range(d):
                rot[i, j] = within[k, i, j]
        rotate_block(rot, R, e, RM)
        for j in range(e):
            dev[j] = me[1 + j, k, n, s] + gain[k, j] * dt[k] - mean_e[j]
        dev[e], dev[e + 1], dev[e + 2] = log_map(q, p)
        for i in range(d):
            for j in range(d):
                out[i, j] += h[k] * (rot[i, j] + dev[i] * dev[j])
    for i in range(d):
        for j in range(i):
            out[i, j] = out[j, i] = 0.5 * (out[i, j] + out[j, i])


@jit
def rotate_block(M, R, e, RM):
    """``M <- Γ M Γᵀ`` with ``Γ = diag(I_e, R)`` (``_manifold_gmr._rotate_block``), in place
    (``RM`` a ``(3, 3)`` buffer)."""
    for i in range(e):  # rows of the Euclidean block: M_eo Rᵀ, and its transpose
        c0, c1, c2 = M[i, e], M[i, e + 1], M[i, e + 2]
        for j in range(3):
            M[i, e + j] = c0 * R[j, 0] + c1 * R[j, 1] + c2 * R[j, 2]
    for j in range(e):
        c0, c1, c2 = M[e, j], M[e + 1, j], M[e + 2, j]
        for i in range(3):
            M[e + i, j] = R[i, 0] * c0 + R[i, 1] * c1 + R[i, 2] * c2
    for i in range(3):
        for j in range(3):
            RM[i, j] = R[i, 0] * M[e, e + j] + R[i, 1] * M[e + 1, e + j] + R[i, 2] * M[e + 2, e + j]
    for i in range(3):
        for j in range(3):
            M[e + i, e + j] = RM[i, 0] * R[j, 0] + RM[i, 1] * R[j, 1] + RM[i, 2] * R[j, 2]


@jit
def gmr(log_weights, me, mq, cov, times, tol, max_iter, out_e, out_q, out_cov):
    """:func:`~sklearn_tpgmr._manifold_gmr.gmr_soa` on ``(., K, N, S)`` arrays (``S`` 1 or
    ``T``) into ``out_e`` ``(N, T, e)``, ``out_q`` ``(N, T, 4)`` and, when it has entries,
    ``out_cov`` ``(N, T, D - 1, D - 1)``."""
    K, N, S = me.shape[1], me.shape[2], me.shape[3]
    T, d = times.shape[0], cov.shape[0] - 1
    with_cov = out_cov.shape[0] > 0
    h = np.empty((N, T, K))
    dt = np.empty((N, T, K))
    points = np.empty((N, T, K, 4))
    largest = np.empty(N * T)
    vectors = np.empty((3, K))
    scratch = (vectors[0], vectors[1], vectors[2], np.empty((K, 4)), np.empty((K, d)))
    for n in range(N):
        for t in range(T):
            s = 0 if S == 1 else t
            if s == t:  # new components: every step, or the first
                components(log_weights, mq, cov, n, s, scratch)
            q, w = points[n, t], h[n, t]
            conditionals(me, mq, times[t], n, s, scratch, w, dt[n, t], q, out_e[n, t])
            mu, size = newton_step(reweighted_mean(chordal_mean(q, w), q, w), q, w)
            out_q[n, t, 0], out_q[n, t, 1], out_q[n, t, 2], out_q[n, t, 3] = mu
            largest[n * T + t] = size
    # The cells one step did not finish iterate on together, as in the NumPy twin: until the
    # largest step is below tol, or contracts (ratio ρ <= 1/2) with ρ / (1 - ρ) of it below tol
    # (_manifold_soa.steps_converged).
    left = np.empty(N * T, dtype=np.int64)
    n_left, previous = 0, 0.0
    for cell in range(N * T):
        if largest[cell] > math.sqrt(tol):
            left[n_left] = cell
            n_left += 1
            previous = max(previous, largest[cell])
    if n_left and max_iter > 1:
        for _ in range(max_iter - 1):
            step = 0.0
            for cell in left[:n_left]:
                n, t = cell // T, cell % T
                mu = (out_q[n, t, 0], out_q[n, t, 1], out_q[n, t, 2], out_q[n, t, 3])
                mu, size = newton_step(mu, points[n, t], h[n, t])
                out_q[n, t, 0], out_q[n, t, 1], out_q[n, t, 2], out_q[n, t, 3] = mu
                step = max(step, size)
            rho = step / previous
            if not step > tol or (rho <= 0.5 and step * rho / (1.0 - rho) <= tol):
                break
            previous = step
    if not with_cov:
        return
    buffers = (np.empty((d, d)), np.empty(d), np.empty((3, 3)), np.empty((3, 3)))
    within = np.empty((K, d, d))
    for n in range(N):
        for t in range(T):
            s = 0 if S == 1 else t
            if s == t:
                components(log_weights, mq, cov, n, s, scratch)
                conditional_covariances(cov, n, s, scratch[4], within)
            gmr_cov(
                me,
                n,
                s,
                scratch[4],
                within,
                h[n, t],
                dt[n, t],
                points[n, t],
                out_e[n, t],
                out_q[n, t],
                buffers,
                out_cov[n, t],
            )
