"""Shared helpers of the graph benchmarks (bench_sil, bench_realtime, bench_memory, bench_analysis).

Nothing here is timed by itself.  What it provides:

* :func:`acquire_domain`: a ``ROS_DOMAIN_ID`` in 1..100 held with the same ``flock`` files as
  the test harness (``/tmp/sub_autopilot_ros_domain_<id>.lock``), so a benchmark never shares a
  DDS domain with a test session or another benchmark.
* :class:`Graph`: the node graph as separate processes, started from the installed executables
  (``install/sub_autopilot/lib/sub_autopilot/<exe>``, what ``ros2 run`` starts) with the shipped
  parameter files plus overrides; each node in its own session with its log in a file; stopped
  with SIGINT (recorder last) and reaped with ``os.wait4`` so that each node's CPU time
  (user + system) and peak RSS (``ru_maxrss``) are known.  This is a benchmark's own minimal
  launcher, used when ``sub_autopilot.sil.runner`` is absent or ``--launcher bench`` is asked.
* :class:`OrderPublisher`: publishes a scenario's orders (reliable, transient_local, as the
  order topics' contract) from the benchmark process.
* :func:`bag_timing`: the wall-clock span of the stepping from a recorded bag: the recorder's
  receive times (``log_time``) of the measurements ``t_0`` and ``t_N``.  Runner-independent.
* :func:`proc_status`, :func:`descendants`: ``/proc/<pid>/status`` fields and a process tree.
"""
from __future__ import annotations

import fcntl
import os
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXE_DIR = REPO / "install" / "sub_autopilot" / "lib" / "sub_autopilot"
PARAMS = REPO / "config" / "params"
NODES = ("plant_node", "controller_node", "actuator_node", "recorder_node")

_domain_lock = None


def acquire_domain() -> int:
    """Take a free ``ROS_DOMAIN_ID`` (1..100) for this process's lifetime and export it."""
    global _domain_lock
    if _domain_lock is not None:
        return int(os.environ["ROS_DOMAIN_ID"])
    start = 1 + os.getpid() % 100
    for i in range(100):
        d = 1 + (start + i - 1) % 100
        f = open(f"/tmp/sub_autopilot_ros_domain_{d}.lock", "a+")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _domain_lock = f
        os.environ["ROS_DOMAIN_ID"] = str(d)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="bench_roslog_"))
        return d
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..100 (all held by other sessions)")


def loadavg() -> str:
    """The 1/5/15-minute load averages, as printed beside every figure."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def proc_status(pid: int, keys=("VmRSS", "VmHWM")) -> dict:
    """Selected fields of ``/proc/<pid>/status`` in kB ({} if the process is gone)."""
    out = {}
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                k, _, v = line.partition(":")
                if k in keys:
                    out[k] = int(v.split()[0])
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        pass
    return out


def proc_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process (``/proc/<pid>/stat``), NaN if gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        tck = os.sysconf("SC_CLK_TCK")
        return (int(fields[11]) + int(fields[12])) / tck
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return float("nan")


def proc_cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace").strip()
    except (FileNotFoundError, ProcessLookupError):
        return ""


def descendants(pid: int) -> list:
    """PIDs of every live descendant of ``pid`` (from ``/proc/*/stat`` parent links)."""
    children = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for c in children.get(p, []):
            out.append(c)
            todo.append(c)
    return out


def node_name_of(cmdline: str):
    for n in NODES:
        if n in cmdline:
            return n.replace("_node", "")
    return None


class Graph:
    """The node graph as separate processes (see the module docstring).

    Parameters
    ----------
    mode : {"lockstep", "realtime"}
    speed_kt, duration_s, period_s : plant/controller settings (duration 0: no end)
    bag_path : path or None (None: no recorder)
    log_dir : where each node's stdout/stderr goes
    extra : {node: {param: value}} further overrides
    """

    def __init__(self, mode="lockstep", speed_kt=20.0, duration_s=600.0, period_s=0.1, bag_path=None,
                 log_dir=None, extra=None, scenario="step"):
        self.mode = mode
        self.bag_path = Path(bag_path) if bag_path else None
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix="bench_graph_"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        rec = self.bag_path is not None
        lock = mode == "lockstep"
        common = {"time_mode": mode, "use_sim_time": lock, "period_s": period_s}
        self.params = {
            "plant": dict(common, speed_kt=float(speed_kt), duration_s=float(duration_s),
                          lockstep_wait_measurement_subscribers=1 + rec,
                          lockstep_wait_state_subscribers=1 + rec),
            "controller": dict(common, lockstep_wait_subscribers=1 + rec),
            "actuator": dict(common, lockstep_wait_subscribers=2 + rec),
        }
        if rec:
            self.params["recorder"] = {"bag_path": str(self.bag_path), "scenario": scenario,
                                       "speed_kt": float(speed_kt), "use_sim_time": False}
        for node, kv in (extra or {}).items():
            self.params.setdefault(node, {}).update(kv)
        self.procs = {}
        self.usage = {}
        self.returncodes = {}

    @staticmethod
    def _fmt(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        return repr(v) if isinstance(v, float) else str(v)

    def start(self):
        """Start the recorder first (so it is matched before t = 0), then the rest."""
        missing = [n for n in NODES if not (EXE_DIR / n).exists()]
        if missing:
            raise RuntimeError(f"not installed: {missing} under {EXE_DIR}; run scripts/setup.sh")
        for node in ("recorder", "actuator", "controller", "plant"):
            if node not in self.params:
                continue
            cmd = [str(EXE_DIR / f"{node}_node"), "--ros-args", "--params-file", str(PARAMS / f"{node}.yaml")]
            for k, v in self.params[node].items():
                cmd += ["-p", f"{k}:={self._fmt(v)}"]
            log = open(self.log_dir / f"{node}.log", "w")
            self.procs[node] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                                start_new_session=True, env=os.environ.copy())
            log.close()
        return self

    def log(self, node) -> str:
        try:
            return (self.log_dir / f"{node}.log").read_text(errors="replace")
        except FileNotFoundError:
            return ""

    def wait_log(self, node, text, timeout_s, poll_s=0.05):
        """Wall time (time.monotonic) when ``text`` first appears in the node's log, or None."""
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if text in self.log(node):
                return time.monotonic()
            for n, p in self.procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f"{n} exited with code {p.returncode}:\n{self.log(n)[-3000:]}")
            time.sleep(poll_s)
        return None

    def pids(self) -> dict:
        return {n: p.pid for n, p in self.procs.items()}

    def stop(self, timeout_s=20.0):
        """SIGINT every node (recorder last), reap with wait4: self.usage[node] = rusage."""
        order = [n for n in ("plant", "controller", "actuator", "recorder") if n in self.procs]
        for n in order:
            p = self.procs[n]
            if n == "recorder":
                for m in order[:-1]:
                    self._reap(m, timeout_s)
            if p.returncode is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        for n in order:
            self._reap(n, timeout_s)
        return self.usage

    def _reap(self, n, timeout_s):
        p = self.procs[n]
        if n in self.usage:
            return
        t_end = time.monotonic() + timeout_s
        while True:
            try:
                pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            except ChildProcessError:
                self.usage[n] = None
                return
            if pid:
                p.returncode = os.waitstatus_to_exitcode(status)
                self.returncodes[n] = p.returncode
                self.usage[n] = ru
                return
            if time.monotonic() > t_end:
                for sig in (signal.SIGTERM, signal.SIGKILL):
                    try:
                        os.killpg(p.pid, sig)
                    except ProcessLookupError:
                        pass
                    time.sleep(1.0)
                t_end = time.monotonic() + 10
            time.sleep(0.05)


class OrderPublisher:
    """Publishes a scenario's orders from this process (private rclpy context, spinning thread)."""

    def __init__(self, scenario):
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from sub_interfaces.msg import DepthOrder as DepthMsg
        from sub_interfaces.msg import HeadingOrder as HeadingMsg

        from sub_autopilot import node_common as nc
        from sub_autopilot.orders import DepthOrder
        from sub_sim.units import ft_to_m

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("bench_orders", context=self.ctx)
        self.pub_h = self.node.create_publisher(HeadingMsg, "/sub/orders/heading", nc.qos_order())
        self.pub_d = self.node.create_publisher(DepthMsg, "/sub/orders/depth", nc.qos_order())
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()
        for o in scenario.orders:
            if isinstance(o, DepthOrder):
                m = DepthMsg(depth=ft_to_m(o.depth_ft), ramp=bool(o.ramp), rate=ft_to_m(o.rate_ft_s))
                pub = self.pub_d
            else:
                m = HeadingMsg(heading=float(o.heading_rad), ramp=bool(o.ramp), rate=float(o.rate_rad_s))
                pub = self.pub_h
            m.header.frame_id = "map_ned"
            nc.set_stamp(m.header.stamp, int(round(o.t * 1e9)))
            pub.publish(m)

    def close(self):
        self.ex.shutdown()
        self.thread.join(timeout=5)
        self.node.destroy_node()
        import rclpy
        rclpy.shutdown(context=self.ctx)


def _cdr_stamp_ns(data: bytes) -> int:
    """Header stamp of a CDR message that starts with ``std_msgs/Header`` (4-byte encapsulation)."""
    sec, nsec = struct.unpack_from("<iI", data, 4)
    return sec * 1_000_000_000 + nsec


def bag_messages(path, topics=None):
    """(topic, log_time ns, publish_time ns, stamp ns or None, size bytes) of every message."""
    sys.path.insert(0, str(REPO))
    from sub_autopilot import bagio
    stamped = {"/sub/measurement", "/sub/state", "/sub/surfaces/command", "/sub/surfaces/actual",
               "/sub/controller/status", "/sub/orders/heading", "/sub/orders/depth"}
    for m in bagio.iter_messages(path):
        if topics is not None and m.topic not in topics:
            continue
        d = m.message.data
        st = _cdr_stamp_ns(d) if m.topic in stamped else None
        yield m.topic, m.message.log_time, m.message.publish_time, st, len(d)


def bag_timing(path, period_s=0.1):
    """Stepping span from the recorder's receive times of the measurements (first of each stamp).

    Returns dict: n_periods, span_s (log_time of the first t_N measurement minus that of t_0),
    period_cost_ms, and the per-period wall increments' p50/p99/max (ms), counts per topic.
    """
    import numpy as np
    first = {}
    counts = {}
    sizes = {}
    for topic, log_ns, _pub, st, size in bag_messages(path):
        counts[topic] = counts.get(topic, 0) + 1
        sizes[topic] = sizes.get(topic, 0) + size
        if topic == "/sub/measurement" and st is not None and st not in first:
            first[st] = log_ns
    if len(first) < 2:
        raise RuntimeError(f"{path}: fewer than two measurements recorded")
    stamps = np.array(sorted(first))
    t = np.array([first[s] for s in stamps], dtype=float) * 1e-9
    n = int(round((stamps[-1] - stamps[0]) * 1e-9 / period_s))
    span = t[-1] - t[0]
    inc = np.diff(t) * 1e3
    return {"n_periods": n, "measurements": len(stamps), "span_s": span, "period_cost_ms": 1e3 * span / n,
            "period_p50_ms": float(np.percentile(inc, 50)), "period_p99_ms": float(np.percentile(inc, 99)),
            "period_max_ms": float(inc.max()), "sim_s": n * period_s, "counts": counts, "bytes": sizes}
