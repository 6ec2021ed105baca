"""The paper's experiments as functions returning tables (plain dicts of arrays and floats).

Reaching task (Sena, Michael and Howard, IROS 2019, section V):

- :func:`leave_one_out` — Table I; :func:`extrapolation_grid` — Table II and Fig. 5;
  :func:`generalisation_tests` — Fig. 6; :func:`alpha_vs_gamma` — Fig. 4.
- :func:`reaching_estimators` builds the three methods for one of :data:`SETTINGS`;
  :func:`orient_like_paper` reverses PbDlib's Data02 into the paper's direction of time.
- :func:`reproduce_reaching` runs everything (the ``python -m sklearn_tpgmr reproduce``
  command); :func:`table_i_text`, :func:`table_ii_text` and :func:`generalisation_text` render
  the tables beside the paper's figures (:data:`PAPER_TABLE_I`, :data:`PAPER_TABLE_II`).
"""

from ._paper import DIFFERENCES
from ._paper import TABLE_I as PAPER_TABLE_I
from ._paper import TABLE_II as PAPER_TABLE_II
from ._run import reproduce_reaching, results_to_json
from ._tables import format_table, generalisation_text, table_i_text, table_ii_text
from .reaching import (
    GENERALISATION_TESTS,
    SETTINGS,
    alpha_vs_gamma,
    extrapolation_grid,
    generalisation_tests,
    leave_one_out,
    orient_like_paper,
    pocket_directions,
    reaching_estimators,
)

__all__ = [
    "DIFFERENCES",
    "GENERALISATION_TESTS",
    "PAPER_TABLE_I",
    "PAPER_TABLE_II",
    "SETTINGS",
    "alpha_vs_gamma",
    "extrapolation_grid",
    "format_table",
    "generalisation_tests",
    "generalisation_text",
    "leave_one_out",
    "orient_like_paper",
    "pocket_directions",
    "reaching_estimators",
    "reproduce_reaching",
    "results_to_json",
    "table_i_text",
    "table_ii_text",
]
