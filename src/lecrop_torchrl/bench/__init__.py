"""Benchmark sections (``recipes/bench.py section=<name>``): ``run(options) -> dict`` and ``table(dict) -> str``."""
