"""Data sets: PbDlib's reaching data, and generators the package ships."""

from ._pbdlib import load_pbdlib
from ._reaching import make_reaching

__all__ = ["load_pbdlib", "make_reaching"]
