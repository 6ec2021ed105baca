"""Controller-ready trajectories: linear quadratic tracking of a reproduction.

A reproduction (``predict(frames, return_cov=True)``) is a sequence of Gaussians
:math:`\\mathcal N(\\mu_t, \\Sigma_t)`: it does not start where the robot is, has no velocities,
and says through :math:`\\Sigma_t` where precision matters. :class:`LQTracker` turns it into a
plan a robot executes, following the minimal intervention principle of PbDlib: each dimension is
a chain of ``order`` integrators (``order=2``: state position and velocity, command
acceleration) and the plan minimises

.. math::

    \\sum_{t=1}^{T-1} (p_t - \\mu_t)^\\top \\Sigma_t^{-1} (p_t - \\mu_t)
    + \\sum_{t=0}^{T-2} u_t^\\top R\\, u_t,

from the robot's current state :math:`x_0`, so that it tracks tightly where the demonstrations
agree and loosely where they vary. Via-points add terms :math:`(p_t - v)^\\top \\Lambda_v
(p_t - v)`; they are folded into the step's Gaussian as a product (precisions add).

Two solution routes give the same plan: the backward Riccati recursion (the default; linear in
the number of steps, and the source of the feedback gains) and the batch least-squares form
(one linear system over all commands; cubic in the number of steps). The recursion is sequential
in time by nature, so it loops over the steps; each step is batched over queries and dimensions.
"""

from ._dynamics import integrator_dynamics
from ._tracker import LQTracker, TrackingPlan

__all__ = ["LQTracker", "TrackingPlan", "integrator_dynamics"]
