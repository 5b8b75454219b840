"""Performance-regression suite: a registry of benchmark specs, its baselines and their refresh.

Kept apart from the unit tests (``tests/``): its two CI gates are ``tests/perf`` (run with
``python -m pytest tests/perf ...``, from a checkout); see ``bench/perf/README.md`` for the gates, the
command CI runs and how to refresh the baselines.
"""
