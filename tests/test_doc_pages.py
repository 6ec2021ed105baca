"""Every page's Python code runs on its own: its ``.. code-block:: python`` blocks, in order.

Each page is one program: its blocks run one after the other in a fresh namespace, so a page
that uses ``data`` must make it itself (no page relies on another's variables). Figures go to
the non-interactive Agg backend; files are written in a temporary working directory.
"""

import re
import textwrap
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAGES = sorted(
    p for p in [*DOCS.glob("*.rst"), *DOCS.glob("user_guide/*.rst")] if p.name != "api.rst"
)
BLOCK = re.compile(
    r"^( *)\.\. code-block:: python *\n((?:\1 +:[^\n]*\n)*)\n((?:\1 +[^\n]*\n|\n)+)", re.M
)
#: Pages whose code needs what a test run cannot give, with the reason.
SKIP = {
    "scaling.rst": "starts a Dask cluster and a remote scheduler (tests/test_dask.py covers it)",
}
#: Single blocks left out, (page, 1-based block number): reason.
SKIP_BLOCKS = {}


def code_blocks(page):
    """The Python blocks of a page, dedented, in order."""
    text = page.read_text(encoding="utf-8")
    return [textwrap.dedent(m.group(3)) for m in BLOCK.finditer(text)]


def _pages_with_code():
    for page in PAGES:
        if not code_blocks(page):
            continue
        name = str(page.relative_to(DOCS))
        reason = SKIP.get(page.name)
        yield pytest.param(page, id=name, marks=[pytest.mark.skip(reason=reason)] if reason else [])


def test_the_blocks_are_found():
    counts = {page.name: len(code_blocks(page)) for page in PAGES}
    assert counts["getting_started.rst"] >= 5 and counts["tuning.rst"] >= 3
    assert sum(counts.values()) >= 25


@pytest.mark.parametrize("page", list(_pages_with_code()))
def test_page_code_runs_on_its_own(page, tmp_path, monkeypatch):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(plt, "show", lambda *a, **k: None)
    namespace = {"__name__": "__main__"}
    for k, block in enumerate(code_blocks(page)):
        if (page.name, k + 1) in SKIP_BLOCKS:
            continue
        try:
            exec(compile(block, f"{page.name} block {k + 1}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"{page.name}, block {k + 1}:\n{block}") from exc
    plt.close("all")
