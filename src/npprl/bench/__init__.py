"""Benchmarks: scripts that print a table (``python -m npprl.bench.plant``)."""
