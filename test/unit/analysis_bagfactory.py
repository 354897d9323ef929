"""Write small MCAP bags for the analysis tests (no ROS needed).

Bags are written with mcap-ros2-support's writer, rosbag2 layout (profile
``ros2``, ``ros2msg`` schemas with ``====`` MSG: separators for nested types,
CDR messages), from the project's own ``sub_interfaces/msg/*.msg`` and the
standard ``std_msgs/Header`` and ``builtin_interfaces/Time`` definitions.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import yaml
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

REPO = Path(__file__).resolve().parents[2]
MSG_DIR = REPO / "sub_interfaces" / "msg"

# The standard definitions (field lines of std_msgs/Header and builtin_interfaces/Time).
_STANDARD = {
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
}
_PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}


def _msg_text(full):
    if full in _STANDARD:
        return _STANDARD[full]
    pkg, _, name = full.split("/")
    assert pkg == "sub_interfaces", full
    return (MSG_DIR / f"{name}.msg").read_text()


def _deps(full):
    pkg = full.split("/")[0]
    out = []
    for line in _msg_text(full).splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        typ = line.split()[0].split("[")[0]
        if typ in _PRIMITIVES:
            continue
        if "/" in typ:
            p, n = typ.split("/")[0], typ.split("/")[-1]
            out.append(f"{p}/msg/{n}")
        else:
            out.append(f"{pkg}/msg/{typ}")
    return out


def schema_text(full):
    """Full ros2msg schema text of ``pkg/msg/Type``: its .msg, then every nested type once."""
    text = _msg_text(full)
    done = {full}

    def visit(t):
        nonlocal text
        for d in _deps(t):
            if d in done:
                continue
            done.add(d)
            text += "\n" + "=" * 80 + "\nMSG: " + d + "\n" + _msg_text(d)
            visit(d)

    visit(full)
    return text


def _hdr(t):
    sec = int(math.floor(t))
    return NS(stamp=NS(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1000000000), frame_id="map_ned")


def _defl(v):
    return {"header": None, "sternplane": float(v[0]), "fairwater": float(v[1]), "rudder": float(v[2])}


def write_bag(
    path,
    t,
    heading,
    depth,
    speed,
    surfaces,
    orders,
    *,
    commands=None,
    references=None,
    meta=None,
    topics=None,
    measurement_noise=None,
    chunk_size=4096,
    compression=CompressionType.NONE,
    extra_topic=False,
    clock_start_s=0.0,
    pitch=None,
):
    """Write a run to ``path``.

    Parameters
    ----------
    t, heading, depth, speed : (n,) arrays, s, rad (unwrapped), m, m/s
    surfaces : (n, 3) rad, actual [sternplane, fairwater, rudder]
    orders : list of dicts {t, kind, value (rad or m), ramp, rate}
    commands : (n, 3) rad, optional (published on /sub/surfaces/command at ``t``)
    references : (n, 2) [heading rad, depth m], optional (on /sub/controller/status)
    meta : dict for the ``sub_autopilot_run`` metadata record (values str()-ed;
        ``parameters`` YAML-dumped); None writes no record
    topics : set of topic names to write (default all the above)
    extra_topic : also write an unrelated /chatter topic (std_msgs/Header) to be ignored
    clock_start_s : messages stamped before this are logged at time 0 (a recorder on sim
        time before its first /clock message)
    pitch : (n,) rad, optional, the VehicleState ``pitch`` (default 0)
    """
    from sub_sim.units import wrap_angle

    all_topics = {"/sub/state", "/sub/measurement", "/sub/surfaces/actual", "/sub/orders/heading", "/sub/orders/depth"}
    if commands is not None:
        all_topics.add("/sub/surfaces/command")
    if references is not None:
        all_topics.add("/sub/controller/status")
    topics = all_topics if topics is None else set(topics)
    types = {
        "/sub/state": "VehicleState",
        "/sub/measurement": "Measurement",
        "/sub/surfaces/actual": "SurfaceDeflections",
        "/sub/surfaces/command": "SurfaceDeflections",
        "/sub/orders/heading": "HeadingOrder",
        "/sub/orders/depth": "DepthOrder",
        "/sub/controller/status": "ControllerStatus",
    }
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=compression)
        schemas = {}

        def sch(name):
            full = f"sub_interfaces/msg/{name}"
            if full not in schemas:
                schemas[full] = w.register_msgdef(full, schema_text(full))
            return schemas[full]

        if meta is not None:
            md = {k: (yaml.safe_dump(v) if k == "parameters" else str(v)) for k, v in meta.items()}
            w.add_metadata("sub_autopilot_run", md)
        if extra_topic:
            hs = w.register_msgdef("std_msgs/msg/Header", schema_text("std_msgs/msg/Header"))
        ev = sorted(orders, key=lambda o: o["t"])
        k = 0
        for i, ti in enumerate(t):
            ns = int(round(ti * 1e9)) + 1 if ti >= clock_start_s else 0
            while k < len(ev) and ev[k]["t"] <= ti + 1e-12:
                o = ev[k]
                topic = f"/sub/orders/{o['kind']}"
                if topic in topics:
                    msg = {
                        "header": _hdr(o["t"]),
                        o["kind"]: float(o["value"]),
                        "ramp": bool(o.get("ramp", False)),
                        "rate": float(o.get("rate", 0.0)),
                    }
                    w.write_message(topic, sch(types[topic]), msg, log_time=ns, publish_time=ns)
                k += 1
            h = _hdr(ti)
            d = _defl(surfaces[i])
            d["header"] = h
            if "/sub/state" in topics:
                msg = {
                    "header": h,
                    "u": float(speed[i]),
                    "v": 0.0,
                    "w": 0.0,
                    "p": 0.0,
                    "q": 0.0,
                    "r": 0.0,
                    "roll": 0.0,
                    "pitch": 0.0 if pitch is None else float(pitch[i]),
                    "heading": float(wrap_angle(heading[i])),
                    "depth": float(depth[i]),
                    "north": 0.0,
                    "east": 0.0,
                    "heading_unwrapped": float(heading[i]),
                    "surfaces": d,
                }
                w.write_message("/sub/state", sch("VehicleState"), msg, log_time=ns, publish_time=ns)
            if "/sub/measurement" in topics:
                dz = 0.0 if measurement_noise is None else float(measurement_noise[i])
                msg = {
                    "header": h,
                    "heading": float(wrap_angle(heading[i])),
                    "depth": float(depth[i]) + dz,
                    "speed": float(speed[i]),
                }
                w.write_message("/sub/measurement", sch("Measurement"), msg, log_time=ns, publish_time=ns)
            if "/sub/surfaces/actual" in topics:
                w.write_message("/sub/surfaces/actual", sch("SurfaceDeflections"), d, log_time=ns, publish_time=ns)
            if "/sub/surfaces/command" in topics:
                c = _defl(commands[i])
                c["header"] = h
                w.write_message("/sub/surfaces/command", sch("SurfaceDeflections"), c, log_time=ns, publish_time=ns)
            if "/sub/controller/status" in topics:
                msg = {
                    "header": h,
                    "mode": "tracking",
                    "scheduled_speed": float(speed[i]),
                    "heading_reference": float(references[i][0]),
                    "depth_reference": float(references[i][1]),
                    "heading_error": 0.0,
                    "depth_error": 0.0,
                    "heading_innovation": 0.0,
                    "depth_innovation": 0.0,
                    "heading_error_limited": False,
                    "depth_error_limited": False,
                    "sternplane_saturated": False,
                    "rudder_saturated": False,
                    "speed_clamped": False,
                    "faults": [],
                }
                w.write_message("/sub/controller/status", sch("ControllerStatus"), msg, log_time=ns, publish_time=ns)
            if extra_topic:
                w.write_message("/chatter", hs, {"stamp": h.stamp, "frame_id": "x"}, log_time=ns, publish_time=ns)
        w.finish()
    return Path(path)


def first_order_run(
    tau_h=30.0, tau_z=60.0, t_end=300.0, dt=0.1, dpsi_deg=10.0, dz_ft=30.0, z0_ft=100.0, psi0_deg=0.0, speed_kt=20.0
):
    """Arrays of a first-order response to simultaneous steps at t = 0 (hand-computable).

    heading = psi0 + dpsi (1 - exp(-t/tau_h)), depth = z0 + dz (1 - exp(-t/tau_z));
    surfaces: sternplane 5 deg * exp(-t/20), rudder -3 deg * exp(-t/20), fairwater 0.
    """
    from sub_sim.units import ft_to_m, kt_to_mps

    t = np.round(np.arange(0.0, t_end + dt / 2, dt), 9)
    psi = np.radians(psi0_deg + dpsi_deg * (1.0 - np.exp(-t / tau_h)))
    z = ft_to_m(z0_ft + dz_ft * (1.0 - np.exp(-t / tau_z)))
    sp = np.full(t.size, kt_to_mps(speed_kt))
    s = np.zeros((t.size, 3))
    s[:, 0] = np.radians(5.0) * np.exp(-t / 20.0)
    s[:, 2] = np.radians(-3.0) * np.exp(-t / 20.0)
    orders = [
        dict(t=0.0, kind="heading", value=math.radians(psi0_deg + dpsi_deg)),
        dict(t=0.0, kind="depth", value=ft_to_m(z0_ft + dz_ft)),
    ]
    return t, psi, z, sp, s, orders
