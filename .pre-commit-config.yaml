# The static checks of the README's test command (bench/selftest.py), before each commit:
#   python -m pip install -c constraints.txt -e ".[dev]" && pre-commit install
# Local hooks (language: system) run the ruff and mypy of the activated project environment, i.e. the
# versions constraints.txt pins, so a hook and CI never disagree. Run them all: pre-commit run --all-files
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: python -m ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: python -m ruff format --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (the whole package, [tool.mypy] in pyproject.toml)
        entry: python -m mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
