"""Read a recorded run (a rosbag2 bag) into a :class:`~sub_autopilot.analysis.run.Run`.

No ROS is needed: :func:`sub_autopilot.bagio.scan` reads the bag (a ``.mcap`` or
``.db3`` file or a bag directory) and decodes the messages from the definitions
stored in it, so bags written by the project's recorder and by ``ros2 bag record``
both work; topics the analysis does not know are ignored.

Topics used (docs/ARCHITECTURE.md):

=========================  ==============================  ==========================
topic                      type                            gives
=========================  ==============================  ==========================
/sub/state                 sub_interfaces/msg/VehicleState truth psi (unwrapped), z, u, theta
/sub/measurement           sub_interfaces/msg/Measurement  truth fallback; replay input
/sub/orders/accepted       AcceptedOrder                   orders (the ones the controller accepted)
/sub/orders/heading        sub_interfaces/msg/HeadingOrder orders of a bag without the above
/sub/orders/depth          sub_interfaces/msg/DepthOrder   orders of a bag without the above
/sub/surfaces/actual       SurfaceDeflections              deflections
/sub/surfaces/command      SurfaceDeflections              commands (optional)
/sub/controller/status     ControllerStatus                references, modes (optional)
=========================  ==============================  ==========================

The table is :data:`sub_autopilot.graph.ANALYSIS_TOPICS` (the graph's contract).

Orders: the controller's ``/sub/orders/accepted`` when the bag has it (each order once per
identity: the controller and the keeper both publish it); a bag from before that topic
existed falls back to the order topics, minus what is obviously invalid (non-finite, a ramp
rate <= 0), and ``meta['warnings']`` says so (the controller's envelope and frame checks
cannot be replayed from the bag).

Completeness (``meta['complete']``, ``meta['completeness']``): a bag is complete when it was
closed properly (not truncated) and its truth covers the ``duration_s`` of its run
description (the plant's parameter; 0 or none: an open-ended run, judged on what it holds).

Time base: message header stamps, s.  Simulated time (stamps below 1e6 s) is
kept as is; wall-clock stamps (a real-time run) are shifted so that the first
truth sample is at 0 (the shift is ``meta['t_origin_s']``).

Damaged files (errors: the :class:`~sub_autopilot.bagio.BagError` family of bagio)
-----------------------------------------------------------------------------------
* A file without its footer (a recorder killed with SIGKILL) is read up to the
  last complete record; ``meta['truncated']`` is True and ``meta['warnings']``
  says so.  If nothing usable was complete, :class:`BagTruncated` is raised.
* A file that is not MCAP, or whose records are damaged while its end is intact,
  raises :class:`BagCorrupt`.
* Expected topics without messages raise :class:`BagMissingTopics` naming them.
"""

from __future__ import annotations

import math

import numpy as np
import yaml

from .. import bagio, graph
from ..bagio import BagContents, BagCorrupt, BagError, BagMissingTopics, BagTruncated  # noqa: F401
from .run import OrderEvent, Run

__all__ = [
    "BagError",
    "BagCorrupt",
    "BagTruncated",
    "BagMissingTopics",
    "read_bag",
    "scan_bag",
    "TOPICS",
    "RUN_METADATA_NAME",
]

#: Topic -> expected ROS type (the graph's contract).
TOPICS = dict(graph.ANALYSIS_TOPICS)
ACCEPTED = graph.ACCEPTED_ORDER.name

#: Name of the project's Metadata record.
RUN_METADATA_NAME = bagio.RUN_METADATA_NAME

_WALL_CLOCK_S = 1.0e6


def scan_bag(path, topics=None):
    """:func:`sub_autopilot.bagio.scan` of ``path`` decoding ``topics`` (default :data:`TOPICS`).

    The run description is the ``sub_autopilot_run`` record, or where a conversion dropped
    MCAP metadata (sqlite3, rosbags-convert), the last ``/sub/run_info`` message.
    """
    bc = bagio.scan(path, set(TOPICS if topics is None else topics) | {bagio.RUN_INFO_TOPIC})
    infos = bc.messages.pop(bagio.RUN_INFO_TOPIC, [])
    if infos and RUN_METADATA_NAME not in bc.metadata:
        bc.metadata[RUN_METADATA_NAME] = bagio.run_info_record(infos[-1][1])
    return bc


# --------------------------------------------------------------------------- conversion


def _stamp(msg):
    s = msg.header.stamp
    return s.sec + s.nanosec * 1e-9


def _series(items, fields):
    """Sort (stamp, values) by stamp, dropping duplicate stamps (the last one wins)."""
    if not items:
        return np.zeros(0), np.zeros((0, len(fields)))
    t = np.array([_stamp(m) for _, m in items])
    v = np.array([[float(getattr(m, f)) for f in fields] for _, m in items])
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.append(np.diff(t) > 0, True)
    return t[keep], v[keep]


def _zoh(t_src, v_src, t_eval):
    """Zero-order hold of ``v_src`` (k, c) onto ``t_eval``; before the first sample, the first."""
    idx = np.searchsorted(t_src, t_eval, side="right") - 1
    return v_src[np.clip(idx, 0, len(t_src) - 1)]


def _parse_run_metadata(md, warnings):
    meta = {}
    for k, v in md.items():
        meta[k] = v
    if "speed_kt" in md:
        try:
            meta["speed_kt"] = float(md["speed_kt"])
        except ValueError:
            warnings.append(f"metadata speed_kt {md['speed_kt']!r} is not a number")
            meta.pop("speed_kt")
    if "parameters" in md:
        try:
            meta["parameters"] = yaml.safe_load(md["parameters"]) or {}
        except yaml.YAMLError as e:
            warnings.append(f"metadata parameters are not YAML: {e}")
            meta["parameters"] = {}
    return meta


def read_bag(path):
    """Read a bag (a .mcap file, or a rosbag2 bag directory) into a :class:`Run` (SI units).

    ``run.meta`` holds the ``sub_autopilot_run`` metadata (``scenario``,
    ``speed_kt`` float, ``parameters`` parsed YAML, ``git_revision``) when present,
    plus ``source`` (the path), ``truncated``, ``warnings``, ``truth_topic``,
    ``topics`` (message count per topic, every channel), ``ignored_topics``,
    ``rejected_orders`` (non-finite values or ramps with rate <= 0, not in
    ``run.orders``), ``t_origin_s``, ``status_modes_s`` (time per controller
    mode) and ``faults`` (every fault string the controller reported).

    Raises
    ------
    BagCorrupt, BagTruncated, BagMissingTopics
    """
    bc = scan_bag(path)
    p = bc.path
    present = sorted(t for t, n in bc.counts.items() if n > 0)
    has = {t: len(bc.messages.get(t, [])) > 0 for t in TOPICS}
    missing = []
    if not (has["/sub/state"] or has["/sub/measurement"]):
        missing.append("/sub/state (or /sub/measurement)")
    if not has["/sub/surfaces/actual"]:
        missing.append("/sub/surfaces/actual")
    if not (has["/sub/orders/heading"] or has["/sub/orders/depth"] or has[ACCEPTED]):
        missing.append("/sub/orders/accepted, /sub/orders/heading or /sub/orders/depth")
    if missing:
        if bc.truncated:
            raise BagTruncated(
                f"{p}: truncated, and no messages on {', '.join(missing)} "
                "before the cut (nothing to analyse); " + " ".join(bc.warnings)
            )
        raise BagMissingTopics(p, missing, present)
    for topic, want in TOPICS.items():
        got = bc.types.get(topic)
        if got and got != want and has.get(topic):
            raise BagCorrupt(f"{p}: topic {topic} has type {got}, expected {want}")

    warnings = list(bc.warnings)
    meta = {
        "source": p,
        "truncated": bc.truncated,
        "warnings": warnings,
        "topics": dict(sorted(bc.counts.items())),
        "ignored_topics": sorted(t for t in bc.counts if t not in TOPICS and t != bagio.RUN_INFO_TOPIC),
    }
    if RUN_METADATA_NAME in bc.metadata:
        meta.update(_parse_run_metadata(bc.metadata[RUN_METADATA_NAME], warnings))
    else:
        warnings.append(
            f"no run description (no {bagio.RUN_INFO_TOPIC} message, no "
            f"'{RUN_METADATA_NAME}' metadata record): scenario, speed, parameters unknown"
        )
    if "rosbag2" in bc.metadata:
        meta["rosbag2_metadata"] = True

    # Truth.
    if has["/sub/state"]:
        meta["truth_topic"] = "/sub/state"
        items = bc.messages["/sub/state"]
        t, v = _series(items, ["heading", "heading_unwrapped", "depth", "u"])
        heading = v[:, 1]
        from sub_sim.units import wrap_angle

        if np.max(np.abs(wrap_angle(heading - v[:, 0]))) > 1e-6:
            warnings.append(
                "/sub/state heading_unwrapped disagrees with heading; heading unwrapped from the wrapped values instead"
            )
            heading = np.unwrap(v[:, 0])
        depth, speed = v[:, 2], v[:, 3]
        # Pitch (theta, rad), when the recorded VehicleState definition has the field.
        pitch = _series(items, ["pitch"])[1][:, 0] if hasattr(items[0][1], "pitch") else np.zeros(0)
    else:
        meta["truth_topic"] = "/sub/measurement"
        warnings.append("no /sub/state: truth taken from /sub/measurement (sensor noise included)")
        t, v = _series(bc.messages["/sub/measurement"], ["heading", "depth", "speed"])
        heading, depth, speed = np.unwrap(v[:, 0]), v[:, 1], v[:, 2]
        pitch = np.zeros(0)
    origin = float(t[0]) if t[0] > _WALL_CLOCK_S else 0.0
    meta["t_origin_s"] = origin
    truth_log = np.array(sorted(lt for lt, _ in bc.messages[meta["truth_topic"]]), float)

    tm, vm = _series(bc.messages.get("/sub/measurement", []), ["heading", "depth", "speed"])
    ta, va = _series(bc.messages["/sub/surfaces/actual"], ["sternplane", "fairwater", "rudder"])
    surfaces = _zoh(ta, va, t)
    tc, vc = _series(bc.messages.get("/sub/surfaces/command", []), ["sternplane", "fairwater", "rudder"])

    # Controller status: references, modes, faults.
    st_items = bc.messages.get("/sub/controller/status", [])
    ts, vs = _series(st_items, ["heading_reference", "depth_reference"])
    modes, faults = {}, []
    if st_items:
        st_sorted = sorted(st_items, key=lambda it: _stamp(it[1]))
        stamps = np.array([_stamp(m) for _, m in st_sorted])
        dts = np.append(np.diff(stamps), np.median(np.diff(stamps)) if len(stamps) > 1 else 0.0)
        for (_, m), dt in zip(st_sorted, dts):
            modes[m.mode] = modes.get(m.mode, 0.0) + float(dt)
            for fl in m.faults:
                if fl not in faults:
                    faults.append(fl)
    meta["status_modes_s"] = modes
    meta["faults"] = faults

    # Orders.
    if has[ACCEPTED]:
        orders, rejected = _accepted_orders(bc.messages[ACCEPTED], truth_log, t, origin), []
        meta["orders_from"] = ACCEPTED
    else:
        orders, rejected = _topic_orders(bc, truth_log, t, origin)
        meta["orders_from"] = "/sub/orders/heading, /sub/orders/depth"
        warnings.append(
            f"no {ACCEPTED} (a bag from before the controller published its accepted orders): orders taken "
            "from the order topics; only non-finite values and ramp rates <= 0 are left out, the "
            "controller's other rejections (envelope, frame, stamp) cannot be told from the bag"
        )
    meta["rejected_orders"] = rejected
    if rejected:
        warnings.append(f"{len(rejected)} invalid order(s) ignored (non-finite value or ramp rate <= 0)")
    meta.update(_completeness(bc.truncated, meta, t - origin))

    return Run(
        t=t - origin,
        heading=heading,
        depth=depth,
        speed=speed,
        surfaces=surfaces,
        commands_t=tc - origin,
        commands=vc,
        heading_reference=vs[:, 0] if vs.size else np.zeros(0),
        depth_reference=vs[:, 1] if vs.size else np.zeros(0),
        reference_t=ts - origin if ts.size else np.zeros(0),
        orders=orders,
        meta=meta,
        measurements_t=tm - origin,
        measurements=vm,
        surfaces_actual_t=ta - origin,
        surfaces_actual=va,
        pitch=pitch,
    )


def _effective(m, lt, truth_log, t, origin):
    """An order's effective time, s from the origin: its stamp, or (stamp 0, "at once") the first
    truth sample logged at or after its reception (the controller's next step)."""
    ts_o = _stamp(m)
    if ts_o == 0.0:
        k = int(np.searchsorted(truth_log, lt, side="left"))
        ts_o = float(t[max(0, min(k, len(t) - 1))]) + origin
    return ts_o - origin


def _accepted_orders(items, truth_log, t, origin):
    """The orders of ``/sub/orders/accepted``: one per (source, source_id, axis), the first
    accepted (a copy from the keeper, or an order accepted again after a restart, is the same order)."""
    first = {}
    for lt, m in items:
        acc = m.accepted.sec * 1_000_000_000 + m.accepted.nanosec
        for kind, on, val, ramp, rate in (
            ("heading", m.set_heading, m.heading, m.heading_ramp, m.heading_rate),
            ("depth", m.set_depth, m.depth, m.depth_ramp, m.depth_rate),
        ):
            if not on:
                continue
            key = (m.source, m.source_id, kind)
            ev = OrderEvent(
                t=_effective(m, lt, truth_log, t, origin),
                kind=kind,
                value=float(val),
                ramp=bool(ramp),
                rate=float(rate),
            )
            if key not in first or acc < first[key][0]:
                first[key] = (acc, ev)
    return sorted((ev for _, ev in first.values()), key=lambda o: o.t)


def _topic_orders(bc, truth_log, t, origin):
    """The orders of the order topics (a bag without the accepted orders)."""
    orders, rejected = [], []
    seen = set()
    for topic, kind, fld in (("/sub/orders/heading", "heading", "heading"), ("/sub/orders/depth", "depth", "depth")):
        for lt, m in bc.messages.get(topic, []):
            ev = OrderEvent(
                t=_effective(m, lt, truth_log, t, origin),
                kind=kind,
                value=float(getattr(m, fld)),
                ramp=bool(m.ramp),
                rate=float(m.rate),
            )
            key = (round(ev.t, 9), kind, ev.value, ev.ramp, ev.rate)
            if key in seen:
                continue  # transient-local re-delivery of the same order
            seen.add(key)
            if not math.isfinite(ev.value) or (ev.ramp and not (math.isfinite(ev.rate) and ev.rate > 0)):
                rejected.append(ev.__dict__)
                continue
            orders.append(ev)
    orders.sort(key=lambda o: o.t)
    return orders, rejected


def planned_duration_s(meta):
    """The run's planned duration from its run description (the plant's ``duration_s``, else
    the controller's), s; None for an open-ended run (0) or when the bag does not say."""
    params = meta.get("parameters")
    if not isinstance(params, dict):
        return None
    for node in ("plant", "controller"):
        v = (params.get(node) or {}).get("duration_s") if isinstance(params.get(node), dict) else None
        try:
            v = float(v)
        except (TypeError, ValueError):
            continue
        if math.isfinite(v) and v > 0.0:
            return v
        if v == 0.0:
            return None
    return None


def _completeness(truncated, meta, t):
    """``complete`` and ``completeness`` (a sentence for the report) of a bag (module text)."""
    end = float(t[-1]) if len(t) else 0.0
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    planned = planned_duration_s(meta)
    out = {"planned_duration_s": planned, "data_end_s": end, "open_ended": planned is None}
    if truncated:
        out["complete"] = False
        out["completeness"] = f"incomplete: the bag was not closed properly (truncated); data up to {end:.1f} s"
    elif planned is not None and end < planned - 1.5 * dt - 1e-6:
        out["complete"] = False
        out["completeness"] = (
            f"incomplete: the data ends at {end:.1f} s of the run's {planned:g} s ({100.0 * end / planned:.0f} %)"
        )
    else:
        out["complete"] = True
        out["completeness"] = (
            f"complete: closed properly, covers the run's {planned:g} s"
            if planned is not None
            else f"open-ended run (no duration in its run description): judged on what the bag holds ({end:.1f} s)"
        )
    return out
