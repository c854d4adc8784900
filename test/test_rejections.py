"""Bad input everywhere it enters: refused with a reason on /diagnostics, previous state kept.

The ``ros`` tests send each fault straight through rclpy (not through balancer-cmd, which checks
on its own side first) to nodes running in this process, wait for the DiagnosticStatus naming the
problem, check that the node kept its previous valid state and that it still answers. The other
tests are offline: the balance range of the controllers, the rejections a bag holds, and the
bringup that stops when the controller refuses part of a scenario's command.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosbags.rosbag2 import StoragePlugin, Writer
from sensor_msgs.msg import JointState as JointStateMsg
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from balancer_bringup_scripts.bag import bag_info, read_rejections
from balancer_bringup_scripts.bag.typestore import balancer_typestore
from balancer_bringup_scripts.ros.reference_node import ReferenceNode
from balancer_control.analysis import closed_loop_poles
from balancer_control.balance_range import check_entry, check_target, entry_targets
from balancer_control.controllers.angular_momentum import AngularMomentumController
from balancer_control.controllers.base import Controller, Reference
from balancer_control.controllers.grizzle import ControllerSingularityError
from balancer_control.reference_schedule import check_setpoint, check_trajectory
from balancer_control.registry import CONTROLLERS, make_controller
from balancer_control.ros.controller_node import ControllerNode
from balancer_control.ros.sensor_node import SensorNode
from balancer_control.stage_specs import SensorSpec
from balancer_msgs.msg import BalanceSetpoint, HipCommand, PlantStatus
from balancer_msgs.srv import ControllerStatus
from balancer_plant.errors import TargetError
from balancer_plant.model import TABLE1_SIMULATOR, JointState, RobotModel, RobotParameters
from balancer_plant.param_tree import flatten
from balancer_plant.ros import diagnostics
from balancer_plant.ros.conversions import joint_state, message_fields, read_joint_state, stamp
from balancer_plant.ros.diagnostics import REPORT_BURST
from balancer_plant.ros.plant_node import PlantNode, main
from balancer_plant.ros.qos import DIAGNOSTICS_QOS, SCHEDULE_QOS, STREAM_QOS
from balancer_plant.topics import DIAGNOSTICS, GRAPH_TOPIC_TYPES

ros = pytest.mark.ros
TIMEOUT = 30.0
"""Seconds any one wait may take before the test fails (a deadline, not a pace)."""

NEUTRAL_MODEL = RobotParameters(m1=0.49, l1=0.4, lc1=0.1714, I1=0.0036, m2=0.41993, l2=0.6,
                                lc2=0.6, I2=0.0043)
"""c4 = c5 (m1 lc1 + m2 l1 = m2 lc2): folded, q2d = pi, the CoM sits on the foot for every q1."""
UNCONTROLLABLE_MODEL = RobotParameters(m1=0.49, l1=0.4, lc1=0.38, I1=0.045, m2=1.5, l2=0.6,
                                       lc2=0.18, I2=0.0016)
"""K of eq (14) is zero at q2d = +-0.5508 rad: the hip torque cannot move the CoM there."""
UNCONTROLLABLE_Q2 = 0.5508


def model_overrides(robot: RobotParameters) -> dict[str, Any]:
    """The controller node's ``model.*`` parameters for a robot."""
    return {name: float(value) for name, value in flatten(robot, 'model').items()}


# --- offline: the balance range ---------------------------------------------------------------

class HipPd(Controller):
    """The README's example law: a PD on the hip plus gravity compensation, no balance at all."""

    name = 'hip_pd'
    summary = 'PD on q2 - q2d with gravity compensation'

    def _retarget(self, reference: Reference) -> None:
        self.q2d = reference.q2

    def torque(self, state: JointState) -> float:
        return 5.0 * (self.q2d - state.q2) + self.model.gravity_torque_hip(state.q1, state.q2)

    def report(self) -> dict[str, float]:
        return {'q2d': self.q2d}


class CheckedAngularMomentum(AngularMomentumController):
    """Eq (12) without the claim of stability by design: the arrival check differentiates it."""

    stable_by_design = False


TABLE1 = RobotModel(TABLE1_SIMULATOR)


@pytest.mark.parametrize('name', sorted(CONTROLLERS))
def test_the_stable_by_design_claim_of_every_shipped_controller_holds(name: str) -> None:
    """Where the gain design accepts a target, the nonlinear closed loop is stable there."""
    assert CONTROLLERS[name].stable_by_design
    accepted = 0
    for q2d in (-2.8, -1.9, -math.pi / 2, -0.6, 0.0, 0.7, 1.9, 2.8):
        controller = make_controller(name, TABLE1)
        try:
            check_target(controller, q2d)
        except TargetError:
            continue
        accepted += 1
        poles = closed_loop_poles(TABLE1, make_controller(name, TABLE1), Reference(q2d))
        assert max(poles.real) < 0.0, q2d
    assert accepted >= 4


def test_a_controller_without_a_stability_claim_is_checked_on_its_closed_loop() -> None:
    with pytest.raises(TargetError, match='hip_pd: q2d = 0 rad: its closed loop linearised there '
                                          'is not stable'):
        check_target(HipPd(TABLE1), 0.0)
    check_target(CheckedAngularMomentum(TABLE1), -math.pi / 2)  # eq (12) is stable: accepted


def test_the_2012_range_is_both_links_upward_and_a_ramp_is_checked_between_its_points() -> None:
    controller = make_controller('angular_momentum_2012', TABLE1)
    check_target(controller, 1.9)
    with pytest.raises(TargetError, match='both links pointing upward'):
        check_target(controller, 2.0)
    uncontrollable = make_controller('angular_momentum', RobotModel(UNCONTROLLABLE_MODEL))
    ramp = check_trajectory(0.0, ['hip'], [0.0, 5.0], [[0.3], [0.8]])
    assert ramp.swept_range() == (0.3, 0.8)
    assert len(entry_targets(ramp)) == 51
    with pytest.raises(TargetError, match=r'sweeps q2d over \[0.3, 0.8\] rad.*uncontrollable'):
        check_entry(uncontrollable, ramp)  # both points are fine: the band lies between them
    check_entry(uncontrollable, check_setpoint(0.0, 0.3))


# --- offline: rejections in a bag -------------------------------------------------------------

def write_diagnostics_bag(folder: Path, statuses: Sequence[tuple[int, str, str, int]]) -> None:
    """A bag with /diagnostics only: (log time ns, name, message, count) per status."""
    store = balancer_typestore()
    msgtype = GRAPH_TOPIC_TYPES[DIAGNOSTICS]
    array, status_type, key_value = (store.types[msgtype],
                                     store.types['diagnostic_msgs/msg/DiagnosticStatus'],
                                     store.types['diagnostic_msgs/msg/KeyValue'])
    header, time_type = store.types['std_msgs/msg/Header'], store.types[
        'builtin_interfaces/msg/Time']
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection(DIAGNOSTICS, msgtype, typestore=store)
        for ns, name, message, count in statuses:
            status = status_type(level=2, name=name, message=message, hardware_id='balancer',
                                 values=[key_value(key='kept', value='the old one'),
                                         key_value(key='count', value=str(count))])
            writer.write(connection, ns, store.serialize_cdr(
                array(header=header(stamp=time_type(sec=0, nanosec=0), frame_id=''),
                      status=[status]), msgtype))


def test_a_bag_counts_its_rejections_and_a_streak_is_one_line(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    write_diagnostics_bag(bag, [(0, 'controller/balance_setpoint', 'must be finite', 1),
                                (1_000_000, 'plant/hip_command', 'not finite', 1),
                                (2_000_000, 'plant/hip_command', 'not finite', 2),
                                (5_000_000, 'plant/hip_command', 'not finite', 5)])
    rejections = read_rejections(bag)
    assert [(r.name, r.count, r.time) for r in rejections] == [
        ('controller/balance_setpoint', 1, 0.0), ('plant/hip_command', 5, 0.001)]
    text = bag_info(bag)
    assert 'rejections: 6' in text
    assert ('plant/hip_command at t = 0.001 s: not finite (kept: the old one) [5 in a row]'
            in text)


# --- the ROS nodes ----------------------------------------------------------------------------

@dataclass
class Probe:
    """The test's own node and executor: publishes straight through rclpy, collects
    /diagnostics and what the nodes publish, and waits on conditions with a deadline."""

    make: Callable[..., Any]
    executor: Any
    node: Any
    statuses: list[Any]
    received: dict[str, list[Any]]
    publishers: dict[str, Any]

    def add(self, cls: type[Any], **parameters: Any) -> Any:
        """A node of ``cls`` with parameter overrides, spun by the probe's executor."""
        node = self.make(cls, parameter_overrides=[Parameter(name, value=value)
                                                   for name, value in parameters.items()])
        self.executor.add_node(node)
        return node

    def run(self, *command: str) -> subprocess.CompletedProcess[str]:
        """Run a command (e.g. balancer-cmd) to its end while the probe's nodes spin."""
        process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   text=True)
        self.wait_for(lambda: process.poll() is not None, f'{command[-1]!r} to finish')
        stdout, stderr = process.communicate()
        return subprocess.CompletedProcess(command, process.returncode, stdout, stderr)

    def wait_for(self, condition: Callable[[], bool], what: str) -> None:
        """Spin until ``condition()`` holds; fail the test after TIMEOUT seconds."""
        deadline = time.monotonic() + TIMEOUT
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f'no {what} within {TIMEOUT:g} s')
            self.executor.spin_once(timeout_sec=0.05)

    def publish(self, topic: str, message: Any) -> None:
        """Publish on ``topic`` with the QoS the nodes use (transient local: no lost match)."""
        if topic not in self.publishers:
            self.publishers[topic] = self.node.create_publisher(type(message), topic,
                                                                SCHEDULE_QOS)
        self.publishers[topic].publish(message)

    def listen(self, topic: str, msg_type: Any, matched: Any = None) -> list[Any]:
        """Every message the nodes publish on ``topic`` from now on; with ``matched``, a node's
        publisher that publishes only to subscribers it knows of (the controller's reference),
        wait until it knows of this one."""
        self.received[topic] = []
        self.node.create_subscription(msg_type, topic, self.received[topic].append, STREAM_QOS)
        if matched is not None:
            self.wait_for(lambda: matched.get_subscription_count() > 0, f'{topic} matched')
        return self.received[topic]

    def rejections(self, name: str, count: int = 1) -> list[Any]:
        """The first ``count`` DiagnosticStatus named ``name`` (waits for them)."""
        def named() -> list[Any]:
            return [status for status in self.statuses if status.name == name]
        self.wait_for(lambda: len(named()) >= count, f'{count} /diagnostics status(es) {name}')
        return named()[:count]

    def trigger(self, service: str) -> Any:
        """Call a std_srvs/Trigger service and return its answer."""
        return self.call(service, Trigger)

    def call(self, service: str, kind: Any) -> Any:
        """Call a service of type ``kind`` without request fields and return its answer."""
        client = self.node.create_client(kind, service)
        self.wait_for(client.service_is_ready, f'service {service}')
        future = client.call_async(kind.Request())
        self.wait_for(future.done, f'answer from {service}')
        return future.result()

    def reference_status(self) -> dict[str, Any]:
        """The controller's ~/reference_status: what its schedule holds, what it refused."""
        return message_fields(self.call('/controller/reference_status', ControllerStatus))

    def set_parameter(self, node: str, name: str, value: Any) -> Any:
        """Set one parameter through the node's SetParameters service (as ros2 param set)."""
        client = AsyncParameterClient(self.node, node)
        self.wait_for(lambda: client.services_are_ready(), f'parameter services of {node}')
        future = client.set_parameters([Parameter(name, value=value)])
        self.wait_for(future.done, f'answer from {node}/set_parameters')
        (result,) = future.result().results
        return result


@pytest.fixture
def probe(nodes: Callable[..., Any], ros_context: Any) -> Iterator[Probe]:
    """A probe node on a MultiThreadedExecutor of the test's context; the nodes come with add."""
    executor = MultiThreadedExecutor(context=ros_context)
    node = nodes(Node, node_name='probe')
    statuses: list[Any] = []
    node.create_subscription(DiagnosticArray, DIAGNOSTICS,
                             lambda array: statuses.extend(array.status), DIAGNOSTICS_QOS)
    executor.add_node(node)
    yield Probe(nodes, executor, node, statuses, {}, {})
    executor.shutdown()


def values(status: Any) -> dict[str, str]:
    """A DiagnosticStatus' key/values as a mapping."""
    return {item.key: item.value for item in status.values}


def setpoint(q2: float, at: float = 0.0) -> Any:
    """A BalanceSetpoint of q2 (rad) from ``at`` (s)."""
    message = BalanceSetpoint(q2=float(q2))
    message.header.stamp = stamp(round(at * 1e9))
    return message


def trajectory(names: Sequence[str], times: Sequence[float], positions: Sequence[float],
               velocities: Sequence[float] = (), at: float = 1.0) -> Any:
    """A JointTrajectory from field values, bypassing every client-side check."""
    message = JointTrajectory(joint_names=list(names))
    message.header.stamp = stamp(round(at * 1e9))
    for i, (t, q) in enumerate(zip(times, positions, strict=True)):
        ns = round(t * 1e9)
        message.points.append(JointTrajectoryPoint(
            positions=[float(q)], velocities=[float(velocities[i])] if velocities else [],
            time_from_start=Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
    return message


def estimate(t: float, names: Sequence[str] = ('foot', 'hip'), q2: float = 0.0,
             q1: float | None = None, rates: Sequence[float] = (0.0, 0.0)) -> Any:
    """A sensor_msgs/JointState at sim time t near the balanced pose of q2 (Table 1)."""
    first = TABLE1.balanced_q1(q2) if q1 is None else q1
    return joint_state(round(t * 1e9), names, (first, q2)[:len(names)], rates[:len(names)])


def controller(probe: Probe, **parameters: Any) -> Any:
    """A controller node (default law angular_momentum) holding one valid setpoint, q2d = 0."""
    node = probe.add(ControllerNode, **parameters)
    probe.publish('/balance_setpoint', setpoint(0.0))
    probe.wait_for(lambda: probe.reference_status()['setpoints'] == 1, 'the valid setpoint held')
    return node


@ros
@pytest.mark.parametrize(('parameters', 'q2', 'reason'), [
    pytest.param({}, math.nan, 'setpoint q2 must be finite, got nan', id='nan'),
    pytest.param({}, math.inf, 'setpoint q2 must be finite, got inf', id='inf'),
    pytest.param({}, 4.0, 'setpoint q2 = 4 rad is beyond +-3.14159 rad', id='beyond-pi'),
    pytest.param(model_overrides(NEUTRAL_MODEL), math.pi, 'neutral balance', id='neutral'),
    pytest.param(model_overrides(UNCONTROLLABLE_MODEL), UNCONTROLLABLE_Q2, 'uncontrollable',
                 id='uncontrollable'),
    pytest.param({'controller': 'angular_momentum_2012'}, 2.5,
                 'angular_momentum_2012 cannot balance at this setpoint: q2d = 2.5 rad: the '
                 '2012 controller (eq 11) balances only with both links pointing upward',
                 id='outside-the-2012-range'),
])
def test_a_bad_setpoint_is_refused_on_arrival_and_the_schedule_kept(
        probe: Probe, parameters: dict[str, Any], q2: float, reason: str) -> None:
    controller(probe, **parameters)
    probe.publish('/balance_setpoint', setpoint(q2, at=1.0))  # after the valid one: no replace
    (status,) = probe.rejections('controller/balance_setpoint')
    assert reason in status.message
    assert status.level == b'\x02'  # ERROR
    assert status.hardware_id == 'balancer'
    assert values(status)['value'].startswith(f'q2 = {q2!r} rad')
    assert 'schedule of 1 setpoint(s) and 0 trajectory(ies)' in values(status)['kept']
    status_now = probe.reference_status()  # still answering, schedule as before
    assert (status_now['setpoints'], status_now['trajectories'], status_now['rejected']) == \
        (1, 0, 1)


@ros
@pytest.mark.parametrize(('parameters', 'message', 'reason'), [
    pytest.param({}, trajectory(['foot'], [1.0], [0.1]), "joint_names must be ['hip']",
                 id='wrong-joint-names'),
    pytest.param({}, trajectory([], [1.0], [0.1]), "joint_names must be ['hip']",
                 id='missing-joint-names'),
    pytest.param({}, trajectory(['hip'], [1.0, 0.5], [0.1, 0.2]), 'times must increase',
                 id='non-increasing-times'),
    pytest.param({}, trajectory(['hip'], [0.0, 1.0], [0.1, math.nan]),
                 'point 1 position must be finite', id='nan'),
    pytest.param({}, trajectory(['hip'], [], []), 'trajectory has no points', id='empty'),
    pytest.param({}, trajectory(['hip'], [0.0, 0.01], [0.0, 1.0]),
                 'velocity implied between points 0 and 1 = 100 rad/s is beyond +-50',
                 id='absurd-implied-velocity'),
    pytest.param({}, trajectory(['hip'], [0.0, 1.0], [0.0, 0.2], velocities=[0.0, 1e3]),
                 'point 1 velocity = 1000 rad/s is beyond', id='absurd-velocity'),
    pytest.param({'controller': 'angular_momentum_2012'},
                 trajectory(['hip'], [0.0, 5.0], [0.0, 2.5]), 'both links pointing upward',
                 id='outside-the-2012-range'),
    pytest.param(model_overrides(UNCONTROLLABLE_MODEL),
                 trajectory(['hip'], [0.0, 5.0], [0.3, 0.8]), 'uncontrollable',
                 id='sweeping-an-uncontrollable-target'),
])
def test_a_bad_trajectory_is_refused_on_arrival_and_the_schedule_kept(
        probe: Probe, parameters: dict[str, Any], message: Any, reason: str) -> None:
    controller(probe, **parameters)
    probe.publish('/hip_trajectory', message)
    (status,) = probe.rejections('controller/hip_trajectory')
    assert reason in status.message
    assert 'schedule of 1 setpoint(s) and 0 trajectory(ies)' in values(status)['kept']
    status_now = probe.reference_status()
    assert (status_now['setpoints'], status_now['trajectories'], status_now['rejected']) == \
        (1, 0, 1)


@ros
def test_a_reference_refused_when_due_keeps_the_previous_target_and_the_commands(
        probe: Probe) -> None:
    """A target accepted for eq (12) becomes due after a swap to eq (11), which cannot take it."""
    node = controller(probe)
    probe.publish('/balance_setpoint', setpoint(2.5, at=0.5))
    probe.wait_for(lambda: probe.reference_status()['setpoints'] == 2, 'both setpoints held')
    result = probe.set_parameter('controller', 'controller', 'angular_momentum_2012')
    assert result.successful, result.reason  # no reference is active yet: nothing refuses it
    commands = probe.listen('/hip_command', HipCommand)
    references = probe.listen('/joint_states/reference', JointStateMsg, node.reference_pub)
    for t in (0.0, 1.0, 1.001, 1.002):  # one at a time, as the loop sends them (keep-last 1)
        answered = len(commands), len(references)
        probe.publish('/joint_states/estimated', estimate(t))
        # Two topics: the reference, published first, may still arrive after the command.
        probe.wait_for(lambda: len(commands) > answered[0]  # noqa: B023 (waited for here)
                       and len(references) > answered[1],  # noqa: B023
                       'a command and a reference for every estimate')
    assert len(commands) == 4
    first, second = probe.rejections('controller/reference', 2)
    assert first.message.startswith('t = 1.000 s: ')
    assert 'both links pointing upward' in first.message
    assert (values(first)['count'], values(second)['count']) == ('1', '2')  # 3rd not reported
    assert [message.step for message in commands] == [0, 1000, 1001, 1002]
    assert all(math.isfinite(message.value) for message in commands)
    assert [list(message.position) for message in references] == [[0.0]] * 4  # kept q2d = 0


@ros
@pytest.mark.parametrize(('message', 'reason'), [
    pytest.param(estimate(0.0, names=('foot',)), "without the joints ('foot', 'hip')",
                 id='missing-joint'),
    pytest.param(estimate(0.0, q2=math.nan), 'values must be finite', id='nan'),
])
def test_a_bad_estimate_gets_no_command_and_the_controller_goes_on(
        probe: Probe, message: Any, reason: str) -> None:
    controller(probe)
    commands = probe.listen('/hip_command', HipCommand)
    probe.publish('/joint_states/estimated', message)
    (status,) = probe.rejections('controller/joint_states/estimated')
    assert reason in status.message
    probe.publish('/joint_states/estimated', estimate(0.001))
    probe.wait_for(lambda: bool(commands), 'a command for the valid estimate')
    assert [command.step for command in commands] == [1]


@ros
def test_a_second_estimate_for_a_stamp_that_disagrees_is_flagged_and_not_answered(
        probe: Probe) -> None:
    """Issue 14: a spoofed estimate (q1 1 rad off) for a stamp the controller has answered is
    flagged at once and gets no command; the next valid one is answered as before."""
    controller(probe)
    commands = probe.listen('/hip_command', HipCommand)
    probe.publish('/joint_states/estimated', estimate(0.0))
    probe.wait_for(lambda: len(commands) == 1, 'the command for the estimate')
    probe.publish('/joint_states/estimated', estimate(0.0, q1=TABLE1.balanced_q1(0.0) + 1.0))
    (status,) = probe.rejections('controller/joint_states/estimated conflict')
    assert 'a second estimate for stamp 0 ns disagrees with the one used' in status.message
    probe.publish('/joint_states/estimated', estimate(0.001))
    probe.wait_for(lambda: len(commands) == 2, 'the command for the next estimate')
    assert [command.step for command in commands] == [0, 1]


@ros
def test_refusals_between_valid_inputs_are_reported_at_a_bounded_rate(
        probe: Probe, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 14: a stranger's bad estimates between the graph's own end and start a streak each
    time; at most REPORT_BURST reports go out at once, the rest are counted (``unreported``) in a
    report the once-a-second flush sends. A refused estimate changes nothing: every valid one is
    answered. The refill rate is lowered to 1 report per second for the test: on a slow host the
    probe's executor delivers the 120 messages over several seconds, and 10 a second would then
    report each refusal on its own (a rate, not the burst, is what the arrival speed decides)."""
    monkeypatch.setattr(diagnostics, 'REPORTS_PER_SECOND', 1.0)
    controller(probe)
    commands = probe.listen('/hip_command', HipCommand)
    bad = 3 * REPORT_BURST
    for k in range(bad):
        probe.publish('/joint_states/estimated', estimate(0.001 * k, names=()))
        probe.publish('/joint_states/estimated', estimate(0.001 * k))
    probe.wait_for(lambda: len(commands) == bad, 'a command for every valid estimate')
    assert [command.step for command in commands] == list(range(bad))
    name = 'controller/joint_states/estimated'

    def accounted() -> int:  # each report stands for itself and the refusals it says it held
        return sum(1 + int(values(status).get('unreported', 0)) for status in probe.statuses
                   if status.name == name)
    probe.wait_for(lambda: accounted() == bad, 'every refusal reported or counted')
    reports = [status for status in probe.statuses if status.name == name]
    assert len(reports) < bad
    assert any('unreported' in values(status) for status in reports)


@ros
@pytest.mark.parametrize(('name', 'value', 'reason'), [
    pytest.param('controller', 'nope', "controller = 'nope' is not one of", id='unknown-law'),
    pytest.param('angular_momentum.pole', -1.0, 'angular_momentum.pole = -1 1/s is outside (0',
                 id='negative-pole'),
    pytest.param('angular_momentum.pole', math.nan, 'angular_momentum.pole must be finite',
                 id='nan-gain'),
    pytest.param('lqr.r_weight', math.inf, 'lqr.r_weight must be finite', id='inf-gain'),
    pytest.param('angular_momentum.pole', 'fast', 'angular_momentum.pole (1/s) must be a double',
                 id='wrong-type'),
    pytest.param('control_period', 0.002, 'control_period is read-only', id='read-only'),
    pytest.param('angular_momentum.poles', 5.0,
                 'angular_momentum.poles is not a parameter of controller', id='unknown-name'),
])
def test_a_bad_parameter_is_refused_reported_and_the_old_value_kept(
        probe: Probe, name: str, value: Any, reason: str) -> None:
    node = controller(probe)
    before = node.get_parameter(name).value if node.has_parameter(name) else None
    result = probe.set_parameter('controller', name, value)
    assert not result.successful
    (status,) = probe.rejections('controller/parameters')
    assert reason in status.message
    assert values(status)['parameter'] == name
    if before is not None:
        assert node.get_parameter(name).value == before
        assert values(status)['kept'] == f'{name} = {before!r}'
    assert probe.reference_status()['controller'] == 'angular_momentum'  # still answering


@ros
def test_a_law_that_cannot_take_the_present_reference_is_refused_by_the_whole_node_check(
        probe: Probe) -> None:
    node = controller(probe)
    probe.publish('/balance_setpoint', setpoint(2.5, at=0.5))
    probe.wait_for(lambda: probe.reference_status()['setpoints'] == 2, 'both setpoints held')
    probe.publish('/joint_states/estimated', estimate(0.5, q2=2.5))  # 2.5 rad is now the target
    probe.wait_for(lambda: node.reference is not None and node.reference.q2 == 2.5,
                   'the 2.5 rad target taken')
    result = probe.set_parameter('controller', 'controller', 'angular_momentum_2012')
    assert not result.successful
    (status,) = probe.rejections('controller/parameters')
    assert 'both links pointing upward' in status.message
    assert node.get_parameter('controller').value == 'angular_momentum'
    assert node.stage.controller.name == 'angular_momentum'


@ros
@pytest.mark.parametrize(('message', 'reason'), [
    pytest.param(estimate(1.0, names=('foot', 'knee')), "without the joints ('foot', 'hip')",
                 id='missing-joint'),
    pytest.param(estimate(1.0, q1=math.nan), 'values must be finite', id='nan-position'),
    pytest.param(estimate(1.0, rates=(math.inf, 0.0)), 'values must be finite',
                 id='inf-velocity'),
    pytest.param(estimate(1.0, rates=()), '2 name(s) but 2 position(s) and 0 velocity(ies)',
                 id='no-velocities'),
])
def test_a_bad_joint_state_is_refused_by_the_sensors_which_go_on(
        probe: Probe, message: Any, reason: str) -> None:
    probe.add(SensorNode)
    estimated = probe.listen('/joint_states/estimated', JointStateMsg)
    probe.publish('/joint_states', message)
    (status,) = probe.rejections('sensors/joint_states')
    assert reason in status.message
    probe.publish('/joint_states', estimate(2.0, q2=0.1))
    probe.wait_for(lambda: bool(estimated), 'the estimate of the valid state')
    assert [(m.header.stamp.sec, list(m.position)) for m in estimated] == \
        [(2, [TABLE1.balanced_q1(0.1), 0.1])]  # nothing for the bad one; the valid one exact


def plant_step(probe: Probe, states: list[Any], k: int, value: float, mode: int = 0,
               q2_reference: float = 0.0) -> None:
    """Answer the plant's step k (once its state is out) with a command."""
    probe.wait_for(lambda: len(states) > k, f'the plant state of step {k}')
    command = HipCommand(mode=mode, value=value, step=k, q2_reference=q2_reference)
    command.header.stamp = states[k].header.stamp
    probe.publish('/hip_command', command)


@ros
def test_a_non_finite_command_is_refused_and_the_previous_one_held(probe: Probe) -> None:
    probe.add(PlantNode)
    states = probe.listen('/joint_states', JointStateMsg)
    reports = probe.listen('/plant_status', PlantStatus)
    assert probe.trigger('/plant/start').success
    for k, value in enumerate((0.2, math.nan, math.inf, math.nan, 0.1)):
        plant_step(probe, states, k, value)
    probe.wait_for(lambda: len(reports) == 5, 'the status of every step')
    assert [report.hip_torque for report in reports] == [0.2, 0.2, 0.2, 0.2, 0.1]
    assert all(math.isfinite(v) for state in states for v in (*state.position, *state.velocity))
    first, second, last = probe.rejections('plant/hip_command', 3)
    assert 'value nan for step 1 is not finite' in first.message
    assert values(first)['kept'] == 'the previous command 0.2 for this step'
    assert [values(s)['count'] for s in (first, second, last)] == ['1', '2', '3']
    assert 'for step 3' in last.message  # the streak's end, reported when step 4 was accepted


@ros
def test_the_plant_reports_the_balanced_q1_of_the_commands_reference(probe: Probe) -> None:
    """PlantStatus.q1_reference is the true robot's balanced q1 of the q2d each command carries;
    a non-finite q2d changes nothing, and the plant steps on through it."""
    probe.add(PlantNode)
    states = probe.listen('/joint_states', JointStateMsg)
    reports = probe.listen('/plant_status', PlantStatus)
    assert probe.trigger('/plant/start').success
    true_robot = RobotModel(TABLE1_SIMULATOR)
    for k, q2 in enumerate((0.3, math.nan, math.inf, -0.2)):
        plant_step(probe, states, k, 0.0, q2_reference=q2)
    probe.wait_for(lambda: len(reports) == 4, 'the status of every step')
    q1 = [report.q1_reference for report in reports]
    assert q1 == [true_robot.balanced_q1(0.3)] * 3 + [true_robot.balanced_q1(-0.2)]


@ros
def test_a_command_in_the_wrong_mode_is_refused_and_the_plant_steps_on(probe: Probe) -> None:
    """Issue 14: the wrong mode is a refused input (the previous command kept), no longer a
    fault that stops the plant."""
    probe.add(PlantNode)
    states = probe.listen('/joint_states', JointStateMsg)
    reports = probe.listen('/plant_status', PlantStatus)
    assert probe.trigger('/plant/start').success
    plant_step(probe, states, 0, 0.2)
    plant_step(probe, states, 1, 0.5, mode=HipCommand.MODE_VELOCITY)
    plant_step(probe, states, 2, 0.1)
    probe.wait_for(lambda: len(reports) == 3, 'the status of every step')
    (status,) = probe.rejections('plant/hip_command')
    assert 'mode 1 but this plant takes torque commands' in status.message
    assert [report.hip_torque for report in reports] == [0.2, 0.2, 0.1]
    assert not any(report.fault for report in reports)


@ros
def test_implausible_commands_are_refused_and_never_stop_the_plant(probe: Probe) -> None:
    """1e300 and 1.7e308 N m (beyond the 10 N m limit), a step far ahead (2^64 - 1) and one far
    behind: refused on /diagnostics, the previous command kept, the run goes on (issue 14)."""
    probe.add(PlantNode)
    states = probe.listen('/joint_states', JointStateMsg)
    reports = probe.listen('/plant_status', PlantStatus)
    assert probe.trigger('/plant/start').success
    plant_step(probe, states, 0, 0.2)
    plant_step(probe, states, 1, 1e300)
    plant_step(probe, states, 2, 1.7e308)
    probe.wait_for(lambda: len(states) > 3, 'the plant state of step 3')
    for step in (2**64 - 1, 2**63, 4):  # ahead of the plant: dropped, step 3 still waits
        command = HipCommand(mode=0, value=5.0, step=step)
        command.header.stamp = states[3].header.stamp
        probe.publish('/hip_command', command)
    plant_step(probe, states, 3, -0.1)
    probe.wait_for(lambda: len(reports) == 4, 'the status of every step')
    assert [report.hip_torque for report in reports] == [0.2, 0.2, 0.2, -0.1]
    assert not any(report.fault or report.safe_state for report in reports)
    refusals = probe.rejections('plant/hip_command', 3)
    messages = ' | '.join(status.message for status in refusals)
    assert "value 1e+300 N m for step 1 is beyond the actuator's 10 N m" in messages
    assert 'ahead of the plant' in messages


@ros
def test_the_reference_node_refuses_a_parameter_set_with_a_report(probe: Probe) -> None:
    node = probe.add(ReferenceNode)
    result = probe.set_parameter('reference', 'segments', '[{"at": 0, "step": 0.5}]')
    assert not result.successful
    (status,) = probe.rejections('reference/parameters')
    assert 'segments is read-only' in status.message
    assert node.get_parameter('segments').value == '[]'


@ros
@pytest.mark.parametrize(('line', 'message'), [
    pytest.param('      speed: 2.0\n', 'unknown parameter(s) robot.speed', id='unknown-key'),
    pytest.param("      m1: '0.5 kg'\n", 'robot.m1', id='wrong-unit'),
    pytest.param('      m1: [0.5\n', "bad --ros-args: Failed to parse ROS arguments: Couldn't "
                 'parse params file', id='not-yaml'),
])
def test_a_bad_params_file_stops_the_node_at_start_up_naming_the_field(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], line: str, message: str) -> None:
    path = tmp_path / 'params.yaml'
    path.write_text(f'plant:\n  ros__parameters:\n    robot:\n{line}', encoding='utf-8')
    assert main(['plant_node', '--ros-args', '--params-file', str(path)]) == 2
    error = capsys.readouterr().err
    assert error.startswith('error: ')
    assert message in error


BAD_COMMAND = ('duration: 2\ncontroller: {name: angular_momentum_2012}\n'
               'command: [{at: 0.5, step: 2.5}]\n')
"""A scenario whose step leaves the 2012 law's balance range (a link would point downward)."""


@ros
def test_the_bringup_stops_when_the_controller_refuses_the_scenarios_command(
        tmp_path: Path, run_bringup: Callable[..., subprocess.CompletedProcess[str]]) -> None:
    scenario = tmp_path / 'bad.yaml'
    scenario.write_text(BAD_COMMAND, encoding='utf-8')
    bag = tmp_path / 'bag'
    result = run_bringup(str(scenario), '--single-process', '--bag', str(bag), cwd=tmp_path)
    assert result.returncode == 3, result.stderr
    assert ('rejected: controller/balance_setpoint at t = 0.000 s: angular_momentum_2012 cannot '
            'balance at this setpoint: q2d = 2.5 rad') in result.stderr
    assert 'the controller refused 1 of the setpoint(s) and trajectory(ies)' in result.stderr
    assert [r.name for r in read_rejections(bag)] == ['controller/balance_setpoint']


@ros
def test_a_law_that_cannot_compute_sends_no_command_says_why_and_goes_on(
        probe: Probe, monkeypatch: pytest.MonkeyPatch) -> None:
    """Grizzle's law at its singularity raises: no command (the plant's timeout or watchdog then
    acts), a DiagnosticStatus naming the step, and the node answers the next estimate."""
    node = controller(probe, controller='grizzle')
    working = node.stage.step

    def singular(state: JointState) -> Any:
        raise ControllerSingularityError('|b| fell below 5 % of its value at the target')
    monkeypatch.setattr(node.stage, 'step', singular)
    commands = probe.listen('/hip_command', HipCommand)
    probe.publish('/joint_states/estimated', estimate(0.0))
    (status,) = probe.rejections('controller/control_law')
    assert status.message.startswith('no command for step 0 (t = 0.000 s): |b| fell below')
    monkeypatch.setattr(node.stage, 'step', working)
    probe.publish('/joint_states/estimated', estimate(0.001))
    probe.wait_for(lambda: bool(commands), 'a command once the law computes again')
    assert [command.step for command in commands] == [1]


@ros
def test_balancer_cmd_reports_the_controllers_verdict(probe: Probe) -> None:
    """A setpoint balancer-cmd itself accepts but the active law cannot balance: the command
    says the controller refused it, with the controller's reason, and exits 2."""
    node = controller(probe, controller='angular_momentum_2012')
    cmd = (sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.cli_cmd', 'setpoint')
    refused = probe.run(*cmd, '2.5')
    assert refused.returncode == 2, refused.stderr
    assert 'the controller refused the balance_setpoint: ' in refused.stderr
    assert 'both links pointing upward' in refused.stderr
    accepted = probe.run(*cmd, '0.5')
    assert accepted.returncode == 0, accepted.stderr
    assert 'accepted by the controller' in accepted.stdout
    assert probe.reference_status()['rejected'] == 1
    references = probe.listen('/joint_states/reference', JointStateMsg, node.reference_pub)
    probe.publish('/joint_states/estimated', estimate(0.0))
    probe.wait_for(lambda: bool(references), 'the reference in effect')
    assert list(references[0].position) == [0.5]  # the accepted setpoint, not 2.5


@ros
@pytest.mark.parametrize(('cls', 'topic', 'msg_type', 'name'), [
    pytest.param(PlantNode, '/hip_command', HipCommand, 'plant/hip_command publishers',
                 id='plant-hip_command'),
    pytest.param(ControllerNode, '/joint_states/estimated', JointStateMsg,
                 'controller/estimate publishers', id='controller-estimate'),
])
def test_a_second_publisher_on_a_single_publisher_topic_is_reported_at_once(
        probe: Probe, cls: type[Any], topic: str, msg_type: Any, name: str) -> None:
    """Issue 14: two publishers where the graph has one (a stranger, a second graph) are said
    on /diagnostics within a check period (0.25 s)."""
    probe.add(cls)
    probe.publish(topic, msg_type())  # the graph's own publisher (the probe's)
    stranger = probe.node.create_publisher(msg_type, topic, STREAM_QOS)
    (status,) = probe.rejections(name)
    assert f'2 publishers on {topic}, which must have one' in status.message
    assert values(status)['publishers'] == '2'
    probe.node.destroy_publisher(stranger)
# --- who may publish a reference ----------------------------------------------------------------

DEFAULT_QOS_DEPTH = 10
"""What ``ros2 topic pub``, rqt and Foxglove publish with: reliable, volatile, keep last 10."""


@ros
def test_a_default_qos_publisher_commands_the_controller_and_each_sample_counts_once(
        probe: Probe) -> None:
    controller(probe)  # one setpoint from a transient-local publisher: counted once
    default = probe.node.create_publisher(BalanceSetpoint, '/balance_setpoint', DEFAULT_QOS_DEPTH)
    probe.wait_for(lambda: default.get_subscription_count() >= 1, 'a match with default QoS')
    default.publish(setpoint(0.3, at=1.0))
    default.publish(setpoint(0.35, at=1.5))
    probe.wait_for(lambda: probe.reference_status()['setpoints'] == 3, 'both default-QoS samples')
    tl_trajectory = trajectory(['hip'], [0.0, 1.0], [0.0, 0.2], at=2.0)
    probe.publish('/hip_trajectory', tl_trajectory)
    default_trajectories = probe.node.create_publisher(JointTrajectory, '/hip_trajectory',
                                                       DEFAULT_QOS_DEPTH)
    probe.wait_for(lambda: default_trajectories.get_subscription_count() >= 1, 'a match')
    default_trajectories.publish(trajectory(['hip'], [0.0, 1.0], [0.2, 0.4], at=3.0))
    probe.wait_for(lambda: probe.reference_status()['trajectories'] == 2, 'both trajectories')
    status = probe.reference_status()
    assert (status['setpoints'], status['trajectories'], status['rejected']) == (3, 2, 0)


@ros
def test_a_late_joining_controller_gets_the_setpoint_a_transient_local_publisher_sent(
        probe: Probe) -> None:
    probe.publish('/balance_setpoint', setpoint(0.25))  # before any controller exists
    node = probe.add(ControllerNode)
    probe.wait_for(lambda: probe.reference_status()['setpoints'] == 1, 'the setpoint held')
    references = probe.listen('/joint_states/reference', JointStateMsg, node.reference_pub)
    probe.publish('/joint_states/estimated', estimate(0.0))
    probe.wait_for(lambda: bool(references), 'the reference in effect')
    assert list(references[0].position) == [0.25]
    assert probe.reference_status()['setpoints'] == 1  # its live copy was not counted twice


# --- parameters as ROS users write them -------------------------------------------------------

@ros
def test_an_integer_for_a_double_is_that_double_at_run_time(probe: Probe) -> None:
    node = controller(probe)
    result = probe.set_parameter('controller', 'angular_momentum.pole', 4)  # ros2 param set ... 4
    assert result.successful, result.reason
    value = node.get_parameter('angular_momentum.pole').value
    assert value == 4.0
    assert isinstance(value, float)
    assert node.stage.controller.params['pole'] == 4.0  # the law was rebuilt with it


@ros
def test_an_unknown_parameter_gets_the_nodes_own_reason_naming_the_valid_ones(
        probe: Probe) -> None:
    controller(probe)
    result = probe.set_parameter('controller', 'angular_momentum.poles', 5.0)
    assert not result.successful
    assert result.reason.startswith('angular_momentum.poles is not a parameter of controller '
                                    '(its parameters: controller, control_period, ')
    assert 'angular_momentum.pole,' in result.reason
    cmd = probe.run(sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.cli_cmd', 'param',
                    'controller', 'angular_momentum.poles', '5')
    assert cmd.returncode == 2, cmd.stderr
    assert 'is not a parameter of controller (its parameters: ' in cmd.stderr
    assert 'undeclared' not in cmd.stderr
    accepted = probe.run(sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.cli_cmd',
                         'param', 'controller', 'angular_momentum.pole', '5')
    assert accepted.returncode == 0, accepted.stderr


@ros
def test_an_integer_for_a_double_in_a_params_file_is_that_double(
        nodes: Callable[..., Any], tmp_path: Path) -> None:
    path = tmp_path / 'params.yaml'
    path.write_text('controller:\n  ros__parameters:\n    angular_momentum:\n      pole: 4\n'
                    'plant:\n  ros__parameters:\n    robot:\n      m1: 1\n', encoding='utf-8')
    args = ['--ros-args', '--params-file', str(path)]
    node = nodes(ControllerNode, cli_args=args)
    assert node.get_parameter('angular_momentum.pole').value == 4.0
    assert node.stage.controller.params['pole'] == 4.0
    plant = nodes(PlantNode, cli_args=args)
    assert plant.get_parameter('robot.m1').value == 1.0
    assert plant.model.parameters.m1 == 1.0


@ros
def test_a_real_time_plant_without_its_loop_does_not_start_its_clock_and_names_the_node(
        probe: Probe) -> None:
    statuses = probe.listen('/plant_status', PlantStatus)
    probe.add(PlantNode, mode='realtime', command_timeout=0.5, duration=1.0)
    assert probe.trigger('/plant/start').success
    probe.wait_for(lambda: any(s.fault for s in statuses), 'the bounded wait to end')
    (status,) = statuses  # no step was integrated: the only status is the fault
    assert int(status.step) == 0
    assert 'no /hip_command for step 0 (t = 0.000 s) within 0.5 s (the real-time clock starts ' \
           "on step 0's command)" in status.fault
    assert 'is the sensors node running?' in status.fault
    assert not status.safe_state  # the watchdog was never armed


@ros
def test_a_sensor_node_behind_feeds_every_queued_state_to_its_observers_and_answers_the_newest(
        probe: Probe) -> None:
    """Five true states queued before the sensor node runs (a node that fell behind, real time):
    all five step its Harnefors-Nee observers, as offline, and one estimate goes out, the newest
    state's (not five, of which the controller would read the last)."""
    parameters = {'observer.enabled': True}
    sensors = probe.add(SensorNode, **parameters)
    estimated = probe.listen('/joint_states/estimated', JointStateMsg)
    states = [estimate(0.001 * k, q2=0.01 * k, rates=(0.0, 10.0 * k)) for k in range(1, 6)]
    probe.executor.remove_node(sensors)  # queued, not taken: the node is not running
    for message in states:
        probe.publish('/joint_states', message)
    probe.wait_for(lambda: sensors.count_publishers('/joint_states') == 1, 'the publisher')
    probe.executor.add_node(sensors)
    newest = states[-1].header.stamp
    probe.wait_for(lambda: bool(estimated) and estimated[-1].header.stamp == newest,
                   'the estimate of the newest state')
    offline = SensorSpec.from_values({**SensorSpec().values(), **parameters}).build()
    for message in states:
        last = offline.sample(read_joint_state(message, ('foot', 'hip'))).estimate
    assert len(estimated) == 1
    assert list(estimated[0].velocity) == [last.q1_dot, last.q2_dot]
    assert last.q2_dot != 0.0  # the observers did move
