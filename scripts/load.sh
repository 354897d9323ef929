#!/usr/bin/env bash
# Run a command beside a load that mixes CPU and disk: four CPU-burning processes and one
# disk writer (issue 11: the fault tests must pass on a loaded machine).
#
#   bash scripts/load.sh [--cpu N] [--repeat R] -- COMMAND [ARGS...]
#
# e.g.  bash scripts/load.sh -- .venv/bin/python -m pytest -q test/sil/test_sil_faults.py
#       bash scripts/load.sh --repeat 3 -- bash scripts/run-tests.sh
#
# The burners are `nice -n 0` busy loops (the same priority as the command); the writer writes
# and fsyncs 64 MB files in a temporary directory over and over (dd conv=fsync), deleting each.
# The load is stopped (by the process ids this script started) when the command ends, also on
# Ctrl-C.  Exit code: the first failing run's, else 0.
set -u
CPU=4
REPEAT=1
while [ $# -gt 0 ]; do
  case "$1" in
    --cpu) CPU="$2"; shift 2 ;;
    --repeat) REPEAT="$2"; shift 2 ;;
    --) shift; break ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "load.sh: unknown option $1 (usage: load.sh [--cpu N] [--repeat R] -- COMMAND...)" >&2; exit 2 ;;
  esac
done
if [ $# -eq 0 ]; then
  echo "load.sh: no command given (usage: load.sh [--cpu N] [--repeat R] -- COMMAND...)" >&2
  exit 2
fi
DIR=$(mktemp -d "${TMPDIR:-/tmp}/sub_load.XXXXXX")
PIDS=()
stop_load() {
  for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null; done
  for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null; done
  rm -rf "$DIR"
}
trap 'stop_load; exit 130' INT TERM
for _ in $(seq "$CPU"); do
  ( while :; do :; done ) &
  PIDS+=($!)
done
( while :; do dd if=/dev/zero of="$DIR/w" bs=1M count=64 conv=fsync status=none; rm -f "$DIR/w"; done ) &
PIDS+=($!)
echo "[load] $CPU CPU burners + 1 disk writer (pids ${PIDS[*]}); running: $* ($REPEAT time(s))" >&2
CODE=0
for i in $(seq "$REPEAT"); do
  T0=$(date +%s)
  "$@"
  RC=$?
  echo "[load] run $i of $REPEAT: exit $RC in $(( $(date +%s) - T0 )) s" >&2
  if [ $RC -ne 0 ] && [ $CODE -eq 0 ]; then CODE=$RC; fi
done
stop_load
exit $CODE
