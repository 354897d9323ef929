#!/usr/bin/env bash
# The main job: set up (idempotent, fast when done), then run the default SIL scenario
# through the whole node graph (separate processes), record the bag directory bags/<run>/ and print
# the report.  Extra arguments go to `sub-sil run` (e.g. --json).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

bash scripts/setup.sh
# shellcheck source=scripts/env.sh
source scripts/env.sh

exec sub-sil run --scenario step --speed-kt 20 "$@"
