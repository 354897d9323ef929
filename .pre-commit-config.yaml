# pre-commit (https://pre-commit.com): `pre-commit install` once, then every commit runs
# ruff's lint with the settings of pyproject.toml [tool.ruff].  The same check runs in
# scripts/run-tests.sh (and so in .ci/run), and so does `ruff format --check`.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.5
    hooks:
      - id: ruff-check
      - id: ruff-format
