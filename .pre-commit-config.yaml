# pre-commit: `pip install pre-commit && pre-commit install` (in the project's .venv, which has the
# pinned ruff and codespell of pyproject.toml's `lint` extra). The hooks are local, so they run the same
# versions as CI (.ci/run) and need no download; their settings are pyproject.toml's [tool.ruff] and
# [tool.codespell].
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types: [python]
      - id: codespell
        name: codespell
        entry: codespell
        language: system
        types: [text]
        exclude: ^(tests/io/seeds/|samples/)
