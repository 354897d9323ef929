"""``sub-order``: give heading and depth orders to the autopilot, in degrees and feet.

Usage::

    sub-order --heading-deg H [--rate-deg-s R] --depth-ft D [--rate-ft-s R]
              [--at-s T] [--subscribers N] [--timeout-s S] [--keep]
    sub-order --action [--wait [--settle-window-s W]] --heading-deg H ... --depth-ft D ...

Either order may be given alone.  A rate makes a ramp order (the thesis's 30 deg turn
over 100 s is ``--heading-deg 30 --rate-deg-s 0.3``); without one the order is a step.
The orders are published on ``/sub/orders/heading`` and ``/sub/orders/depth`` (SI: rad,
m, rad/s, m/s; reliable, transient_local, depth 1), stamped ``--at-s`` (the time the
order takes effect, simulated time in lockstep mode; default 0: at once).  The command
waits until ``--subscribers`` readers (default 1: the controller) are matched on each
topic and have acknowledged the order, then exits; with ``--keep`` it stays (until Ctrl-C)
so that a controller started or restarted later still receives the order.

With ``--action`` the orders go as one goal of the ``/sub/order`` action
(``sub_interfaces/action/Order``, at once); ``--wait`` then prints the feedback (references,
errors, time to go) about once a second and the result (settled, settle time, overshoot,
depth excursion).

The controller validates orders (finite, inside the depth envelope, rate > 0) and rejects
bad ones with a logged reason; this command only refuses what cannot be sent (a rate
without its order, a non-finite number).  Exit codes: 0 delivered (``--wait``: settled); 1 not
matched or not acknowledged in time, a rejected goal, or (``--wait``) a goal that ended
without settling; 2 usage error.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from sub_sim.units import ft_to_m

from .graph import DEPTH_ORDER, HEADING_ORDER, MAP_FRAME

__all__ = ['main', 'build_orders']


def build_orders(heading_deg=None, rate_deg_s=None, depth_ft=None, rate_ft_s=None):
    """``[(topic, msg), ...]`` for the given orders (SI messages); ValueError on a usage error."""
    from sub_interfaces.msg import DepthOrder, HeadingOrder

    if heading_deg is None and depth_ft is None:
        raise ValueError('give --heading-deg and/or --depth-ft')
    if rate_deg_s is not None and heading_deg is None:
        raise ValueError('--rate-deg-s needs --heading-deg')
    if rate_ft_s is not None and depth_ft is None:
        raise ValueError('--rate-ft-s needs --depth-ft')
    for name, v in (
        ('--heading-deg', heading_deg),
        ('--rate-deg-s', rate_deg_s),
        ('--depth-ft', depth_ft),
        ('--rate-ft-s', rate_ft_s),
    ):
        if v is not None and not math.isfinite(v):
            raise ValueError(f'{name} must be finite, got {v!r}')
    out = []
    if heading_deg is not None:
        m = HeadingOrder(
            heading=math.radians(heading_deg),
            ramp=rate_deg_s is not None,
            rate=math.radians(rate_deg_s) if rate_deg_s is not None else 0.0,
        )
        m.header.frame_id = MAP_FRAME
        out.append((HEADING_ORDER.name, m))
    if depth_ft is not None:
        m = DepthOrder(
            depth=ft_to_m(depth_ft),
            ramp=rate_ft_s is not None,
            rate=ft_to_m(rate_ft_s) if rate_ft_s is not None else 0.0,
        )
        m.header.frame_id = MAP_FRAME
        out.append((DEPTH_ORDER.name, m))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog='sub-order', description=__doc__.split('\n\n')[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument('--heading-deg', type=float, help='ordered heading, deg (NED, clockwise from north)')
    ap.add_argument('--rate-deg-s', type=float, help='ramp rate of the heading order, deg/s (> 0)')
    ap.add_argument('--depth-ft', type=float, help='ordered depth, ft (positive down)')
    ap.add_argument('--rate-ft-s', type=float, help='ramp rate of the depth order, ft/s (> 0)')
    ap.add_argument('--at-s', type=float, default=0.0, help='time the orders take effect, s (default 0: at once)')
    ap.add_argument('--subscribers', type=int, default=1, help='readers to wait for on each topic (default 1)')
    ap.add_argument('--timeout-s', type=float, default=30.0, help='how long to wait for them, s (default 30)')
    ap.add_argument('--keep', action='store_true', help='stay until Ctrl-C (late-joining controllers get the order)')
    ap.add_argument('--action', action='store_true', help='send the orders as one goal of the /sub/order action')
    ap.add_argument('--wait', action='store_true', help='with --action: wait for the result, print the progress')
    ap.add_argument(
        '--settle-window-s',
        type=float,
        default=10.0,
        help='with --action: how long the errors must stay in their bands, s (default 10)',
    )
    args = ap.parse_args(argv)
    try:
        orders = build_orders(args.heading_deg, args.rate_deg_s, args.depth_ft, args.rate_ft_s)
        if args.wait and not args.action:
            raise ValueError('--wait needs --action')
        if not (math.isfinite(args.at_s) and args.at_s >= 0):
            raise ValueError(f'--at-s must be finite and >= 0, got {args.at_s!r}')
    except ValueError as exc:
        print(f'sub-order: {exc}', file=sys.stderr)
        return 2

    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from .graph import ORDER_WRITER
    from .stamps import set_stamp

    if args.action:
        return _send_goal(orders, args)

    rclpy.init()
    node = rclpy.create_node('sub_order')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    code = 0
    try:
        pubs = []
        for topic, msg in orders:
            set_stamp(msg.header.stamp, int(round(args.at_s * 1e9)))
            pubs.append((node.create_publisher(type(msg), topic, ORDER_WRITER.profile()), msg))
        deadline = time.monotonic() + args.timeout_s
        while not all(p.get_subscription_count() >= args.subscribers for p, _ in pubs):
            if time.monotonic() > deadline:
                missing = [p.topic_name for p, _ in pubs if p.get_subscription_count() < args.subscribers]
                print(
                    f'sub-order: no {args.subscribers} subscriber(s) on {missing} within {args.timeout_s:g} s '
                    '(is the controller running, in this ROS_DOMAIN_ID?)',
                    file=sys.stderr,
                )
                return 1
            ex.spin_once(timeout_sec=0.05)
        for p, msg in pubs:
            p.publish(msg)
        for p, msg in pubs:
            left = max(0.1, deadline - time.monotonic())
            if not p.wait_for_all_acked(Duration(seconds=left)):
                print(f'sub-order: {p.topic_name} not acknowledged within {args.timeout_s:g} s', file=sys.stderr)
                code = 1
        if code == 0:
            for topic, msg in orders:
                if topic.endswith('heading'):
                    what = f'heading {math.degrees(msg.heading):g} deg' + (
                        f' at {math.degrees(msg.rate):g} deg/s' if msg.ramp else ' (step)'
                    )
                else:
                    what = f'depth {msg.depth / 0.3048:g} ft' + (
                        f' at {msg.rate / 0.3048:g} ft/s' if msg.ramp else ' (step)'
                    )
                print(f'sent {what} on {topic}, acknowledged by {pubs[0][0].get_subscription_count()} reader(s)')
        if args.keep and code == 0:
            print('keeping the orders available for late joiners; Ctrl-C to stop', flush=True)
            ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


def _send_goal(orders, args) -> int:
    """``--action``: one goal of the order action; with ``--wait`` its progress and result."""
    import rclpy
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from sub_interfaces.action import Order

    from .graph import ORDER_ACTION

    goal = Order.Goal(settle_window=float(args.settle_window_s))
    goal.header.frame_id = MAP_FRAME
    for topic, msg in orders:
        if topic == HEADING_ORDER.name:
            goal.set_heading, goal.heading, goal.heading_rate = True, msg.heading, msg.rate if msg.ramp else 0.0
        else:
            goal.set_depth, goal.depth, goal.depth_rate = True, msg.depth, msg.rate if msg.ramp else 0.0
    rclpy.init()
    node = rclpy.create_node('sub_order')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    client = ActionClient(node, Order, ORDER_ACTION)
    last = [0.0]

    def progress(fb):
        now = time.monotonic()
        if now - last[0] >= 1.0:
            last[0] = now
            f = fb.feedback
            print(
                f'heading ref {math.degrees(f.heading_reference):.2f} deg (error {math.degrees(f.heading_error):.2f}), '
                f'depth ref {f.depth_reference / 0.3048:.1f} ft (error {f.depth_error / 0.3048:.2f}), '
                f'time to go {f.time_to_go:.1f} s',
                flush=True,
            )

    try:
        deadline = time.monotonic() + args.timeout_s
        while not client.server_is_ready():
            if time.monotonic() > deadline:
                print(
                    f'sub-order: no {ORDER_ACTION} action server within {args.timeout_s:g} s '
                    '(is the controller configured, in this ROS_DOMAIN_ID?)',
                    file=sys.stderr,
                )
                return 1
            ex.spin_once(timeout_sec=0.05)
        fut = client.send_goal_async(goal, feedback_callback=progress if args.wait else None)
        ex.spin_until_future_complete(fut, timeout_sec=args.timeout_s)
        handle = fut.result() if fut.done() else None
        if handle is None or not handle.accepted:
            print(
                'sub-order: goal rejected by the controller (its reason: controller status faults, /diagnostics)',
                file=sys.stderr,
            )
            return 1
        print('goal accepted', flush=True)
        if not args.wait:
            return 0
        res_fut = handle.get_result_async()
        ex.spin_until_future_complete(res_fut)
        res = res_fut.result()
        r = res.result
        print(
            f'result: {r.message}; settled {r.settled}, settle time {r.settle_time:.1f} s, overshoot '
            f'{math.degrees(r.heading_overshoot):.2f} deg / {r.depth_overshoot / 0.3048:.2f} ft, depth excursion '
            f'{r.depth_excursion / 0.3048:.2f} ft',
            flush=True,
        )
        return 0 if res.status == GoalStatus.STATUS_SUCCEEDED and r.settled else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    sys.exit(main())
