"""``balancer-cmd``: drive a running balancer graph without ros2cli.

Setpoints and trajectories take effect at once (stamp zero: the controller's present time);
after sending one, the controller's verdict is read back (its ~/reference_status count of
refusals, and the reason from /diagnostics). Parameters go through the node's SetParameters
service. A refusal prints the node's reason. Exit code 0, 1 if the graph is not there, 2 on bad
input (refused here or by the node).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import rclpy
import rclpy.duration
import rclpy.task
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState as JointStateMsg
from trajectory_msgs.msg import JointTrajectory

from balancer_bringup_scripts.cli_sim import cli_angle
from balancer_bringup_scripts.fields import ScenarioError, load_yaml, read_yaml_file
from balancer_bringup_scripts.graph_params import CONTROLLER
from balancer_bringup_scripts.profile import CommandProfile, Segment
from balancer_bringup_scripts.reference_plan import profile_entries
from balancer_control.reference_schedule import (
    Entry,
    Trajectory,
    TrajectoryPoint,
    check_setpoint,
    check_trajectory,
)
from balancer_control.registry import controller_class
from balancer_control.ros.reference_messages import entry_message
from balancer_msgs.msg import BalanceSetpoint
from balancer_msgs.srv import ControllerStatus
from balancer_plant.errors import BalancerError
from balancer_plant.ros.conversions import message_fields
from balancer_plant.ros.qos import DIAGNOSTICS_QOS, SCHEDULE_QOS, STREAM_QOS
from balancer_plant.topics import (
    BALANCE_SETPOINT,
    DIAGNOSTICS,
    HIP_JOINT,
    HIP_TRAJECTORY,
    JOINT_STATES_REFERENCE,
)

TIMEOUT = 5.0
"""Seconds to wait for the graph (a subscriber, a service, the present reference)."""


class GraphMissingError(BalancerError):
    """The running graph (a node, a topic) is not there, or it refused the request."""


def positive(text: str) -> float:
    """An argparse type: a finite number > 0."""
    value = float(text)
    if not value > 0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'expected a positive number of seconds, got {text}')
    return value


def trajectory_from_file(path: Path) -> Trajectory:
    """A trajectory file: {joint_names: [hip], points: [{time_from_start, positions, ...}]}."""
    data = read_yaml_file(path, f'--file {path}')
    if not isinstance(data, dict) or not isinstance(data.get('points'), list):
        raise ScenarioError(f'--file {path}: expected a mapping with joint_names and points')
    points = data['points']
    try:
        return check_trajectory(0.0, data.get('joint_names', []),
                                [float(p['time_from_start']) for p in points],
                                [p['positions'] for p in points],
                                [p.get('velocities', []) for p in points],
                                [p.get('accelerations', []) for p in points])
    except (KeyError, TypeError, ValueError) as error:
        raise ScenarioError(f'--file {path}: malformed point ({error})') from None


def present_reference(node: Node) -> float:
    """The q2d the controller follows now, from /joint_states/reference."""
    seen: list[float] = []

    def keep(message: JointStateMsg) -> None:
        if HIP_JOINT in message.name:
            seen.append(float(message.position[list(message.name).index(HIP_JOINT)]))
    node.create_subscription(JointStateMsg, JOINT_STATES_REFERENCE, keep, STREAM_QOS)
    rclpy.spin_until_future_complete(node, _until(node, lambda: bool(seen)), timeout_sec=TIMEOUT)
    if not seen:
        raise GraphMissingError('no /joint_states/reference within 5 s: is the graph running?')
    return seen[-1]


def _until(node: Node, condition: Any) -> Any:
    """A future completed by a timer once ``condition()`` holds."""
    future = rclpy.task.Future()
    node.create_timer(0.02, lambda: future.set_result(True)
                      if condition() and not future.done() else None)
    return future


def reference_status(node: Node) -> dict[str, Any] | None:
    """The controller's ~/reference_status (held entries, refusals, law), None if it is silent.

    Asked up to three times: a server can lose the answer to a client whose reply reader has not
    matched yet ("failed to send response").
    """
    client = node.create_client(ControllerStatus, f'/{CONTROLLER}/reference_status')
    try:
        if not client.wait_for_service(timeout_sec=TIMEOUT):
            return None
        for _ in range(3):
            future = client.call_async(ControllerStatus.Request())
            rclpy.spin_until_future_complete(node, future, timeout_sec=2.0)
            if future.done():
                return message_fields(future.result())
            client.remove_pending_request(future)
        return None
    finally:
        node.destroy_client(client)


def send(node: Node, entry: Entry) -> None:
    """Publish a setpoint or trajectory once the controller subscribes, wait for delivery, and
    read the controller's verdict: RefusedError with its reason if it refused the entry."""
    message = entry_message(entry)
    kind, topic = ((BalanceSetpoint, BALANCE_SETPOINT) if isinstance(message, BalanceSetpoint)
                   else (JointTrajectory, HIP_TRAJECTORY))
    publisher = node.create_publisher(kind, topic, SCHEDULE_QOS)

    def everyone_matched() -> bool:
        # Every subscription the graph knows of (the controller's, the bringup's recorder's):
        # a sample sent before a reader has matched never reaches it once balancer-cmd exits.
        readers = node.get_subscriptions_info_by_topic(topic)
        return (any(info.node_name == CONTROLLER for info in readers)
                and publisher.get_subscription_count() >= len(readers))
    rclpy.spin_until_future_complete(node, _until(node, everyone_matched), timeout_sec=TIMEOUT)
    if publisher.get_subscription_count() == 0:
        raise GraphMissingError(f'nobody subscribes to {topic}: is the controller running?')
    before = reference_status(node)
    refusals: list[str] = []  # the reasons of the controller's setpoint and trajectory refusals
    names = {f'{CONTROLLER}/balance_setpoint', f'{CONTROLLER}/hip_trajectory'}

    def keep(array: Any) -> None:
        refusals.extend(s.message for s in array.status if s.name in names)
    node.create_subscription(DiagnosticArray, DIAGNOSTICS, keep, DIAGNOSTICS_QOS)
    publisher.publish(message)
    publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=TIMEOUT))
    after = reference_status(node) if before is not None else None
    if before is None or after is None:
        print(f'sent {topic} (no verdict: the controller\'s ~/reference_status did not answer)')
        return
    if after['rejected'] <= before['rejected']:
        print(f'sent {topic}: accepted by the controller')
        return
    # Every entry refusal is on /diagnostics (transient local, the last 100): once all of them
    # are in, the newest is this one.
    expected = min(int(after['rejected']), DIAGNOSTICS_QOS.depth)
    rclpy.spin_until_future_complete(node, _until(node, lambda: len(refusals) >= expected),
                                     timeout_sec=TIMEOUT)
    reason = refusals[-1] if refusals else 'see /diagnostics'
    raise RefusedError(f'the controller refused the {topic.strip("/")}: {reason}')


def set_parameter(node: Node, target: str, name: str, value: Any) -> None:
    """Set one parameter through the node's SetParameters service; refusal -> its reason.

    The value as typed: the node itself takes an integer for a double (``pole 5``) and names
    its parameters when the name is not one of them (ParameterTable)."""
    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(timeout_sec=TIMEOUT):
        raise GraphMissingError(f'no node {target!r} answers parameter requests')
    future = client.set_parameters([Parameter(name, value=value)])
    rclpy.spin_until_future_complete(node, future, timeout_sec=TIMEOUT)
    if not future.done():
        raise GraphMissingError(f'{target} did not answer within {TIMEOUT:g} s')
    (result,) = future.result().results
    if not result.successful:
        raise RefusedError(f'{target} refused {name} = {value!r}: {result.reason}')
    print(f'{target}: {name} = {value!r}')


class RefusedError(BalancerError):
    """A node refused a request (a parameter, a setpoint, a trajectory); the message carries its
    reason (exit code 2)."""


def parameter_value(text: str) -> Any:
    """A parameter value typed on the command line: YAML scalar (1, 1.5, true, text)."""
    value = load_yaml(text, 'parameter value')
    if isinstance(value, (list, dict)) or value is None:
        raise ScenarioError(f'parameter value must be a number, true/false or text, got {text!r}')
    return value


def build_parser() -> argparse.ArgumentParser:
    """The command line, one sub-command per job."""
    parser = argparse.ArgumentParser(prog='balancer-cmd', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    setpoint = sub.add_parser('setpoint', help='hold a hip angle (rad, or -90deg)')
    setpoint.add_argument('q2d')
    trajectory = sub.add_parser('trajectory', help='follow a hip trajectory')
    kind = trajectory.add_mutually_exclusive_group(required=True)
    kind.add_argument('--ramp', metavar='TO', help='ramp to this angle over --duration')
    kind.add_argument('--sine', metavar='AMP', help='a sine of this amplitude about the present '
                      'reference, for --duration at --frequency')
    kind.add_argument('--file', type=Path, help='YAML: joint_names, points (time_from_start, '
                      'positions, velocities, accelerations)')
    trajectory.add_argument('--duration', type=positive)
    trajectory.add_argument('--frequency', type=positive)
    controller = sub.add_parser('controller', help='swap the control law while running')
    controller.add_argument('name')
    param = sub.add_parser('param', help='set a node parameter')
    param.add_argument('node')
    param.add_argument('name')
    param.add_argument('value')
    return parser


def entry_from_args(args: argparse.Namespace, node_factory: Any) -> Entry:
    """The setpoint or trajectory the command line asks for, checked."""
    if args.command == 'setpoint':
        return check_setpoint(0.0, cli_angle(args.q2d, 'q2d'))
    if args.file is not None:
        return trajectory_from_file(args.file)
    if args.duration is None:
        raise ScenarioError('--duration is required with --ramp and --sine')
    if args.ramp is not None:
        to = cli_angle(args.ramp, '--ramp')
        return check_trajectory(0.0, [HIP_JOINT], [args.duration], [[to]])
    if args.frequency is None:
        raise ScenarioError('--frequency is required with --sine')
    amplitude = cli_angle(args.sine, '--sine')
    check_setpoint(0.0, amplitude)
    center = present_reference(node_factory())
    profile = CommandProfile(center, [Segment('sine', 0.0, amplitude=amplitude,
                                              frequency=args.frequency,
                                              duration=args.duration)])
    (sine,) = profile_entries(profile)
    assert isinstance(sine, Trajectory)
    return check_trajectory(0.0, [HIP_JOINT], [p.time for p in sine.points],
                            *_columns(sine.points))


def _columns(points: Sequence[TrajectoryPoint]) -> tuple[list[list[float]], ...]:
    return ([[p.position] for p in points], [[p.velocity or 0.0] for p in points],
            [[p.acceleration or 0.0] for p in points])


def negative_values(argv: Sequence[str]) -> list[str]:
    """Let angles such as -90deg follow options and positions: argparse takes them for options."""
    out: list[str] = []
    for item in argv:
        if item.startswith('-') and len(item) > 1 and (item[1].isdigit() or item[1] == '.'):
            if out and out[-1].startswith('--') and '=' not in out[-1]:
                out[-1] = f'{out[-1]}={item}'
                continue
            if '--' not in out:
                out.append('--')
        out.append(item)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``balancer-cmd``."""
    args = build_parser().parse_args(negative_values(sys.argv[1:] if argv is None else argv))
    rclpy.init()
    node: Node | None = None

    def make_node() -> Node:
        nonlocal node
        if node is None:
            node = Node('balancer_cmd')
        return node
    try:
        if args.command in ('setpoint', 'trajectory'):
            entry = entry_from_args(args, make_node)
            send(make_node(), entry)
        elif args.command == 'controller':
            controller_class(args.name)
            set_parameter(make_node(), CONTROLLER, 'controller', args.name)
        else:
            set_parameter(make_node(), args.node.strip('/'), args.name,
                          parameter_value(args.value))
    except GraphMissingError as error:
        print(f'error: {error}', file=sys.stderr)
        return 1
    except BalancerError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()  # type: ignore[attr-defined]
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
