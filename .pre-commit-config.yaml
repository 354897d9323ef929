# pre-commit (https://pre-commit.com): `pre-commit install` once, then every commit runs
# ruff's lint with the settings of pyproject.toml [tool.ruff].  The same check runs in
# scripts/run-tests.sh (and so in .ci/run).  `ruff format` is configured there too; the
# hook is enabled once the tree has had its one format-only commit.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.5
    hooks:
      - id: ruff-check
