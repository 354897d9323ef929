#!/usr/bin/env python3
"""Log volume of an order flood (issue 11 item 5): the controller's log during ``--seconds`` of
orders sent as fast as one publisher can, half valid, half rejected (NaN), heading and depth.

Starts the installed ``controller_node`` (real time, autostart) in its own ROS domain, stands
in for the plant and the actuator (a measurement and an actual deflection every 0.1 s), floods
``/sub/orders/heading`` and ``/sub/orders/depth``, stops the controller with SIGINT and prints
the orders sent, the log lines and bytes.  ``--pythonpath DIR`` runs the controller on another
copy of the sources (e.g. ``git archive`` of an older commit) for a before/after.

Run:  .venv/bin/python bench/bench_order_flood.py [--seconds 10] [--json] [--pythonpath DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--pythonpath', help='sources of the controller to measure (default: this tree)')
    ap.add_argument('--json', action='store_true')
    a = ap.parse_args(argv)

    import rclpy
    from sub_interfaces.msg import DepthOrder, HeadingOrder, Measurement, SurfaceDeflections

    from sub_autopilot import graph

    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(150, 230)), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if a.pythonpath:
        env['PYTHONPATH'] = a.pythonpath + os.pathsep + env.get('PYTHONPATH', '')
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    exe = REPO / 'install' / 'sub_autopilot' / 'lib' / 'sub_autopilot' / 'controller_node'
    params = REPO / 'config' / 'params' / 'controller.yaml'
    log = Path(tempfile.mkstemp(suffix='.log')[1])
    with open(log, 'wb') as f:
        proc = subprocess.Popen(
            [
                str(exe),
                '--ros-args',
                '--params-file',
                str(params),
                '-p',
                'time_mode:=realtime',
                '-p',
                'autostart:=true',
                '-p',
                'use_sim_time:=false',
            ],
            stdout=f,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
    rclpy.init()
    node = rclpy.create_node('order_flood')
    meas = node.create_publisher(Measurement, graph.MEASUREMENT.name, graph.STREAM_WRITER.profile())
    act = node.create_publisher(SurfaceDeflections, graph.ACTUAL.name, graph.STREAM_WRITER.profile())
    ph = node.create_publisher(HeadingOrder, graph.HEADING_ORDER.name, graph.HEADING_ORDER.writer.profile())
    pd = node.create_publisher(DepthOrder, graph.DEPTH_ORDER.name, graph.DEPTH_ORDER.writer.profile())
    t_wait = time.monotonic() + 180
    while (ph.get_subscription_count() == 0 or meas.get_subscription_count() == 0) and time.monotonic() < t_wait:
        rclpy.spin_once(node, timeout_sec=0.05)

    def feed():
        m = Measurement(depth=30.48, speed=10.3)
        m.header.stamp = node.get_clock().now().to_msg()
        meas.publish(m)
        act.publish(SurfaceDeflections())

    for _ in range(30):  # 3 s of inputs: the controller tracking before the flood (not measured)
        feed()
        time.sleep(0.1)

    size0 = log.stat().st_size
    lines0 = log.read_bytes().count(b'\n')
    sent, t0, t_feed = 0, time.monotonic(), 0.0
    while time.monotonic() - t0 < a.seconds:
        now = time.monotonic()
        if now - t_feed >= 0.1:
            feed()
            t_feed = now
        i = sent
        bad = i % 2 == 1
        if (i // 2) % 2:
            ph.publish(HeadingOrder(heading=math.nan if bad else 0.1 * (i % 7)))
        else:
            pd.publish(DepthOrder(depth=math.nan if bad else 30.0 + (i % 5)))
        sent += 1
    wall = time.monotonic() - t0
    time.sleep(1.5)  # let the last second's summaries out
    size1 = log.stat().st_size
    lines1 = log.read_bytes().count(b'\n')
    os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
    node.destroy_node()
    rclpy.shutdown()
    out = {
        'seconds': round(wall, 2),
        'orders_sent': sent,
        'log_bytes': size1 - size0,
        'log_lines': lines1 - lines0,
        'sources': a.pythonpath or str(REPO),
        'log': str(log),
    }
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f'{out["orders_sent"]} orders in {out["seconds"]} s: {out["log_bytes"] / 1e6:.3f} MB, '
            f'{out["log_lines"]} lines of controller log ({out["sources"]})'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
