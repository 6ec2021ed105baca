"""Adapters between robot recordings and the estimators' state trajectories.

- :mod:`~sklearn_tpgmr.adapters.sawyer`: :class:`SawyerTrajectoryAdapter`, the transformer;
- :mod:`~sklearn_tpgmr.adapters.recordings`: reading one recording from any source (CSV logs,
  ROS bags, arrays, dicts) and writing one back; the log readers behind it are private modules
  (``_csv``, ``_bags``, ``_hand``);
- :mod:`~sklearn_tpgmr.adapters.rotations`: continuous rotation vectors and quaternions.
"""

from .recordings import read_recording, write_recording
from .sawyer import SawyerTrajectoryAdapter

__all__ = ["SawyerTrajectoryAdapter", "read_recording", "write_recording"]
