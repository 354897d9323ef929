#!/usr/bin/env python3
"""Recorder intake: the real ``recorder_node``'s RSS growth while another process publishes to it.

No plant, no controller: one publisher process sends, per period, ``/clock`` and the
hand-shake topics (measurement, state, command, actual, controller status), with the graph's
writer QoS, at ``--rate`` periods per wall second (500: a lockstep run at 50x real time) for
``--seconds``.  The recorder (the installed executable, ``autostart``, default topics, or
``--topics``) records them into a temporary bag.  Its ``VmRSS`` is sampled every second;
printed: RSS 15 s after the publishing starts, at the end, the growth between, and the bag's
message count (lossless: every published message in the bag).

Variants isolate what grows (bench/README.md, the recorder's memory):
``--no-clock`` leaves ``/clock`` out, ``--only TOPIC[,TOPIC]`` publishes those alone,
``--transport UDPv4|SHM`` (Fast DDS's built-in transports), ``--depth N`` (the recorder's history).
``--heaptrack FILE`` attaches heaptrack (through gdb) to the recorder before the publishing
starts and writes its trace to ``FILE.zst``.  Read it with
``heaptrack_print -f FILE.zst --print-peaks 1`` (the call sites holding the most memory), or
with ``-M FILE.massif`` (the heap over time).

Run:  source scripts/env.sh && python bench/bench_recorder_intake.py [--rate 500] [--seconds 90]
[--no-clock] [--only /sub/measurement] [--topics /clock] [--depth 100] [--transport UDPv4]
[--heaptrack out/recorder_heap] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import _graph  # noqa: E402

from sub_autopilot import graph  # noqa: E402

#: The stream topics the synthetic publisher sends every period (besides /clock).
PUBLISHED = (graph.MEASUREMENT, graph.STATE, graph.COMMAND, graph.ACTUAL, graph.CONTROLLER_STATUS)

PUBLISHER = r"""
import sys, time, rclpy
from rosgraph_msgs.msg import Clock
from sub_autopilot import graph
rate, seconds, names = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3].split(',')
rclpy.init()
node = rclpy.create_node('intake_publisher')
topics = [graph.TOPICS[n] for n in names if n != graph.CLOCK.name]
pubs = [(node.create_publisher(t.msg_type(), t.name, t.writer.profile()), t.msg_type()()) for t in topics]
cpub = None
if graph.CLOCK.name in names:
    cpub = node.create_publisher(Clock, graph.CLOCK.name, graph.CLOCK.writer.profile())
deadline = time.monotonic() + 10.0
while time.monotonic() < deadline and not all(p.get_subscription_count() for p, _ in pubs):
    time.sleep(0.05)
time.sleep(1.0)
print('start', flush=True)
t0, k, sent = time.monotonic(), 0, 0
while time.monotonic() - t0 < seconds:
    sec, nsec = k // 10, (k % 10) * 100_000_000
    if cpub is not None:
        c = Clock()
        c.clock.sec, c.clock.nanosec = sec, nsec
        cpub.publish(c)
        sent += 1
    for p, m in pubs:
        if hasattr(m, 'header'):
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        p.publish(m)
        sent += 1
    k += 1
    d = t0 + k / rate - time.monotonic()
    if d > 0:
        time.sleep(d)
print('sent', sent, flush=True)
time.sleep(2.0)
"""


def main(argv=None):
    from sub_autopilot.sil import runner

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=500.0, help="periods per wall s (default 500)")
    ap.add_argument("--seconds", type=float, default=90.0, help="wall s of publishing (default 90)")
    ap.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    ap.add_argument("--only", default="", help="publish only these topics (comma-separated)")
    ap.add_argument("--topics", default="", help="the recorder's topics parameter (comma-separated)")
    ap.add_argument("--depth", type=int, default=0, help="the recorder's depth parameter (0: its default)")
    ap.add_argument("--transport", choices=("", "UDPv4", "SHM"), default="", help="Fast DDS built-in transports")
    ap.add_argument("--heaptrack", default="", help="attach heaptrack to the recorder, trace to this path (.zst)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.rate <= 0 or a.seconds <= 20:
        ap.error("--rate must be > 0 and --seconds > 20 (the growth is taken from 15 s on)")
    if a.heaptrack and not (shutil.which("heaptrack") and shutil.which("gdb")):
        ap.error("--heaptrack needs heaptrack and gdb on the PATH")
    from sub_autopilot import bagio

    # What the publisher sends each period: /clock and the hand-shake topics, or --only's.
    names = [graph.CLOCK.name] * (not a.no_clock) + [t.name for t in PUBLISHED]
    if a.only:
        unknown = [n for n in a.only.split(",") if n not in names]
        if unknown:
            ap.error(f"--only: not published here: {', '.join(unknown)} (choose from {', '.join(names)})")
        names = a.only.split(",")
    domain, lock = runner.lock_free_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    if a.transport:
        env["FASTDDS_BUILTIN_TRANSPORTS"] = a.transport
    tmp = tempfile.mkdtemp(prefix="bench_intake_")
    bag = Path(tmp) / "bag"
    args = [str(runner.executable("recorder_node")), "--ros-args", "-p", "autostart:=true", "-p", f"bag_path:={bag}"]
    if a.topics:
        args += ["-p", f"topics:=[{a.topics}]"]
    if a.depth:
        args += ["-p", f"depth:={a.depth}"]
    log = open(Path(tmp) / "recorder.log", "w")
    rec = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT)
    samples = []
    tracer = None
    try:
        time.sleep(3.0)
        if a.heaptrack:
            tracer = _attach_heaptrack(rec.pid, a.heaptrack)
        pub = subprocess.Popen(
            [sys.executable, "-c", PUBLISHER, str(a.rate), str(a.seconds), ",".join(names)],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        pub.stdout.readline()  # 'start'
        t0 = time.monotonic()
        while pub.poll() is None:
            samples.append((time.monotonic() - t0, _graph.proc_status(rec.pid).get("VmRSS", 0) / 1024.0))
            time.sleep(1.0)
        sent_line = pub.stdout.read().split()
        sent = int(sent_line[sent_line.index("sent") + 1]) if "sent" in sent_line else -1
    finally:
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=60)
        log.close()
        lock.close()
        if tracer is not None:
            tracer.wait(timeout=120)
    _, files = bagio.bag_files(bag)
    n_bag = sum(1 for f in files for m in bagio.iter_messages(f) if m.topic in names)
    shutil.rmtree(tmp, ignore_errors=True)
    if not samples or samples[-1][0] < 15.0:
        print("bench_recorder_intake: the publisher ended before 15 s (see its output)", file=sys.stderr)
        return 1
    at15 = next(r for t, r in samples if t >= 15.0)
    out = {
        "rate": a.rate,
        "seconds": a.seconds,
        "clock": graph.CLOCK.name in names,
        "only": a.only,
        "topics": a.topics,
        "depth": a.depth,
        "transport": a.transport or "default",
        "rss_at_15s_mb": at15,
        "rss_end_mb": samples[-1][1],
        "growth_mb": samples[-1][1] - at15,
        "over_s": samples[-1][0] - 15.0,
        "sent": sent,
        "in_bag": n_bag,
        "load": _graph.loadavg(),
        "heaptrack": f"{a.heaptrack}.zst" if a.heaptrack else "",
    }
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f"recorder intake at {a.rate:g} periods/s for {a.seconds:g} s ({out['transport']} transport, clock "
            f"{'on' if out['clock'] else 'off'}{', only ' + a.only if a.only else ''}"
            f"{', topics ' + a.topics if a.topics else ''}{', depth ' + str(a.depth) if a.depth else ''}): RSS "
            f"{at15:.2f} MB at 15 s -> {out['rss_end_mb']:.2f} MB ({out['growth_mb']:+.2f} MB over "
            f"{out['over_s']:.0f} s); messages sent {sent}, in the bag {n_bag}; load {out['load']}"
        )
        if a.heaptrack:
            print(f"  heaptrack trace: {out['heaptrack']} (heaptrack_print -f {out['heaptrack']} --print-peaks 1)")
    return 0


def _attach_heaptrack(pid, out_path):
    """Start ``heaptrack -p pid`` and return once it reports the injection done (or 60 s passed)."""
    Path(out_path).parent.mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen(
        ["heaptrack", "-o", str(out_path), "-p", str(pid)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + 60.0
    for line in proc.stdout:
        if "injection finished" in line or time.monotonic() > deadline:
            break
    return proc


if __name__ == "__main__":
    sys.exit(main())
