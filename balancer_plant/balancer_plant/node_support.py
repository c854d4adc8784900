"""What every balancer node shares: parameter tables with descriptors and checks, stamps, main().

Not maths: the one module of balancer_plant that imports rclpy, used by the nodes of all three
Python packages (plant, sensors, controller, reference) so that none of them repeats it.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
import rclpy.exceptions
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor  # type: ignore[attr-defined]
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState as JointStateMsg

from balancer_plant.errors import BalancerError

Value = bool | int | float | str
"""A parameter value of the balancer nodes."""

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
SCHEDULE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Setpoints and trajectories: published ahead of time, kept for subscribers that join later."""

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


@dataclass(frozen=True)
class Param:
    """A node parameter: name, default (its type is the parameter's), unit, meaning, range."""

    name: str
    default: Value
    unit: str
    description: str
    minimum: float = -math.inf
    maximum: float = math.inf
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = True
    """True for what builds the node (robot, initial state); False for run-time tunables."""

    def descriptor(self) -> ParameterDescriptor:
        """The ROS descriptor: type, description with unit and range, numeric range."""
        unit = f' ({self.unit})' if self.unit else ''
        limits = []
        if self.choices:
            limits.append(f'one of: {", ".join(self.choices)}')
        if math.isfinite(self.minimum):
            limits.append(f'{">" if self.exclusive_minimum else ">="} {self.minimum:g}')
        if math.isfinite(self.maximum):
            limits.append(f'<= {self.maximum:g}')
        text = f'{self.description}{unit}' + (f' [{"; ".join(limits)}]' if limits else '')
        descriptor = ParameterDescriptor(name=self.name, type=_TYPES[type(self.default)],
                                         description=text, read_only=self.read_only)
        bounded = math.isfinite(self.minimum) and math.isfinite(self.maximum)
        if bounded and isinstance(self.default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.minimum), to_value=float(self.maximum), step=0.0)]
        elif bounded and isinstance(self.default, int) and not isinstance(self.default, bool):
            descriptor.integer_range = [IntegerRange(from_value=int(self.minimum),
                                                     to_value=int(self.maximum), step=1)]
        return descriptor

    def problem(self, value: Any) -> str:
        """Why ``value`` is refused, or '' if it is fine."""
        if isinstance(value, float) and not math.isfinite(value):
            return f'{self.name} must be finite, got {value}'
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            low = value <= self.minimum if self.exclusive_minimum else value < self.minimum
            if low or value > self.maximum:
                left = '(' if self.exclusive_minimum else '['
                return (f'{self.name} = {value:g} {self.unit} is outside {left}{self.minimum:g}, '
                        f'{self.maximum:g}]: {self.description}')
        if self.choices and value not in self.choices:
            return f'{self.name} = {value!r} is not one of: {", ".join(self.choices)}'
        return ''


Check = Callable[[dict[str, Value]], str]
"""A whole-node check of the values after a change: '' if fine, else the reason."""


class ParameterTable:
    """A node's declared parameters: on-set checks (no side effects), post-set handlers."""

    def __init__(self, node: Node, params: Sequence[Param], *, check: Check | None = None,
                 on_change: Callable[[dict[str, Value]], None] | None = None) -> None:
        self.node = node
        self.params = {param.name: param for param in params}
        self.values: dict[str, Value] = {}
        self._check = check
        self._on_change = on_change
        self._declaring = True
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)
        unknown = sorted(set(node._parameter_overrides) - set(self.params) - {'use_sim_time'})
        if unknown:
            raise BalancerError(f'{node.get_name()}: unknown parameter(s) {", ".join(unknown)}; '
                                f'it takes: {", ".join(self.params)}')
        for param in params:
            value = node.declare_parameter(param.name, param.default, param.descriptor()).value
            self.values[param.name] = value
        self._declaring = False
        reason = self._check(dict(self.values)) if self._check else ''
        if reason:
            raise BalancerError(f'{node.get_name()}: {reason}')

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        proposed = dict(self.values)
        for parameter in parameters:
            param = self.params.get(parameter.name)
            if param is None:
                continue
            reason = param.problem(parameter.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            proposed[parameter.name] = parameter.value
        if not self._declaring and self._check is not None:
            reason = self._check(proposed)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _applied(self, parameters: list[Parameter]) -> None:
        changed = {p.name: p.value for p in parameters if p.name in self.params}
        self.values.update(changed)
        if changed and not self._declaring and self._on_change is not None:
            self._on_change(changed)

    def group(self, prefix: str) -> dict[str, Value]:
        """The values under ``prefix.`` with the prefix taken off."""
        start = len(prefix) + 1
        return {name[start:]: value for name, value in self.values.items()
                if name.startswith(prefix + '.')}


def stamp(ns: int) -> Time:
    """A builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_to_ns(time: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (or Duration)."""
    return int(time.sec) * 1_000_000_000 + int(time.nanosec)


def joint_state(ns: int, names: Sequence[str], position: Iterable[float],
                velocity: Iterable[float] = (), effort: Iterable[float] = ()) -> JointStateMsg:
    """A sensor_msgs/JointState stamped at ``ns`` (sim time)."""
    message = JointStateMsg(name=list(names), position=[float(v) for v in position],
                            velocity=[float(v) for v in velocity],
                            effort=[float(v) for v in effort])
    message.header.stamp = stamp(ns)
    return message


def run_node(factory: Callable[[argparse.Namespace], Node], description: str,
             argv: Sequence[str] | None = None,
             add_arguments: Callable[[argparse.ArgumentParser], None] | None = None) -> int:
    """The node main(): init rclpy, build the node, spin; errors -> `error: ...`, exit 2."""
    args = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(description=description)
    if add_arguments is not None:
        add_arguments(parser)
    options = parser.parse_args(remove_ros_args(args)[1:])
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
