"""The offline simulator: the plant with the controller in the loop, no ROS.

The loop is three stages, each a class a ROS node can own (plant / encoders+observer / controller):

(a) :class:`~balancer_plant.plant_stage.PlantStage`: the true state; takes one command per period
    (a hip torque, or a hip velocity for the servo of Sect. 7.2 v), with the optional one-period
    delay of Sect. 7.2 i.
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
"""

from __future__ import annotations

from collections.abc import Callable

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
from balancer_plant.model import RobotModel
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
    return (PlantStage(plant, delay=imperfect.delay),
            SensorStage(imperfect.encoders, imperfect.observer_rho, period),
            ControlStage(controller, path))


def simulate(scenario: Scenario, *, progress: ProgressCallback | None = None) -> Trace:
    """Run a scenario offline; return its trace (cut short if the robot falls)."""
    plant, sensors, control = build_stages(scenario)
    plant_model = plant.model
    period = scenario.control_period
    samples = round(scenario.duration / period) + 1
    trace = Trace.allocate(samples, scenario=scenario.name, controller=scenario.controller,
                           step=step_window(scenario), tracking_window=scenario.tracking_window,
                           link_lengths=(scenario.robot.l1, scenario.robot.l2),
                           extra={'imperfections': scenario.imperfections.describe()})
    columns = (trace.t, trace.q1, trace.q2, trace.q1_dot, trace.q2_dot, trace.q1_measured,
               trace.q2_measured, trace.q1_dot_estimated, trace.q2_dot_estimated, trace.q2_ref,
               trace.q2_ref_dot, trace.q1_ref, trace.torque, trace.hip_torque, trace.voltage,
               trace.current, trace.saturated)
    reference: Reference | None = None
    q1_ref = 0.0
    report_every = max(samples // 100, 1)
    for k in range(samples):
        t = k * period
        state = plant.state
        reason = fall_reason(plant_model, state)
        if reason:
            trace.fall_time, trace.fall_reason = t, reason
            return trace.head(k)
        sample = scenario.command(t)
        if sample != reference:
            try:
                control.set_reference(sample)
            except TargetError as error:
                raise TargetError(f't = {t:.3f} s: {error}') from None
            reference = sample
            q1_ref = plant_model.balanced_q1(sample.q2)
        measured = sensors.sample(state)
        estimate = measured.estimate
        output = control.step(estimate)
        applied = plant.advance(output.command, period)
        row = (t, *state, measured.q1_measured, measured.q2_measured, estimate.q1_dot,
               estimate.q2_dot, sample.q2, sample.q2_dot, q1_ref, output.torque,
               applied.hip_torque, applied.voltage, applied.current, float(applied.saturated))
        for column, value in zip(columns, row, strict=True):
            column[k] = value
        if progress is not None and k % report_every == 0:
            progress(k / samples)
    if progress is not None:
        progress(1.0)
    return trace
