"""Read a recorded run (rosbag2-layout MCAP) into a :class:`~sub_autopilot.analysis.run.Run`.

No ROS is needed: the messages are decoded with mcap-ros2-support from the
``ros2msg`` schemas stored in the file, so bags written by the project's
recorder and by ``ros2 bag record`` both work; topics the analysis does not
know are ignored.

Topics used (docs/ARCHITECTURE.md):

=========================  ==============================  ==========================
topic                      type                            gives
=========================  ==============================  ==========================
/sub/state                 sub_interfaces/msg/VehicleState truth psi (unwrapped), z, u, theta
/sub/measurement           sub_interfaces/msg/Measurement  truth fallback; replay input
/sub/orders/heading        sub_interfaces/msg/HeadingOrder orders
/sub/orders/depth          sub_interfaces/msg/DepthOrder   orders
/sub/surfaces/actual       SurfaceDeflections              deflections
/sub/surfaces/command      SurfaceDeflections              commands (optional)
/sub/controller/status     ControllerStatus                references, modes (optional)
=========================  ==============================  ==========================

Time base: message header stamps, s.  Simulated time (stamps below 1e6 s) is
kept as is; wall-clock stamps (a real-time run) are shifted so that the first
truth sample is at 0 (the shift is ``meta['t_origin_s']``).

Damaged files
-------------
* A file without its footer (a recorder killed with SIGKILL) is read up to the
  last complete record; ``meta['truncated']`` is True and ``meta['warnings']``
  says so.  If nothing usable was complete, :class:`BagTruncated` is raised.
* A file that is not MCAP, or whose records are damaged while its end is intact,
  raises :class:`BagCorrupt`.
* Expected topics without messages raise :class:`BagMissingTopics` naming them.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np
import yaml

from .run import OrderEvent, Run

__all__ = ["BagError", "BagCorrupt", "BagTruncated", "BagMissingTopics", "read_bag", "scan_bag",
           "TOPICS", "RUN_METADATA_NAME"]

#: Topic -> expected ROS type.
TOPICS = {
    "/sub/state": "sub_interfaces/msg/VehicleState",
    "/sub/measurement": "sub_interfaces/msg/Measurement",
    "/sub/orders/heading": "sub_interfaces/msg/HeadingOrder",
    "/sub/orders/depth": "sub_interfaces/msg/DepthOrder",
    "/sub/surfaces/actual": "sub_interfaces/msg/SurfaceDeflections",
    "/sub/surfaces/command": "sub_interfaces/msg/SurfaceDeflections",
    "/sub/controller/status": "sub_interfaces/msg/ControllerStatus",
}

#: Name of the project's Metadata record.
RUN_METADATA_NAME = "sub_autopilot_run"

_MAGIC = b"\x89MCAP0\r\n"
_WALL_CLOCK_S = 1.0e6


class BagError(Exception):
    """A bag that cannot be analysed.  ``exit_code`` is what ``sub-analyze`` exits with."""

    exit_code = 3


class BagCorrupt(BagError):
    """Not an MCAP file, or damaged records inside a file whose end is intact."""

    exit_code = 3


class BagTruncated(BagError):
    """Truncated file with no usable data before the cut."""

    exit_code = 3


class BagMissingTopics(BagError):
    """Expected topics are absent or have no messages; ``missing`` lists them."""

    exit_code = 4

    def __init__(self, path, missing, present):
        self.missing = list(missing)
        self.present = list(present)
        super().__init__(
            f"{path}: missing topics: {', '.join(self.missing)} "
            f"(topics with messages in the bag: {', '.join(self.present) or 'none'})")


@dataclass
class BagContents:
    """What a scan of the file found (raw, before conversion to a Run)."""

    path: str
    messages: dict = field(default_factory=dict)   # topic -> list of (log_time_ns, decoded)
    types: dict = field(default_factory=dict)      # topic -> schema name (every channel)
    counts: dict = field(default_factory=dict)     # topic -> messages seen (every channel)
    metadata: dict = field(default_factory=dict)   # name -> dict (last record of each name)
    profile: str = ""
    library: str = ""
    truncated: bool = False
    warnings: list = field(default_factory=list)


def _has_intact_end(path):
    """True when the file ends with the MCAP magic (a footer was written)."""
    try:
        size = os.path.getsize(path)
        if size < 2 * len(_MAGIC):
            return False
        with open(path, "rb") as f:
            f.seek(size - len(_MAGIC))
            return f.read(len(_MAGIC)) == _MAGIC
    except OSError:
        return False


def scan_bag(path, topics=None):
    """Read every complete record of an MCAP file, decoding the messages of ``topics``.

    Parameters
    ----------
    path : str or path-like
    topics : iterable of str, optional
        Topics to decode (default :data:`TOPICS`); other channels are counted only.

    Returns
    -------
    BagContents

    Raises
    ------
    BagCorrupt, BagTruncated
    """
    from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    path = os.fspath(path)
    wanted = set(TOPICS if topics is None else topics)
    out = BagContents(path=path)
    try:
        f = open(path, "rb")
    except OSError as e:
        raise BagCorrupt(f"{path}: cannot open: {e.strerror or e}") from e
    with f:
        head = f.read(len(_MAGIC))
        if len(head) < len(_MAGIC):
            raise BagTruncated(f"{path}: {len(head)} bytes, too short to be an MCAP file "
                               "(truncated before the first record)")
        if head != _MAGIC:
            raise BagCorrupt(f"{path}: not an MCAP file (bad magic {head!r})")
        f.seek(0)
        intact = _has_intact_end(path)
        schemas, channels, decoders = {}, {}, {}
        factory = DecoderFactory()
        footer = False
        n_records = 0
        reader = StreamReader(f, validate_crcs=True)
        try:
            for rec in reader.records:
                n_records += 1
                if isinstance(rec, Header):
                    out.profile, out.library = rec.profile, rec.library
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                    sc = schemas.get(rec.schema_id)
                    out.types[rec.topic] = sc.name if sc else ""
                    out.counts.setdefault(rec.topic, 0)
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is None:
                        raise BagCorrupt(f"{path}: message on unknown channel {rec.channel_id}")
                    out.counts[ch.topic] = out.counts.get(ch.topic, 0) + 1
                    if ch.topic not in wanted:
                        continue
                    dec = decoders.get(ch.id)
                    if dec is None:
                        sc = schemas.get(ch.schema_id)
                        try:
                            dec = factory.decoder_for(ch.message_encoding, sc)
                        except Exception as e:   # schema text that mcap-ros2 cannot parse
                            raise BagCorrupt(f"{path}: topic {ch.topic}: cannot parse schema "
                                             f"{sc.name if sc else '?'}: {e}") from e
                        if dec is None:
                            raise BagCorrupt(
                                f"{path}: topic {ch.topic}: no ROS 2 decoder for encoding "
                                f"{ch.message_encoding!r} / schema "
                                f"{sc.encoding if sc else None!r}")
                        decoders[ch.id] = dec
                    try:
                        msg = dec(rec.data)
                    except Exception as e:
                        raise BagCorrupt(f"{path}: topic {ch.topic}: message at log time "
                                         f"{rec.log_time} ns does not decode: {e}") from e
                    out.messages.setdefault(ch.topic, []).append((rec.log_time, msg))
                elif isinstance(rec, Metadata):
                    out.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Footer):
                    footer = True
        except BagError:
            raise
        except Exception as e:  # McapError, struct/EOF/decode errors, zstd/lz4's own types, OSError
            kind = type(e).__name__
            if intact:
                raise BagCorrupt(f"{path}: damaged record after {n_records} complete records "
                                 f"({kind}: {e})") from e
            if n_records == 0:
                raise BagTruncated(f"{path}: truncated before the first complete record") from e
            out.truncated = True
            out.warnings.append(
                f"{path} is truncated (no footer: the recorder did not close it, e.g. it was "
                f"killed); read up to the last complete record ({n_records} records, "
                f"{sum(len(v) for v in out.messages.values())} messages decoded; stopped at "
                f"{kind}: {e})")
        if not footer and not out.truncated:
            out.truncated = True
            out.warnings.append(f"{path} has no footer (truncated); all complete records read")
    return out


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


def _scan_any(path):
    """Scan a .mcap file, or a rosbag2 bag directory (its .mcap files merged in name order)."""
    p = os.fspath(path)
    if not os.path.isdir(p):
        return scan_bag(p)
    files = sorted(f for f in os.listdir(p) if f.endswith(".mcap"))
    if not files:
        raise BagCorrupt(f"{p}: a directory without .mcap files (a rosbag2 bag in another "
                         "storage format?)")
    merged = None
    for f in files:
        bc = scan_bag(os.path.join(p, f))
        if merged is None:
            merged = bc
            merged.path = p
            continue
        for topic, items in bc.messages.items():
            merged.messages.setdefault(topic, []).extend(items)
        for topic, n in bc.counts.items():
            merged.counts[topic] = merged.counts.get(topic, 0) + n
        merged.types.update({k: v for k, v in bc.types.items() if k not in merged.types})
        merged.metadata.update(bc.metadata)
        merged.truncated |= bc.truncated
        merged.warnings.extend(bc.warnings)
    return merged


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
    bc = _scan_any(path)
    p = bc.path
    present = sorted(t for t, n in bc.counts.items() if n > 0)
    has = {t: len(bc.messages.get(t, [])) > 0 for t in TOPICS}
    missing = []
    if not (has["/sub/state"] or has["/sub/measurement"]):
        missing.append("/sub/state (or /sub/measurement)")
    if not has["/sub/surfaces/actual"]:
        missing.append("/sub/surfaces/actual")
    if not (has["/sub/orders/heading"] or has["/sub/orders/depth"]):
        missing.append("/sub/orders/heading or /sub/orders/depth")
    if missing:
        if bc.truncated:
            raise BagTruncated(f"{p}: truncated, and no messages on {', '.join(missing)} "
                               "before the cut (nothing to analyse); " + " ".join(bc.warnings))
        raise BagMissingTopics(p, missing, present)
    for topic, want in TOPICS.items():
        got = bc.types.get(topic)
        if got and got != want and has.get(topic):
            raise BagCorrupt(f"{p}: topic {topic} has type {got}, expected {want}")

    warnings = list(bc.warnings)
    meta = {"source": p, "truncated": bc.truncated, "warnings": warnings,
            "topics": dict(sorted(bc.counts.items())),
            "ignored_topics": sorted(t for t in bc.counts if t not in TOPICS)}
    if RUN_METADATA_NAME in bc.metadata:
        meta.update(_parse_run_metadata(bc.metadata[RUN_METADATA_NAME], warnings))
    else:
        warnings.append(f"no '{RUN_METADATA_NAME}' metadata record (scenario, speed, parameters "
                        "unknown)")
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
            warnings.append("/sub/state heading_unwrapped disagrees with heading; "
                            "heading unwrapped from the wrapped values instead")
            heading = np.unwrap(v[:, 0])
        depth, speed = v[:, 2], v[:, 3]
        # Pitch (theta, rad), when the recorded VehicleState definition has the field.
        pitch = (_series(items, ["pitch"])[1][:, 0] if hasattr(items[0][1], "pitch")
                 else np.zeros(0))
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
    tc, vc = _series(bc.messages.get("/sub/surfaces/command", []),
                     ["sternplane", "fairwater", "rudder"])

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
    orders, rejected = [], []
    seen = set()
    for topic, kind, fld in (("/sub/orders/heading", "heading", "heading"),
                             ("/sub/orders/depth", "depth", "depth")):
        for lt, m in bc.messages.get(topic, []):
            ts_o = _stamp(m)
            if ts_o == 0.0:
                # Unstamped ("at once"): effective at the first truth sample logged at or after
                # the order's reception (the controller's next step).
                k = int(np.searchsorted(truth_log, lt, side="left"))
                ts_o = float(t[max(0, min(k, len(t) - 1))]) + origin
            ev = OrderEvent(t=ts_o - origin, kind=kind, value=float(getattr(m, fld)),
                            ramp=bool(m.ramp), rate=float(m.rate))
            key = (round(ev.t, 9), kind, ev.value, ev.ramp, ev.rate)
            if key in seen:
                continue           # transient-local re-delivery of the same order
            seen.add(key)
            if not math.isfinite(ev.value) or (ev.ramp and not (math.isfinite(ev.rate)
                                                                 and ev.rate > 0)):
                rejected.append(ev.__dict__)
                continue
            orders.append(ev)
    orders.sort(key=lambda o: o.t)
    meta["rejected_orders"] = rejected
    if rejected:
        warnings.append(f"{len(rejected)} invalid order(s) ignored (non-finite value or ramp "
                        "rate <= 0)")

    return Run(t=t - origin, heading=heading, depth=depth, speed=speed, surfaces=surfaces,
               commands_t=tc - origin, commands=vc,
               heading_reference=vs[:, 0] if vs.size else np.zeros(0),
               depth_reference=vs[:, 1] if vs.size else np.zeros(0),
               reference_t=ts - origin if ts.size else np.zeros(0),
               orders=orders, meta=meta,
               measurements_t=tm - origin, measurements=vm,
               surfaces_actual_t=ta - origin, surfaces_actual=va, pitch=pitch)
