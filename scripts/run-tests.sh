#!/usr/bin/env bash
# The test command: set up (idempotent, fast when done), lint (ruff check, settings in
# pyproject.toml), then run the whole test suite.
#
#   bash scripts/run-tests.sh [pytest args...]     e.g. -k recorder, test/unit
#
# Runs the tests in parallel, one worker per CPU (at most 4; SUB_TEST_WORKERS=N to choose,
# 0 for one process).
#
# Exits non-zero when a test fails, when nothing was collected, and when every test was
# skipped (a run that tested nothing is not a pass).  JUnit XML: out/test-results.xml.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

bash scripts/setup.sh
# shellcheck source=scripts/env.sh
source scripts/env.sh

# Lint first: a finding fails the run before the (long) suite starts.
ruff check --quiet . || { echo "run-tests: ruff check found problems (fix them, or see pyproject.toml [tool.ruff])" >&2; exit 1; }
ruff format --check --quiet . || { echo "run-tests: files not formatted (run: ruff format .)" >&2; exit 1; }

mkdir -p out
results="$ROOT/out/test-results.xml"
rm -f "$results"
# One pytest worker per CPU (pytest-xdist), at most 4: each worker holds its own ROS domain
# (test/conftest.py).  --dist loadgroup schedules test by test, except that the tests sharing
# a module-scoped fixture (the expensive graph runs) stay in one worker (test/conftest.py
# groups them).  SUB_TEST_WORKERS=0 runs in one process.
cpus="$(nproc 2>/dev/null || echo 1)"
workers="${SUB_TEST_WORKERS:-$(( cpus < 4 ? cpus : 4 ))}"
[[ "$workers" -le 1 ]] && workers=0
set +e
python -m pytest -n "$workers" --dist loadgroup --junitxml="$results" "$@"
rc=$?
set -e

# Fast DDS leaves shared-memory files of killed processes in /dev/shm; remove the stale
# ones (segments still in use by live processes are kept).
fastdds shm clean >/dev/null 2>&1 || true

if [[ "$rc" -ne 0 ]]; then
  if [[ "$rc" -eq 5 ]]; then echo "run-tests: pytest collected no tests" >&2; fi
  exit "$rc"
fi
# pytest exits 0 when every test is skipped: count what actually ran.
ran="$(python - "$results" <<'PY'
import sys
import xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
suites = [root] if root.tag == 'testsuite' else root.findall('testsuite')
tests = sum(int(s.get('tests', 0)) for s in suites)
skipped = sum(int(s.get('skipped', 0)) for s in suites)
print(tests - skipped)
PY
)"
if [[ "$ran" -le 0 ]]; then
  echo "run-tests: no test was executed (all skipped or none collected): failing" >&2
  exit 1
fi
echo "run-tests: $ran tests executed, all passed"
