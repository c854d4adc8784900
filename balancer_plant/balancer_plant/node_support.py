"""What every balancer node shares: parameter tables with descriptors and checks, the refusal of
bad input (logged and published on /diagnostics), reading joint states, stamps, main().

Not maths: the one module of balancer_plant that imports rclpy, used by the nodes of all three
Python packages (plant, sensors, controller, reference) so that none of them repeats it.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import rclpy
import rclpy.exceptions
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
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
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState as JointStateMsg

from balancer_plant.errors import BalancerError
from balancer_plant.model import JointState
from balancer_plant.parameters import Param, Value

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
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""/diagnostics: reliable, and kept (the last 100) for a reader that matches late, such as a
recorder whose discovery of a node completes after the node refused its first input."""
DIAGNOSTICS = '/diagnostics'
"""The ROS standard status topic (REP 107), diagnostic_msgs/DiagnosticArray."""
HARDWARE_ID = 'balancer'
"""hardware_id of every DiagnosticStatus the balancer nodes publish."""

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def descriptor(param: Param) -> ParameterDescriptor:
    """The ROS descriptor of a parameter: type, description with unit and range, numeric range."""
    unit = f' ({param.unit})' if param.unit else ''
    limits = []
    if param.choices:
        limits.append(f'one of: {", ".join(param.choices)}')
    if math.isfinite(param.minimum):
        limits.append(f'{">" if param.exclusive_minimum else ">="} {param.minimum:g}')
    if math.isfinite(param.maximum):
        limits.append(f'<= {param.maximum:g}')
    text = f'{param.description}{unit}' + (f' [{"; ".join(limits)}]' if limits else '')
    result = ParameterDescriptor(name=param.name, type=_TYPES[type(param.default)],
                                 description=text, read_only=param.read_only)
    bounded = math.isfinite(param.minimum) and math.isfinite(param.maximum)
    if bounded and isinstance(param.default, float):
        result.floating_point_range = [FloatingPointRange(
            from_value=float(param.minimum), to_value=float(param.maximum), step=0.0)]
    elif bounded and isinstance(param.default, int) and not isinstance(param.default, bool):
        result.integer_range = [IntegerRange(from_value=int(param.minimum),
                                             to_value=int(param.maximum), step=1)]
    return result


T = TypeVar('T')


@dataclass
class _Streak:
    """Refusals of one input in a row with the same ``repeat_key`` and nothing accepted between."""

    key: object
    count: int
    reason: str
    values: dict[str, object]
    reported: bool


class Rejections:
    """How a node refuses bad input: an error in its log and a DiagnosticStatus on /diagnostics.

    Each refusal is one status (REP 107): level ERROR, name ``<node>/<input>`` (e.g.
    ``controller/balance_setpoint``), message = the reason, hardware_id ``balancer``, and
    key/values: what was refused (``value``, ...), what the node keeps instead (``kept``) and
    ``count``. The node itself keeps its previous valid state and goes on; this only reports.

    Inputs that arrive every step (commands, joint states) pass a ``repeat_key``: refusals of the
    same input with the same key and nothing accepted in between form a streak, of which the 1st,
    2nd, 4th, 8th, ... are reported, and the last when the streak ends (an accepted input, or a
    refusal for another reason), so a broken publisher at 1 kHz cannot flood the log and the bag
    while ``count`` still says how many were refused.
    """

    def __init__(self, node: Node) -> None:
        self.node = node
        self.publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        self._streaks: dict[str, _Streak] = {}

    def reject(self, input_name: str, reason: str, *, repeat_key: object = None,
               **values: object) -> None:
        """Log and publish the refusal of ``input_name`` (e.g. 'balance_setpoint') for ``reason``.

        ``values`` become the status' key/values (``value=``, ``kept=``, ...), as text.
        """
        streak = self._streaks.get(input_name)
        if streak is not None and repeat_key is not None and streak.key == repeat_key:
            streak.count += 1
            streak.reason, streak.values = reason, values
            streak.reported = not streak.count & (streak.count - 1)  # a power of two
            if streak.reported:
                self._publish(input_name, reason, streak.count, values)
            return
        self.accept(input_name)
        if repeat_key is not None:
            self._streaks[input_name] = _Streak(repeat_key, 1, reason, values, True)
        self._publish(input_name, reason, 1, values)

    def accept(self, input_name: str) -> None:
        """An input of this kind was accepted: a streak of its refusals ends (its length is
        reported if the last refusal was not). Cheap: it runs for every accepted message."""
        if input_name in self._streaks:
            streak = self._streaks.pop(input_name)
            if not streak.reported:
                self._publish(input_name, streak.reason, streak.count, streak.values)

    def admit(self, input_name: str, read: Callable[[], T], **values: object) -> T | None:
        """``read()`` (which checks a per-step input), or None after rejecting the input with the
        BalancerError it raised (``values`` as in :meth:`reject`); a streak per reason."""
        try:
            result = read()
        except BalancerError as error:
            self.reject(input_name, str(error), repeat_key=str(error), **values)
            return None
        self.accept(input_name)
        return result

    def _publish(self, input_name: str, reason: str, count: int,
                 values: dict[str, object]) -> None:
        name = f'{self.node.get_name()}/{input_name}'
        items = {**{key: str(value) for key, value in values.items()}, 'count': str(count)}
        kept = f' (kept: {items["kept"]})' if 'kept' in items else ''
        again = f' [{count} in a row]' if count > 1 else ''
        self.node.get_logger().error(f'refused {input_name}: {reason}{kept}{again}')
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR, name=name, message=reason,
                                  hardware_id=HARDWARE_ID,
                                  values=[KeyValue(key=k, value=v) for k, v in items.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)


Check = Callable[[dict[str, Value]], str]
"""A whole-node check of the values after a change: '' if fine, else the reason."""


_KINDS = {bool: 'true or false', int: 'an integer',
          float: 'a double (a number with a decimal point: 5.0, not 5)', str: 'a string'}
"""What a parameter of each default's type takes, for the refusal of a value of another type."""


class ParameterTable:
    """A node's declared parameters: on-set checks (no side effects), post-set handlers.

    Every refused set at run time is reported through ``rejections`` (input ``parameters``):
    the per-parameter problems (unknown name, read-only, type, range, finiteness, choices) before
    rclpy's own descriptor checks, which would refuse some of them first without a word to us;
    the whole-node check's refusals where it runs, in the on-set callback.
    """

    def __init__(self, node: Node, params: Sequence[Param], *, rejections: Rejections,
                 check: Check | None = None,
                 on_change: Callable[[dict[str, Value]], None] | None = None) -> None:
        self.node = node
        self.params = {param.name: param for param in params}
        self.values: dict[str, Value] = {}
        self.rejections = rejections
        self._check = check
        self._on_change = on_change
        self._declaring = True
        node.add_pre_set_parameters_callback(self._screen)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)
        unknown = sorted(set(node._parameter_overrides) - set(self.params) - {'use_sim_time'})
        if unknown:
            raise BalancerError(f'{node.get_name()}: unknown parameter(s) {", ".join(unknown)}; '
                                f'it takes: {", ".join(self.params)}')
        for param in params:
            value = node.declare_parameter(param.name, param.default, descriptor(param)).value
            self.values[param.name] = value
        self._declaring = False
        reason = self._check(dict(self.values)) if self._check else ''
        if reason:
            raise BalancerError(f'{node.get_name()}: {reason}')

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def problem(self, parameter: Parameter) -> str:
        """Why this one value is refused ('' if fine): unknown, read-only, type, range, choice."""
        param = self.params.get(parameter.name)
        if param is None:
            if self.node.has_parameter(parameter.name):
                return ''  # one of rclpy's own (use_sim_time)
            return (f'{parameter.name} is not a parameter of {self.node.get_name()} '
                    f'(its parameters: {", ".join(self.params)})')
        if param.read_only:
            return (f'{param.name} is read-only: it builds the node, so it is given at start-up '
                    f'(--params-file)')
        if parameter.type_ != Parameter.Type.from_parameter_value(param.default):
            unit = f' ({param.unit})' if param.unit else ''
            return (f'{param.name}{unit} must be {_KINDS[type(param.default)]}, got '
                    f'{parameter.value!r}')
        return param.problem(parameter.value)

    def _screen(self, parameters: list[Parameter]) -> list[Parameter]:
        """Pre-set callback: report the first refused value; the list goes on unchanged."""
        for parameter in parameters:
            reason = self.problem(parameter)
            if reason:
                self._reject(parameter.name, parameter.value, reason)
                break
        return parameters

    def _reject(self, name: str, value: Any, reason: str) -> None:
        kept = f'{name} = {self.values[name]!r}' if name in self.values else 'all parameters'
        self.rejections.reject('parameters', reason, parameter=name, value=repr(value),
                               kept=kept)

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        """On-set callback: refuse with the reason (the per-parameter ones reported by _screen,
        which does not run while the parameters are declared at start-up)."""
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
                changed = [p for p in parameters if p.name in self.params]
                self._reject(', '.join(p.name for p in changed),
                             ', '.join(repr(p.value) for p in changed), reason)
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


def read_joint_state(message: JointStateMsg, names: Sequence[str]) -> JointState:
    """(q1, q2, q1', q2') of the joints ``names`` (foot, hip) of a sensor_msgs/JointState.

    BalancerError naming what is wrong: a joint missing, fewer positions or velocities than
    names, or a value that is not finite (a state no encoder or observer can take).
    """
    listed = list(message.name)
    try:
        i, j = listed.index(names[0]), listed.index(names[1])
    except ValueError:
        raise BalancerError(f'JointState without the joints {tuple(names)}: it names '
                            f'{listed}') from None
    position, velocity = message.position, message.velocity
    if len(position) != len(listed) or len(velocity) != len(listed):
        raise BalancerError(f'JointState with {len(listed)} name(s) but {len(position)} '
                            f'position(s) and {len(velocity)} velocity(ies)')
    state = JointState(position[i], position[j], velocity[i], velocity[j])
    if not (math.isfinite(state.q1) and math.isfinite(state.q2) and math.isfinite(state.q1_dot)
            and math.isfinite(state.q2_dot)):
        raise BalancerError(f'JointState values must be finite, got {names[0]} '
                            f'{state.q1} rad, {state.q1_dot} rad/s, {names[1]} {state.q2} rad, '
                            f'{state.q2_dot} rad/s')
    return state


def run_node(factory: Callable[[argparse.Namespace], Node], description: str,
             argv: Sequence[str] | None = None,
             add_arguments: Callable[[argparse.ArgumentParser], None] | None = None) -> int:
    """The node main(): init rclpy, build the node, spin; errors -> `error: ...`, exit 2."""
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
