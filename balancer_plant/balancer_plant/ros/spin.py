"""A node's main(): arguments, rclpy start-up and shut-down, spinning."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

import rclpy
import rclpy.exceptions
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor  # type: ignore[attr-defined]
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from balancer_plant.errors import BalancerError
from balancer_plant.lifetime import die_with_parent


def run_node(factory: Callable[[argparse.Namespace], Node], description: str,
             argv: Sequence[str] | None = None,
             add_arguments: Callable[[argparse.ArgumentParser], None] | None = None) -> int:
    """The node main(): init rclpy, build the node, spin; errors -> `error: ...`, exit 2."""
    die_with_parent()  # started by a bringup: never outlive it, even if it is killed
    args = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(description=description)
    if add_arguments is not None:
        add_arguments(parser)
    try:
        ros_free = remove_ros_args(args)
    except rclpy_implementation.RCLInvalidROSArgsError as error:  # e.g. a params file's YAML
        print(f'error: bad --ros-args: {error}', file=sys.stderr)
        return 2
    options = parser.parse_args(ros_free[1:])
    rclpy.init(args=args)
    try:
        node = factory(options)
    except (BalancerError, rclpy.exceptions.InvalidParameterValueException,
            rclpy.exceptions.InvalidParameterTypeException) as error:
        print(f'error: {error}', file=sys.stderr)
        rclpy.try_shutdown()  # type: ignore[attr-defined]
        return 2
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        spin(executor, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()  # type: ignore[attr-defined]
    return 0


def spin(executor: Executor, context: Context) -> None:
    """Spin until the context shuts down (SIGINT does that).

    In bounded slices: this EventsExecutor's spin() and unbounded waits busy-loop without
    dispatching anything (rclpy 7.1.6 wheels).
    """
    never: Future = Future()
    while context.ok():
        executor.spin_until_future_complete(never, timeout_sec=0.5)
