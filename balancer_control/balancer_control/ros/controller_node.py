"""The controller node: estimate + reference schedule -> /hip_command, /controller_state.

Per step it publishes the command (carrying the q2d it steers to, for the plant's status) and,
while something reads it (the bringup's recorder, a viewer), its state (q2d and its rate
included); /joint_states/reference, the same q2d and rate as a JointState for viewers, also goes
out only while subscribed: no node of the graph needs either, and every message costs its
publisher and each reader time (docs/performance.md).

One node class hosts the whole controller registry: the parameter ``controller`` picks the law
(swappable while running) and every registered law's gains are parameters ``<name>.<gain>``.
``presets.<name>`` are the console scripts (``lqr_controller``, ...) that preset ``controller``.

Bad input is refused, logged and published on /diagnostics
(``balancer_plant.ros.diagnostics.Rejections``) while the node keeps its previous valid state: a
setpoint or trajectory that is malformed or has a target outside the active law's balance range
(:mod:`balancer_control.balance_range`) on arrival, leaving the schedule as it was; a scheduled
reference the law cannot take when it becomes due (the law or its gains changed since it
arrived), keeping the previous target; a parameter set, keeping the old values; a malformed
estimate, answered with no command. An estimate for the stamp the law last stepped on (the
lockstep plant sends a state again while it waits, ``resend_after``) gets the same command again.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState as JointStateMsg
from trajectory_msgs.msg import JointTrajectory

from balancer_control.balance_range import check_entry
from balancer_control.control_stage import ControlStage
from balancer_control.controllers.base import Controller, Reference
from balancer_control.estimate_check import SameStampCheck
from balancer_control.reference_schedule import Entry, ReferenceSchedule
from balancer_control.refused_content import RefusedContent
from balancer_control.registry import CONTROLLERS
from balancer_control.ros.reference_messages import setpoint_entry, trajectory_entry
from balancer_control.stage_specs import ControlSpec, control_params
from balancer_msgs.msg import BalanceSetpoint, ControllerState, HipCommand
from balancer_msgs.srv import ControllerStatus
from balancer_plant.answers import LastAnswer
from balancer_plant.errors import BalancerError, TargetError
from balancer_plant.model import JointState
from balancer_plant.parameters import Param, Value
from balancer_plant.ros.conversions import joint_state, read_joint_state, stamp_to_ns
from balancer_plant.ros.diagnostics import PublisherWatch, Rejections
from balancer_plant.ros.parameters import NODE_OPTIONS, ParameterTable
from balancer_plant.ros.qos import LATEST_ONLY, STREAM_QOS, state_qos, subscribe_schedule
from balancer_plant.ros.run_token import RunToken
from balancer_plant.ros.spin import run_node
from balancer_plant.run_token import RUN_TOKEN_PARAM
from balancer_plant.timebase import seconds_to_ns
from balancer_plant.topics import (
    BALANCE_SETPOINT,
    CONTROLLER_STATE,
    HIP_COMMAND,
    HIP_TRAJECTORY,
    JOINT_NAMES,
    JOINT_STATES_ESTIMATED,
    JOINT_STATES_REFERENCE,
)


def node_params(default_controller: str = 'angular_momentum') -> list[Param]:
    """The node's parameters: its control stage's (with ``default_controller`` as the law), then
    the node's own."""
    return [*control_params(default_controller), RUN_TOKEN_PARAM, LATEST_ONLY]


class ControllerNode(Node):
    """Owns a ControlStage and a ReferenceSchedule; answers each estimate with one command."""

    def __init__(self, name: str = 'controller', default_controller: str = 'angular_momentum',
                 **kwargs: object) -> None:
        super().__init__(name, **NODE_OPTIONS, **kwargs)  # type: ignore[arg-type]
        self.schedule = ReferenceSchedule()
        self.reference: Reference | None = None
        self.now = 0.0
        self.rejected = 0
        """Setpoints and trajectories refused on arrival (reported by ~/reference_status)."""
        self.rejections = Rejections(self)
        self.table = ParameterTable(self, node_params(default_controller),
                                    rejections=self.rejections, check=self._check,
                                    on_change=self._changed)
        p = self.table
        self.run_token = RunToken(self, self.rejections, str(p['run_token']))
        self.stage = ControlSpec.from_values(p.values).build()
        self.model = self.stage.controller.model
        self.period = float(p['control_period'])
        self.period_ns = seconds_to_ns(self.period)
        self.mode = (HipCommand.MODE_VELOCITY if self.stage.actuator_path is not None
                     else HipCommand.MODE_TORQUE)
        self.q1_target = math.nan
        self.estimates = SameStampCheck()
        """The estimates used for the latest stamps: a second that differs is flagged."""
        self.answer = LastAnswer()
        """The command sent for the latest stamp the law stepped on: a repeat of the stamp (the
        plant's resend) gets it again; the law does not step twice."""
        self._warned: set[str] = set()
        self.command_pub = self.create_publisher(HipCommand, HIP_COMMAND, STREAM_QOS)
        self.state_pub = self.create_publisher(ControllerState, CONTROLLER_STATE, STREAM_QOS)
        self.reference_pub = self.create_publisher(JointStateMsg, JOINT_STATES_REFERENCE,
                                                   STREAM_QOS)
        self.run_token.subscribe(JointStateMsg, JOINT_STATES_ESTIMATED, self._on_estimate,
                                 state_qos(bool(p['latest_only'])), 'joint_states/estimated')
        self.publishers_watch = PublisherWatch(self, self.rejections,
                                               {JOINT_STATES_ESTIMATED: 'estimate'})
        self.refused_content = RefusedContent()
        """References refused for their fields, by their bytes: refused again unread."""
        subscribe_schedule(self, BalanceSetpoint, BALANCE_SETPOINT, self._reference_reader(
            BalanceSetpoint, setpoint_entry, _setpoint_text, 'balance_setpoint'), raw=True)
        subscribe_schedule(self, JointTrajectory, HIP_TRAJECTORY, self._reference_reader(
            JointTrajectory, trajectory_entry, _trajectory_text, 'hip_trajectory'), raw=True)
        self.create_service(ControllerStatus, '~/reference_status', self._on_status)

    # --- parameters -----------------------------------------------------------------------
    def _build(self, values: dict[str, Value]) -> Controller:
        """The controller the values name, with its gains, retargeted to the present reference."""
        controller = ControlSpec.from_values(values).make_law(getattr(self, 'model', None))
        if self.reference is not None:
            controller.set_reference(self.reference)
        return controller

    def _check(self, values: dict[str, Value]) -> str:
        """Refuse a law or gains that cannot be built or cannot take the present reference."""
        try:
            self._build(values)
        except BalancerError as error:
            return str(error)
        return ''

    def _changed(self, changed: dict[str, Value]) -> None:
        active = str(self.table['controller'])
        if 'controller' in changed or any(k.startswith(f'{active}.') for k in changed):
            self.stage = ControlStage(self._build(self.table.values), self.stage.actuator_path)
            self.get_logger().info(f'controller now {active} '
                                   f'{self.stage.controller.params} from t = {self.now:.3f} s')

    # --- the reference --------------------------------------------------------------------
    def _reference_reader(self, msg_type: Any, make: Callable[[Any, float], Entry],
                          text: Callable[[Any], str], input_name: str
                          ) -> Callable[[bytes], None]:
        """The callback of a reference topic's (raw) subscriptions: check an arriving entry
        (fields, then the active law's balance range) and schedule it, or refuse it with the
        reason and leave the schedule as it was. The bytes of one refused for its fields are
        remembered: the same bytes again (a stranger's flood, issue 14) are refused unread."""
        def read(data: bytes) -> None:
            known = self.refused_content.verdict(data)
            if known is not None:
                self._refuse_reference(input_name, *known)
                return
            message = deserialize_message(data, msg_type)
            try:
                entry = make(message, self.now)
            except BalancerError as error:
                self.refused_content.remember(data, str(error), text(message))
                self._refuse_reference(input_name, str(error), text(message))
                return
            try:
                entry = self.schedule.prepare(entry)
                check_entry(self._build(self.table.values), entry)
            except BalancerError as error:
                self._refuse_reference(input_name, str(error), text(message))
                return
            self.schedule.add(entry)
        return read

    def _refuse_reference(self, input_name: str, reason: str, value: str) -> None:
        """Count and report a refused setpoint or trajectory (a streak per reason)."""
        self.rejected += 1
        self.rejections.reject(input_name, reason, repeat_key=reason, value=value,
                               kept=self._kept())

    def _kept(self) -> str:
        """What the controller keeps following, for a refusal's report."""
        setpoints, trajectories = self.schedule.counts()
        target = ('no reference yet' if self.reference is None
                  else f'target q2d = {self.reference.q2:.6g} rad')
        return (f'{self.table["controller"]}, {target}, schedule of {setpoints} setpoint(s) '
                f'and {trajectories} trajectory(ies)')

    def _refuse_due(self, t: float, error: TargetError) -> None:
        """A scheduled reference the law cannot take now that it is due (the law or its gains
        changed since it arrived, or a trajectory sample between its points): the previous
        target is kept. One report per schedule entry, however many steps it is refused."""
        self.rejections.reject('reference', f't = {t:.3f} s: {error}',
                               repeat_key=self.schedule.entry_at(t), kept=self._kept())

    def _read_estimate(self, message: JointStateMsg) -> JointState | None:
        """The estimate of a /joint_states/estimated message, or None once it is refused."""
        return self.rejections.admit('joint_states/estimated',
                                     lambda: read_joint_state(message, JOINT_NAMES),
                                     kept='no command for this estimate')

    def _on_status(self, _request: ControllerStatus.Request,
                   response: ControllerStatus.Response) -> ControllerStatus.Response:
        response.setpoints, response.trajectories = self.schedule.counts()
        response.rejected = self.rejected
        response.controller = str(self.table['controller'])
        return response

    # --- one control step -----------------------------------------------------------------
    def _on_estimate(self, message: JointStateMsg) -> None:
        estimate = self._read_estimate(message)  # first: a refused one changes nothing
        if estimate is None:
            return
        ns = stamp_to_ns(message.header.stamp)
        conflict = self.estimates.conflict(ns, estimate)
        if conflict:  # a spoofed estimate (with the token, or on a graph without one)
            self.rejections.reject('joint_states/estimated conflict', conflict,
                                   repeat_key='conflict',
                                   kept='the estimate used first for this stamp; no second command')
            return
        if self.answer.send_again(ns):  # the plant sent this state again: the same command
            return
        k = round(ns / self.period_ns)
        self.now = t = k * self.period
        sample = self.schedule.sample(t)
        if sample is None:
            self._warn_once('no reference yet: waiting for /balance_setpoint or /hip_trajectory')
            return
        if sample != self.reference:
            try:
                self.stage.set_reference(sample)
                self.reference = sample
                self.q1_target = self.model.balanced_q1(sample.q2)
            except TargetError as error:
                self._refuse_due(t, error)
            if self.reference is None:
                return
        try:
            output = self.stage.step(estimate)
        except BalancerError as error:  # e.g. Grizzle's law at its singularity
            self.answer.send(ns)  # stepped: a repeat gets no command either
            self.rejections.reject('control_law', f'no command for step {k} (t = {t:.3f} s): '
                                   f'{error}', repeat_key=type(error).__name__, step=k,
                                   kept='no command: the plant times out (lockstep) or its '
                                   'watchdog trips (real time)')
            return
        reference = self.reference
        if self.reference_pub.get_subscription_count():  # for viewers only: not a step message
            self.reference_pub.publish(self.run_token.mark(joint_state(
                ns, JOINT_NAMES[1:], (reference.q2,), (reference.q2_dot,))))
        if self.state_pub.get_subscription_count():  # a recorder, a viewer: else nobody reads it
            self.state_pub.publish(self.run_token.mark(self._state(message, estimate,
                                                                   output.torque, k)))
        command = HipCommand(mode=self.mode, value=float(output.command), step=k,
                             q2_reference=reference.q2)
        command.header.stamp = message.header.stamp
        self.answer.send(ns, (self.command_pub, self.run_token.mark(command)))

    def _state(self, message: JointStateMsg, estimate: JointState, torque: float,
               k: int) -> ControllerState:
        model, controller, reference = self.model, self.stage.controller, self.reference
        assert reference is not None
        report = controller.report()
        state = ControllerState(
            controller=controller.name, angular_momentum=model.angular_momentum(estimate),
            angular_momentum_ref=report.get('L_ref', model.balanced_angular_momentum(
                reference.q2, reference.q2_dot)),
            com_x=model.com_x(estimate.q1, estimate.q2), com_x_rate=model.com_x_rate(estimate),
            q1_target=self.q1_target, q2_target=reference.q2,
            q2_target_rate=reference.q2_dot, torque=float(torque),
            gains=[float(v) for v in report.values()], gain_names=list(report), step=k)
        state.header.stamp = message.header.stamp
        return state

    def _warn_once(self, text: str) -> None:
        if text not in self._warned:
            self._warned.add(text)
            self.get_logger().warning(text)


def _setpoint_text(message: BalanceSetpoint) -> str:
    """A setpoint's fields, for a refusal's report."""
    return f'q2 = {message.q2!r} rad from {stamp_to_ns(message.header.stamp)} ns'


def _trajectory_text(message: JointTrajectory) -> str:
    """A trajectory's points and joints, for a refusal's report."""
    return f'{len(message.points)} point(s) of joint(s) {list(message.joint_names)}'


def main(argv: list[str] | None = None, default_controller: str = 'angular_momentum') -> int:
    """Run the controller node until shut down."""
    def build(_: argparse.Namespace) -> Node:
        return ControllerNode(default_controller=default_controller)
    return run_node(build, f'The 2D balancer controller node (default law '
                    f'{default_controller}).', argv, params=node_params(default_controller))


def _preset(name: str) -> Callable[[], int]:
    def run() -> int:
        return main(default_controller=name)
    run.__doc__ = f'Run the controller node with controller:={name}.'
    return run


presets = SimpleNamespace(**{name: _preset(name) for name in CONTROLLERS})
"""One main() per registered law: console scripts ``<name>_controller`` point here."""


if __name__ == '__main__':
    raise SystemExit(main())
