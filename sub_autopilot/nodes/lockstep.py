"""The lockstep hand-shake on the publishing side: one helper for the plant, controller and actuator.

In lockstep mode each node of the chain publishes one message per period and then waits
for the next node's.  :class:`HandshakePublisher` is that publisher: it publishes, counts,
remembers the last message and, while the chain is stalled, sends it again to a subscriber
that joined after it was sent (:class:`Redelivery`).  Receivers drop copies by stamp
(:class:`sub_autopilot.stamps.StampJoin`, or a ``k`` check), so a copy never changes the run.
"""

from __future__ import annotations

import math
import time
from typing import Sequence

from .. import graph
from .shell import RateMeter

__all__ = ['Redelivery', 'HandshakePublisher']


class Redelivery:
    """When a stalled lockstep node sends its last message again.

    The handshake topics are reliable, so live peers lose nothing; a message needs sending
    again only when a subscriber appeared that cannot have received it: a restarted node,
    seen as a subscription endpoint GID that was not there before.  A peer that is merely
    slow (a loaded machine) therefore does not cause a duplicate in the bag, which keeps
    lockstep bags identical run to run.

    One exception: a sample can be lost although every reader shows as matched.  Discovery
    is asymmetric, and a writer that has matched a reader may send before that reader has
    matched the writer; the reader then drops the sample (seen once in CI: a lockstep run
    that never left t = 0).  So a stall of ``BLIND_AFTER`` times ``stall_s`` sends the
    message again even though no new subscriber is seen, and each further such copy waits
    twice as long as the one before, until the next regular send.  Receivers drop copies by
    stamp, so the simulated outcome never changes, and the recorder writes a byte-identical
    copy once (:data:`sub_autopilot.nodes.recorder.COPY_TOPICS`).

    Parameters
    ----------
    node : rclpy.node.Node
    topics : sequence of str
        Topics whose subscribers the last message went to.
    stall_s : float
        Wall seconds without a send before new subscribers are looked for.
    check_every_s : float
        Smallest wall interval between two graph queries.
    """

    #: A stall this many times ``stall_s`` sends the last message again without a new subscriber.
    BLIND_AFTER = 5.0

    def __init__(self, node, topics: Sequence[str], stall_s: float, check_every_s: float = 0.2, publisher=None):
        self.node = node
        self.publisher = publisher
        self._matched_at_send = 0
        self.topics = tuple(topics)
        self.stall_s = float(stall_s)
        self.check_every_s = float(check_every_s)
        self.count = 0
        self.blind = 0  # copies sent without a new subscriber (a sample lost in discovery)
        self._blind_n = 0  # such copies since the last regular send (each waits twice as long)
        self._known = None
        self._t_send = time.monotonic()
        self._t_known = -math.inf
        self._t_check = -math.inf

    def _gids(self) -> set:
        return {
            (topic, bytes(info.endpoint_gid))
            for topic in self.topics
            for info in self.node.get_subscriptions_info_by_topic(topic)
        }

    def sent(self) -> None:
        """Call after every publish of the message that may need sending again."""
        now = time.monotonic()
        self._t_send = now
        self._blind_n = 0
        if self.publisher is not None:
            self._matched_at_send = self.publisher.get_subscription_count()
        if now - self._t_known > 0.5:  # refresh the receivers at most twice a second
            self._known = self._gids()
            self._t_known = now

    def due(self) -> bool:
        """True when the node is stalled and a subscriber joined after the last send, or the
        stall has lasted ``BLIND_AFTER * stall_s`` (doubling with each such copy)."""
        now = time.monotonic()
        if now - self._t_send <= self.stall_s or now - self._t_check < self.check_every_s:
            return False
        self._t_check = now
        gids = self._gids()
        fresh = self._known is not None and bool(gids - self._known)
        # A reader matched at the DDS level after the send (discovery can report an endpoint
        # before it is matched): it may have missed the message too.
        if self.publisher is not None and self.publisher.get_subscription_count() > self._matched_at_send:
            fresh = True
            self._matched_at_send = self.publisher.get_subscription_count()
        self._known, self._t_known = gids, now
        if not fresh and now - self._t_send > self.BLIND_AFTER * self.stall_s * 2.0**self._blind_n:
            fresh = True
            self.blind += 1
            self._blind_n += 1
        if fresh:
            self.count += 1
            self._t_send = now
        return fresh


class HandshakePublisher:
    """The publisher of one hand-shake topic of the lockstep chain.

    Parameters
    ----------
    node : rclpy.node.Node
    topic : sub_autopilot.graph.Topic
        The topic (its name, type and writer QoS come from the graph's contract).
    resend_s : float
        Wall seconds of stall before a late subscriber gets the last message again.
    watch : sequence of str
        Further topics whose new subscribers also call for a re-send (the plant re-sends
        its state with its measurement).

    Nothing waits for subscribers here: who starts when is the orchestrator's business (the
    runner activates the plant once every reader is matched; launch activates the nodes in
    order).  A reader that matched after a send still gets the message again once the chain
    stalls (:class:`Redelivery`).
    """

    def __init__(self, node, topic: graph.Topic, resend_s: float, watch: Sequence[str] = ()):
        self.pub = node.create_publisher(topic.msg_type(), topic.name, topic.writer.profile())
        self.redelivery = Redelivery(node, (topic.name,) + tuple(watch), resend_s, publisher=self.pub)
        self.rate = RateMeter()
        self.last = None
        self.resends = 0

    def publish(self, msg, *companions) -> None:
        """Publish ``msg``, then each ``(publisher, message)`` of ``companions``."""
        self.pub.publish(msg)  # first: it is on the hand-shake chain
        self.rate.tick()
        for pub, m in companions:
            pub.publish(m)
        self.last = msg
        self.redelivery.sent()

    def resend_if_due(self) -> bool:
        """Send the last message again if the chain is stalled and a subscriber joined since; True if sent."""
        if self.last is None or not self.redelivery.due():
            return False
        self.pub.publish(self.last)
        self.resends += 1
        return True
