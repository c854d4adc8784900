"""The robustness axes: one table entry per axis (name, unit, default levels, value -> Scenario).

An axis maps one number to a variant of a scenario: the true plant's parameter scaled while the
controller keeps its model, measurement noise (with and without the observers), torque noise, a
slow torque response, a command delay or loss, an encoder bias or resolution, an offset of the
initial state, another target, another pole. A new axis is one more entry in :data:`AXES`; a
study (:data:`STUDIES`) sweeps one axis (with bisection of its boundary) or a grid over two (a
heatmap: the basin of attraction, m2 error x delay).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from balancer_bringup_scripts.metrics import RunMetrics
from balancer_bringup_scripts.profile import CommandProfile
from balancer_bringup_scripts.scenario import Scenario
from balancer_control.observer import PAPER_RHO
from balancer_control.registry import controller_class
from balancer_plant.encoders import Encoder
from balancer_plant.errors import ParameterError
from balancer_plant.link_faults import LinkParameters
from balancer_plant.model import JointState, RobotModel
from balancer_plant.noise import MeasurementNoise, TorqueNoise

BALANCE_BAND_DEG = 5.0
"""Half-width (deg) of the band "balanced" allows around the target, on q1 and on q2."""

MODEL_PARAMETERS = ('m1', 'm2', 'l1', 'l2', 'lc1', 'lc2', 'I1', 'I2', 'g')
"""The true-plant parameters the model-error axes scale, one at a time (Table 1)."""


def is_balanced(metrics: RunMetrics) -> bool:
    """"Balanced": no fall, and the steady-state errors of the TRUE q1 and q2 (the mean over the
    tail of the run, :mod:`~balancer_bringup_scripts.metrics`) both within BALANCE_BAND_DEG."""
    errors = (metrics.steady_state_error_q1_deg, metrics.steady_state_error_q2_deg)
    return (not metrics.fell and all(e is not None and abs(e) <= BALANCE_BAND_DEG
                                     for e in errors))


Apply = Callable[[Scenario, float], Scenario]


@dataclass(frozen=True)
class Axis:
    """One robustness axis: what a value means, its default and quick levels, its bisection."""

    name: str
    unit: str
    meaning: str
    levels: tuple[float, ...]
    """Default sweep levels."""
    quick_levels: tuple[float, ...]
    """The levels of ``--quick``."""
    apply: Apply
    """value -> the scenario variant (raises ParameterError for a value that makes no robot)."""
    resolution: float
    """Bisection stops when the bracket of a boundary is this narrow."""
    two_sided: bool = False
    """True: a boundary below the nominal value too (the tolerated interval)."""
    integer: bool = False
    """Values are whole numbers (command delay in periods)."""
    nominal: Callable[[Scenario], float] = lambda scenario: 0.0
    """The scenario's own value (where the axis changes nothing)."""
    applies_to: Callable[[str], bool] = lambda controller: True
    """Whether the axis means something for a controller (the pole: not for LQR)."""


def _levels(low: float, high: float, count: int) -> tuple[float, ...]:
    """``count`` evenly spaced levels, rounded so that they print (and key the cache) cleanly."""
    return tuple(round(float(v), 9) for v in np.linspace(low, high, count))


def _scaled_parameter(name: str) -> Apply:
    """True plant's ``name`` times (1 + value); the controller keeps its model; the start stays
    balanced for the true plant (with the scenario's own offset from balance, if any)."""
    def apply(scenario: Scenario, value: float) -> Scenario:
        robot = replace(scenario.robot, **{name: getattr(scenario.robot, name) * (1.0 + value)})
        start = scenario.initial_state
        offset = start.q1 - RobotModel(scenario.robot).balanced_q1(start.q2)
        q1 = RobotModel(robot).balanced_q1(start.q2) + offset
        return replace(scenario, robot=robot, initial_state=start._replace(q1=q1))
    return apply


def _command_delay(scenario: Scenario, value: float) -> Scenario:
    """Every command reaches the plant ``value`` whole control periods late (a link delay)."""
    if value == 0:
        return scenario
    link = scenario.imperfections.link or LinkParameters()
    return scenario.with_imperfections(
        link=replace(link, delay=round(value) * scenario.control_period))


def _command_loss(scenario: Scenario, value: float) -> Scenario:
    """Each command is lost with probability ``value`` (seeded: see runs.RunDescription.seed)."""
    if value == 0:
        return scenario
    link = scenario.imperfections.link or LinkParameters()
    return scenario.with_imperfections(link=replace(link, loss=value))


def _passive_bias(scenario: Scenario, value: float) -> Scenario:
    """A bias of ``value`` degrees on the passive-joint (q1) encoder (Sect. 7.3)."""
    return scenario.with_imperfections(passive_bias=math.radians(value))


def _encoder_resolution(joint: int) -> Apply:
    """The encoder of q1 (joint 0) or q2 (joint 1) quantised to ``value`` degrees per count at
    the joint (0: exact); the other encoder stays as the scenario has it (exact if none)."""
    def apply(scenario: Scenario, value: float) -> Scenario:
        encoders = list(scenario.imperfections.encoders
                        or (Encoder(name='encoders.q1'), Encoder(name='encoders.q2')))
        encoder = encoders[joint]
        counts = None
        if value > 0:
            counts = max(round(360.0 / (value * encoder.gear_ratio)), 1)
        encoders[joint] = replace(encoder, counts_per_rev=counts)
        return replace(scenario, imperfections=replace(scenario.imperfections,
                                                       encoders=(encoders[0], encoders[1])))
    return apply


def _initial_offset(joint: int) -> Apply:
    """The start moved by ``value`` degrees on q1 (joint 0) or q2 (joint 1) from the scenario's
    (balanced) start, at rest: a point of the basin of attraction."""
    def apply(scenario: Scenario, value: float) -> Scenario:
        start = list(scenario.initial_state)
        start[joint] += math.radians(value)
        return replace(scenario, initial_state=JointState(start[0], start[1], 0.0, 0.0))
    return apply


NOISE_FIELDS = {'q1': ('deg', 20.0), 'q2': ('deg', 20.0), 'q1_dot': ('deg/s', 200.0),
                'q2_dot': ('deg/s', 200.0)}
"""The measurement-noise axes: the joint quantity, its unit (degrees at the edge, as the other
angle axes) and the default range's top (0..top in 11 levels)."""


def _measurement_noise(name: str, observer: bool) -> Apply:
    """Gaussian noise of ``value`` (deg or deg/s, one standard deviation) on the measured ``name``
    (q1, q2 or a rate), with the paper's Harnefors-Nee observers estimating the rates from the
    noisy angles (``observer``) or the true rates plus the noise handed to the controller."""
    def apply(scenario: Scenario, value: float) -> Scenario:
        imperfections = scenario.imperfections
        if observer and imperfections.observer_rho is None:
            imperfections = replace(imperfections, observer_rho=PAPER_RHO)
        if value > 0:  # seeded per run (runs.seeded)
            sigma = {key: math.radians(value) if key == name else 0.0 for key in NOISE_FIELDS}
            imperfections = replace(imperfections, noise=MeasurementNoise(
                q1=sigma['q1'], q2=sigma['q2'], q1_dot=sigma['q1_dot'], q2_dot=sigma['q2_dot']))
        return replace(scenario, imperfections=imperfections)
    return apply


def _torque_noise(scenario: Scenario, value: float) -> Scenario:
    """Gaussian noise of ``value`` N m (one standard deviation) on the applied hip torque."""
    if value == 0:
        return scenario
    return replace(scenario, imperfections=replace(scenario.imperfections,
                                                   torque_noise=TorqueNoise(sigma=value)))


def _torque_lag(scenario: Scenario, value: float) -> Scenario:
    """The double_pendulum leaderboard's torque response tau = tau_prev + k (tau_des - tau_prev)
    with k = 1 - ``value``: 0 is an ideal torque source, 0.9 passes a tenth of each change."""
    if value == 0:
        return scenario
    return replace(scenario, imperfections=replace(scenario.imperfections,
                                                   torque_response=1.0 - value))


def _final_target(scenario: Scenario) -> float:
    """The scenario's last commanded q2d (deg): the setpoint it ends at."""
    segments = scenario.command.segments
    return math.degrees(segments[-1].value if segments else scenario.command.initial)


def _target(scenario: Scenario, value: float) -> Scenario:
    """The scenario's last step commands q2d = ``value`` degrees instead."""
    segments = list(scenario.command.segments)
    if not segments or segments[-1].kind != 'step':
        raise ParameterError(f'axis target: scenario {scenario.name} does not end in a step')
    index = len(segments) - 1
    q2d = math.radians(value)
    segments[index] = replace(segments[index], value=q2d)
    command = CommandProfile(scenario.command.initial, segments)
    step = scenario.step_segment
    if step == index and q2d == command.start_value(index):
        step = None  # a step of zero size has no settling band: the run is judged on its tail
    return replace(scenario, command=command, step_segment=step)


def _has_pole(controller: str) -> bool:
    return any(spec.name == 'pole' for spec in controller_class(controller).parameters)


def _pole(scenario: Scenario, value: float) -> Scenario:
    """The controller's pole parameter (closed-loop poles at -value, 1/s)."""
    return scenario.with_overrides(pole=value)


AXES: dict[str, Axis] = {axis.name: axis for axis in (
    *(Axis(f'model_{name}', 'fraction', f'true-plant {name} scaled by 1 + value; the controller '
           'keeps its model', _levels(-0.5, 0.5, 11), (-0.4, 0.0, 0.4), _scaled_parameter(name),
           resolution=0.01, two_sided=True)
      for name in MODEL_PARAMETERS),
    Axis('delay', 'periods', 'every command reaches the plant this many control periods late',
         _levels(0, 100, 11), (0.0, 20.0, 80.0), _command_delay, resolution=1.0, integer=True),
    Axis('loss', 'fraction', 'probability that a command is lost (seeded, per command)',
         _levels(0.0, 1.0, 11), (0.0, 0.5, 0.9), _command_loss, resolution=0.01),
    Axis('bias_q1', 'deg', 'bias of the passive-joint (q1) encoder (Sect. 7.3)',
         _levels(-5.0, 5.0, 21), (-2.0, 0.0, 2.0), _passive_bias, resolution=0.01,
         two_sided=True),
    Axis('resolution_q1', 'deg/count', 'q1 encoder quantised to this angle per count (0: exact)',
         (0.0, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0), (0.0, 1.0, 5.0),
         _encoder_resolution(0), resolution=0.1),
    Axis('resolution_q2', 'deg/count', 'q2 encoder quantised to this angle per count (0: exact)',
         (0.0, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0), (0.0, 1.0, 5.0),
         _encoder_resolution(1), resolution=0.1),
    *(Axis(f'noise_{name}{"_observer" if observer else ""}', unit,
           f'seeded Gaussian noise (1 sigma) on the measured {name}'
           + (', rates estimated by the Harnefors-Nee observers' if observer else ''),
           _levels(0.0, top, 11), (0.0, top / 2, top), _measurement_noise(name, observer),
           resolution=top / 100)
      for name, (unit, top) in NOISE_FIELDS.items() for observer in (False, True)),
    Axis('torque_noise', 'N m', 'seeded Gaussian noise (1 sigma) on the applied hip torque',
         _levels(0.0, 10.0, 11), (0.0, 3.0, 10.0), _torque_noise, resolution=0.1),
    Axis('torque_lag', '1', 'torque response tau += (1 - value) (tau_des - tau) per period '
         '(k_resp = 1 - value; 0: ideal)', _levels(0.0, 0.99, 12), (0.0, 0.5, 0.95),
         _torque_lag, resolution=0.01),
    Axis('target', 'deg', 'the last step commands this q2d (across the balance range)',
         _levels(-160.0, 160.0, 41), (-150.0, -90.0, 0.0, 90.0), _target, resolution=1.0,
         two_sided=True, nominal=_final_target),
    Axis('pole', '1/s', "the controller's pole parameter (poles at -pole)",
         (1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0), (2.0, 7.0, 30.0), _pole,
         resolution=0.5, two_sided=True,
         nominal=lambda scenario: scenario.controller_params['pole'], applies_to=_has_pole),
    Axis('q1_offset', 'deg', 'the start moved on q1 from balance, at rest (basin)',
         _levels(-10.0, 10.0, 41), _levels(-10.0, 10.0, 5), _initial_offset(0),
         resolution=0.1, two_sided=True),
    Axis('q2_offset', 'deg', 'the start moved on q2 from balance, at rest (basin)',
         _levels(-60.0, 60.0, 41), _levels(-60.0, 60.0, 5), _initial_offset(1),
         resolution=0.5, two_sided=True),
)}
"""Every axis, by name."""


@dataclass(frozen=True)
class Study:
    """What the benchmark runs: one axis swept and bisected, or a grid over two (a heatmap)."""

    name: str
    axes: tuple[str, ...]
    scored: bool = True
    """Whether its success fraction counts in the overall score."""

    @property
    def grid(self) -> bool:
        """A two-axis grid: no bisection, a heatmap."""
        return len(self.axes) == 2

    def applies_to(self, controller: str) -> bool:
        """Whether every axis of the study means something for this controller."""
        return all(AXES[name].applies_to(controller) for name in self.axes)


STUDIES: dict[str, Study] = {study.name: study for study in (
    *(Study(name, (name,)) for name in AXES if name not in ('q1_offset', 'q2_offset')),
    Study('basin', ('q1_offset', 'q2_offset')),
    Study('model_m2_x_delay', ('model_m2', 'delay'), scored=False),
)}
"""The default studies: every 1-D axis but the basin's two, the basin grid, m2 error x delay."""
