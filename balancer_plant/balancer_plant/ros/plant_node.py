"""The plant node: the true robot, actuator and delay as a PlantStage, stepped by /hip_command.

Lockstep (default): publishes /clock and /joint_states of step k, then integrates step k only when
the /hip_command (and /joint_states/reference) answering step k has arrived; a bounded wait names
the missing input. Real-time: steps on the wall clock with the latest command, counting late and
missing ones; a command watchdog (``command_watchdog`` s of sim time without a fresh command)
puts the actuator in its safe state for good (zero hip torque; with the servo, servo off at 0 V).
Starts stepping when its ``~/start`` service is called (std_srvs/Trigger).

A /hip_command whose value is not finite is refused (logged, on /diagnostics) and the previous
valid command's value (before any, the hold command) stands in for it, so the step is still
integrated and lockstep goes on. A command in the wrong mode (torque for a servo plant or the
reverse) is a fault: the plant stops stepping, says why in PlantStatus.fault and on
/diagnostics, and goes on answering; so is a missing input in lockstep (PlantStatus.fault only).
"""

from __future__ import annotations

import argparse
import math
import time

from rclpy.node import Node
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState as JointStateMsg
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from balancer_msgs.msg import HipCommand, PlantStatus
from balancer_plant.command_check import MAX_HIP_TORQUE, STEP_WINDOW, CommandLimits, command_problem
from balancer_plant.errors import BalancerError, TargetError
from balancer_plant.fall import fall_reason
from balancer_plant.latency import CommandLatency
from balancer_plant.model import JointState, RobotModel
from balancer_plant.parameters import Param, Value
from balancer_plant.plant_spec import PLANT_PARAMS, PlantSpec
from balancer_plant.plant_stage import PeriodRecord
from balancer_plant.ros.conversions import joint_state, stamp, stamp_to_ns
from balancer_plant.ros.diagnostics import PublisherWatch, Rejections
from balancer_plant.ros.parameters import ParameterTable
from balancer_plant.ros.qos import STREAM_QOS
from balancer_plant.ros.run_token import RunToken
from balancer_plant.ros.spin import run_node
from balancer_plant.run_token import RUN_TOKEN_PARAM
from balancer_plant.topics import (
    CLOCK,
    HIP_COMMAND,
    HIP_JOINT,
    JOINT_NAMES,
    JOINT_STATES,
    JOINT_STATES_REFERENCE,
    PLANT_STATUS,
    ROBOT_MARKERS,
)
from balancer_plant.watchdog import (
    COMMAND_WATCHDOG,
    MAX_WATCHDOG,
    CommandWatchdog,
    watchdog_steps,
)

_NO_PERIOD = PeriodRecord(hip_torque=0.0)
"""The status fields of a message that reports no step (a fall or a fault)."""


PARAMS: list[Param] = [
    Param('mode', 'lockstep', '', 'lockstep: step when the command arrives; realtime: step on '
          'the wall clock with the latest command', choices=('lockstep', 'realtime')),
    Param('control_period', 0.001, 's', 'control period Ts = the plant step', minimum=0.0,
          maximum=0.1, exclusive_minimum=True),
    Param('duration', 0.0, 's', 'simulated time of the run; 0 runs until stopped', minimum=0.0),
    Param('command_timeout', 5.0, 's', 'lockstep: wall-clock wait for a step\'s command before '
          'the plant reports the missing input and stops', minimum=0.0, exclusive_minimum=True,
          maximum=3600.0, read_only=False),
    Param('clock_every', 10, '1', 'publish /clock every this many steps (100 Hz at 1 kHz: '
          'for sim-time tools; the lockstep handshake uses the stamps, not /clock)', minimum=1,
          maximum=1_000_000, read_only=False),
    Param('command_watchdog', COMMAND_WATCHDOG, 's', 'real-time: sim time without a fresh '
          '/hip_command after which the actuator goes to its safe state for good (zero hip '
          'torque; with the servo, servo off at 0 V)', minimum=0.0, exclusive_minimum=True,
          maximum=MAX_WATCHDOG, read_only=False),
    Param('marker_every', 20, '1', 'publish /robot_markers every this many steps', minimum=1,
          maximum=1_000_000, read_only=False),
    Param('command_limit.torque', MAX_HIP_TORQUE, 'N m', 'a torque command beyond this is '
          'refused (on /diagnostics; the previous command is kept): no balancing law asks for '
          'it', minimum=0.0, exclusive_minimum=True, maximum=1e3),
    Param('command_window', STEP_WINDOW, '1', 'a command for a step more than this many steps '
          'behind the plant\'s (or for a step ahead of it) is refused and dropped', minimum=1,
          maximum=1_000_000),
    RUN_TOKEN_PARAM,
    *PLANT_PARAMS,
]
"""The node's own parameters (how it steps and reports), then those of its plant stage."""


class PlantNode(Node):
    """Owns the PlantStage; publishes /clock, /joint_states, /plant_status, /robot_markers."""

    def __init__(self, name: str = 'plant', **kwargs: object) -> None:
        super().__init__(name, **kwargs)  # type: ignore[arg-type]
        self.rejections = Rejections(self)
        self.table = ParameterTable(self, PARAMS, rejections=self.rejections, check=self._check)
        p = self.table
        self.run_token = RunToken(self, self.rejections, str(p['run_token']))
        spec = PlantSpec.from_values(p.values)
        self.stage = spec.build()
        self.model = self.stage.model
        self.period = float(p['control_period'])
        self.lockstep = p['mode'] == 'lockstep'
        duration = float(p['duration'])
        self.samples = round(duration / self.period) + 1 if duration > 0 else math.inf
        self.velocity_mode = bool(p['actuator.enabled'])
        self.command_limits = CommandLimits.for_plant(
            spec.actuator, max_torque=float(p['command_limit.torque']),
            window=int(p['command_window']))
        self.k = 0
        self.phase = 'waiting'
        self.command: HipCommand | None = None
        self.reference_ns = -1
        self.q2_reference = math.nan
        self.q1_reference = self._initial_q1_reference(float(p['initial.q2']))
        """Real time can integrate the first steps before the first reference arrives: until
        then the plant reports the balanced q1 of its initial hip angle (the scenario's
        reference before its first command), not NaN, which no metric could measure."""
        self.late = self.missing = 0
        self._applied = 0.0
        """Hip torque applied over the last step (N m): the effort of /joint_states."""
        self.waiting_since = time.monotonic()
        self.latency = CommandLatency()
        self.clock_pub = self.create_publisher(Clock, CLOCK, STREAM_QOS)
        self.joint_pub = self.create_publisher(JointStateMsg, JOINT_STATES, STREAM_QOS)
        self.status_pub = self.create_publisher(PlantStatus, PLANT_STATUS, STREAM_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, ROBOT_MARKERS, 10)
        self.run_token.subscribe(HipCommand, HIP_COMMAND, self._on_command, STREAM_QOS,
                                 'hip_command')
        self.run_token.subscribe(JointStateMsg, JOINT_STATES_REFERENCE, self._on_reference,
                                 STREAM_QOS, 'joint_states/reference')
        self.create_service(Trigger, '~/start', self._on_start)
        self.publishers_watch = PublisherWatch(self, self.rejections, {
            HIP_COMMAND: 'hip_command', JOINT_STATES: 'joint_states'})
        self._hold = self.stage.plant.hold_command()
        self.ticker: Timer | None = None
        self.watchdog = self.create_timer(0.05, self._watch)
        self.command_watchdog = CommandWatchdog()
        """Real-time mode: trips after command_watchdog s without a fresh command (latched)."""
        self._safe_reason = ''
        self._resumed = False

    def _initial_q1_reference(self, q2: float) -> float:
        """The true robot's balanced q1 at the initial hip angle (NaN if it has none)."""
        try:
            return self.model.balanced_q1(q2)
        except TargetError:
            return math.nan

    @staticmethod
    def _check(values: dict[str, Value]) -> str:
        """The robot, actuator and initial state must build a plant."""
        try:
            PlantSpec.from_values(values).build()
        except BalancerError as error:
            return str(error)
        return ''

    # --- stepping -------------------------------------------------------------------------
    def _on_start(self, _request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        if self.phase != 'waiting':
            response.success, response.message = False, f'already {self.phase}'
            return response
        self.phase = 'running'
        response.success, response.message = True, f'{self.get_parameter("mode").value} run'
        self.get_logger().info(f'starting ({response.message}, {self.samples} steps)')
        self._publish_sample()
        if not self.lockstep:
            self.ticker = self.create_timer(self.period, self._tick)
        return response

    def _t(self, k: int) -> tuple[float, int]:
        t = k * self.period
        return t, round(t * 1e9)

    def _publish_sample(self) -> None:
        """Step k's state: fall check, then /clock, /joint_states (and markers)."""
        if self.k >= self.samples:
            self.phase = 'done'
            self.get_logger().info(f'run complete: {self.k} steps; late commands {self.late}, '
                                   f'missing commands {self.missing}')
            return
        state = self.stage.state
        t, ns = self._t(self.k)
        reason = fall_reason(self.model, state)
        if reason:
            self.phase = 'done'
            self.get_logger().warning(f'fell at t = {t:.3f} s: {reason}')
            self.status_pub.publish(self._status(ns, fallen=reason))
            return
        if self.k % int(self.table['clock_every']) == 0:
            self.clock_pub.publish(Clock(clock=stamp(ns)))
        self.joint_pub.publish(self.run_token.mark(joint_state(
            ns, JOINT_NAMES, state[:2], state[2:], (0.0, self._applied))))
        if self.k % int(self.table['marker_every']) == 0:
            self.marker_pub.publish(robot_markers(self.model, state, stamp(ns)))
        self.waiting_since = now = time.monotonic()
        self.latency.published(self.k, now)

    def _on_reference(self, message: JointStateMsg) -> None:
        names = list(message.name)
        index = names.index(HIP_JOINT) if HIP_JOINT in names else -1
        if 0 <= index < len(message.position) and math.isfinite(message.position[index]):
            self.reference_ns = stamp_to_ns(message.header.stamp)
            q2 = float(message.position[index])
            if q2 != self.q2_reference:
                self.q2_reference = q2
                try:
                    self.q1_reference = self.model.balanced_q1(q2)
                except TargetError:
                    self.q1_reference = math.nan
        if self.lockstep:
            self._try_advance()

    def _on_command(self, message: HipCommand) -> None:
        step_problem, value_problem = command_problem(self.command_limits, message.mode,
                                                      message.value, message.step, self.k)
        if step_problem:  # no answer to a state this plant published: dropped, never used
            self.rejections.reject('hip_command', f'/hip_command {step_problem}',
                                   repeat_key='step', step=message.step,
                                   kept='the previous command')
            return
        self.latency.answered(message.step, time.monotonic())
        message = self._admit(message, value_problem)
        if message.step < self.k and self.phase == 'running':
            self.late += 1
        self.command = message
        if self.lockstep:
            self._try_advance()

    def _admit(self, message: HipCommand, problem: tuple[str, str]) -> HipCommand:
        """The command as the plant uses it: one whose value or mode is refused (``problem``,
        from command_check) is replaced by the previous valid command's value (before any, the
        hold command) in this plant's mode."""
        kind, why = problem
        if not kind:
            self.rejections.accept('hip_command')
            return message
        held = self._hold if self.command is None else float(self.command.value)
        self.rejections.reject('hip_command', f'/hip_command {why}', repeat_key=kind,
                               value=message.value, step=message.step,
                               kept=f'the previous command {held:g} for this step')
        substitute = HipCommand(mode=self.command_limits.mode, value=held, step=message.step)
        substitute.header = message.header
        return substitute

    def _try_advance(self) -> None:
        command = self.command
        _, ns = self._t(self.k)
        if (self.phase != 'running' or command is None or command.step != self.k
                or self.reference_ns != ns):
            return
        self._advance(command)

    def _tick(self) -> None:
        if self.phase != 'running':
            return
        command = self.command
        if command is None or command.step != self.k:
            self.missing += 1
        self._watch_commands(command)
        self._advance(command)

    def _watch_commands(self, command: HipCommand | None) -> None:
        """The real-time command watchdog: trip into the safe state once, say so once."""
        watchdog = self.command_watchdog
        if watchdog.tripped:
            if command is not None and command.step > watchdog.newest and not self._resumed:
                self._resumed = True
                self.get_logger().warning(f'/hip_command for step {command.step} arrived at '
                                          f'step {self.k}, after the watchdog tripped: ignored, '
                                          f'the safe state is latched (restart the plant)')
            return
        seconds = float(self.table['command_watchdog'])
        step = None if command is None else int(command.step)
        if watchdog.observe(self.k, step, watchdog_steps(seconds, self.period)):
            self.stage.switch_off()
            safe = 'servo off, 0 V on the motor' if self.velocity_mode else 'zero hip torque'
            self._safe_reason = f'{watchdog.reason(self.period, seconds)}: {safe}'
            self.get_logger().error(self._safe_reason)

    def _advance(self, command: HipCommand | None) -> None:
        value = self._hold if command is None else float(command.value)
        record = self.stage.advance(value, self.period)
        _, ns = self._t(self.k)
        self._applied = record.hip_torque
        self.status_pub.publish(self._status(ns, record=record))
        self.k += 1
        self._publish_sample()

    def _status(self, ns: int, *, record: PeriodRecord = _NO_PERIOD, fallen: str = '',
                fault: str = '') -> PlantStatus:
        message = PlantStatus(
            sim_time=self.k * self.period, step=self.k, motor_voltage=float(record.voltage),
            motor_current=float(record.current), servo_saturated=bool(record.saturated),
            fallen=bool(fallen), fall_reason=fallen, hip_torque=float(record.hip_torque),
            q1_reference=self.q1_reference, late_commands=self.late,
            missing_commands=self.missing, fault=fault, safe_state=self.stage.switched_off,
            safe_state_reason=self._safe_reason, command_latencies=self.latency.take())
        message.header.stamp = stamp(ns)
        return self.run_token.mark(message)

    # --- the bounded wait -----------------------------------------------------------------
    def _watch(self) -> None:
        if self.phase != 'running' or not self.lockstep:
            return
        timeout = float(self.table['command_timeout'])
        if time.monotonic() - self.waiting_since <= timeout:
            return
        t, _ = self._t(self.k)
        if self.command is None or self.command.step != self.k:
            missing = HIP_COMMAND
            hint = (f'{self.count_publishers("/hip_command")} publisher(s) of /hip_command, '
                    f'{self.count_subscribers("/joint_states")} subscriber(s) of /joint_states')
        else:
            missing = JOINT_STATES_REFERENCE
            hint = f'{self.count_publishers(missing)} publisher(s) of {missing}'
        self._fault(f'no {missing} for step {self.k} (t = {t:.3f} s) within {timeout:g} s: '
                    f'{hint}; is the controller (or sensor) node running?', rejected_input='')

    def _fault(self, reason: str, rejected_input: str = 'hip_command') -> None:
        """Stop stepping; PlantStatus.fault says why. A fault caused by a bad input (by default a
        /hip_command in the wrong mode) is also a rejection on /diagnostics; a missing input
        (``rejected_input=''``) is only logged."""
        self.phase = 'fault'
        if rejected_input:
            self.rejections.reject(rejected_input, reason, step=self.k,
                                   kept=f'the state of step {self.k}; the plant stopped stepping')
        else:
            self.get_logger().error(reason)
        _, ns = self._t(self.k)
        self.status_pub.publish(self._status(ns, fault=reason))

    def destroy_node(self) -> None:
        """Log the real-time counts once more on the way out."""
        if not self.lockstep:
            tripped = self.command_watchdog.tripped_at
            safe = '' if tripped is None else f'; safe state since step {tripped}'
            self.get_logger().info(f'stopped at step {self.k}: late commands {self.late}, '
                                   f'missing commands {self.missing}{safe}')
        super().destroy_node()


def robot_markers(model: RobotModel, state: JointState, when: object) -> MarkerArray:
    """Links, joints, CoM and ground in frame 'world'; the robot's plane is world x-z (z up)."""
    foot, hip, tip = model.joint_positions(state.q1, state.q2)
    com = (model.com_x(state.q1, state.q2), model.com_y(state.q1, state.q2))
    markers = []
    specs = ((Marker.LINE_STRIP, (foot, hip, tip), 0.02, (0.2, 0.4, 0.9)),
             (Marker.SPHERE_LIST, (foot, hip), 0.05, (0.1, 0.1, 0.1)),
             (Marker.SPHERE, (com,), 0.06, (0.9, 0.2, 0.2)),
             (Marker.LINE_LIST, ((-1.0, 0.0), (1.0, 0.0)), 0.01, (0.3, 0.6, 0.3)))
    for index, (kind, points, size, rgb) in enumerate(specs):
        marker = Marker(ns='balancer', id=index, type=kind, action=Marker.ADD)
        marker.header.frame_id = 'world'
        marker.header.stamp = when
        marker.scale.x = marker.scale.y = marker.scale.z = size
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = (*rgb, 1.0)
        marker.pose.orientation.w = 1.0
        if kind == Marker.SPHERE:
            marker.pose.position.x, marker.pose.position.z = points[0]
        else:
            for x, y in points:
                point = type(marker.pose.position)()
                point.x, point.z = x, y
                marker.points.append(point)
        markers.append(marker)
    return MarkerArray(markers=markers)


def main(argv: list[str] | None = None) -> int:
    """Run the plant node until shut down."""
    def build(_: argparse.Namespace) -> Node:
        return PlantNode()
    return run_node(build, 'The 2D balancer plant node.', argv)


if __name__ == '__main__':
    raise SystemExit(main())
