"""The unit tests' root: the performance gates under ``tests/perf`` run as a session of their own
(``python -m pytest tests/perf ...``, the README's test command runs it second), never with the unit tests."""

collect_ignore = ["perf"]
