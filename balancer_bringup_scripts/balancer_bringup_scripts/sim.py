"""The offline simulator: the plant with the controller in the loop, no ROS.

The loop is three stages, each a class a ROS node can own (plant / encoders+observer / controller):

(a) :class:`~balancer_plant.plant_stage.PlantStage`: the true state; takes one command per period
    (a hip torque, or a hip velocity for the servo of Sect. 7.2 v), with the optional one-period
    delay of Sect. 7.2 i, and optionally behind a faulty link (delay, loss: the real-time plant
    node's view of the relay node, :class:`~balancer_plant.link_faults.CommandLink`).
(b) :class:`~balancer_control.sensor_stage.SensorStage`: true state -> encoder readings and the
    state estimate (Sects. 7.2 iii-iv, 7.3), or the true state when perfect.
(c) :class:`~balancer_control.control_stage.ControlStage`: estimate -> control-law torque ->
    (with a servo) the velocity command of Fig. 7's actuator path.

Each control period Ts, at t_k = k Ts: (b) samples the plant, the command profile gives the
reference (a new one retargets the controller, recomputing its gains), (c) computes the command,
and (a) integrates over [t_k, t_k + Ts). These are the same library calls, in the same order,
that the ROS nodes make in lockstep.

Perfect modelling (Sect. 7.1) runs the controller at the scenario's control rate (1 kHz by
default) with no delay, where the paper's Simulink model ran it continuously: at poles of -7 the
difference is far below the metrics' resolution (see docs/reproduction.md).

Two engines run the same loop. 'python' runs every period through the stages. 'compiled' (the
perfect case with a controller that has a compiled law) runs the spans between two changes of a
setpoint command in :mod:`balancer_bringup_scripts.fast_sim`'s numba loop, which calls the same
scalar functions as the stages; the controller is still retargeted here, in Python, at each
span's start, and trajectory spans (ramps, sines, points) still run in Python. Their traces are
the same (tested bit for bit in test/test_fast_sim.py).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from balancer_bringup_scripts import fast_sim
from balancer_bringup_scripts.scenario import Scenario
from balancer_bringup_scripts.trace import StepWindow, Trace
from balancer_control.actuator_path import ActuatorPath
from balancer_control.control_stage import ControlStage
from balancer_control.controllers.base import Reference
from balancer_control.registry import make_controller
from balancer_control.sensor_stage import SensorStage
from balancer_plant.actuated_plant import ServoPlant
from balancer_plant.errors import TargetError
from balancer_plant.fall import fall_reason
from balancer_plant.link_faults import CommandLink
from balancer_plant.model import JointState, RobotModel
from balancer_plant.plant_stage import DrivenPlant, PlantStage, TorqueSource

ProgressCallback = Callable[[float], None]


def step_window(scenario: Scenario) -> StepWindow | None:
    """The setpoint step the step metrics describe: its start, the next change, from, to."""
    index = scenario.step_segment
    if index is None:
        return None
    command = scenario.command
    segment = command.segments[index]
    end = command.segments[index + 1].at if index + 1 < len(command.segments) else scenario.duration
    return StepWindow(start=segment.at, end=end, initial=command.start_value(index),
                      target=segment.value)


def build_stages(scenario: Scenario) -> tuple[PlantStage, SensorStage, ControlStage]:
    """The three stages of the loop for a scenario and its imperfections."""
    imperfect = scenario.imperfections
    period = scenario.control_period
    plant: DrivenPlant
    if imperfect.actuator is None:
        plant = TorqueSource(RobotModel(scenario.robot), scenario.initial_state,
                             scenario.substeps)
    else:
        plant = ServoPlant(scenario.robot, imperfect.actuator, scenario.initial_state)
    controller_model = RobotModel(scenario.controller_model)
    controller = make_controller(scenario.controller, controller_model,
                                 scenario.controller_params)
    controller.period = period
    path = ActuatorPath(controller_model, period) if imperfect.actuator is not None else None
    link = None
    if imperfect.link is not None:
        link = CommandLink(imperfect.link, period, plant.hold_command(),
                           imperfect.command_watchdog)
    return (PlantStage(plant, delay=imperfect.delay, link=link),
            SensorStage(imperfect.encoders, imperfect.observer_rho, period),
            ControlStage(controller, path))


class SimulationRun:
    """One run's stages, trace and reference; runs spans of periods in Python or compiled."""

    def __init__(self, scenario: Scenario, progress: ProgressCallback | None) -> None:
        self.scenario = scenario
        self.plant, self.sensors, self.control = build_stages(scenario)
        self.model = self.plant.model
        self.period = scenario.control_period
        self.samples = round(scenario.duration / self.period) + 1
        self.trace = Trace.allocate(
            self.samples, scenario=scenario.name, controller=scenario.controller,
            step=step_window(scenario), tracking_window=scenario.tracking_window,
            link_lengths=(scenario.robot.l1, scenario.robot.l2),
            extra={'imperfections': scenario.imperfections.describe()})
        trace = self.trace
        self.columns = (trace.t, trace.q1, trace.q2, trace.q1_dot, trace.q2_dot,
                        trace.q1_measured, trace.q2_measured, trace.q1_dot_estimated,
                        trace.q2_dot_estimated, trace.q2_ref, trace.q2_ref_dot, trace.q1_ref,
                        trace.torque, trace.hip_torque, trace.voltage, trace.current,
                        trace.saturated, trace.late_commands, trace.missing_commands,
                        trace.safe_state)
        self.reference: Reference | None = None
        self.q1_ref = 0.0
        self.progress = progress
        self.report_every = max(self.samples // 100, 1)

    def fallen(self, k: int) -> bool:
        """Whether the plant has fallen at sample k (then the trace says when and why)."""
        reason = fall_reason(self.model, self.plant.state)
        if reason:
            self.trace.fall_time, self.trace.fall_reason = k * self.period, reason
        return bool(reason)

    def retarget(self, t: float) -> Reference:
        """The command at t; a new one retargets the controller (recomputing its gains)."""
        sample = self.scenario.command(t)
        if sample != self.reference:
            try:
                self.control.set_reference(sample)
            except TargetError as error:
                raise TargetError(f't = {t:.3f} s: {error}') from None
            self.reference = sample
            self.q1_ref = self.model.balanced_q1(sample.q2)
        return sample

    def python(self, start: int, stop: int) -> int | None:
        """Periods start..stop-1 one by one in Python; the sample index of a fall, or None."""
        plant, sensors, control, period = self.plant, self.sensors, self.control, self.period
        columns, progress = self.columns, self.progress
        for k in range(start, stop):
            t = k * period
            state = plant.state
            if self.fallen(k):
                return k
            sample = self.retarget(t)
            measured = sensors.sample(state)
            estimate = measured.estimate
            output = control.step(estimate)
            applied = plant.advance(output.command, period)
            row = (t, *state, measured.q1_measured, measured.q2_measured, estimate.q1_dot,
                   estimate.q2_dot, sample.q2, sample.q2_dot, self.q1_ref, output.torque,
                   applied.hip_torque, applied.voltage, applied.current,
                   float(applied.saturated), plant.late_commands, plant.missing_commands,
                   float(applied.safe_state))
            for column, value in zip(columns, row, strict=True):
                column[k] = value
            if progress is not None and k % self.report_every == 0:
                progress(k / self.samples)
        return None

    def compiled(self, start: int, stop: int) -> int | None:
        """Periods start..stop-1, over which the command is constant, in the compiled loop.

        The controller is retargeted here in Python (its own gain design) and hands its law to
        :func:`~balancer_bringup_scripts.fast_sim.run_span`; a controller without a compiled
        law, or a plant that is not the ideal torque source, runs in Python instead.
        """
        if self.fallen(start):
            return start
        sample = self.retarget(start * self.period)
        controller = self.control.controller
        law = controller.compiled_law()
        source = self.plant.plant
        if (law is None or not isinstance(source, TorqueSource) or self.plant.delay
                or self.plant.link is not None or self.control.actuator_path is not None
                or not self.sensors.perfect):
            return self.python(start, stop)
        kernel = fast_sim.compiled_run_span()
        torque_plant, trace, robot = source.plant, self.trace, self.scenario.robot
        constants = tuple(float(v) for v in self.model.constants)
        params = tuple(float(v) for v in law.params)
        chunk = stop - start if self.progress is None else 10 * self.report_every
        q1, q2, w1, w2 = torque_plant.state
        n = reached = start
        while n < stop:
            end = min(n + chunk, stop)
            reached, q1, q2, w1, w2 = kernel(
                constants, robot.l1, robot.l2, law.law, params, q1, q2, w1, w2, n, end,
                self.period, torque_plant.substeps, trace.q1, trace.q2, trace.q1_dot,
                trace.q2_dot, trace.torque)
            self.fill_constant_columns(n, reached, sample)
            if reached < end:
                break
            n = end
            if self.progress is not None:
                self.progress(n / self.samples)
        torque_plant.state = JointState(q1, q2, w1, w2)
        if reached > start:  # report() tells the last step, as after the Python loop
            last = reached - 1
            controller.torque(JointState(trace.q1[last], trace.q2[last], trace.q1_dot[last],
                                         trace.q2_dot[last]))
        if reached < stop and self.fallen(reached):
            return reached
        return None

    def run(self, engine: str) -> Trace:
        """The whole run with engine 'python' or 'compiled'; the trace, cut at a fall."""
        spans = (fast_sim.plan_spans(self.scenario.command, self.period, self.samples)
                 if engine == 'compiled' else [fast_sim.Span(0, self.samples, constant=False)])
        for span in spans:
            runner = self.compiled if span.constant else self.python
            fell_at = runner(span.start, span.stop)
            if fell_at is not None:
                return self.trace.head(fell_at)
        if self.progress is not None:
            self.progress(1.0)
        return self.trace

    def fill_constant_columns(self, start: int, stop: int, sample: Reference) -> None:
        """The columns the compiled loop does not write, as the Python loop writes them."""
        trace, rows = self.trace, slice(start, stop)
        trace.t[rows] = np.arange(start, stop) * self.period
        trace.q1_measured[rows] = trace.q1[rows]
        trace.q2_measured[rows] = trace.q2[rows]
        trace.q1_dot_estimated[rows] = trace.q1_dot[rows]
        trace.q2_dot_estimated[rows] = trace.q2_dot[rows]
        trace.q2_ref[rows] = sample.q2
        trace.q2_ref_dot[rows] = sample.q2_dot
        trace.q1_ref[rows] = self.q1_ref
        trace.hip_torque[rows] = trace.torque[rows]


def simulate(scenario: Scenario, *, progress: ProgressCallback | None = None,
             engine: str = 'auto') -> Trace:
    """Run a scenario offline; return its trace (cut short if the robot falls).

    ``engine``: 'python' runs every period through the stages above; 'compiled' runs the spans
    where the command is constant in the numba loop of :mod:`balancer_bringup_scripts.fast_sim`
    (perfect modelling and a controller with a compiled law only; the same trace to rounding);
    'auto' (default) compiles when that pays (:func:`~balancer_bringup_scripts.fast_sim.
    choose_engine`). ``progress`` is called with the fraction done, about every 1 % in Python,
    every 10 % in the compiled loop.
    """
    return SimulationRun(scenario, progress).run(fast_sim.choose_engine(scenario, engine))
