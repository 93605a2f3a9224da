"""Speed benchmarks: each section measures figures side by side in one run (``recipes/bench.py section=<name>``).

A section is a module here with ``measure(options) -> dict`` and ``table(figures) -> str``.
"""

SECTIONS = ("env", "agent", "backbone", "eval", "deploy", "train")
