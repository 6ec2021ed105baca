"""Data sets: PbDlib's reaching data, and generators the package ships."""

from ._pbdlib import load_pbdlib

__all__ = ["load_pbdlib"]
