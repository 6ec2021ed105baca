"""Shared numpydoc entries: written once in _docstrings.py, the same in every estimator."""

import textwrap

import pytest
from numpydoc.docscrape import ClassDoc

from sklearn_tpgmr import MPGMM, TPGMM, TPGMR, AlphaTPGMR
from sklearn_tpgmr._docstrings import PARAMETERS, fill_doc

ESTIMATORS = [TPGMM, TPGMR, AlphaTPGMR, MPGMM]


def _entries(cls):
    return {p.name: (p.type, "\n".join(p.desc)) for p in ClassDoc(cls)["Parameters"]}


@pytest.mark.parametrize("name", sorted(PARAMETERS))
def test_each_shared_entry_is_shared_and_identical(name):
    shared = ClassDoc(
        fill_doc(
            type(
                "Doc",
                (),
                {
                    "__doc__": f"""Shared.

    Parameters
    ----------
    {{{name}}}
    """
                },
            )
        )
    )["Parameters"][0]
    # MPGMM keeps its own tol and max_iter: its EM runs twice (the initial GMM, then the PGMM).
    users = [cls for cls in ESTIMATORS if name in _entries(cls) and cls.__doc__ is not None]
    same = [cls for cls in users if _entries(cls)[name] == (shared.type, "\n".join(shared.desc))]
    assert len(same) >= 2, [c.__name__ for c in same]
    assert set(users) - set(same) <= ({MPGMM} if name in ("tol", "max_iter") else set())


def test_an_unknown_field_names_itself():
    class Documented:
        __doc__ = textwrap.dedent("""Summary.

        Parameters
        ----------
        {no_such_entry}
        """)

    with pytest.raises(KeyError, match="no_such_entry"):
        fill_doc(Documented)


def test_other_braces_are_left_alone():
    class Documented:
        """Summary: ``{"a", "b"}`` and :math:`x_{n,j}`.

        Parameters
        ----------
        {n_jobs}
        mode : {"a", "b"}
            A set of options.
        """

    doc = fill_doc(Documented).__doc__
    assert '``{"a", "b"}``' in doc and "x_{n,j}" in doc and 'mode : {"a", "b"}' in doc
    assert "n_jobs : int, default=None" in doc
