"""A stranger flooding the graph with input every node refuses, as fast as one Python process can.

``python flooder.py SECONDS KIND [TOPIC[:READERS] ...]`` publishes round robin on the topics
(default: every one the test floods) until SECONDS of wall time after every topic had READERS
matched readers (default 1; the graph's nodes and the recorder: in separate processes each is
discovered on its own, and a flood matched with the recorder alone never reached a node), so the
flood reaches a graph for that long however long discovery took, then prints the numbers sent as
JSON (with the times of its joins of the domain, of its first matched reader and of the last
topic's READERS, in s from its start). KIND ``refused``: /hip_command 1e300 N m for step 2^63
(refused by the plant), /joint_states/estimated and /joint_states without joints (refused by
the controller and the sensors), /balance_setpoint of NaN (refused by the controller). KIND
``plausible``: what only the run token tells from the graph's own: /hip_command 5 N m and
/joint_states/estimated 1 rad off the upright (q1) for every step in turn, 0 to 3000. Used by
test_flood.py (issue 14).
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState

from balancer_msgs.msg import BalanceSetpoint, HipCommand
from balancer_plant.ros.qos import SCHEDULE_QOS, STREAM_QOS

TOPICS = ('/hip_command', '/joint_states/estimated', '/balance_setpoint', '/joint_states')


STEPS = 3001
"""Steps of the plausible messages (cycled): 3 s at 1 kHz."""


def refused(topic: str) -> Any:
    """A message on ``topic`` that its reader refuses."""
    if topic == '/hip_command':
        return HipCommand(mode=0, value=1e300, step=2**63)
    if topic == '/balance_setpoint':
        return BalanceSetpoint(q2=math.nan)
    return JointState()  # no joints


def plausible(topic: str, k: int) -> Any:
    """A well-formed message on ``topic`` for step ``k`` (1 ms steps) that would upset the run."""
    if topic == '/hip_command':
        message: Any = HipCommand(mode=0, value=5.0, step=k)
    else:
        message = JointState(name=['foot', 'hip'], position=[math.pi / 2 + 1.0, 0.0],
                             velocity=[0.0, 0.0])
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
    return message


REJOIN = 2.0
"""Seconds after which a flooder no reader has matched leaves the domain and joins it again: on
these loaded machines a participant that floods from its start is now and then never discovered
(LOCALHOST discovery); a new participant announces itself afresh."""


MATCH_WAIT = 60.0
"""Seconds a flooder waits for its first matched reader (rejoining every REJOIN s) before it
gives up; it floods all along."""


def main(argv: list[str]) -> int:
    """Flood until SECONDS after the first reader matched (or MATCH_WAIT without one); print the
    counts."""
    seconds, kind = float(argv[1]), argv[2]
    readers: dict[str, int] = {}
    for arg in argv[3:] or TOPICS:
        topic, _, count = arg.partition(':')
        readers[topic] = int(count or 1)
    topics = list(readers)
    sent = dict.fromkeys(topics, 0)
    matched = dict.fromkeys(topics, 0)
    print('flooding', flush=True)
    start = time.monotonic()
    joins: list[float] = []
    while True:
        joins.append(round(time.monotonic() - start, 3))
        rclpy.init()
        node = Node('flooder')
        publishers = [(node.create_publisher(type(refused(topic)), topic,
                                             SCHEDULE_QOS if topic == '/balance_setpoint'
                                             else STREAM_QOS), refused(topic), topic)
                      for topic in topics]
        first, _ = flood(publishers, sent, matched, {}, kind,
                         min(start + MATCH_WAIT, time.monotonic() + REJOIN))
        if math.isinf(first) and time.monotonic() < start + MATCH_WAIT:
            node.destroy_node()  # type: ignore[no-untyped-call]
            rclpy.try_shutdown()  # type: ignore[attr-defined]
            continue
        break
    full = math.inf
    if not math.isinf(first):  # every topic's readers, then SECONDS of flood
        _, full = flood(publishers, sent, matched, readers, kind, start + MATCH_WAIT)
        if not math.isinf(full):
            flood(publishers, sent, matched, {}, kind, full + seconds)

    def since_start(when: float) -> float | None:
        return None if math.isinf(when) else round(when - start, 3)
    print(json.dumps({'sent': sent, 'readers': matched, 'joins': joins,
                      'first_match': since_start(first), 'all_matched': since_start(full)}),
          flush=True)
    node.destroy_node()  # type: ignore[no-untyped-call]
    rclpy.try_shutdown()  # type: ignore[attr-defined]
    return 0


def flood(publishers: list[tuple[Any, Any, str]], sent: dict[str, int], matched: dict[str, int],
          readers: dict[str, int], kind: str, end: float) -> tuple[float, float]:
    """Publish until ``end`` (monotonic s), or until every topic has its ``readers`` if given;
    count what was sent and the readers matched. The times (monotonic s) a reader was first seen
    matched and every topic had its ``readers``, each inf if not seen."""
    first = full = math.inf
    k = 0
    while time.monotonic() < end and math.isinf(full):
        k = (k + 1) % STEPS
        for publisher, message, topic in publishers:
            publisher.publish(message if kind == 'refused' else plausible(topic, k))
            sent[topic] += 1
        if k % 128 == 0:  # let discovery in (a new reader must be matched): about 1 % of the time
            time.sleep(1e-3)
            for publisher, _, topic in publishers:
                count = publisher.get_subscription_count()
                matched[topic] = max(matched[topic], count)
                if count and math.isinf(first):
                    first = time.monotonic()
            if readers and all(matched[topic] >= n for topic, n in readers.items()):
                full = time.monotonic()
    return first, full


if __name__ == '__main__':
    raise SystemExit(main(sys.argv))
