#!/usr/bin/env python3
"""The bench/README.md table from the outputs of ``bench/run_all.sh``.

Reads ``OUT/<name>.json`` (``plant.txt`` for bench_plant.py) and ``OUT/<name>.log`` (start
time and load average) and prints a Markdown table: benchmark, figure, target and ratio,
load average at the start and how to rerun it.  Missing outputs are listed as not run.
Nothing is computed here beyond ratios of the measured figures.

Run:  python bench/make_table.py OUT
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path


def _load(out, name):
    p = out / f"{name}.json"
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError:
        return None


def _header(out, name):
    p = out / f"{name}.log"
    if not p.is_file():
        return "", ""
    m = re.search(r"\((\d\d:\d\d:\d\d) UTC, load ([\d. ]+)\)", p.read_text())
    return (m.group(1), m.group(2).strip()) if m else ("", "")


def _us(v):
    """Per-call figures: a number, or [wall, cpu]."""
    if isinstance(v, (list, tuple)):
        return f"{v[0]:.1f} (CPU {v[1]:.1f})"
    return f"{v:.1f}"


def rows(out):
    r = []

    def add(name, bench, figure, target, cmd):
        t, load = _header(out, name)
        r.append((bench, figure, target, f"{load}" + (f" ({t} UTC)" if t else ""), f"`{cmd}`"))

    txt = out / "plant.txt"
    if txt.is_file():
        for line in txt.read_text().splitlines():
            m = re.match(
                r"(nonlinear, 2 deg rudder, 20 kt|linear \(Table C.2\)[^ ]*.*?20 kt)\s+(\d+) x real time"
                r".*?;\s+(\d+) x per CPU second \(([\d.]+) us",
                line,
            )
            if m:
                add(
                    "plant",
                    "plant, open loop 600 s (bench_plant)",
                    f"{m.group(1)}: {m.group(2)}x real time ({m.group(3)}x per CPU s; {m.group(4)} us per RK4 stage)",
                    ">= 500x (issue 2)",
                    "python bench/bench_plant.py",
                )
    b = _load(out, "batch")
    if b:
        x = b["x_real_time_best"]
        cpu = f", {b['x_real_time_cpu_best']:.0f}x per CPU s" if "x_real_time_cpu_best" in b else ""
        add(
            "batch",
            "batch: nonlinear plant + MBC + actuator, 600 s (bench_batch)",
            f"{x:.0f}x real time best, {b['x_real_time_median']:.0f}x median{cpu}",
            f">= 500x: **{x / 500:.2f} of target**",
            "python bench/bench_batch.py",
        )
        costs = ", ".join(
            f"{k[:-3].replace('_', ' ')} {_us(b[k])}"
            for k in (
                "plant_derivative_us",
                "plant_period_rk4_us",
                "autopilot_step_us",
                "mbc_update_us",
                "actuator_step_us",
            )
            if k in b
        )
        add("batch", "per-step costs, us (bench_batch)", costs, "", "python bench/bench_batch.py")
    d = _load(out, "dds")
    if d:
        add(
            "dds",
            "DDS one hop, two processes, Measurement (bench_dds)",
            f"median {d['one_hop_median_us']:.0f} us, p99 {d['one_hop_p99_us']:.0f} us, max {d['one_hop_max_us']:.0f} us; "
            f"floor of a lockstep period (3 hops) {d['lockstep_period_floor_ms']:.3f} ms = at most "
            f"{100 / d['lockstep_period_floor_ms']:.0f}x at Ts 0.1 s",
            "",
            "python bench/bench_dds.py",
        )
    s = _load(out, "sil")
    if s:
        add(
            "sil",
            f"SIL lockstep, {s['scenario']} {s['speed_kt']:g} kt {s['sim_s']:g} s, 4 processes, recording on "
            "(bench_sil)",
            f"stepping {s['stepping_wall_s']:.2f} s -> **{s['real_time_factor']:.1f}x**; whole run incl. start-up "
            f"{s['wall_total_s']:.1f} s ({s['real_time_factor_total']:.1f}x)",
            f">= 50x: **{s['real_time_factor'] / 50:.2f} of target**",
            "python bench/bench_sil.py",
        )
        add(
            "sil",
            "SIL period cost vs DDS floor (bench_sil)",
            f"{s['period_cost_ms']:.3f} ms per period (p50 {s['period_p50_ms']:.3f}, p99 {s['period_p99_ms']:.2f} ms) vs "
            f"floor {s['dds_floor_ms']:.3f} ms -> **{s['cost_over_floor']:.2f}x the floor**",
            "<= 2x floor",
            "python bench/bench_sil.py",
        )
        if s.get("node_cpu"):
            add(
                "sil",
                "SIL CPU per period by node (bench_sil)",
                ", ".join(f"{k} {v['us_per_period']:.0f} us" for k, v in sorted(s["node_cpu"].items())),
                "",
                "python bench/bench_sil.py",
            )
    rt = _load(out, "realtime")
    if rt:
        st = rt["stamp"]
        ar = rt["arrival"]
        add(
            "realtime",
            f"real-time mode, controller period jitter, {rt['span_s'] / 60:.1f} min (bench_realtime)",
            f"timer stamps: p50 {st['jitter_p50_ms']:.2f}, p99 {st['jitter_p99_ms']:.2f}, max {st['jitter_max_ms']:.1f} ms, "
            f"{st['missed_periods']} intervals > 1.5 Ts; at the recorder: p50 {ar['jitter_p50_ms']:.2f}, "
            f"p99 {ar['jitter_p99_ms']:.2f}, max {ar['jitter_max_ms']:.1f} ms",
            "",
            f"python bench/bench_realtime.py --minutes {rt['minutes_requested']:g}",
        )
    a = _load(out, "analysis")
    if a:
        add(
            "analysis",
            f"sub-analyze on a {a['bag_mb']:.1f} MB bag ({a['messages']} messages, "
            f"{a.get('bag_sim_s', float('nan')) / 3600:.2g} h lockstep graph run) (bench_analysis)",
            f"command, no plot: {a['cli_no_plot']['mb_per_s_best']:.2f} MB/s ({a['cli_no_plot']['wall_s_best']:.2f} s); "
            f"with plot: {a['cli_plot']['mb_per_s_best']:.2f} MB/s; read_bag in-process "
            f"{a['read_bag']['mb_per_cpu_s']:.2f} MB per CPU s",
            "",
            "python bench/bench_analysis.py --bag BAG",
        )
    for key in ("matrix", "matrix_graph"):
        m = _load(out, key)
        if m:
            sp = m.get("speeds_kt") or []
            sub = f" --speeds {','.join(f'{x:g}' for x in sp)}" if 0 < len(sp) < 12 else ""
            add(
                key,
                f"scenario matrix, {m['backend']} backend, {m['cells']} cells"
                + (f" ({','.join(f'{x:g}' for x in sp)} kt only)" if sub else "")
                + " (bench_matrix)",
                f"total {m['wall_s']:.1f} s wall ({m['sim_s']:.0f} s simulated; verdicts {m['verdicts']})",
                "",
                f"python bench/bench_matrix.py --backend {m['backend']}{sub}",
            )
    mem = _load(out, "memory")
    if mem:
        parts = []
        for node, v in mem["nodes"].items():
            g = f", +{v['growth_after_1min_mb']:.2f} MB after 1 min" if "growth_after_1min_mb" in v else ""
            parts.append(f"{node} {v['peak_rss_mb']:.0f} MB{g}")
        add(
            "memory",
            f"peak RSS per node, {mem['sim_s'] / 3600:.2g} h lockstep run (bench_memory)",
            "; ".join(parts),
            "no growth after 1 min",
            f"python bench/bench_memory.py --hours {mem['sim_s'] / 3600:g}",
        )
    return r


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print(__doc__)
        return 2
    out = Path(argv[0])
    print("| benchmark | measured here | target / ratio | load avg 1/5/15 min at start | rerun |")
    print("|---|---|---|---|---|")
    for row in rows(out):
        print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
