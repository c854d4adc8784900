"""The QoS profiles of the balancer's topics, as rclpy QoSProfiles; the reference topics'
pair of subscriptions, taken from a timer."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.context import Context
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.type_support import check_is_valid_msg_type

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
every state (STREAM_READER_QOS): a keep-last reader lets a stranger's flood push the graph's own
message out before the run-token check sees it (test_flood.py)."""
STREAM_READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The nodes' per-step readers in lockstep (the plant's /hip_command, the sensors' and the
controller's states): keep all. A stranger's flood (issue 14) outruns a node's takes; a keep-last
queue then pushed the graph's own message out before it was taken, for good (DDS resends no
evicted sample: measured, a flood of 10 k/s against takes of 5 k/s stalled lockstep in separate
processes, resends every 0.25 s included, since each resent answer was pushed out the same way).
A full keep-all queue refuses a new sample instead, and the reliable writer sends it again once
there is room: the flood slows the run, never loses its message (Fast DDS: up to 5000 samples)."""
SCHEDULE_QOS = STREAM_QOS
"""Setpoints and trajectories as the balancer's nodes publish them: published ahead of time and
kept (transient local, the last 1000) for subscribers that join later: the per-step profile."""
SCHEDULE_READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The first subscription of a reference topic: SCHEDULE_QOS's history reaches it, and it keeps
all (Fast DDS: up to 5000 samples, then reliable writers resend): a stranger's flood of refused
setpoints (issue 14) queues ahead of a valid one, but never pushes it out of a keep-last queue
before the node has read it (measured, separate processes: the scenario's one setpoint lost to a
17 k/s flood with keep last 1000)."""
SCHEDULE_LIVE_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
"""The second subscription of a reference topic: volatile, so that it matches a publisher with
default QoS (reliable, volatile, keep last 10: ``ros2 topic pub``, rqt, Foxglove) as well as a
transient-local one. DDS matches a transient-local reader only with transient-local writers.
Keeps all, as SCHEDULE_READER_QOS."""
LATEST_ONLY = Param('latest_only', False, '', 'read only the newest state (keep last 1), so a '
                    'node that fell behind answers the present step (real time: the bringup sets '
                    'it, except for sensors with observers, which need every sample); false '
                    'keeps every state (keep all), so a stranger\'s flood cannot push the '
                    'graph\'s own message out (lockstep)')
"""The sensor and controller nodes' choice of state reader: LATEST_QOS or STREAM_READER_QOS."""


def state_qos(latest_only: bool) -> QoSProfile:
    """The QoS of a loop state reader (the sensors' /joint_states, the controller's estimate)."""
    return LATEST_QOS if latest_only else STREAM_READER_QOS


DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""/diagnostics: reliable, and kept (the last 100) for a reader that matches late, such as a
recorder whose discovery of a node completes after the node refused its first input."""


INTAKE_PERIOD = 0.01
"""s (steady clock) between two takes of a reference topic's messages: a setpoint sent by hand
reaches the node at most this much later."""
INTAKE_BUDGET = 0.002
"""s of work per take at most: under a flood of setpoints (they take no run token, issue 14) the
per-step messages wait behind the reference topics for no more than this; what the node has not
taken waits in DDS's reader queue (SCHEDULE_READER_QOS). As subscriptions of the executor every
sample cost a Python callback (two, through the pair) queued before the next per-step message: a
Python stranger publishing 10-20 k/s outran the node, and a single-process lockstep run stalled
(``no /hip_command for step 277 ... within 5 s``)."""


_INTAKES: dict[int, Node] = {}
"""The intake node of each context that reads reference topics (by the context's id)."""


def intake_node(node: Node) -> Node:
    """The node that holds the reference-topic subscriptions of ``node``'s context (one per
    process and context): it lives in a context of its own, so a DDS participant of its own with
    its own transport, and a flood of setpoints (which take no run token) loads that participant
    alone, never the one the per-step messages cross. Measured with one participant: under a
    NaN-setpoint flood in separate processes the controller took no estimate for 5 s while the
    sensors answered every resent state (docs/failure.md). Shut down with ``node``'s context."""
    key = id(node.context)
    intake = _INTAKES.get(key)
    if intake is None:
        context = Context()
        rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
        intake = Node(f'_{node.get_name()}_references', context=context, enable_rosout=False,
                      start_parameter_services=False)
        _INTAKES[key] = intake

        def close() -> None:
            _INTAKES.pop(key, None)
            intake.destroy_node()
            context.try_shutdown()
        node.context.on_shutdown(close)
    return intake


def subscribe_schedule(node: Node, msg_type: Any, topic: str, callback: Callable[[Any], None],
                       *, raw: bool = False) -> PairedCopies:
    """Subscribe ``callback`` to a reference topic for publishers of either durability.

    Two subscriptions feed the one callback: SCHEDULE_READER_QOS (transient local: the history of a
    transient-local publisher reaches a late joiner) and SCHEDULE_LIVE_QOS (volatile: matches a
    default-QoS publisher); the copy of a sample that comes through both is dropped
    (:class:`balancer_plant.copies.PairedCopies`).

    The node takes their messages itself, from a steady timer (every :data:`INTAKE_PERIOD` s, for
    at most :data:`INTAKE_BUDGET` s each), instead of the executor calling back for each sample:
    the subscriptions are rcl's, not rclpy's (none of the node's ``subscriptions``, no QoS-event
    warnings), so a flood of them never queues before the per-step messages. They belong to
    :func:`intake_node`'s participant, so a flood of them never crowds the per-step messages'
    transport either.
    """
    copies = PairedCopies()
    check_is_valid_msg_type(msg_type)  # imports the type support
    handles = []
    intake = intake_node(node)
    with intake.handle:
        for qos in (SCHEDULE_READER_QOS, SCHEDULE_LIVE_QOS):
            handles.append(_rclpy.Subscription(intake.handle, msg_type, topic,
                                               qos.get_c_qos_profile()))
    steady = Clock(clock_type=ClockType.STEADY_TIME)

    def take() -> None:
        end = time.monotonic() + INTAKE_BUDGET
        empty = [False, False]
        while not all(empty) and time.monotonic() < end:
            for side, handle in enumerate(handles):
                if empty[side]:
                    continue
                with handle:
                    taken = handle.take_message(msg_type, True)
                if taken is None:
                    empty[side] = True
                    continue
                # Paired by the wire bytes (one serialisation, the same through both).
                data: bytes = taken[0]
                if copies.admit(side, data, time.monotonic()):
                    callback(data if raw else deserialize_message(data, msg_type))
    node.create_timer(INTAKE_PERIOD, take, clock=steady)
    return copies
