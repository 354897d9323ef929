#!/usr/bin/env python3
"""Analysis throughput: ``sub-analyze`` in MB/s on a 1-hour bag.

The bag is the recording of a 1-simulated-hour lockstep run of the full graph (20 kt ``step``
scenario extended to 3600 s, ``sub_autopilot.sil.runner.run``, separate processes), made here
unless ``--bag`` names an existing one (``bench_memory.py --bag-out`` makes the same run).
Measured, each ``--repeat`` times (best and median printed):

* ``sub-analyze BAG --json --no-plot --out DIR`` as a command (a fresh process: interpreter
  start-up and imports included), wall time and CPU time of the child (``RUSAGE_CHILDREN``);
* the same with the PNG plot (the command's default);
* in-process, after a warm-up: ``read_bag`` alone (MCAP scan + CDR decode) and the whole
  ``analyze`` (read, metrics, criteria, Markdown/JSON report, no plot), wall and CPU.

Throughput = bag file size (MB, 10^6 bytes) / time.  The load average is printed.

Run:  source scripts/env.sh && python bench/bench_analysis.py [--bag PATH] [--hours 1]
      [--repeat 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import _graph  # noqa: E402


def timed_cmd(argv):
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode not in (0, 1):  # 1: a criterion failed, still a complete analysis
        raise RuntimeError(f"{' '.join(argv)} exited {p.returncode}: {p.stderr[-2000:]}")
    return wall, (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime), p.returncode


def timed_call(fn):
    c0, t0 = time.process_time(), time.perf_counter()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bag", default=None, help="an existing bag (default: record a lockstep run now)")
    ap.add_argument("--hours", type=float, default=1.0, help="simulated hours of the run made here")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep-bag", default=None, help="keep the bag made here at this path")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    tmp = tempfile.mkdtemp(prefix="bench_ana_")
    made = None
    if a.bag:
        bag = Path(a.bag)
        source = f"given: {bag}"
    else:
        from bench_sil import run_graph

        res, _s, wall, _c = run_graph(
            "step", 20.0, round(a.hours * 36000) / 10.0, 0.1, "nonlinear", tmp, sample_period_s=30.0
        )
        bag = Path(res.bag)
        made = wall
        source = f"recorded now: {a.hours:g} h lockstep graph run ({wall:.0f} s of wall time)"
    size_mb = sum(f.stat().st_size for f in [bag, *bag.rglob("*")] if f.is_file()) / 1e6  # file or directory
    n_msgs = 0
    stamps = []
    for tp, _log, _pub, st, _size in _graph.bag_messages(bag):
        n_msgs += 1
        if tp == "/sub/measurement" and st is not None:
            stamps.append(st)
    sim_s = (max(stamps) - min(stamps)) * 1e-9 if stamps else float("nan")
    load0 = _graph.loadavg()
    exe = shutil.which("sub-analyze") or str(Path(sys.executable).with_name("sub-analyze"))
    fig = {"cli_no_plot": [], "cli_plot": [], "read_bag": [], "analyze_no_plot": []}
    rc = None
    for i in range(a.repeat):
        w, c, rc = timed_cmd([exe, str(bag), "--json", "--no-plot", "--out", os.path.join(tmp, f"r{i}")])
        fig["cli_no_plot"].append((w, c))
        w, c, rc = timed_cmd([exe, str(bag), "--out", os.path.join(tmp, f"p{i}")])
        fig["cli_plot"].append((w, c))
    from sub_autopilot.analysis.bag import read_bag
    from sub_autopilot.analysis.cli import analyze

    read_bag(bag)  # warm-up (imports, caches)
    for i in range(a.repeat):
        fig["read_bag"].append(timed_call(lambda: read_bag(bag)))
        fig["analyze_no_plot"].append(
            timed_call(lambda i=i: analyze(bag, None, os.path.join(tmp, f"a{i}"), plot=False))
        )
    load1 = _graph.loadavg()
    out = {
        "bag": str(bag),
        "bag_source": source,
        "bag_mb": size_mb,
        "messages": n_msgs,
        "bag_sim_s": sim_s,
        "sub_analyze_exit": rc,
        "loadavg_before": load0,
        "loadavg_after": load1,
        "repeat": a.repeat,
    }
    for k, v in fig.items():
        walls = [x[0] for x in v]
        cpus = [x[1] for x in v]
        out[k] = {
            "wall_s_best": min(walls),
            "wall_s_median": statistics.median(walls),
            "cpu_s_best": min(cpus),
            "mb_per_s_best": size_mb / min(walls),
            "mb_per_s_median": size_mb / statistics.median(walls),
            "mb_per_cpu_s": size_mb / max(min(cpus), 1e-9),
        }
    if a.keep_bag and made is not None:
        Path(a.keep_bag).parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(bag), a.keep_bag)
        out["bag"] = a.keep_bag
    shutil.rmtree(tmp, ignore_errors=True)
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"sub-analyze throughput on a {size_mb:.1f} MB bag ({n_msgs} messages, {sim_s:.0f} s simulated; {source}), "
        f"best / median of {a.repeat}"
    )
    print(f"  load average {load0} (before)  {load1} (after), {os.cpu_count()} cores")
    names = {
        "cli_no_plot": "sub-analyze --no-plot (process)",
        "cli_plot": "sub-analyze with plot (process)",
        "read_bag": "read_bag in-process",
        "analyze_no_plot": "analyze in-process, no plot",
    }
    for k, label in names.items():
        d = out[k]
        print(
            f"  {label:34s} {d['wall_s_best']:7.2f} s ({d['mb_per_s_best']:6.2f} MB/s; median "
            f"{d['mb_per_s_median']:6.2f} MB/s); CPU {d['cpu_s_best']:.2f} s ({d['mb_per_cpu_s']:.2f} MB per CPU s)"
        )
    print(f"  sub-analyze exit code {rc} (0 pass, 1 a criterion failed)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
