#!/usr/bin/env python3
"""Scenario matrix: total wall time (``sub_autopilot.sil.matrix.run_matrix``).

Runs the analysis engineer's matrix (every speed of ``SPEEDS_KT`` x ``step``/``turn``/``dive``
plus ``speed_ramp``, nominal variant, the thesis's criteria) with the chosen backend into a
temporary directory and prints the total wall time (from ``MatrixResult.wall_s``, and around
the call including writing the outputs), this process's CPU time (batch backend: everything
runs here) or the children's CPU time (graph backend), the number of cells, the simulated
seconds, the verdict counts and the load average.

``--backend batch`` (default): the cores in one process.  ``--backend graph``: every cell
through the node graph in lockstep (separate processes, a bag per cell): expect tens of
seconds per cell here.  ``--speeds 5,20`` restricts the speeds (the figure then says so).

Run:  source scripts/env.sh && python bench/bench_matrix.py [--backend batch|graph] [--speeds LIST] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import _graph  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", choices=("batch", "graph"), default="batch")
    ap.add_argument("--speeds", default=None, help="comma-separated kt (default: the whole SPEEDS_KT)")
    ap.add_argument("--no-speed-ramp", action="store_true")
    ap.add_argument("--keep", default=None, help="keep the matrix outputs in this directory")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from sub_autopilot.sil import matrix

    speeds = tuple(float(x) for x in a.speeds.split(",")) if a.speeds else matrix.SPEEDS_KT
    out_dir = a.keep or tempfile.mkdtemp(prefix="bench_matrix_")
    load0 = _graph.loadavg()
    c0 = time.process_time()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res, _paths = matrix.run_matrix(
        speeds=speeds, speed_ramp=not a.no_speed_ramp, backend=a.backend, out_dir=out_dir, progress=False
    )
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_self = time.process_time() - c0
    cpu_children = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    load1 = _graph.loadavg()
    verdicts = Counter(c.verdict for c in res.cells)
    out = {
        "backend": a.backend,
        "speeds_kt": list(speeds),
        "cells": len(res.cells),
        "sim_s": sum(c.duration_s for c in res.cells),
        "matrix_wall_s": res.wall_s,
        "wall_s": wall,
        "cpu_s_self": cpu_self,
        "cpu_s_children": cpu_children,
        "cell_wall_s_mean": sum(c.wall_s for c in res.cells) / max(len(res.cells), 1),
        "cell_wall_s_max": max((c.wall_s for c in res.cells), default=0.0),
        "verdicts": dict(verdicts),
        "errors": [f"{c.scenario} {c.speed_kt:g} kt: {c.error}" for c in res.cells if c.verdict == "ERROR"],
        "loadavg_before": load0,
        "loadavg_after": load1,
    }
    if not a.keep:
        shutil.rmtree(out_dir, ignore_errors=True)
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    full = "all speeds" if not a.speeds else f"speeds {a.speeds} kt only"
    print(f"scenario matrix, backend {a.backend}, {full}: {out['cells']} cells, {out['sim_s']:.0f} s simulated")
    print(f"  load average {load0} (before)  {load1} (after), {os.cpu_count()} cores")
    print(
        f"  total wall {wall:.1f} s (matrix's own figure {res.wall_s:.1f} s); per cell mean "
        f"{out['cell_wall_s_mean']:.2f} s, max {out['cell_wall_s_max']:.2f} s"
    )
    print(f"  CPU: this process {cpu_self:.1f} s, child processes {cpu_children:.1f} s")
    print(f"  verdicts {dict(verdicts)}")
    for e in out["errors"][:5]:
        print(f"  ERROR {e[:300]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
