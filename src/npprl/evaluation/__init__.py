"""Evaluation: suites, controllers, metrics (``npprl evaluate``)."""
