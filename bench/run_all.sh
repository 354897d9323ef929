#!/usr/bin/env bash
# Run every benchmark of bench/ one after the other (never in parallel: each one's figures
# would disturb the others'), keep their outputs in OUT (default out/bench-<UTC time>/): one
# JSON per benchmark (plant: text), NAME.log with the start time and load average, and
# table.md, the bench/README.md table made from them by bench/make_table.py.
#
#   bash bench/run_all.sh            # full lengths: 600 s SIL, 1 h memory + analysis bag,
#                                    # 10 min real-time jitter, whole batch matrix (~20 min)
#   bash bench/run_all.sh --quick    # short versions of the long ones (~5 min)
#   BENCH_GRAPH_MATRIX=1 bash bench/run_all.sh   # also the matrix through the node graph (long)
#
# Every benchmark prints the load average beside its figures; bench/README.md says how to
# read them.  Exit status: non-zero if a benchmark failed (the others still run).
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
QUICK=0
[ "${1:-}" = "--quick" ] && QUICK=1
OUT="${OUT:-out/bench-$(date -u +%Y%m%dT%H%M%SZ)}"
mkdir -p "$OUT"

if [ "${BENCH_SKIP_SETUP:-0}" != 1 ]; then   # idempotent; BENCH_SKIP_SETUP=1 when already set up
  bash scripts/setup.sh >/dev/null || { echo "run_all: scripts/setup.sh failed" >&2; exit 1; }
fi
# shellcheck source=scripts/env.sh
source scripts/env.sh
PY="$ROOT/.venv/bin/python"

if [ "$QUICK" = 1 ]; then
  SIL=(--duration 120); MEM=(--hours 0.1); RT=(--minutes 1); MAT=(--speeds 5,20)
else
  SIL=(); MEM=(--hours 1); RT=(--minutes 10); MAT=()
fi

fail=0
run() {   # run NAME EXT CMD...: the output goes to $OUT/NAME.EXT, the header (time, load) to $OUT/NAME.log
  local name="$1" ext="$2"; shift 2
  echo "=== $name: $* ($(date -u +%H:%M:%S) UTC, load $(cut -d' ' -f1-3 /proc/loadavg))" | tee "$OUT/$name.log"
  if ! "$@" > "$OUT/$name.$ext" 2>> "$OUT/$name.log"; then
    echo "run_all: $name FAILED (see $OUT/$name.log)" | tee -a "$OUT/$name.log" >&2
    fail=1
  fi
  [ "$ext" = txt ] && cat "$OUT/$name.$ext"
}

run plant    txt  "$PY" bench/bench_plant.py
run batch    json "$PY" bench/bench_batch.py --json
run dds      json "$PY" bench/bench_dds.py --json
run sil      json "$PY" bench/bench_sil.py --json "${SIL[@]}"
run memory   json "$PY" bench/bench_memory.py --json "${MEM[@]}" --bag-out "$OUT/bench_lockstep.mcap"
run analysis json "$PY" bench/bench_analysis.py --json --bag "$OUT/bench_lockstep.mcap"
run realtime json "$PY" bench/bench_realtime.py --json "${RT[@]}"
run matrix   json "$PY" bench/bench_matrix.py --json "${MAT[@]}"
if [ "${BENCH_GRAPH_MATRIX:-0}" = 1 ]; then
  run matrix_graph json "$PY" bench/bench_matrix.py --json --backend graph "${MAT[@]}"
fi
rm -f "$OUT/bench_lockstep.mcap"
"$PY" bench/make_table.py "$OUT" | tee "$OUT/table.md"
echo "outputs in $OUT"
exit "$fail"
