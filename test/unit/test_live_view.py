"""Live view in Foxglove: a WebSocket client subscribes per Foxglove's protocol and decodes
what the server streams from a bag; the shipped layout names only real topics and fields."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from sub_autopilot import bagio

pytest.importorskip("foxglove", reason="foxglove-sdk (requirements/ros.txt) not installed")
websockets_client = pytest.importorskip("websockets.sync.client")

REPO = Path(__file__).resolve().parents[2]
MSG_DIR = REPO / "sub_interfaces" / "msg"
STANDARD = {
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
}


def _definitions():
    extra = dict(STANDARD)
    extra.update({f"sub_interfaces/msg/{p.stem}": p.read_text() for p in MSG_DIR.glob("*.msg")})
    return bagio.MessageDefinitions(prefixes=[], extra=extra)


def _fields(type_name, defs):
    from rosbags.typesys import get_types_from_msg

    _, fields = get_types_from_msg(defs.msg_text(type_name), type_name)[type_name]
    return {name for name, _ in fields}


def _panels(node):
    """The panels of a foxglove.layouts layout (its JSON), depth first."""
    if node.get("type") == "panel":
        return [node]
    return [p for item in node.get("items", []) for p in _panels(item["content"])]


def test_the_shipped_layout_is_the_one_built_in_code():
    from sub_autopilot.foxglove_layout import layout_json

    shipped = (REPO / "config" / "foxglove" / "sub_autopilot.json").read_text()
    assert shipped == layout_json(), "regenerate: python -m sub_autopilot.foxglove_layout"


def test_layout_names_only_topics_and_fields_that_exist():
    from sub_autopilot.analysis.bag import TOPICS
    from sub_autopilot.foxglove_layout import message_paths

    layout = json.loads((REPO / "config" / "foxglove" / "sub_autopilot.json").read_text())
    assert layout["version"] == 1
    panels = _panels(layout["content"])
    kinds = [p["panelType"] for p in panels]
    assert kinds.count("Plot") == 4 and {"StateTransitions", "RawMessages", "DiagnosticsSummary"} <= set(kinds), kinds
    paths = [s["value"] for p in panels for s in p["config"].get("paths", [])]
    paths += [p["config"]["topicPath"] for p in panels if "topicPath" in p["config"]]
    assert sorted(paths) == sorted(message_paths())
    defs = _definitions()
    for path in paths:
        topic, field = path.split(".", 1)
        assert topic in TOPICS, path
        assert field in _fields(TOPICS[topic], defs), path
    text = json.dumps(layout)
    for wanted in ("heading_reference", "depth_reference", "/sub/surfaces/command", "pitch", "mode", "faults"):
        assert wanted in text


def test_websocket_client_receives_and_decodes_a_streamed_bag(tmp_path):
    import struct

    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    from sub_autopilot.live_view import LiveView, stream_bag
    from test_bagio import cdr_measurement

    bag = tmp_path / "run"
    w = bagio.BagWriter(bag, _definitions(), min_free_bytes=0)
    w.add_topic("/sub/measurement", "sub_interfaces/msg/Measurement", [bagio.qos_profile()])
    for i in range(20):
        w.write("/sub/measurement", cdr_measurement(i, 0.01 * i, depth=30.0 + i), 1_000_000_000 * (i + 1))
    w.close()

    with LiveView(port=0, definitions=_definitions()) as view:
        view.add_topic("/sub/measurement", "sub_interfaces/msg/Measurement")
        with websockets_client.connect(
            f"ws://127.0.0.1:{view.port}", subprotocols=["foxglove.sdk.v1"], open_timeout=10
        ) as ws:
            info = json.loads(ws.recv(timeout=10))
            adv = json.loads(ws.recv(timeout=10))
            assert info["op"] == "serverInfo" and adv["op"] == "advertise"
            (ch,) = [c for c in adv["channels"] if c["topic"] == "/sub/measurement"]
            assert ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg"
            assert ch["schemaName"] == "sub_interfaces/msg/Measurement" and "MSG: std_msgs/Header" in ch["schema"]
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 3, "channelId": ch["id"]}]}))
            deadline = time.monotonic() + 20
            while not view._channels["/sub/measurement"].has_sinks():  # the server took the subscription
                assert time.monotonic() < deadline, "subscription not registered"
                time.sleep(0.01)
            assert stream_bag(bag, view, rate=0) == 20
            decode = DecoderFactory().decoder_for(
                "cdr", Schema(id=1, name=ch["schemaName"], encoding="ros2msg", data=ch["schema"].encode())
            )
            got = []
            while len(got) < 20:
                frame = ws.recv(timeout=20)
                if isinstance(frame, str):
                    continue
                op, sub_id, log_time = struct.unpack_from("<BIQ", frame)
                assert op == 1 and sub_id == 3
                msg = decode(frame[13:])
                got.append((log_time, msg.header.stamp.sec, msg.depth))
    assert got == [(1_000_000_000 * (i + 1), i, 30.0 + i) for i in range(20)]


def test_sub_foxglove_cli_errors_are_one_line(tmp_path, capsys):
    from sub_autopilot.live_view import main

    assert main([str(tmp_path / "nope"), "--port", "0"]) == 3
    err = capsys.readouterr().err
    assert err.startswith("sub-foxglove: ") and "no such bag" in err and len(err.strip().splitlines()) == 1
