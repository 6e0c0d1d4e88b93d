# `pip install pre-commit && pre-commit install`: ruff on every commit, as CI runs it.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff
        entry: ruff check --fix
        language: system
        types: [python]
