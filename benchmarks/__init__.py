"""Benchmarks of sklearn_tpgmr: ``python -m benchmarks [--quick]``.

``reference.py`` holds a plain per-step implementation used for the ratios and by
``tests/test_fast_path.py``; ``__main__.py`` runs the cases and prints / writes the table.
"""
