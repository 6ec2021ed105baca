"""Adapters between robot recordings and the estimators' state trajectories."""

from .sawyer import SawyerTrajectoryAdapter, critical_points, read_recording, write_recording

__all__ = ["SawyerTrajectoryAdapter", "critical_points", "read_recording", "write_recording"]
