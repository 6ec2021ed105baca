"""sklearn_tpgmr: task-parameterised movement learning for scikit-learn.

TP-GMR, the paper's relevance-weighted αTP-GMR (Sena, Michael and Howard, IROS 2019) and the
mPGMM baseline, as scikit-learn estimators that take task frames through ``fit(X, frames)`` and
``predict(frames)``.
"""

from .adapters import SawyerTrajectoryAdapter
from .compose import TransformedTrajectoryRegressor
from .mixture import TPGMM
from .pgmm import MPGMM
from .regression import TPGMR, AlphaTPGMR

__version__ = "0.1.0"

__all__ = [
    "AlphaTPGMR",
    "MPGMM",
    "SawyerTrajectoryAdapter",
    "TPGMM",
    "TPGMR",
    "TransformedTrajectoryRegressor",
    "__version__",
]
