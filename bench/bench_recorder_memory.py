#!/usr/bin/env python3
"""Recorder memory: the bag writer's heap growth per simulated hour, with and without splitting.

The recorder's state that grows with a run is the bag writer's (``sub_autopilot.bagio.BagWriter``
on ``mcap``'s ``Writer``): one chunk index entry per chunk, plus per-channel message-index
offsets of the chunk being filled.  This bench writes the graph's message mix (per 0.1 s period:
measurement, state, command, actual, controller status, clock; odometry every 10th period;
4 diagnostics arrays per second; sizes of the real CDR messages, random bytes) into a bag
directory for ``--hours`` simulated hours, as a lockstep run at ``--x-real-time`` would: the
writer's wall clock (``time.monotonic``, which decides when a chunk is closed,
``flush_interval_s`` = 0.5 s) advances by the simulated time / x.  ``tracemalloc`` measures the
Python heap held after the first simulated minute and every simulated 10 minutes after it
(what stays allocated: the writer's indexes; the chunk being filled comes and goes), for the
default ``max_chunks_per_file`` (the bag splits into ``<name>_1.mcap``, ...) and with splitting
off.  The promise (docs/bags.md): at most 1 MB of growth per simulated hour after the first
minute.

Run:  source scripts/env.sh && python bench/bench_recorder_memory.py [--hours 3] [--x-real-time 30] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sub_autopilot import bagio, graph  # noqa: E402

#: (topic, CDR bytes, every n-th period) of the graph in lockstep at 10 Hz.
MIX = (
    (graph.MEASUREMENT.name, 60, 1),
    (graph.STATE.name, 180, 1),
    (graph.COMMAND.name, 72, 1),
    (graph.ACTUAL.name, 72, 1),
    (graph.CONTROLLER_STATUS.name, 240, 1),
    (graph.CLOCK.name, 12, 1),
    (graph.ODOM.name, 720, 10),
    (graph.DIAGNOSTICS.name, 600, 2),  # 4 nodes' arrays per second, ~300 B each
)


def measure(hours, x_real_time, max_chunks_per_file, out_dir, seed=0):
    import random

    rng = random.Random(seed)
    period_ns = 100_000_000
    n_periods = int(round(hours * 3600 * 10))
    payload = {t: bytes(rng.getrandbits(8) for _ in range(n)) for t, n, _ in MIX}
    wall = [0.0]
    real_monotonic = bagio.time.monotonic
    bagio.time.monotonic = lambda: wall[0]  # the writer's clock: simulated time / x
    tracemalloc.start()
    try:
        w = bagio.BagWriter(
            Path(out_dir) / f"bag_{max_chunks_per_file}", min_free_bytes=0, max_chunks_per_file=max_chunks_per_file
        )
        for t, _, _ in MIX:
            w.add_topic(t, graph.TOPICS[t].type_name, [bagio.qos_profile()])
        w.add_run_metadata("bench", 20.0, {"bench": {"hours": hours}}, "bench")
        samples = []
        for k in range(n_periods + 1):
            t_ns = k * period_ns
            wall[0] = t_ns * 1e-9 / x_real_time
            for topic, _, every in MIX:
                if k % every == 0:
                    w.write(topic, payload[topic], t_ns)
            if k % 25 == 0:  # the recorder's 0.25 s flush timer (wall), roughly
                w.flush_if_due()
            if k == 600 or (k > 600 and k % 6000 == 0) or k == n_periods:
                samples.append((t_ns * 1e-9, tracemalloc.get_traced_memory()[0]))
        files = len(w._done_files) + 1
        w.close()
    finally:
        tracemalloc.stop()
        bagio.time.monotonic = real_monotonic
    t1, m1 = samples[0]
    growth = max(m for _, m in samples) - m1
    hours_after = (samples[-1][0] - t1) / 3600.0
    size = sum(f.stat().st_size for f in (Path(out_dir) / f"bag_{max_chunks_per_file}").iterdir())
    return {
        "max_chunks_per_file": max_chunks_per_file,
        "files": files,
        "messages": w.message_count,
        "bag_mb": size / 1e6,
        "heap_at_1min_mb": m1 / 1e6,
        "heap_max_after_1min_mb": max(m for _, m in samples) / 1e6,
        "growth_after_1min_mb": growth / 1e6,
        "growth_mb_per_sim_hour": growth / 1e6 / hours_after if hours_after > 0 else float("nan"),
        "samples": [(round(t), round(m / 1e6, 3)) for t, m in samples],
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=3.0, help="simulated hours (default 3)")
    ap.add_argument("--x-real-time", type=float, default=30.0, help="lockstep speed to emulate (default 30x)")
    ap.add_argument("--json", action="store_true", help="print JSON")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_recmem_") as tmp:
        measure(0.02, a.x_real_time, 7, tmp + "/warmup" if os.mkdir(tmp + "/warmup") is None else tmp)  # imports
        rows = [measure(a.hours, a.x_real_time, m, tmp) for m in (1200, 10**9)]
    if a.json:
        print(json.dumps({"hours": a.hours, "x_real_time": a.x_real_time, "runs": rows}, indent=2))
        return 0
    print(f"bag writer heap over {a.hours:g} simulated hours at {a.x_real_time:g}x real time (pid {os.getpid()})")
    print(
        "| max_chunks_per_file | files | messages | bag MB | heap at 1 min MB | growth after 1 min MB | MB per sim hour |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        label = "off (no split)" if r["max_chunks_per_file"] >= 10**9 else str(r["max_chunks_per_file"])
        print(
            f"| {label} | {r['files']} | {r['messages']} | {r['bag_mb']:.1f} | {r['heap_at_1min_mb']:.3f} | "
            f"{r['growth_after_1min_mb']:.3f} | {r['growth_mb_per_sim_hour']:.3f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
