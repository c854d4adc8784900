"""A node's main(): arguments, rclpy start-up and shut-down, spinning."""

from __future__ import annotations

import argparse
import gc
import signal
import sys
from collections.abc import Callable, Sequence

import rclpy
import rclpy.exceptions
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor  # type: ignore[attr-defined]
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from balancer_plant.errors import BalancerError
from balancer_plant.lifetime import die_with_parent, wait_at_start_gate
from balancer_plant.parameters import Param
from balancer_plant.ros.parameters import parameter_help

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""Signals that stop a node cleanly (exit 0), and the bringup (children stopped, bag closed,
metrics printed)."""


def run_node(factory: Callable[[argparse.Namespace], Node], description: str,
             argv: Sequence[str] | None = None,
             add_arguments: Callable[[argparse.ArgumentParser], None] | None = None,
             params: Sequence[Param] = ()) -> int:
    """The node main(): init rclpy, build the node, spin; errors -> `error: ...`, exit 2.
    ``--help`` lists ``params`` (the node's Param table)."""
    die_with_parent()  # started by a bringup: never outlive it, even if it is killed
    args = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(description=description,
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=parameter_help(params) if params else None)
    if add_arguments is not None:
        add_arguments(parser)
    try:
        ros_free = remove_ros_args(args)
    except rclpy_implementation.RCLInvalidROSArgsError as error:  # e.g. a params file's YAML
        print(f'error: bad --ros-args: {error}', file=sys.stderr)
        return 2
    options = parser.parse_args(ros_free[1:])
    if not wait_at_start_gate():  # started by a bringup that stopped before letting it on
        return 0
    # Ctrl-C and SIGTERM set a flag; the spin loop ends, then the executor, the node and rclpy
    # are shut down in that order. rclpy's own handler shut the context down under a running
    # callback, whose next publish then failed with a FATAL "publisher's context is invalid".
    stopping: list[int] = []
    for stop_signal in STOP_SIGNALS:
        signal.signal(stop_signal, lambda number, _frame: stopping.append(number))
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = factory(options)
    except (BalancerError, rclpy.exceptions.InvalidParameterValueException,
            rclpy.exceptions.InvalidParameterTypeException) as error:
        print(f'error: {error}', file=sys.stderr)
        rclpy.try_shutdown()  # type: ignore[attr-defined]
        return 2
    executor = EventsExecutor()
    executor.add_node(node)
    freeze_start_up_heap()
    try:
        spin(executor, node.context, lambda: bool(stopping))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()  # type: ignore[attr-defined]
    return 0


def freeze_start_up_heap() -> None:
    """Collect the start-up garbage, then move every surviving object (the imported modules of
    numpy, scipy, rclpy and the node itself) out of the garbage collector's sight (gc.freeze).

    Called once a node is built, before it runs. Without it the interpreter's first full
    collection (gen 2) comes early in every run, once some 70 000 message objects have been
    allocated, and walks the whole start-up heap: measured 40-160 ms per process on this 2-core
    machine, longer than the 50 ms command watchdog, which then tripped in real time. After the
    freeze a full collection walks only what the run allocated since.
    """
    gc.collect()
    gc.freeze()


def spin(executor: Executor, context: Context,
         stopped: Callable[[], bool] = lambda: False) -> None:
    """Spin until the context shuts down or ``stopped()`` (a stop signal arrived).

    In bounded slices: this EventsExecutor's spin() and unbounded waits busy-loop without
    dispatching anything (rclpy 7.1.6 wheels).
    """
    never: Future = Future()
    while context.ok() and not stopped():
        executor.spin_until_future_complete(never, timeout_sec=0.5)
