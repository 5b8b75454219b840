"""Performance-regression suite: a registry of benchmark specs and its two CI gates.

Kept apart from the unit tests (``tests/``): run it with ``python -m pytest bench/perf ...``; see
``bench/perf/README.md`` for the gates, the command CI runs and how to refresh the baselines.
"""
