# Run before each commit: `pre-commit install` once (pre-commit is not a project dependency;
# `pipx install pre-commit` or `pip install pre-commit`). The hooks use the project's own
# virtual environment (`make install` creates .venv), so they check with the versions that
# pyproject.toml pins, the same as `make lint`.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff
        entry: .venv/bin/python -m ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (strict, every package)
        entry: .venv/bin/python -m mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
      - id: lint-imports
        name: lint-imports (the import contracts of pyproject.toml)
        entry: .venv/bin/lint-imports
        language: system
        types_or: [python, pyi]
        pass_filenames: false
