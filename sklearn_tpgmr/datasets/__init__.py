"""Data sets: PbDlib's reaching data, and generators the package ships."""

from ._horticulture import load_horticulture, make_horticulture
from ._pbdlib import load_pbdlib
from ._pick import make_pick
from ._reaching import make_reaching

__all__ = ["load_horticulture", "load_pbdlib", "make_horticulture", "make_pick", "make_reaching"]
