"""Reproduction for new frames: the kernel of the fitted model, chunks of queries, and the
few-query path; shared by :class:`~sklearn_tpgmr.TPGMR` and its subclasses.

``predict`` validates the user's arguments and calls :meth:`ReproductionMixin._reproduce`,
which moves the fitted components by the frames and fuses them with the kernel of ``fusion``
(``_fusion``, or the pose model's), one cache-sized chunk of queries at a time.
"""

import numpy as np

from . import _compiled, _few_queries
from ._base import reproduce_in_chunks
from ._fusion import FUSIONS, checked_inverse, frame_maps, homogeneous_row, inverse_frames
from ._pose_model import pose_kernel
from ._validation import MAX_ABS_VALUE, MAX_FRAME_CONDITION, check_frames

__all__ = ["ReproductionMixin"]

# Doubles that the temporary arrays of one chunk of queries touch (1 MB: cache-sized, where the
# element-wise passes of the reproduction run fastest); see ReproductionMixin._chunk_size.
_CHUNK_DOUBLES = 2**17
# Up to this many queries, the few-query paths: where the compiled kernels run, one kernel call
# (_few_queries.reproduce_compiled: both fusion orders, static or per-step frames and weights);
# else, with static frames and weights, fusion="product"'s NumPy few-query path
# (_few_queries.reproduce). Their cost grows faster with the queries but starts lower (the
# general NumPy path catches up between 4 and 8 queries on the reaching data).
_FEW_QUERIES = 4


class ReproductionMixin:
    """The reproduction machinery of a fitted TP-GMR (needs ``fusion``, ``orientation``,
    ``batch_size``, ``n_jobs`` and the fitted mixture's attributes)."""

    def _kernel(self):
        """The reproduction kernel of ``fusion`` (the pose model's when ``orientation`` is set)."""
        return FUSIONS[self.fusion] if self.orientation is None else pose_kernel(self.fusion, self)

    def _step_weights(self, times):
        """Per-step frame precision scales ``(n_steps or 1, n_frames)``; None = plain product."""
        return None

    def _reproduction_state(self, times):
        """The kernel's fit-time state, for other time stamps when ``times`` is not ``times_``."""
        if times is self.times_:
            return self._reproduction_
        return self._kernel().at_times(
            self._reproduction_,
            self.weights_,
            self.means_,
            self.covariances_,
            self.reg_covar_,
            times,
        )

    def _chunk_size(self, frames, times, weights):
        """Queries per chunk: ``batch_size``, or what keeps the temporaries near the cache."""
        if self.batch_size != "auto":
            return self.batch_size
        K, P, D = self.means_.shape
        moving = frames.ndim == 5
        per_step = moving or (weights is not None and weights.shape[0] > 1)
        per_query = self._kernel().doubles_per_query(K, P, D, times.shape[0], per_step, moving)
        return max(1, _CHUNK_DOUBLES // per_query)

    def _reproduce(self, frames, times, weights, return_cov, inverse=None):
        """Means ``(Q, T, d)`` (and covariances) for validated frames, chunk by chunk."""
        kernel = self._kernel()
        state = self._reproduction_state(times)
        Q = frames.shape[0]
        if Q <= _FEW_QUERIES and self.orientation is None:
            kernels = _compiled.load("few_queries")
            if kernels is not None:
                B = inverse_frames(frames)[0] if inverse is None else inverse[0]
                b = frames[..., :-1, -1]
                args = (kernels, self.fusion, state, B, b, weights, return_cov)
                out = _few_queries.reproduce_compiled(*args)
                if out is not None:
                    return out
        if self._few_queries(frames, weights):
            B, c = inverse_frames(frames) if inverse is None else inverse
            out = _few_queries.reproduce(state, B, c, weights, return_cov)
            if out is not None:
                return out
        # What the kernel takes of the frames (inverses; a pose kernel's rotations too), for
        # every query at once: per chunk, only slices.
        terms = kernel.frame_terms(*frame_maps(frames, inverse))
        step = Q if Q == 1 else self._chunk_size(frames, times, weights)
        if Q <= step:
            return kernel.fuse(state, kernel.move(state, *terms), weights, return_cov)

        def run(start):
            part = slice(start, start + step)
            moved = kernel.move(state, *(x[part] for x in terms))
            return kernel.fuse(state, moved, weights, return_cov)

        d = self.n_features_in_
        cov_dim = d if self.orientation is None else d - 1  # a pose model's tangent space
        return reproduce_in_chunks(
            run, Q, step, self.n_jobs, (times.shape[0], d), return_cov, cov_dim
        )

    def _few_queries(self, frames, weights):
        """Whether the few-query path reproduces these validated frames and weights."""
        return (
            frames.shape[0] <= _FEW_QUERIES
            and frames.ndim == 4
            and (weights is None or weights.shape[0] == 1)
            and self.fusion == "product"
            and self.orientation is None
        )

    def _check_query_frames(self, frames, n_steps):
        """``check_frames`` for predict, with a fast path for valid float arrays.

        Returns the frames and, when the fast path computed them, their inverses. Frames the
        fast path does not accept go through :func:`check_frames`, which gives the verdict (and
        the error message).
        """
        d, P = self.n_features_in_, self.n_frames_in_
        if (
            type(frames) is np.ndarray
            and frames.dtype == np.float64
            and frames.shape[-3:] == (P, d + 1, d + 1)
            and (frames.ndim == 4 or (frames.ndim == 5 and frames.shape[1] in (1, n_steps)))
            and frames.size > 0
        ):
            kernels = _compiled.load("frame_check") if d == 2 else None
            if kernels is not None:
                # The same checks and inverses in one pass (_compiled.frame_check).
                B = np.empty(frames.shape[:-2] + (2, 2))
                c = np.empty(frames.shape[:-2] + (2,))
                flat = np.ascontiguousarray(frames).reshape(-1, 3, 3)
                limit = 1e-1 * MAX_FRAME_CONDITION
                if kernels.planar_checked_inverse(
                    flat, MAX_ABS_VALUE, limit, B.reshape(-1, 2, 2), c.reshape(-1, 2)
                ):
                    return frames, (B, c)
            elif (
                # Finite and within the magnitudes check_frames allows (NaN fails the
                # comparison), with exact homogeneous last rows.
                np.abs(frames).max() <= MAX_ABS_VALUE
                and not (frames[..., d, :] != homogeneous_row(d)).any()
            ):
                inverse = checked_inverse(frames, 1e-1 * MAX_FRAME_CONDITION)
                if inverse is not None:
                    return frames, inverse
        frames = check_frames(frames, n_steps=n_steps, n_features=d, n_frames=P)
        return frames, None
