#!/usr/bin/env python3
"""DDS floor: one-hop publish-to-callback latency between two processes.

A child process publishes ``sub_interfaces/msg/Measurement`` at a fixed rate,
stamping ``header.stamp`` with the wall clock just before ``publish()``; this
process receives the messages and takes ``receive - stamp``.  Both processes
read the same system clock, so the difference is the one-hop latency
(serialization + Fast DDS + executor wake-up + deserialization).

The lockstep SIL graph passes three such hops per control period (plant ->
controller -> actuator -> plant), so ``3 x median`` is the floor of one
lockstep period; the figure is printed for the SIL benchmark to compare with.

Run:  .venv/bin/python bench/bench_dds.py [--count 3000] [--rate-hz 500] [--json]
(inside the environment of ``scripts/env.sh``, i.e. after ``source scripts/env.sh``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time

import numpy as np


def _publisher(count: int, rate_hz: float) -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    from sub_interfaces.msg import Measurement

    rclpy.init()
    node = rclpy.create_node("bench_dds_pub")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    pub = node.create_publisher(Measurement, "/bench/measurement", qos)
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            raise SystemExit("bench_dds: no subscriber matched within 30 s")
        time.sleep(0.01)
    time.sleep(0.5)  # let the reader's reliable handshake settle (not discovery: matched above)
    msg = Measurement()
    period = 1.0 / rate_hz
    t_next = time.monotonic()
    for i in range(count):
        msg.depth = float(i)
        now = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        pub.publish(msg)
        t_next += period
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    time.sleep(0.5)
    node.destroy_node()
    rclpy.shutdown()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=3000, help="messages to send")
    ap.add_argument("--rate-hz", type=float, default=500.0, help="publish rate")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--publisher", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.publisher:
        _publisher(args.count, args.rate_hz)
        return 0

    os.environ.setdefault("ROS_DOMAIN_ID", str(40 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    from sub_interfaces.msg import Measurement

    rclpy.init()
    node = rclpy.create_node("bench_dds_sub")
    latencies = []
    done = threading.Event()

    def on_msg(msg):
        now = time.time_ns()
        sent = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        latencies.append((now - sent) / 1e3)
        if len(latencies) >= args.count:
            done.set()

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    node.create_subscription(Measurement, "/bench/measurement", on_msg, qos)
    child = subprocess.Popen(
        [sys.executable, __file__, "--publisher", "--count", str(args.count), "--rate-hz", str(args.rate_hz)],
        env=os.environ.copy(),
    )
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    t_end = time.monotonic() + 60.0 + args.count / args.rate_hz
    while not done.is_set() and time.monotonic() < t_end and child.poll() is None:
        ex.spin_once(timeout_sec=0.1)
    while not done.is_set() and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.1)
        if child.poll() is not None and not done.is_set():
            break
    child.wait(timeout=30)
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    if len(latencies) < args.count // 2:
        print(f"bench_dds: received only {len(latencies)} of {args.count} messages", file=sys.stderr)
        return 1
    lat = np.array(latencies[len(latencies) // 20 :])  # drop the first 5 % (warm-up)
    res = {
        "messages": len(latencies),
        "one_hop_median_us": float(np.median(lat)),
        "one_hop_p99_us": float(np.percentile(lat, 99)),
        "one_hop_max_us": float(lat.max()),
        "lockstep_period_floor_ms": 3 * float(np.median(lat)) / 1e3,
    }
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"one-hop latency, two processes, {res['messages']} messages of sub_interfaces/Measurement:")
        print(
            f"  median {res['one_hop_median_us']:.0f} us   p99 {res['one_hop_p99_us']:.0f} us   "
            f"max {res['one_hop_max_us']:.0f} us"
        )
        print(
            f"  lockstep floor (3 hops per control period): {res['lockstep_period_floor_ms']:.2f} ms "
            f"-> at most {100.0 / res['lockstep_period_floor_ms']:.0f}x real time at Ts = 0.1 s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
