"""Shared helpers of the graph benchmarks (bench_sil, bench_realtime, bench_memory, bench_analysis).

Nothing here is timed by itself.  The graph is always started by the graph engineer's runner
(:func:`sub_autopilot.sil.runner.run`: the installed executables as separate processes, the
shipped parameter files plus the run's overrides, a ROS domain of its own).  What is here:

* :func:`bag_timing`: the wall-clock span of the stepping, from the recorded bag.  The recorder
  stores the sender's DDS source timestamp (wall clock at ``publish()``) as ``publish_time``;
  the plant's publications of the measurements stamped ``t_0`` and ``t_N`` bound the stepping,
  so start-up, discovery and shut-down are excluded, whatever launched the graph.
  (``log_time`` is the recorder's receive time on the ROS clock: simulated time in lockstep.)
* :class:`ProcSampler`: VmRSS / VmHWM (``/proc/<pid>/status``) and CPU time (``/proc/<pid>/stat``)
  of every node process below this one, sampled in a thread.
* :func:`loadavg`: printed beside every figure (the machine is shared).
"""

from __future__ import annotations

import os
import struct
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
NODES = ("plant_node", "controller_node", "actuator_node", "recorder_node")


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
    """'plant', 'controller', 'actuator' or 'recorder' for a node's command line, else None."""
    for n in NODES:
        if f"/{n} " in cmdline + " ":
            return n.replace("_node", "")
    return None


class ProcSampler:
    """Samples every node process below this one (``/proc``) every ``period_s`` in a thread.

    ``samples[node]`` is a list of (wall time.time() s, pid, VmRSS kB, VmHWM kB, CPU s); a node that is
    restarted appears with a new pid.  Sampling costs one ``/proc`` scan per period.
    """

    def __init__(self, period_s=1.0, root_pid=None):
        import threading

        self.period_s = period_s
        self.root = root_pid or os.getpid()
        self.samples = {}
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)

    def start(self):
        self.thread.start()
        return self

    def sample(self):
        now = time.time()
        for pid in descendants(self.root):
            name = node_name_of(proc_cmdline(pid))
            if name is None:
                continue
            st = proc_status(pid)
            if not st:
                continue
            self.samples.setdefault(name, []).append(
                (now, pid, st.get("VmRSS", 0), st.get("VmHWM", 0), proc_cpu_s(pid))
            )

    def _loop(self):
        while not self._stop.is_set():
            self.sample()
            self._stop.wait(self.period_s)

    def stop(self):
        self._stop.set()
        self.thread.join(timeout=10)
        return self.samples

    def cpu_rate(self, t0, t1):
        """{node: (CPU s, wall s)} between its first and last samples inside [t0, t1] (time.time())."""
        out = {}
        for n, ss in self.samples.items():
            ok = [s for s in ss if t0 <= s[0] <= t1]
            if len(ok) >= 2 and ok[0][1] == ok[-1][1]:
                out[n] = (ok[-1][4] - ok[0][4], ok[-1][0] - ok[0][0])
        return out


def _cdr_stamp_ns(data: bytes) -> int:
    """Header stamp of a CDR message that starts with ``std_msgs/Header`` (4-byte encapsulation)."""
    sec, nsec = struct.unpack_from("<iI", data, 4)
    return sec * 1_000_000_000 + nsec


def bag_messages(path, topics=None):
    """(topic, log_time ns, publish_time ns, stamp ns or None, size bytes) of every message."""
    sys.path.insert(0, str(REPO))
    from sub_autopilot import bagio

    stamped = {
        "/sub/measurement",
        "/sub/state",
        "/sub/surfaces/command",
        "/sub/surfaces/actual",
        "/sub/controller/status",
        "/sub/orders/heading",
        "/sub/orders/depth",
    }
    storage, files = bagio.bag_files(path)  # a bag directory (every split file) or one .mcap
    for m in (m for f in files for m in bagio.iter_messages(f)):
        if topics is not None and m.topic not in topics:
            continue
        d = m.message.data
        st = _cdr_stamp_ns(d) if m.topic in stamped else None
        yield m.topic, m.message.log_time, m.message.publish_time, st, len(d)


def bag_timing(path, period_s=0.1, topic="/sub/measurement"):
    """Stepping span from the sender's publish times of ``topic`` (first message of each stamp).

    Returns dict: n_periods, span_s (publish time of the t_N message minus that of t_0),
    period_cost_ms (span / N), the per-period increments' p50/p99/max (ms), sim_s, and the
    message counts and CDR bytes per topic.
    """
    import numpy as np

    first = {}
    counts = {}
    sizes = {}
    for tp, _log_ns, pub_ns, st, size in bag_messages(path):
        counts[tp] = counts.get(tp, 0) + 1
        sizes[tp] = sizes.get(tp, 0) + size
        if tp == topic and st is not None and st not in first:
            first[st] = pub_ns
    if len(first) < 2:
        raise RuntimeError(f"{path}: fewer than two {topic} messages recorded")
    if not all(first.values()):
        raise RuntimeError(f"{path}: {topic} messages carry no publish_time (source timestamp)")
    stamps = np.array(sorted(first))
    t = np.array([first[s] for s in stamps], dtype=float) * 1e-9
    n = int(round((stamps[-1] - stamps[0]) * 1e-9 / period_s))
    span = float(t[-1] - t[0])
    inc = np.diff(t) * 1e3
    return {
        "n_periods": n,
        "messages": int(len(stamps)),
        "span_s": span,
        "period_cost_ms": 1e3 * span / n,
        "period_p50_ms": float(np.percentile(inc, 50)),
        "period_p99_ms": float(np.percentile(inc, 99)),
        "period_max_ms": float(inc.max()),
        "sim_s": n * period_s,
        "counts": counts,
        "bytes": sizes,
        "t0_wall": float(t[0]),
        "t1_wall": float(t[-1]),
    }
