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

Two engines run the same loop. 'python' runs every period through the stages. 'compiled' (any
controller with a compiled law: every registered one) runs the whole loop, every imperfection
included, in :mod:`balancer_bringup_scripts.fast_sim`'s numba loop, which calls the same scalar
functions as the stages, starting from the state of the stages built here; the controller is
retargeted here, in Python, at every change of the reference (its gain design), before the loop
runs. Their traces are the same bit for bit (test/test_fast_sim.py).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from balancer_bringup_scripts import fast_sim
from balancer_bringup_scripts.scenario import Scenario
from balancer_bringup_scripts.trace import StepWindow, Trace, allocate_block
from balancer_control.control_stage import ControlStage
from balancer_control.controllers.base import Reference
from balancer_control.sensor_stage import SensorStage
from balancer_control.stage_specs import ControlSpec, SensorSpec
from balancer_plant.actuated_plant import ServoPlant
from balancer_plant.dynamics import FALL_NONE
from balancer_plant.errors import BalancerError, TargetError
from balancer_plant.fall import fall_reason
from balancer_plant.link_faults import LINK_SLOTS, link_draws
from balancer_plant.model import JointState
from balancer_plant.plant_spec import PlantSpec
from balancer_plant.plant_stage import PlantStage, TorqueSource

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


@dataclass(frozen=True)
class StageSpecs:
    """The three stages of a run, described (what both the offline run and the nodes build)."""

    plant: PlantSpec
    sensors: SensorSpec
    control: ControlSpec


def stage_specs(scenario: Scenario) -> StageSpecs:
    """The descriptions of a scenario's three stages, its imperfections included (the link
    between controller and plant is not a stage: offline it is :func:`build_stages`' concern,
    on the graph the relay node's)."""
    imperfect = scenario.imperfections
    torque_noise = imperfect.torque_noise
    noise = imperfect.noise
    return StageSpecs(
        PlantSpec(robot=scenario.robot, initial=scenario.initial_state,
                  substeps=scenario.substeps, delay=imperfect.delay, actuator=imperfect.actuator,
                  torque_response=imperfect.torque_response,
                  torque_noise=torque_noise if torque_noise and torque_noise.sigma else None),
        SensorSpec(scenario.control_period, imperfect.encoders, imperfect.observer_rho,
                   noise if noise is not None and noise.sigmas.any() else None),
        ControlSpec(scenario.controller, scenario.controller_model,
                    dict(scenario.controller_params), scenario.control_period,
                    velocity_command=imperfect.actuator is not None))


def build_stages(scenario: Scenario) -> tuple[PlantStage, SensorStage, ControlStage]:
    """The three stages of the loop for a scenario and its imperfections."""
    specs = stage_specs(scenario)
    imperfect = scenario.imperfections
    return (specs.plant.build(imperfect.link, period=scenario.control_period,
                              watchdog=imperfect.command_watchdog),
            specs.sensors.build(), specs.control.build())


@dataclass
class LawSchedule:
    """The controller's law for every sample: one row of parameters per distinct reference."""

    rows: list[tuple[float, ...]] = field(default_factory=list)
    """:meth:`Controller.compiled_law` parameters, one row per reference."""
    refs: list[tuple[float, float, float]] = field(default_factory=list)
    """(q2d, q2d', q1d) of each row, for the trace."""
    references: list[Reference] = field(default_factory=list)
    """Each row's reference (to replay a step in Python)."""
    row_of: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """The row of each sample (set for samples 0..stop-1, the only ones the loop reads)."""
    law: int = 0
    """The compiled law's LAW_* code (:attr:`CompiledLaw.law`)."""
    stop: int = 0
    """Samples 0..stop-1 have a row; stop < samples when retargeting failed at ``stop``."""
    error: TargetError | None = None
    """That failure, raised when the run reaches ``stop`` without falling."""


class SimulationRun:
    """One run's stages, trace and reference; runs spans of periods in Python or compiled."""

    def __init__(self, scenario: Scenario, progress: ProgressCallback | None) -> None:
        self.scenario = scenario
        self.plant, self.sensors, self.control = build_stages(scenario)
        self.model = self.plant.model
        self.period = scenario.control_period
        self.samples = round(scenario.duration / self.period) + 1
        self.block = allocate_block(self.samples, zeros=False)
        """The trace's columns as rows (SERIES order): the compiled loop writes them in place.
        Unset: both engines write each sample's whole row, and a run that stops early (a fall)
        is cut to the rows written."""
        self.meta: dict[str, object] = {
            'scenario': scenario.name, 'controller': scenario.controller,
            'step': step_window(scenario), 'tracking_window': scenario.tracking_window,
            'link_lengths': (scenario.robot.l1, scenario.robot.l2),
            'extra': {'imperfections': scenario.imperfections.describe()}}
        """The trace's metadata (:class:`Trace`'s fields after the columns)."""
        self.fall: tuple[float, str] | None = None
        """(time, reason) of the fall, once :meth:`fallen` has seen it."""
        self.reference: Reference | None = None
        self.q1_ref = 0.0
        self.progress = progress
        self.report_every = max(self.samples // 100, 1)

    def fallen(self, k: int) -> bool:
        """Whether the plant has fallen at sample k (then the trace says when and why)."""
        reason = fall_reason(self.model, self.plant.state)
        if reason:
            self.fall = (k * self.period, reason)
        return bool(reason)

    def trace(self, samples: int) -> Trace:
        """The trace of samples 0..samples-1: the block's first columns (no copy), the fall.

        Made once, at the end, of the length the run reached: a fallen run's trace is not
        built whole and then cut (building and cutting took 30-40 us of its fixed cost)."""
        block = self.block if samples == self.samples else self.block[:, :samples]
        fall_time, reason = self.fall if self.fall is not None else (None, '')
        return Trace.from_block(block, fall_time=fall_time, fall_reason=reason, **self.meta)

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
        columns, progress = tuple(self.block), self.progress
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

    def schedule(self) -> LawSchedule:
        """Retarget the controller at every change of the reference, as :meth:`python` does,
        collecting its compiled law's parameters (for :func:`fast_sim.run_loop`)."""
        plan = LawSchedule(row_of=np.empty(self.samples, dtype=np.int64), stop=self.samples)
        controller = self.control.controller
        for span in fast_sim.plan_spans(self.scenario.command, self.period, self.samples):
            for k in range(span.start, span.start + 1 if span.constant else span.stop):
                before = self.reference
                try:
                    sample = self.retarget(k * self.period)
                except TargetError as error:
                    plan.stop, plan.error = k, error
                    return plan
                if self.reference is not before or not plan.rows:
                    law = controller.compiled_law()
                    if law is None:
                        raise BalancerError(f'{controller.name} has no compiled law')
                    plan.rows.append(tuple(law.params))
                    plan.law = law.law
                    plan.refs.append((sample.q2, sample.q2_dot, self.q1_ref))
                    plan.references.append(sample)
                stop = span.stop if span.constant else k + 1
                plan.row_of[k:stop] = len(plan.rows) - 1
        return plan

    def compiled(self) -> Trace:
        """The whole run in :func:`fast_sim.run_loop`, from the stages' present state."""
        plan = self.schedule()
        loop = CompiledLoop(self, plan)
        chunk = plan.stop if self.progress is None else 10 * self.report_every
        n, code = 0, FALL_NONE
        while n < plan.stop:
            n, code = loop.run(n, min(n + chunk, plan.stop))
            if code != FALL_NONE:
                break
            if self.progress is not None:
                self.progress(n / self.samples)
        loop.finish()
        if code == fast_sim.SINGULAR:
            self.replay(plan, n, loop.law_state, loop.estimate(n))
            raise BalancerError(f'the compiled law refused sample {n} and the Python law did '
                                'not (a bug: the engines must agree)')
        if n > 0:
            self.replay(plan, n - 1, loop.law_before, loop.estimate(n - 1))
        if code != FALL_NONE or (n < self.samples and self.fallen(n)):
            self.fallen(n)
            return self.trace(n)
        if plan.error is not None:
            raise plan.error
        if self.progress is not None:
            self.progress(1.0)
        return self.trace(self.samples)

    def replay(self, plan: LawSchedule, k: int, law_state: npt.NDArray[np.float64],
               estimate: JointState) -> None:
        """Step k's control law again in Python from the law's state before it, so the
        controller ends as after the Python engine (its report; a refusal raises here)."""
        controller = self.control.controller
        controller.load_law_state(law_state)
        controller.set_reference(plan.references[int(plan.row_of[k])])
        controller.torque(estimate)

    def run(self, engine: str) -> Trace:
        """The whole run with engine 'python' or 'compiled'; the trace, cut at a fall."""
        if engine == 'compiled':
            return self.compiled()
        fell_at = self.python(0, self.samples)
        if fell_at is not None:
            return self.trace(fell_at)
        if self.progress is not None:
            self.progress(1.0)
        return self.trace(self.samples)


class CompiledLoop:
    """:func:`fast_sim.run_loop`'s arguments, taken from a run's stages, and its state back."""

    def __init__(self, run: SimulationRun, plan: LawSchedule) -> None:
        self.run_ = run
        plant_stage, sensors, control = run.plant, run.sensors, run.control
        source = plant_stage.plant
        samples = run.samples
        # Filled as lists, made arrays once at the end: a numpy item assignment costs ten times
        # a list's, and these are some forty of them per run.
        cfg: list[float] = [0.0] * fast_sim.CONFIG_FLOATS
        icfg: list[int] = [0] * fast_sim.CONFIG_INTS
        state: list[float] = [0.0] * fast_sim.STATE_FLOATS
        flags: list[int] = [0] * fast_sim.STATE_INTS
        cfg[fast_sim.F_PERIOD] = run.period
        cfg[fast_sim.F_L1], cfg[fast_sim.F_L2] = run.model.parameters.l1, run.model.parameters.l2
        controller = control.controller
        icfg[fast_sim.I_LAW] = plan.law
        if sensors.encoders is not None:
            icfg[fast_sim.I_ENCODERS] = 1
            q1, q2 = sensors.encoders
            cfg[fast_sim.F_BIAS1], cfg[fast_sim.F_RES1] = q1.bias, q1.resolution
            cfg[fast_sim.F_BIAS2], cfg[fast_sim.F_RES2] = q2.bias, q2.resolution
        if sensors.observers is not None:
            icfg[fast_sim.I_OBSERVER] = 1
            cfg[fast_sim.F_RHO] = sensors.observers[0].rho
        self.noise = (sensors.noise.draws(samples) if sensors.noise is not None
                      else np.zeros((1, 4)))
        icfg[fast_sim.I_NOISE] = int(sensors.noise is not None)
        icfg[fast_sim.I_PATH] = int(control.actuator_path is not None)
        link = plant_stage.link
        if link is not None:
            icfg[fast_sim.I_LINK] = 1
            cfg[fast_sim.F_LOSS] = link.parameters.loss
            icfg[fast_sim.I_DELAY_NS], icfg[fast_sim.I_PERIOD_NS] = link.delay_ns, link.period_ns
            icfg[fast_sim.I_WATCHDOG] = link.watchdog_limit
            state[fast_sim.S_HELD] = link.held
            self.link = (link.ints.copy(), link.steps.copy(), link.values.copy())
            self.draws = link_draws(link.parameters, samples)
        else:
            self.link = (np.zeros(LINK_SLOTS, dtype=np.int64), np.zeros(1, dtype=np.int64),
                         np.zeros(1))
            self.draws = np.zeros(1)
        icfg[fast_sim.I_DELAY] = int(plant_stage.delay)
        state[fast_sim.S_PENDING] = plant_stage.pending
        if plant_stage.torque_response is not None:
            icfg[fast_sim.I_RESPONSE] = 1
            cfg[fast_sim.F_RESPONSE] = plant_stage.torque_response
            state[fast_sim.S_APPLIED] = plant_stage.applied
        noise = plant_stage.torque_noise
        icfg[fast_sim.I_TORQUE_NOISE] = int(noise is not None)
        self.torque_noise = noise.draws(samples) if noise is not None else np.zeros(1)
        state[:4] = source.state
        flags[fast_sim.B_SWITCHED_OFF] = int(plant_stage.switched_off)
        self.motor: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
        self.gearbox: tuple[float, float, float] = (1.0, 1.0, 1.0)
        self.gains: tuple[float, float, float] = (0.0, 0.0, 1.0)
        if isinstance(source, ServoPlant):
            actuator = source.actuator
            icfg[fast_sim.I_SERVO], icfg[fast_sim.I_SUBSTEPS] = 1, actuator.substeps
            self.motor = actuator.motor.as_tuple()
            self.gearbox = actuator.gearbox.as_tuple()
            self.gains = actuator.servo.as_tuple()
            state[fast_sim.S_CURRENT], state[fast_sim.S_INTEGRAL] = (source.current,
                                                                     source.servo.integral)
            flags[fast_sim.B_SERVO_ENABLED] = int(source.servo.enabled)
        elif isinstance(source, TorqueSource):
            icfg[fast_sim.I_SUBSTEPS] = source.plant.substeps
        else:
            raise BalancerError(f'the compiled engine has no plant like {type(source).__name__}')
        self.cfg, self.icfg = np.array(cfg, dtype=np.float64), np.array(icfg, dtype=np.int64)
        self.state = np.array(state, dtype=np.float64)
        self.flags = np.array(flags, dtype=np.int64)
        self.k_plant = tuple(map(float, run.model.constants))
        self.k_law = tuple(map(float, controller.model.constants))
        self.law_rows = np.array(plan.rows or [(0.0,) * 8], dtype=np.float64)
        self.ref_rows = np.array(plan.refs or [(0.0,) * 3], dtype=np.float64)
        self.row_of = plan.row_of
        self.law_state = controller.law_state()
        self.law_before = self.law_state.copy()
        self.out = run.block

    def run(self, start: int, stop: int) -> tuple[int, int]:
        """Periods start..stop-1 compiled; (where it stopped, FALL_* or SINGULAR code)."""
        reached, code = fast_sim.compiled_loop()(
            self.cfg, self.icfg, self.k_plant, self.k_law, self.motor, self.gearbox,
            self.gains, self.law_rows, self.ref_rows, self.row_of, self.law_state,
            self.law_before, self.state, self.flags, *self.link, self.draws, self.noise,
            self.torque_noise, start, stop, self.out)
        return int(reached), int(code)

    def estimate(self, k: int) -> JointState:
        """The estimate handed to the law at sample k (the loop stores it before the law)."""
        return JointState(*self.out[5:9, k].tolist())

    def finish(self) -> None:
        """Copy the final state into the stages (the loop wrote the trace in place)."""
        run = self.run_
        state = JointState(*self.state[:4].tolist())
        source = run.plant.plant
        if isinstance(source, ServoPlant):
            source.state, source.current = state, float(self.state[fast_sim.S_CURRENT])
            source.servo.integral = float(self.state[fast_sim.S_INTEGRAL])
        elif isinstance(source, TorqueSource):
            source.plant.state = state


def simulate(scenario: Scenario, *, progress: ProgressCallback | None = None,
             engine: str = 'auto') -> Trace:
    """Run a scenario offline; return its trace (cut short if the robot falls).

    ``engine``: 'python' runs every period through the stages above; 'compiled' runs the whole
    loop in the numba loop of :mod:`balancer_bringup_scripts.fast_sim` (any controller with a
    compiled law, every imperfection; the same trace bit for bit); 'auto' (default) compiles
    whenever it can (:func:`~balancer_bringup_scripts.fast_sim.choose_engine`). ``progress`` is
    called with the fraction done, about every 1 % in Python, every 10 % in the compiled loop.
    """
    return SimulationRun(scenario, progress).run(fast_sim.choose_engine(scenario, engine))
