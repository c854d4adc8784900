"""The QoS profiles of the balancer's topics, as rclpy QoSProfiles; the reference topics'
pair of subscriptions."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from balancer_plant.copies import PairedCopies
from balancer_plant.parameters import Param

STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Per-step topics: reliable, keep last 1000 (lockstep sends one message per step and waits).

A reliable keep-last writer never blocks: a reader that falls more than ``depth`` messages behind
(the recorder, on a loaded machine, in real-time mode) silently loses the oldest. 1000 is one
second at 1 kHz of slack for every reader, for a few hundred kB per topic.

Transient local: a reader whose match with a writer completes after the writer's first samples
(discovery is per pair of endpoints and can lag the graph-level counts the bringup checks) still
receives them, so the first lockstep step cannot be lost to a discovery race under load."""
LATEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Only the newest unread message: the plant's /recorder/progress reader, and in real time
(``latest_only``) the sensors' and the controller's state readers, so that a node that fell behind
answers the present step instead of working through a queue of stale ones (measured: commands up
to 400 periods late and a fall in separate processes with the deep queue). In lockstep they keep
STREAM_QOS's deep queue: a keep-last-1 reader lets a stranger's flood push the graph's own message
out before the run-token check sees it (test_flood.py)."""
SCHEDULE_QOS = STREAM_QOS
"""Setpoints and trajectories as the balancer's nodes publish them: published ahead of time and
kept (transient local, the last 1000) for subscribers that join later: the per-step profile."""
SCHEDULE_LIVE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
"""The second subscription of a reference topic: volatile, so that it matches a publisher with
default QoS (reliable, volatile, keep last 10: ``ros2 topic pub``, rqt, Foxglove) as well as a
transient-local one. DDS matches a transient-local reader only with transient-local writers."""
LATEST_ONLY = Param('latest_only', False, '', 'read only the newest state (keep last 1), so a '
                    'node that fell behind answers the present step (real time: the bringup sets '
                    'it, except for sensors with observers, which need every sample); false '
                    'keeps a deep queue, which a stranger\'s flood cannot empty of the graph\'s '
                    'own message (lockstep)')
"""The sensor and controller nodes' choice of state reader: LATEST_QOS or STREAM_QOS."""


def state_qos(latest_only: bool) -> QoSProfile:
    """The QoS of a loop state reader (the sensors' /joint_states, the controller's estimate)."""
    return LATEST_QOS if latest_only else STREAM_QOS


DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""/diagnostics: reliable, and kept (the last 100) for a reader that matches late, such as a
recorder whose discovery of a node completes after the node refused its first input."""


def subscribe_schedule(node: Node, msg_type: Any, topic: str, callback: Callable[[Any], None],
                       *, raw: bool = False) -> PairedCopies:
    """Subscribe ``callback`` to a reference topic for publishers of either durability.

    Two subscriptions feed the one callback: SCHEDULE_QOS (transient local: the history of a
    transient-local publisher reaches a late joiner) and SCHEDULE_LIVE_QOS (volatile: matches a
    default-QoS publisher); the copy of a sample that comes through both is dropped
    (:class:`balancer_plant.copies.PairedCopies`). The transient-local one does not warn about
    the volatile publishers it cannot match: the volatile one takes them.
    """
    copies = PairedCopies()
    lock = threading.Lock()  # a multi-threaded executor runs the two callbacks at once

    def through(side: int) -> Callable[[Any], None]:
        def receive(message: Any) -> None:
            # The wire bytes (one serialisation, the same through both), or every field as text
            # (NaN != NaN, and a serialisation made here has padding bytes of no value).
            content = message if raw else repr(message)
            with lock:
                first = copies.admit(side, content, time.monotonic())
            if first:
                callback(message)
        return receive
    quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _event: None)
    node.create_subscription(msg_type, topic, through(0), SCHEDULE_QOS, raw=raw,
                             event_callbacks=quiet)
    node.create_subscription(msg_type, topic, through(1), SCHEDULE_LIVE_QOS, raw=raw)
    return copies
