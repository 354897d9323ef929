"""Live view in Foxglove: the graph's topics over Foxglove's WebSocket protocol (foxglove-sdk).

:class:`LiveView` runs foxglove-sdk's WebSocket server (in its own
:class:`foxglove.Context`) and advertises one channel per topic with the topic's
``ros2msg`` schema (:class:`sub_autopilot.bagio.MessageDefinitions`, the text the bags
carry) and ``cdr`` message encoding, so Foxglove decodes the CDR bytes as it decodes a
bag.  :meth:`LiveView.log` sends one message as received (no re-serialisation).

``sub-foxglove BAG [--port 8765] [--rate 1]`` streams a recorded bag (directory,
``.mcap`` or ``.db3``) live, paced at ``--rate`` x the recorded time (0: as fast as
possible), for a look at a run in Foxglove without a graph.  To look at a bag itself,
open the bag's ``.mcap`` file in Foxglove (File > Open local file); for the live stream
open the connection ``ws://localhost:8765`` (Open connection > Foxglove WebSocket).
``config/foxglove/sub_autopilot.json`` is a layout for both: heading and depth against
their references, surfaces against commands, pitch, the controller's mode and faults
(Layouts > Import from file).

Needs the ``foxglove-sdk`` package (in ``requirements/ros.txt``); imported lazily.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Dict, Iterator, Optional, Tuple

from . import bagio

__all__ = ["LiveView", "raw_messages", "stream_bag", "main"]


class LiveView:
    """A Foxglove WebSocket server advertising ROS 2 topics with their ros2msg schemas.

    Parameters
    ----------
    port : int
        TCP port (0: any free port; see :attr:`port`).
    host : str
        Interface to listen on (default loopback only).
    definitions : MessageDefinitions, optional
        Where the schemas come from (default: the installed packages).
    """

    def __init__(
        self,
        port: int = 8765,
        host: str = "127.0.0.1",
        definitions: Optional[bagio.MessageDefinitions] = None,
        name: str = "sub_autopilot",
    ):
        try:
            import foxglove
        except ImportError as exc:
            raise RuntimeError("the live view needs foxglove-sdk (pip install foxglove-sdk)") from exc
        self._fox = foxglove
        self._context = foxglove.Context()
        self.definitions = definitions if definitions is not None else bagio.MessageDefinitions()
        self.server = foxglove.start_server(name=name, host=host, port=int(port), context=self._context)
        self._channels: Dict[str, object] = {}

    @property
    def port(self) -> int:
        return int(self.server.port)

    def add_topic(self, topic: str, type_name: str, schema_text: Optional[str] = None) -> None:
        """Advertise ``topic`` (idempotent); ``schema_text`` default: from the definitions."""
        if topic in self._channels:
            return
        full = "%s/msg/%s" % bagio._split_type(type_name)
        text = schema_text if schema_text is not None else self.definitions.schema_text(full)
        schema = self._fox.Schema(name=full, encoding="ros2msg", data=text.encode("utf-8"))
        self._channels[topic] = self._fox.Channel(topic, message_encoding="cdr", schema=schema, context=self._context)

    def log(self, topic: str, data: bytes, log_time_ns: Optional[int] = None) -> None:
        """Send one CDR message of an advertised topic (log time default: now)."""
        self._channels[topic].log(bytes(data), log_time=int(time.time_ns() if log_time_ns is None else log_time_ns))

    def close(self) -> None:
        for ch in self._channels.values():
            ch.close()
        self._channels.clear()
        self.server.stop()

    def __enter__(self) -> "LiveView":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def raw_messages(path) -> Iterator[Tuple[str, str, str, int, bytes]]:
    """``(topic, type, schema text, log time ns, CDR bytes)`` of every message of a bag, in
    file order: MCAP through :func:`bagio.iter_messages` (a killed recorder's file up to
    its last complete record), sqlite3 through rosbags."""
    storage, files = bagio.bag_files(path)
    for f in files:
        if storage == "mcap":
            for m in bagio.iter_messages(f):
                text = m.schema.data.decode("utf-8") if m.schema is not None else ""
                yield m.topic, m.type_name, text, m.message.log_time, m.message.data
            continue
        from rosbags.rosbag2 import Reader

        with Reader(f) as r:
            texts = {}
            for c in r.connections:
                texts[c.id] = c.msgdef.data if c.msgdef and c.msgdef.data else bagio._standard_definition(c.msgtype)
            for c, t, data in r.messages():
                yield c.topic, c.msgtype, texts[c.id], t, data


def stream_bag(path, view: LiveView, rate: float = 1.0, sleep=time.sleep) -> int:
    """Send every message of a bag to ``view``, paced at ``rate`` x the recorded time
    (0: as fast as possible); returns the number of messages sent."""
    n, t_first, wall_first = 0, None, time.monotonic()
    for topic, type_name, text, log_time, data in raw_messages(path):
        view.add_topic(topic, type_name, text)
        if rate > 0:
            if t_first is None:
                t_first = log_time
            due = wall_first + (log_time - t_first) * 1e-9 / rate
            delay = due - time.monotonic()
            if delay > 0:
                sleep(delay)
        view.log(topic, data, log_time)
        n += 1
    return n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="sub-foxglove",
        description="Stream a recorded bag live to Foxglove over its WebSocket protocol "
        "(open ws://localhost:PORT in Foxglove; layout: config/foxglove/sub_autopilot.json).",
    )
    ap.add_argument("bag", help="the recorded run: a rosbag2 bag directory, an .mcap or a .db3 file")
    ap.add_argument("--port", type=int, default=8765, help="WebSocket port (default 8765)")
    ap.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    ap.add_argument(
        "--rate", type=float, default=1.0, help="playback rate, x recorded time (default 1; 0: as fast as possible)"
    )
    ap.add_argument(
        "--wait-s", type=float, default=0.0, help="wait this long for Foxglove to connect before streaming (default 0)"
    )
    a = ap.parse_args(argv)
    if a.rate < 0:
        ap.error("--rate must be >= 0")
    try:
        bagio.bag_files(a.bag)
        with LiveView(a.port, a.host) as view:
            print(f"sub-foxglove: serving ws://{a.host}:{view.port}", file=sys.stderr, flush=True)
            time.sleep(max(0.0, a.wait_s))
            n = stream_bag(a.bag, view, rate=a.rate)
        print(f"sub-foxglove: sent {n} messages of {os.fspath(a.bag)}", file=sys.stderr)
    except bagio.BagError as exc:
        print(f"sub-foxglove: {exc}", file=sys.stderr)
        return exc.exit_code
    except (RuntimeError, OSError) as exc:
        print(f"sub-foxglove: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
