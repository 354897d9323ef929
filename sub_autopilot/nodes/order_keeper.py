"""The accepted orders on ``/sub/orders/accepted``: message conversion, and a keeper that outlives the controller.

``AcceptedOrder`` (SI) <-> :class:`sub_autopilot.order_log.AcceptedRecord` (core units: rad, ft)
for the controller node (:func:`accepted_msg`, :func:`records_of`).

Why a keeper: a transient_local (latched) history lives in its writer.  When the controller
process dies (a crash, SIGKILL, the SIL ``kill`` fault), its writer and the history go with
it, and a restarted controller would find only the latched topic orders, possibly older than
an action goal it had accepted since.  :class:`OrderKeeper`, hosted by a node that outlives
the controller (the recorder), re-publishes each accepted order it has not seen yet on a
latched writer of its own with the same QoS, and re-publishes the orders in force before they
would fall out of its history (:meth:`sub_autopilot.order_log.ResumeBook.refresh`).  A
restarted controller then gets the whole history from the keeper.  Each order is on the topic
twice while both run (the controller's and the keeper's copy, identical): readers take one
per identity (``source``, ``source_id``, axis), as the controller and the analysis do.
"""

from __future__ import annotations

from sub_sim.units import ft_to_m, m_to_ft

from .. import graph
from ..order_log import AcceptedRecord, ResumeBook
from ..stamps import set_stamp, stamp_ns

__all__ = ['OrderKeeper', 'accepted_msg', 'records_of']


def accepted_msg(records, stamp_ns_, frame_id=graph.MAP_FRAME):
    """One ``AcceptedOrder`` carrying ``records`` (one per axis, the same order), stamped ``stamp_ns_``."""
    from sub_interfaces.msg import AcceptedOrder  # noqa: PLC0415

    m = AcceptedOrder()
    set_stamp(m.header.stamp, max(0, int(stamp_ns_)))
    m.header.frame_id = frame_id
    r0 = records[0]
    set_stamp(m.accepted, r0.accepted_ns)
    m.source, m.source_id = r0.source, r0.source_id
    for r in records:
        if r.kind == 'heading':
            m.set_heading, m.heading, m.heading_ramp, m.heading_rate = True, float(r.value), bool(r.ramp), float(r.rate)
        else:
            m.set_depth, m.depth, m.depth_ramp = True, ft_to_m(float(r.value)), bool(r.ramp)
            m.depth_rate = ft_to_m(float(r.rate))
    return m


def records_of(msg, t_of_stamp):
    """The :class:`AcceptedRecord` of each axis of an ``AcceptedOrder``; ``t_of_stamp(ns)`` gives
    the effective time in the reader's time base (s)."""
    t = t_of_stamp(stamp_ns(msg.header.stamp))
    acc = stamp_ns(msg.accepted)
    out = []
    if msg.set_heading:
        out.append(
            AcceptedRecord(
                'heading',
                float(msg.heading),
                bool(msg.heading_ramp),
                float(msg.heading_rate),
                t,
                acc,
                msg.source,
                msg.source_id,
            )
        )
    if msg.set_depth:
        out.append(
            AcceptedRecord(
                'depth',
                m_to_ft(float(msg.depth)),
                bool(msg.depth_ramp),
                m_to_ft(float(msg.depth_rate)),
                t,
                acc,
                msg.source,
                msg.source_id,
            )
        )
    return out


class OrderKeeper:
    """Keeps the accepted orders for a restarted controller (module text): call it from a node
    that outlives the controller (it owns ``pub`` and ``sub``)."""

    def __init__(self, node):
        from sub_interfaces.msg import AcceptedOrder  # noqa: PLC0415

        t = graph.ACCEPTED_ORDER
        self.node = node
        self.book = ResumeBook(graph.ACCEPTED_DEPTH)
        self.t_now = 0.0  # the latest effective time seen, s (stamps)
        self.pub = node.create_publisher(AcceptedOrder, t.name, t.writer.profile())
        self.sub = node.create_subscription(AcceptedOrder, t.name, self._on_accepted, t.reader.profile())
        self.kept = 0

    def _on_accepted(self, msg):
        recs = records_of(msg, lambda ns: ns * 1e-9)
        if not recs or all(self.book.known(r.identity) for r in recs):
            return  # its own copy, or a copy the controller re-published
        for r in recs:
            self.book.offer(r, self.t_now)
            self.t_now = max(self.t_now, r.t)
        self.pub.publish(msg)
        self.book.published(*recs)
        self.kept += 1
        for r in self.book.refresh(self.t_now):
            self.pub.publish(accepted_msg([r], int(round(r.t * 1e9))))
            self.book.published(r)
