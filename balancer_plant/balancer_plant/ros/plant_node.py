"""The plant node: the true robot, actuator and delay as a PlantStage, stepped by /hip_command.

Lockstep (default): publishes /clock and /joint_states of step k, then integrates step k only when
the /hip_command answering step k has arrived; while it waits, /joint_states of step k goes out
again every ``resend_after`` s (a reader may have lost it to a stranger's flood; a second command
for a step already integrated is dropped), and a bounded wait names the missing input.
Real-time: step 0 as in lockstep (the loop is closed before the clock runs, within the same
bounded wait), then on the wall clock with the latest command, counting every
command by how many periods late it came and the steps no command answered; a command watchdog
(``command_watchdog`` s of sim time without a fresh command) puts the actuator in its safe state
for good (zero hip torque; with the servo, servo off at 0 V). When to step is decided by the pure
steppers of :mod:`balancer_plant.stepping`; the node publishes and integrates. Starts stepping
when its ``~/start`` service is called (std_srvs/Trigger).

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
from std_msgs.msg import UInt64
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
from balancer_plant.ros.conversions import joint_state, stamp
from balancer_plant.ros.diagnostics import PublisherWatch, Rejections
from balancer_plant.ros.parameters import NODE_OPTIONS, ParameterTable
from balancer_plant.ros.qos import LATEST_QOS, STREAM_QOS, STREAM_READER_QOS
from balancer_plant.ros.run_token import RunToken
from balancer_plant.ros.spin import run_node
from balancer_plant.run_token import RUN_TOKEN_PARAM
from balancer_plant.stepping import LockstepStepper, RealtimeStepper, late_summary, step_ns
from balancer_plant.topics import (
    CLOCK,
    HIP_COMMAND,
    JOINT_NAMES,
    JOINT_STATES,
    PLANT_STATUS,
    RECORDER_PROGRESS,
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

WAIT_CHECK = 0.05
"""s (steady clock) between two checks of a lockstep step's wait (a shorter ``resend_after``
checks that often)."""


PARAMS: list[Param] = [
    Param('mode', 'lockstep', '', 'lockstep: step when the command arrives; realtime: step on '
          'the wall clock with the latest command', choices=('lockstep', 'realtime')),
    Param('control_period', 0.001, 's', 'control period Ts = the plant step', minimum=0.0,
          maximum=0.1, exclusive_minimum=True),
    Param('duration', 0.0, 's', 'simulated time of the run; 0 runs until stopped', minimum=0.0),
    Param('command_timeout', 5.0, 's', 'lockstep: wall-clock wait for a step\'s command before '
          'the plant reports the missing input and stops', minimum=0.0, exclusive_minimum=True,
          maximum=3600.0, read_only=False),
    Param('resend_after', 0.25, 's', 'lockstep: publish the waiting step\'s /joint_states again '
          'after this much wall time without its command, and again as long as it waits (a '
          'message a stranger\'s flood pushed out of a reader\'s queue is sent anew; the sensors '
          'and the controller answer a repeat with their first answer, so nothing steps twice); '
          '0: never', minimum=0.0, maximum=3600.0, read_only=False),
    Param('closed_loop_start', True, '', 'real time: integrate step 0 on its own command (within '
          'command_timeout) before the wall clock runs; off behind a link relay whose delay runs '
          'on this clock (the relay would hold step 0\'s command until the clock moved)'),
    Param('recorder_window', 0, '1', 'lockstep: steps the plant may run ahead of a recorder '
          'that reports on /recorder/progress (the bringup sets 500 when it records), so that a '
          'stalled recorder loses nothing; 0: no recorder to wait for', minimum=0,
          maximum=900),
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
        super().__init__(name, **NODE_OPTIONS, **kwargs)  # type: ignore[arg-type]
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
        self.q2_reference = math.nan
        self.q1_reference = self._initial_q1_reference(float(p['initial.q2']))
        """Real time can integrate the first steps before the first reference arrives: until
        then the plant reports the balanced q1 of its initial hip angle (the scenario's
        reference before its first command), not NaN, which no metric could measure."""
        self._applied = 0.0
        """Hip torque applied over the last step (N m): the effort of /joint_states."""
        self.lockstep_wait = LockstepStepper()
        """Lockstep, and step 0 of real time: step k waits for its command."""
        self.realtime = RealtimeStepper(self.period)
        """Real time after step 0: the wall clock, lateness histogram, missing steps."""
        self.latency = CommandLatency()
        self.clock_pub = self.create_publisher(Clock, CLOCK, STREAM_QOS)
        self.joint_pub = self.create_publisher(JointStateMsg, JOINT_STATES, STREAM_QOS)
        self.status_pub = self.create_publisher(PlantStatus, PLANT_STATUS, STREAM_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, ROBOT_MARKERS, 10)
        self.run_token.subscribe(HipCommand, HIP_COMMAND, self._on_command, STREAM_READER_QOS,
                                 'hip_command')
        self.create_service(Trigger, '~/start', self._on_start)
        self.publishers_watch = PublisherWatch(self, self.rejections, {
            HIP_COMMAND: 'hip_command', JOINT_STATES: 'joint_states'})
        self.recorded = 0
        """Steps the recorder holds of every per-step topic (/recorder/progress)."""
        if p['recorder_window']:
            self.create_subscription(UInt64, RECORDER_PROGRESS, self._on_progress, LATEST_QOS)
        self._hold = self.stage.plant.hold_command()
        self.ticker: Timer | None = None
        """Real time: the wall-clock timer, made once step 0 is integrated."""
        resend = float(p['resend_after'])
        self.wait_timer = self.create_timer(min(WAIT_CHECK, resend) if resend else WAIT_CHECK,
                                            self._check_wait)
        """Checks the bounded wait of a lockstep step (and of real time's step 0), and resends
        its state."""
        self._sample: JointStateMsg | None = None
        """The present step's /joint_states as published, for a resend."""
        self._sent_at = 0.0
        """Wall time (s, monotonic) at which it was last published."""
        self.resent = 0
        """States published again (``resend_after``)."""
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
        if not self.lockstep and not self.table['closed_loop_start']:
            self._start_clock()
        self._publish_sample()
        return response

    def _start_clock(self) -> None:
        """Real time: the wall clock runs from now, step 0 is integrated at once."""
        self.realtime.start(time.monotonic())
        self.ticker = self.create_timer(self.period, self._tick)

    def _t(self, k: int) -> tuple[float, int]:
        return k * self.period, step_ns(k, self.period)

    @property
    def late(self) -> int:
        """Commands that arrived after their step was integrated (real time)."""
        return self.realtime.late

    @property
    def missing(self) -> int:
        """Steps no command answered (real time), known so far."""
        return self.realtime.missing

    def _publish_sample(self) -> None:
        """Step k's state: fall check, then /clock, /joint_states (and markers)."""
        if self.k >= self.samples:
            self.phase = 'done'
            counts = ('' if self.lockstep else  # lockstep: every step had its own command
                      f'; late commands {self.late}, missing commands '
                      f'{self.realtime.missing_at_end(self.k)}')
            if self.resent:
                counts += (f'; {self.resent} states sent again after '
                           f'{self.table["resend_after"]:g} s without their command')
            self.get_logger().info(f'run complete: {self.k} steps{counts}')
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
        self._sample = self.run_token.mark(joint_state(
            ns, JOINT_NAMES, state[:2], state[2:], (0.0, self._applied)))
        self.joint_pub.publish(self._sample)
        if (self.k % int(self.table['marker_every']) == 0
                and self.marker_pub.get_subscription_count()):  # rviz, a recorder: else no one
            self.marker_pub.publish(robot_markers(self.model, state, stamp(ns)))
        now = time.monotonic()
        self._sent_at = now
        self.lockstep_wait.published(now)
        self.latency.published(self.k, now)

    def _follow_reference(self, q2: float) -> None:
        """The q2d a command steers to: the status reports the true robot's balanced q1 of it
        (NaN where it has none; a non-finite q2d changes nothing)."""
        if q2 != self.q2_reference and math.isfinite(q2):
            self.q2_reference = q2
            try:
                self.q1_reference = self.model.balanced_q1(q2)
            except TargetError:
                self.q1_reference = math.nan

    def _on_command(self, message: HipCommand) -> None:
        """A /hip_command: checked (command_check), admitted, then counted and used."""
        step_problem, value_problem = command_problem(self.command_limits, message.mode,
                                                      message.value, message.step, self.k)
        if step_problem:  # no answer to a state this plant published: dropped, never used
            self.rejections.reject('hip_command', f'/hip_command {step_problem}',
                                   repeat_key='step', step=message.step,
                                   kept='the previous command')
            return
        if self.lockstep and message.step < self.k:
            return  # a second answer to a state sent again (resend_after): the step is done
        self.latency.answered(message.step, time.monotonic())
        message = self._admit(message, value_problem)
        if (self.realtime.started and self.phase == 'running'
                and not self.realtime.arrived(int(message.step), self.k)):
            return  # a repeat or an older command: the newer one stands
        self.command = message
        self._follow_reference(float(message.q2_reference))
        self._try_lockstep()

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

    def _on_progress(self, message: UInt64) -> None:
        self.recorded = int(message.data)
        self._try_lockstep()

    def _recorder_behind(self) -> bool:
        """Lockstep with a recorder window: the recorder is more than the window behind."""
        window = int(self.table['recorder_window'])
        return self.lockstep and window > 0 and self.k - self.recorded > window

    def _try_lockstep(self) -> None:
        """Integrate the present step if it is a lockstep one (every step in lockstep, step 0 in
        real time) and its command and reference are in; step 0 in real time starts the clock."""
        if self.phase != 'running' or self.realtime.started:
            return
        command = self.command
        step = None if command is None else int(command.step)
        if not self.lockstep_wait.ready(self.k, step) or (
                self._recorder_behind()):
            return
        if not self.lockstep:
            assert command is not None
            self._start_clock()
            self.realtime.arrived(int(command.step), self.k)
            self.get_logger().info('step 0 answered: the loop is closed, the real-time clock '
                                   'starts')
        self._advance(command)

    def _tick(self) -> None:
        """Real time: integrate the steps the wall clock has made due, with the latest command."""
        for _ in range(self.realtime.due(self.k, time.monotonic())):
            if self.phase != 'running':
                return
            self._watch_commands(self.command)
            self._advance(self.command)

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
        last = self.realtime.started and self.k + 1 >= self.samples
        missing = self.realtime.missing_at_end(self.k + 1) if last else self.missing
        message = PlantStatus(
            sim_time=self.k * self.period, step=self.k, motor_voltage=float(record.voltage),
            motor_current=float(record.current), servo_saturated=bool(record.saturated),
            fallen=bool(fallen), fall_reason=fallen, hip_torque=float(record.hip_torque),
            q1_reference=self.q1_reference, late_commands=self.late,
            missing_commands=missing, fault=fault, safe_state=self.stage.switched_off,
            safe_state_reason=self._safe_reason, command_latencies=self.latency.take(),
            late_histogram=self.realtime.histogram())
        message.header.stamp = stamp(ns)
        return self.run_token.mark(message)

    # --- the bounded wait -----------------------------------------------------------------
    def _check_wait(self) -> None:
        """A lockstep step (or real time's step 0) waiting for its command: its state sent again
        every ``resend_after`` s; waiting too long, a fault naming the missing input and the node
        that should send it."""
        if self.phase != 'running' or self.realtime.started:
            return
        now = time.monotonic()
        waiting = not self.lockstep_wait.ready(self.k, None if self.command is None else
                                               int(self.command.step))
        if waiting:
            self._resend(now)
        timeout = float(self.table['command_timeout'])
        if not self.lockstep_wait.overdue(now, timeout):
            return
        t, _ = self._t(self.k)
        if not waiting:
            self._fault(f'the recorder holds only {self.recorded} steps at step {self.k} (t = '
                        f'{t:.3f} s), more than recorder_window = '
                        f'{self.table["recorder_window"]} behind, for {timeout:g} s: is the '
                        f'bringup (or its recorder) stopped?', rejected_input='')
            return
        commanders = self.count_publishers(HIP_COMMAND)
        readers = self.count_subscribers(JOINT_STATES)
        hint = (f'{commanders} publisher(s) of {HIP_COMMAND}, {readers} subscriber(s) of '
                f'{JOINT_STATES}; ' + ('is the sensors node running?' if not readers else
                                       'is the controller node running?' if not commanders
                                       else 'are the sensors and controller nodes running '
                                       'and the controller given a reference?'))
        clock = '' if self.lockstep else ' (the real-time clock starts on step 0\'s command)'
        self._fault(f'no {HIP_COMMAND} for step {self.k} (t = {t:.3f} s) within {timeout:g} s'
                    f'{clock}: {hint}', rejected_input='')

    def _resend(self, now: float) -> None:
        """Publish the waiting step's /joint_states again once ``resend_after`` s passed since
        it last went out: a reader that lost it (a stranger's flood filled its keep-last queue
        faster than its node took from it, docs/failure.md) gets it anew; the bounded wait still
        counts from the first."""
        after = float(self.table['resend_after'])
        if after and self._sample is not None and now - self._sent_at >= after:
            self.joint_pub.publish(self._sample)
            self._sent_at = now
            self.resent += 1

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
            self.get_logger().info(f'stopped at step {self.k}: late commands {self.late} '
                                   f'({late_summary(self.realtime.histogram())}), missing '
                                   f'commands {self.realtime.missing_at_end(self.k)}{safe}')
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
    return run_node(build, 'The 2D balancer plant node.', argv, params=PARAMS)


if __name__ == '__main__':
    raise SystemExit(main())
