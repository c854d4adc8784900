"""The bare message capacity of the graph's executor: a ring of nodes that only forward.

Member i subscribes to /ring/hop_i and publishes what it receives to /ring/hop_i+1; member 0
closes the ring, counts laps and starts the next one. Three members make the three hops of a
lockstep step (plant -> sensor -> controller -> plant), with the same message type
(sensor_msgs/JointState), QoS (STREAM_QOS) and executor (EventsExecutor) as the balancer's nodes,
so laps per second is the step rate the graph could reach if its nodes did nothing but forward.
Run inside the loopback-only namespace (bench/ros_lockstep.py is);
``python -P bench/ros_ring.py --member I`` is one member process.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from dataclasses import dataclass

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor  # type: ignore[attr-defined]
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from sensor_msgs.msg import JointState

from balancer_plant.ros.conversions import joint_state
from balancer_plant.ros.qos import STREAM_QOS
from balancer_plant.ros.spin import run_node

MEMBERS = 3
"""Hops per lap: plant -> sensor -> controller -> plant."""


def _topic(index: int, members: int) -> str:
    return f'/ring/hop{index % members}'


class Member(Node):
    """Forwards every message from /ring/hop_i to /ring/hop_i+1 (member 0 counts laps instead)."""

    def __init__(self, index: int, members: int, context: Context | None = None) -> None:
        super().__init__(f'ring_{index}', context=context)
        self.publisher = self.create_publisher(JointState, _topic(index + 1, members), STREAM_QOS)
        self.create_subscription(JointState, _topic(index, members), self.forward, STREAM_QOS)

    def forward(self, message: JointState) -> None:
        """Pass the message on unchanged."""
        self.publisher.publish(message)


class Closer(Member):
    """Member 0: ends a lap, starts the next one until ``laps`` are done."""

    def __init__(self, members: int, laps: int, context: Context) -> None:
        super().__init__(0, members, context)
        self.laps = laps
        self.done = 0
        self.finished: Future = Future()

    def forward(self, message: JointState) -> None:
        """Count the lap; send the next one."""
        self.done += 1
        if self.done >= self.laps:
            self.finished.set_result(True)
            return
        self.publisher.publish(joint_state(self.done, ('foot', 'hip'), (1.0, 0.0), (0.0, 0.0),
                                           (0.0, 0.0)))


@dataclass(frozen=True)
class RingResult:
    """Laps per second of one ring run."""

    members: int
    laps: int
    separate_processes: bool
    wall_s: float

    @property
    def laps_per_s(self) -> float:
        """Capacity in lockstep steps per second (one lap = one step's three hops)."""
        return self.laps / self.wall_s


def stop_children(children: list[subprocess.Popen[bytes]]) -> None:
    """SIGTERM every child (a project node stops on it), then wait for each."""
    for child in children:
        child.terminate()
    for child in children:
        child.wait(10)


def ring_capacity(laps: int, *, separate_processes: bool, members: int = MEMBERS,
                  timeout: float = 120.0) -> RingResult:
    """Time ``laps`` laps of a ring (members in this process, or one process each)."""
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = EventsExecutor(context=context)
    closer = Closer(members, laps, context)
    executor.add_node(closer)
    children: list[subprocess.Popen[bytes]] = []
    local: list[Node] = []
    try:
        for index in range(1, members):
            if separate_processes:
                children.append(subprocess.Popen(
                    [sys.executable, '-P', __file__, '--member', str(index), '--members',
                     str(members)], env=dict(os.environ)))
            else:
                local.append(Member(index, members, context))
                executor.add_node(local[-1])
        deadline = time.monotonic() + timeout
        ready: Future = Future()

        def connected() -> None:
            if all(closer.count_subscribers(_topic(i, members)) >= 1
                   and closer.count_publishers(_topic(i, members)) >= 1
                   for i in range(members)) or time.monotonic() > deadline:
                ready.set_result(True)
        poll = closer.create_timer(0.05, connected)
        executor.spin_until_future_complete(ready, timeout_sec=timeout)
        closer.destroy_timer(poll)
        time.sleep(0.5)  # let every reader/writer pair finish matching (not only the counts)
        start = time.perf_counter()
        closer.forward(JointState())  # lap 0 starts the ring
        while not closer.finished.done() and time.monotonic() < deadline:
            executor.spin_until_future_complete(closer.finished, timeout_sec=0.5)
        wall = time.perf_counter() - start
        if not closer.finished.done():
            raise RuntimeError(f'ring stalled after {closer.done} of {laps} laps')
        return RingResult(members, laps, separate_processes, wall)
    finally:
        stop_children(children)
        executor.shutdown()
        for node in (*local, closer):
            node.destroy_node()
        context.try_shutdown()


def main() -> int:
    """A member process (--member I, as ring_capacity starts it), or time both rings."""
    def add_arguments(parser: argparse.ArgumentParser) -> None:
        parser.add_argument('--member', type=int, help='run member I of the ring (a child)')
        parser.add_argument('--members', type=int, default=MEMBERS)
        parser.add_argument('--laps', type=int, default=5000)
    if '--member' in sys.argv:  # a child: the project's node main (spin until SIGTERM)
        return run_node(lambda args: Member(args.member, args.members), 'A ring member.',
                        add_arguments=add_arguments)
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    add_arguments(parser)
    args = parser.parse_args()
    for separate in (False, True):
        result = ring_capacity(args.laps, separate_processes=separate, members=args.members)
        print(f'ring of {result.members}, {"separate processes" if separate else "one process"}'
              f': {result.laps_per_s:8.0f} laps/s ({result.wall_s:.2f} s for {result.laps})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
