"""The floors pyproject.toml declares are the versions .ci/run installs and tests at."""

import re
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parents[1]


def _pins():
    lines = (ROOT / ".ci" / "lowest-constraints.txt").read_text(encoding="utf-8").splitlines()
    pairs = (line.split("#")[0].strip().split("==") for line in lines)
    return {name.strip(): pin.strip() for name, pin in (p for p in pairs if len(p) == 2)}


def test_every_dependency_floor_is_pinned_for_the_lowest_versions_run():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    floors = {}
    for requirement in project["dependencies"]:
        match = re.fullmatch(r"([A-Za-z0-9_.-]+)\s*>=\s*([0-9.]+)", requirement)
        assert match, f"{requirement!r}: a dependency is declared as 'name>=floor'"
        floors[match[1]] = match[2]
    # a floor "1.24" is the release 1.24.0
    padded = {name: ".".join((floor.split(".") + ["0", "0"])[:3]) for name, floor in floors.items()}
    assert _pins() == padded
