"""What an idle wait costs the next message: rclpy's publish time hot and after a 1 ms wait.

Run inside the loopback-only namespace:
  tools/loopback-run .venv/bin/python -P bench/ros_idle.py [--count 2000] [--rounds 3]

A real-time node waits about one period between two messages; a lockstep node hardly waits.
This times ``Publisher.publish`` of the graph's sensor_msgs/JointState (STREAM_QOS) with no
reader and with one reader in another process (a ``--reader`` child, spun by the project's
run_node), each way in turn and interleaved over rounds: back to back; after busy-waiting 1 ms
(the thread stays on its core); after sleeping 1 ms (the thread leaves its core, as an executor's
wait does). The sleep's figure over the back-to-back one is what every message of a 1 kHz real-time
node pays on this machine beyond lockstep's (docs/performance.md, section 4b).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from balancer_plant.ros.conversions import joint_state
from balancer_plant.ros.qos import STREAM_QOS
from balancer_plant.ros.spin import run_node

try:
    from bench.ros_ring import stop_children
except ImportError:  # a script run without bench/ installed (make test does not install it)
    sys.path.append(str(Path(__file__).resolve().parent))
    from ros_ring import stop_children  # type: ignore[import-not-found,no-redef]

TOPIC = '/idle_bench/states'
WAIT_S = 0.001
"""The wait between two publishes, one period at 1 kHz."""


def busy_wait() -> None:
    """Spin on the clock for WAIT_S: the thread keeps its core (and its caches)."""
    end = time.perf_counter() + WAIT_S
    while time.perf_counter() < end:
        pass


WAITS: dict[str, Callable[[], None] | None] = {
    'back to back': None,
    'busy-wait 1 ms': busy_wait,
    'sleep 1 ms': lambda: time.sleep(WAIT_S),
}
"""How the publisher passes the time between two publishes."""


class Reader(Node):
    """The far reader: takes every message, does nothing with it."""

    def __init__(self) -> None:
        super().__init__('idle_bench_reader')
        self.create_subscription(JointState, TOPIC, lambda message: None, STREAM_QOS)


def publish_cost(publisher: Publisher, count: int, wait: Callable[[], None] | None) -> float:
    """Mean wall time (us) of one publish over ``count`` publishes, ``wait()`` before each."""
    message = joint_state(0, ('foot', 'hip'), (1.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    spent = 0.0
    for _ in range(count):
        if wait is not None:
            wait()
        start = time.perf_counter()
        publisher.publish(message)
        spent += time.perf_counter() - start
    return 1e6 * spent / count


def measure(readers: int, count: int, rounds: int) -> dict[str, float]:
    """Best over ``rounds`` of each wait's mean publish time (us), with ``readers`` (0 or 1)
    readers in another process."""
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = Node('idle_bench_publisher', context=context)
    publisher = node.create_publisher(JointState, TOPIC, STREAM_QOS)
    children = [subprocess.Popen([sys.executable, '-P', __file__, '--reader'],
                                 env=dict(os.environ)) for _ in range(readers)]
    try:
        deadline = time.monotonic() + 60.0
        while publisher.get_subscription_count() < readers:
            if time.monotonic() > deadline or any(c.poll() is not None for c in children):
                raise RuntimeError('the reader process did not connect')
            time.sleep(0.05)
        time.sleep(0.5)  # let the pair finish matching (not only the counts)
        best = {name: float('inf') for name in WAITS}
        for _ in range(rounds):
            for name, wait in WAITS.items():
                best[name] = min(best[name], publish_cost(publisher, count, wait))
        return best
    finally:
        stop_children(children)
        node.destroy_node()
        context.try_shutdown()


def main() -> int:
    """A reader child (--reader), or the table: us per publish, each wait, 0 and 1 readers."""
    def reader_flag(parser: argparse.ArgumentParser) -> None:
        parser.add_argument('--reader', action='store_true')
    if '--reader' in sys.argv:  # a child: the project's node main (spin until SIGTERM)
        return run_node(lambda args: Reader(), 'The idle bench reader.',
                        add_arguments=reader_flag)
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--count', type=int, default=2000, help='publishes per timing')
    parser.add_argument('--rounds', type=int, default=3, help='interleaved rounds (best kept)')
    args = parser.parse_args()
    if args.count < 1 or args.rounds < 1:
        parser.error('--count and --rounds must be at least 1')
    print(f'{"readers":<28}' + ''.join(f'{name:>16}' for name in WAITS) + f'{"sleep / hot":>14}')
    for readers, label in ((0, 'none'), (1, 'one, in another process')):
        cost = measure(readers, args.count, args.rounds)
        print(f'{label:<28}' + ''.join(f'{cost[name]:13.1f} us' for name in WAITS)
              + f'{cost["sleep 1 ms"] / cost["back to back"]:13.2f}x')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
