"""One validation layer for demonstrations, frames, time stamps and frame weights.

Every public entry point calls these before doing any work, so that a bad input fails with a
message naming the argument, what was expected and what was found.
"""

import math
import numbers
import warnings

import numpy as np
from scipy.sparse import issparse
from sklearn.utils._param_validation import Interval

# Above this condition number an orientation block cannot be inverted reliably in float64.
MAX_FRAME_CONDITION = 1e12

# Above this magnitude the squares that covariances and precisions hold leave float64's range
# (about 1e308) once summed over many points: no physical unit gets near it.
MAX_ABS_VALUE = 1e100

_RAGGED_HINT = (
    " Demonstrations must share one number of steps: resample them first with "
    "sklearn_tpgmr.preprocessing.resample_demos(demos, n_steps) or "
    "sklearn_tpgmr.adapters.SawyerTrajectoryAdapter."
)


def _as_float_array(value, name):
    if value is None:
        raise ValueError(f"{name} is required; found None.")
    if issparse(value):
        raise TypeError(
            f"{name} must be a dense array; found a sparse {type(value).__name__}. Sparse input is "
            "not supported."
        )
    if isinstance(value, (list, tuple)) and len(value) > 0:
        shapes = {np.shape(v) for v in value}
        if len(shapes) > 1:
            lengths = sorted({s[0] if len(s) else 0 for s in shapes})
            raise ValueError(
                f"{name} is ragged: its items have shapes {sorted(shapes)[:4]} "
                f"(lengths {lengths[:6]}).{_RAGGED_HINT if name == 'X' else ''}"
            )
    _refuse_masked(value, name)
    try:
        array = np.asarray(value)
        _refuse_text(array, name)
        is_complex = np.iscomplexobj(array)
        if not is_complex:
            array = array.astype(float, copy=False)
    except _TextError:
        raise
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"{name} must be an array of numbers; found {type(value).__name__} ({exc})."
        ) from None
    if is_complex:
        # Casting to float would silently drop the imaginary part.
        raise ValueError(
            f"Complex data not supported: {name} must hold real numbers; found dtype {array.dtype}."
        )
    return array


def _refuse_masked(value, name):
    """Refuse masked values: ``np.asarray`` would silently drop the mask."""
    if np.ma.isMaskedArray(value) and np.ma.getmaskarray(value).any():
        raise TypeError(
            f"{name} is a masked array with {int(np.ma.getmaskarray(value).sum())} masked values; "
            "the mask would be dropped. Remove or fill the masked values first (e.g. "
            f"{name}.filled(...)), or resample the demonstrations without them."
        )


class _TextError(TypeError):
    """Strings posing as numbers (kept apart from the conversion errors it is raised among)."""


def _refuse_text(array, name):
    """Refuse strings posing as numbers, as scikit-learn does: "1_0" would become 10.0."""
    if array.dtype.kind not in "USO":
        return
    if array.dtype.kind == "O":
        text = next((v for v in array.flat if isinstance(v, (str, bytes))), None)
        if text is None:
            return
    else:
        text = str(array.flat[0]) if array.size else ""
    raise _TextError(
        f"{name} must be an array of numbers; found strings (dtype {array.dtype}, e.g. "
        f"{text!r}). Convert them to numbers explicitly first."
    )


def _check_finite(array, name):
    # Two reductions answer the usual case (NaN propagates through both, inf exceeds the bound);
    # the checks below find what is wrong, in their order.
    if (
        array.size
        and -MAX_ABS_VALUE <= np.minimum.reduce(array, axis=None)
        and (np.maximum.reduce(array, axis=None) <= MAX_ABS_VALUE)
    ):
        return
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise ValueError(
            f"{name} must be finite; found NaN or inf ({np.count_nonzero(~np.isfinite(array))} "
            f"values, the first at index {tuple(int(i) for i in bad)})."
        )
    if array.size and (array.max() > MAX_ABS_VALUE or array.min() < -MAX_ABS_VALUE):
        bad = tuple(int(i) for i in np.argwhere(np.abs(array) > MAX_ABS_VALUE)[0])
        raise ValueError(
            f"{name} holds values too large for float64 arithmetic: {name}[{bad}] = "
            f"{array[bad]:.3g}, beyond +-{MAX_ABS_VALUE:.0e} (covariances hold their squares). "
            "Rescale the data, e.g. change its units."
        )


def check_demos(X, *, name="X", n_features=None, min_demos=1):
    """Validate demonstrations of shape ``(n_demos, n_steps, n_features)``."""
    X = _as_float_array(X, name)
    if X.ndim != 3:
        hint = (
            " A single demonstration of shape (n_steps, n_features) needs a leading axis: X[None]."
            if X.ndim == 2
            else ""
        )
        raise ValueError(
            f"{name} must be a 3-D array of shape (n_demos, n_steps, n_features); found "
            f"{X.ndim}-D array of shape {X.shape}.{hint}"
        )
    if 0 in X.shape:
        raise ValueError(f"{name} must not be empty; found shape {X.shape}.")
    if X.shape[0] < min_demos:
        raise ValueError(f"{name} needs at least {min_demos} demonstrations; found {X.shape[0]}.")
    if n_features is not None and X.shape[2] != n_features:
        raise ValueError(
            f"{name} has {X.shape[2]} features per step, but the model was fitted with "
            f"{n_features}."
        )
    _check_finite(X, name)
    return X


# scikit-learn's string scorers call predict(X_test) with the demonstrations; say so.
_DEMOS_AS_FRAMES_HINT = (
    " An array of shape (n, n_steps, {d}) is shaped like demonstrations, not frames: "
    "scikit-learn's string scorers ('neg_mean_squared_error', 'r2', ...) call predict(X_test) "
    "with the demonstrations, which these models cannot score. Pass one of the package's "
    "trajectory scorers instead, e.g. scoring=neg_trajectory_rmse_scorer (also "
    "neg_mean_euclidean_error_scorer, neg_end_point_error_scorer; from "
    "sklearn_tpgmr.model_selection), which call predict(frames) and compare with X."
)


def _frames_shape_hint(F, n_features):
    """Why a 3-D array was passed where frames go: demonstrations, or one situation's frames."""
    if F.ndim != 3:
        return ""
    if n_features is not None and F.shape[-1] == n_features:
        return _DEMOS_AS_FRAMES_HINT.format(d=n_features)
    if F.shape[-1] == F.shape[-2]:
        return " The frames of a single situation need a leading axis: frames[None]."
    return ""


def check_frames(
    frames, *, name="frames", n_demos=None, n_steps=None, n_features=None, n_frames=None
):
    """Validate homogeneous frames ``(n, P, d+1, d+1)`` or ``(n, n_steps, P, d+1, d+1)``."""
    F = _as_float_array(frames, name)
    if F.ndim not in (4, 5):
        raise ValueError(
            f"{name} must have shape (n, n_frames, d+1, d+1) or (n, n_steps, n_frames, d+1, d+1) "
            f"(homogeneous transforms); found {F.ndim}-D array of shape {F.shape}."
            + _frames_shape_hint(F, n_features)
        )
    if F.shape[-1] != F.shape[-2] or F.shape[-1] < 2:
        raise ValueError(
            f"{name} must end in square (d+1, d+1) homogeneous matrices; found trailing shape "
            f"{F.shape[-2:]}."
        )
    if 0 in F.shape:
        raise ValueError(f"{name} must not be empty; found shape {F.shape}.")
    d = F.shape[-1] - 1
    if n_features is not None and d != n_features:
        raise ValueError(
            f"{name} are ({d + 1}, {d + 1}) matrices, but the data has {n_features} features: "
            f"expected ({n_features + 1}, {n_features + 1}) homogeneous transforms."
        )
    if n_demos is not None and F.shape[0] != n_demos:
        raise ValueError(
            f"{name} has {F.shape[0]} entries along axis 0, but X has {n_demos} demonstrations."
        )
    if n_frames is not None and F.shape[-3] != n_frames:
        raise ValueError(
            f"{name} has {F.shape[-3]} frames per situation, but the model has {n_frames}."
        )
    if F.ndim == 5 and n_steps is not None and F.shape[1] not in (1, n_steps):
        raise ValueError(
            f"time-varying {name} have {F.shape[1]} steps, expected {n_steps} (one per time stamp)."
        )
    _check_finite(F, name)
    last_row = np.zeros(d + 1)
    last_row[d] = 1.0
    # np.allclose(..., rtol=0, atol=1e-12) on finite values, without its machinery.
    if (np.abs(F[..., d, :] - last_row) > 1e-12).any():
        found = F[..., d, :].reshape(-1, d + 1)
        first = found[~np.all(np.isclose(found, last_row, rtol=0.0, atol=1e-12), axis=1)][0]
        raise ValueError(
            f"{name} must be homogeneous transforms whose last row is {last_row.tolist()}; found "
            f"a last row {first.tolist()}."
        )
    _check_condition(F[..., :d, :d].reshape(-1, d, d), name)
    return F


def _check_condition(A, name):
    """Every orientation block ``A`` ``(n, d, d)`` invertible, its condition number below the
    limit; the singular values only when the cheap bound of :func:`_well_conditioned` does not
    clear."""
    if _well_conditioned(A):
        return
    cond = np.linalg.cond(A)
    worst = float(np.max(np.where(np.isfinite(cond), cond, np.inf)))
    if not worst < MAX_FRAME_CONDITION:
        kind = "a singular" if not np.isfinite(worst) else "an ill-conditioned"
        raise ValueError(
            f"{name} has {kind} orientation block A (condition number {worst:.3g}, limit "
            f"{MAX_FRAME_CONDITION:.0e}); every frame must be an invertible affine transform."
        )


def _well_conditioned(A):
    """Whether ``||A||_F ||A^{-1}||_F`` (a bound on the 2-norm condition number) stays 100
    times below the limit for every matrix ``(n, d, d)``: then no singular values are needed.

    2 x 2 matrices in closed form (``||A^{-1}||_F = ||A||_F / |det A|``); False (the exact
    check decides) for larger ones, and whenever the bound does not clear.
    """
    if A.shape[-1] != 2:
        return False
    norm2 = np.einsum("nij,nij->n", A, A)
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    return bool((norm2 < 1e-2 * MAX_FRAME_CONDITION * np.abs(det)).all())


def check_times(times, n_steps, *, name="times", steps_of="X"):
    """Validate strictly increasing, finite time stamps, one per step of ``steps_of``."""
    t = _as_float_array(times, name)
    if t.ndim != 1:
        raise ValueError(f"{name} must be 1-D; found shape {t.shape}.")
    if t.shape[0] == 0:
        raise ValueError(f"{name} must hold at least one time stamp; found an empty array.")
    if t.shape[0] != n_steps:
        raise ValueError(f"{name} has {t.shape[0]} stamps, but {steps_of} has {n_steps} steps.")
    _check_finite(t, name)
    if n_steps > 1 and not np.all(np.diff(t) > 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(
            f"{name} must be strictly increasing; found {name}[{i}] = {t[i]:g} followed by "
            f"{t[i + 1]:g}."
        )
    return t


def check_frame_weights(weights, n_frames, n_steps, *, name="frame_weights"):
    """Validate user frame weights; return them as ``(n_steps or 1, n_frames)``, summing to P.

    Only the ratios between frames count: each step's weights are scaled to sum to the number of
    frames P (as αTP-GMR's ``P · α``), so that ``[0.5, 0.5]`` and ``[1, 1]`` are the same plain
    product in both fusion orders. A weight below float64's smallest normal number after the
    scaling (a relative weight under 1e-308) is set to zero: it could not change the product,
    but its subnormal precision would.
    """
    w = _as_float_array(weights, name)
    if w.ndim == 1:
        if w.shape[0] != n_frames:
            raise ValueError(f"{name} must have shape ({n_frames},); found {w.shape}.")
        w = w[None, :]
    elif w.ndim == 2:
        if w.shape != (n_frames, n_steps):
            raise ValueError(
                f"{name} must have shape ({n_frames},) or ({n_frames}, {n_steps}); found {w.shape}."
            )
        w = w.T
    else:
        raise ValueError(
            f"{name} must have shape ({n_frames},) or ({n_frames}, {n_steps}); found {w.shape}."
        )
    _check_finite(w, name)
    if np.any(w < 0):
        raise ValueError(f"{name} must be non-negative; found minimum {w.min():g}.")
    if np.any(w.sum(axis=1) == 0):
        step = int(np.argmax(w.sum(axis=1) == 0))
        raise ValueError(f"{name} are all zero at step {step}; at least one frame must count.")
    w = w / w.max(axis=1, keepdims=True)  # in [0, 1] first: the sum cannot overflow
    w = w * (n_frames / w.sum(axis=1, keepdims=True))
    return np.where(w < np.finfo(float).tiny, 0.0, w)


def check_n_components(n_components, n_points):
    """A mixture cannot have more components than points."""
    if n_components > n_points:
        raise ValueError(
            f"n_components={n_components} is larger than the number of points ({n_points}); use "
            "fewer components or more demonstrations."
        )
    return n_components


class Integers(Interval):
    """``Interval(numbers.Integral, ...)`` without ``bool``: ``n_components=True`` is no int."""

    def __init__(self, left, right=None, *, closed="left"):
        super().__init__(numbers.Integral, left, right, closed=closed)

    def is_satisfied_by(self, val):
        return not isinstance(val, (bool, np.bool_)) and super().is_satisfied_by(val)


# joblib's n_jobs: None, a positive count, or -1, -2, ... (all cores, all but one, ...); 0 is
# meaningless and joblib itself refuses it only once a parallel call is made.
N_JOBS = [Integers(1, None), Integers(None, -1, closed="right"), None]


def check_relevance_covariances(covariances):
    """The per-step, per-frame relevance covariances ``(P, T, d, d)`` must be positive definite.

    They are singular where the demonstrations do not vary at all in a frame at a step and
    ``relevance_reg`` is 0: the log relevance would be -inf and every frame weight NaN.
    """
    smallest = np.linalg.eigvalsh(covariances)[..., 0]
    if np.all(smallest > 0):
        return
    frame, step = (int(i) for i in np.argwhere(~(smallest > 0))[0])
    raise ValueError(
        f"the relevance covariance of frame {frame} at step {step} is singular (smallest "
        f"eigenvalue {smallest[frame, step]:.3g}): the demonstrations do not vary there in that "
        "frame. Set relevance_reg > 0."
    )


def check_gamma_range(gamma, log_relevance, name="gamma"):
    """γ times the log relevance must stay finite, or the frame weights α become NaN."""
    top = float(np.max(np.abs(log_relevance)))
    values = np.atleast_1d(np.asarray(gamma, dtype=float))
    with np.errstate(over="ignore"):
        products = values * top
    if not np.all(np.isfinite(products)):
        raise ValueError(
            f"{name}={gamma!r} overflows float64: γ multiplies log relevances of magnitude up "
            f"to {top:.3g}, so |γ| must be below {np.finfo(float).max / top:.3g}."
        )


def check_positive_int(value, name, *, minimum=1):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}; found {value!r}.")
    return int(value)


_UNIT_FACTORS = (1e-3, 1e-2, 1e-1, 10.0, 100.0, 1000.0)


def _nearest_distance(origins, points):
    """Median over the origins ``(n, k)`` of the distance to the nearest of ``points`` held
    coordinates first, ``(k, m)``."""
    # Coordinates first, so that the broadcast subtraction runs along the points.
    diff = origins.T[:, :, None] - points[:, None, :]
    # The root of the smallest squared distance is the smallest distance (the square root is
    # monotone and correctly rounded): one root per origin instead of one per pair.
    nearest = np.sort(np.sqrt(np.minimum.reduce(np.add.reduce(diff * diff, axis=0), axis=1)))
    half = len(nearest) // 2
    # np.median's value (the middle one, or the mean of the two), without its machinery.
    return float(nearest[half] if len(nearest) % 2 else (nearest[half - 1] + nearest[half]) / 2)


def warn_frame_units(X, frames):
    """Warn when the frame origins look like another unit than the demonstrations.

    Task frames sit on the objects the demonstrations move to or from, so their origins lie
    near some demonstrated points. When they lie far from all of them but a power of ten
    (10 ... 1000 either way) would put them among them — metres against centimetres, say —
    frames and demonstrations are in different units and the model learns nonsense without
    an error. Only the coordinates some frame offsets are compared.
    """
    b = frames[..., :-1, -1]
    active = (b != 0).any(axis=tuple(range(b.ndim - 1)))
    n_active = int(np.count_nonzero(active))
    if not n_active:
        return
    if n_active == active.size:  # every coordinate: no selection
        origins, points = b.reshape(-1, n_active), X.reshape(-1, n_active)
    else:
        origins, points = b[..., active].reshape(-1, n_active), X[..., active].reshape(-1, n_active)
    if len(origins) > 500 or len(points) > 2000:
        # A fixed subsample: the check is deterministic. (Below both sizes every row is used,
        # and nothing below depends on their order.)
        rng = np.random.default_rng(0)
        origins = origins[rng.permutation(len(origins))[:500]]
        points = points[rng.permutation(len(points))[:2000]]
    # Coordinates first: the reductions and subtractions below run along the points.
    points = np.ascontiguousarray(points.T)
    span = np.maximum.reduce(points, axis=1) - np.minimum.reduce(points, axis=1)
    extent = math.sqrt(float(span @ span))  # np.linalg.norm's arithmetic
    # Each nearest distance can only grow when points are left out, and so can their median:
    # if a sixty-fourth of the points already puts it within half the extent, all of them do
    # (the usual case, at a fraction of the cost).
    few = points[:, :: max(1, points.shape[1] // 64)]
    if few.shape[1] < points.shape[1] and _nearest_distance(origins, few) <= 0.5 * extent:
        return
    as_given = _nearest_distance(origins, points)
    if as_given <= 0.5 * extent:
        return
    scaled = {s: _nearest_distance(s * origins, points) for s in _UNIT_FACTORS}
    factor = min(scaled, key=scaled.get)
    if scaled[factor] < 0.1 * as_given:
        ratio = f"{1 / factor:g} times larger" if factor < 1 else f"{factor:g} times smaller"
        warnings.warn(
            f"the frame origins look {ratio} than the demonstrations' positions (median "
            f"distance from an origin to the nearest demonstrated point: {as_given:.3g}; "
            f"{scaled[factor]:.3g} with the origins times {factor:g}): are frames and "
            "demonstrations in the same unit? (With the Sawyer adapter, build frames with "
            "frames_for or frames_from_pose, which apply its position_scale.)",
            UserWarning,
            stacklevel=4,
        )
