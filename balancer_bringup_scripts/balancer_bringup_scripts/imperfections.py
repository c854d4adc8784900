"""The ``imperfections:`` section of a scenario: Sects. 7.2 i-v and 7.3, each switched on its own.

Each entry is ``false`` (or absent: perfect), ``true`` (the paper's values) or a mapping that
overrides some of the paper's values. Model error (7.2 ii) is not here: it is the scenario's
``controller.model``. Beyond the paper, ``link`` puts a faulty link (delay, loss) between the
controller and the plant (docs/failure.md); for the robustness benchmark, seeded measurement
noise (``noise``), seeded hip-torque noise (``torque_noise``) and a first-order torque response
(``torque_response``). The format is documented in docs/imperfections.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, TypeVar

from balancer_bringup_scripts.fields import ScenarioError, Section
from balancer_control.observer import PAPER_RHO, check_observer_gain
from balancer_plant.encoders import HIP_MOTOR_ENCODER, PASSIVE_JOINT_ENCODER, Encoder
from balancer_plant.errors import BalancerError
from balancer_plant.link_faults import LinkParameters
from balancer_plant.motor import (
    ActuatorParameters,
    GearboxParameters,
    MotorParameters,
    ServoParameters,
)
from balancer_plant.noise import MeasurementNoise, TorqueNoise, check_torque_response
from balancer_plant.watchdog import MAX_WATCHDOG, link_watchdog

T = TypeVar('T')

PAPER_ENCODERS = (PASSIVE_JOINT_ENCODER, HIP_MOTOR_ENCODER)
"""Sect. 7.2 iii: 8192 counts/rev on q1; 512 counts/rev on the motor, 66:1, on q2."""


@dataclass(frozen=True)
class Imperfections:
    """Which imperfections a run has, with their parameters; the default is Sect. 7.1 (none)."""

    delay: bool = False
    """7.2 i: the command computed at t_k takes effect at t_{k+1}."""
    encoders: tuple[Encoder, Encoder] | None = None
    """7.2 iii / 7.3: the encoders of q1 and q2; None reads the true angles."""
    observer_rho: float | None = None
    """7.2 iv: rho of the Harnefors-Nee observers (1/s); None gives the true velocities."""
    actuator: ActuatorParameters | None = None
    """7.2 v: motor, gearbox and PI velocity servo; None is an ideal torque source."""
    link: LinkParameters | None = None
    """Beyond the paper: delay and loss between controller and plant; None is a perfect link."""
    watchdog: float | None = None
    """The plant's command watchdog (s of sim time); None: :meth:`command_watchdog`'s default."""
    noise: MeasurementNoise | None = None
    """Beyond the paper: seeded Gaussian noise on the measured angles (after the encoders) and
    on the rates handed to the controller; None: none. Offline only."""
    torque_noise: TorqueNoise | None = None
    """Beyond the paper: seeded Gaussian noise on the hip torque the plant applies (torque
    source only); None: none. Offline only."""
    torque_response: float | None = None
    """Beyond the paper: K of the applied torque's first-order response, tau = tau_prev +
    K (tau_des - tau_prev) per period, 0 < K <= 1 (torque source only); None: immediate.
    Offline only."""

    def __post_init__(self) -> None:
        if self.actuator is not None:
            for name in ('torque_noise', 'torque_response'):
                if getattr(self, name) is not None:
                    raise ScenarioError(
                        f'imperfections.{name}: acts on a torque command, but '
                        'imperfections.actuator makes the command a hip velocity for the '
                        'servo; use one or the other')
        if self.torque_response is not None:
            try:
                check_torque_response(self.torque_response)
            except BalancerError as error:
                raise ScenarioError(f'imperfections.{error}') from None

    @classmethod
    def sect_7_2(cls) -> Imperfections:
        """Every imperfection of Sect. 7.2 (i, iii, iv, v) with the paper's values."""
        return cls(delay=True, encoders=PAPER_ENCODERS, observer_rho=PAPER_RHO,
                   actuator=ActuatorParameters())

    @property
    def perfect(self) -> bool:
        """True when nothing is switched on (Sect. 7.1); a watchdog alone changes nothing."""
        return replace(self, watchdog=None) == Imperfections()

    @property
    def command_watchdog(self) -> float:
        """The plant's command watchdog bound (s): as set, else 50 ms plus any link delay."""
        if self.watchdog is not None:
            return self.watchdog
        return link_watchdog(self.link.delay if self.link is not None else 0.0)

    def with_passive_bias(self, bias: float) -> Imperfections:
        """A bias (rad) on the q1 encoder (Sect. 7.3); adds exact encoders if there are none."""
        q1, q2 = self.encoders or (Encoder(name='encoders.q1'), Encoder(name='encoders.q2'))
        try:
            return replace(self, encoders=(q1.with_bias(bias), q2))
        except BalancerError as error:
            raise ScenarioError(str(error)) from None

    def describe(self) -> str:
        """One line saying what is switched on, for trace metadata and reports."""
        parts = []
        if self.delay:
            parts.append('one-period delay')
        if self.encoders is not None:
            for joint, encoder in zip(('q1', 'q2'), self.encoders, strict=True):
                text = (f'{encoder.counts_per_joint_rev:g} counts/rev' if encoder.quantised
                        else 'exact')
                if encoder.bias:
                    text += f', bias {encoder.bias:+.6g} rad'
                parts.append(f'{joint} encoder {text}')
        if self.observer_rho is not None:
            parts.append(f'observer rho = {self.observer_rho:g}/s')
        if self.actuator is not None:
            servo = self.actuator.servo
            parts.append(f'DC motor + {self.actuator.gearbox.ratio:g}:1 gearbox + PI servo '
                         f'(kp {servo.kp:g}, ki {servo.ki:g}, +-{servo.voltage_limit:g} V)')
        if self.link is not None:
            parts.append(f'link {self.link.describe()}')
        if self.watchdog is not None:
            parts.append(f'command watchdog {self.watchdog:g} s')
        if self.noise is not None:
            parts.append(self.noise.describe())
        if self.torque_response is not None:
            parts.append(f'torque response K = {self.torque_response:g} per period')
        if self.torque_noise is not None:
            parts.append(self.torque_noise.describe())
        return '; '.join(parts) or 'none'


def parse_imperfections(data: Any, control_period: float) -> Imperfections:
    """Validate the ``imperfections`` mapping; every error names its field."""
    top = Section(data, 'imperfections')
    delay = top.flag('delay', False)
    encoders = _optional(top, 'encoders', _encoders)
    observer = _optional(top, 'observer', lambda s: _observer(s, control_period))
    actuator = _optional(top, 'actuator', _actuator)
    link = _optional(top, 'link', _link)
    watchdog = (top.number('watchdog', minimum=0.0, exclusive_minimum=True,
                           maximum=MAX_WATCHDOG, unit='s') if top.has('watchdog') else None)
    noise = _optional(top, 'noise', _noise)
    torque_noise = _optional(top, 'torque_noise', _torque_noise)
    torque_response = None
    raw_response = top.raw('torque_response', None)
    if raw_response is not None and raw_response is not False:
        torque_response = top.number('torque_response', minimum=0.0, exclusive_minimum=True,
                                     maximum=1.0)
    top.finish()
    return Imperfections(delay=delay, encoders=encoders, observer_rho=observer,
                         actuator=actuator, link=link, watchdog=watchdog, noise=noise,
                         torque_noise=torque_noise, torque_response=torque_response)


def _optional(top: Section, key: str, parse: Any) -> Any:
    """``false``/absent -> None; ``true`` -> parse of an empty mapping (the paper); else parse."""
    value = top.raw(key, False)
    if value is False or value is None:
        return None
    if value is True:
        value = {}
    return parse(Section(value, top.path(key)))


def _built(where: str, build: Callable[..., T], **values: Any) -> T:
    """Construct a parameter object, turning its ParameterError into a ScenarioError."""
    try:
        return build(**values)
    except BalancerError as error:
        raise ScenarioError(f'{where}: {error}' if where else str(error)) from None


def _encoder(section: Section, paper: Encoder) -> Encoder:
    counts: int | None = paper.counts_per_rev
    if section.has('counts_per_rev'):
        raw = section.raw('counts_per_rev')
        if raw is None:
            counts = None
        else:
            number = section.number('counts_per_rev', minimum=1.0, unit='counts')
            if number != int(number):
                raise ScenarioError(f'{section.path("counts_per_rev")}: must be a whole number '
                                    f'of counts per revolution, got {number:g}')
            counts = int(number)
    ratio = section.number('gear_ratio', paper.gear_ratio, minimum=0.0, exclusive_minimum=True)
    bias = section.angle('bias', 0.0)
    section.finish()
    return _built('', Encoder, counts_per_rev=counts, gear_ratio=ratio, bias=bias,
                  name=section.where)


def _encoders(section: Section) -> tuple[Encoder, Encoder]:
    q1 = _encoder(section.section('q1'), PASSIVE_JOINT_ENCODER)
    q2 = _encoder(section.section('q2'), HIP_MOTOR_ENCODER)
    section.finish()
    return q1, q2


def _observer(section: Section, control_period: float) -> float:
    rho = section.number('rho', PAPER_RHO, unit='1/s')
    section.finish()
    try:
        return check_observer_gain(rho, control_period, where=section.path('rho'))
    except BalancerError as error:
        raise ScenarioError(str(error)) from None


def _numbers(section: Section, defaults: object, names: tuple[str, ...]) -> dict[str, float]:
    """The listed number fields of a section, each defaulting to the paper's value."""
    values = {name: section.number(name, getattr(defaults, name)) for name in names}
    section.finish()
    return values


def _actuator(section: Section) -> ActuatorParameters:
    paper = ActuatorParameters()
    motor_section = section.section('motor')
    motor = _built(section.where, MotorParameters, **_numbers(
        motor_section, paper.motor, ('resistance', 'inductance', 'torque_constant',
                                     'speed_constant_rpm_per_v', 'rotor_inertia')))
    gear_section = section.section('gearbox')
    gearbox = _built(section.where, GearboxParameters,
                     **_numbers(gear_section, paper.gearbox,
                                 ('ratio', 'efficiency', 'creep_speed')))
    servo_section = section.section('servo')
    servo = _built(section.where, ServoParameters,
                   **_numbers(servo_section, paper.servo, ('kp', 'ki', 'voltage_limit')))
    substeps = section.number('substeps', paper.substeps, minimum=1, maximum=10_000)
    if substeps != int(substeps):
        raise ScenarioError(f'{section.path("substeps")}: must be a whole number, '
                            f'got {substeps:g}')
    section.finish()
    return _built('', ActuatorParameters, motor=motor, gearbox=gearbox, servo=servo,
                  substeps=int(substeps))


def _link(section: Section) -> LinkParameters:
    delay = section.number('delay', 0.0, minimum=0.0, unit='s')
    loss = section.number('loss', 0.0, minimum=0.0, maximum=1.0)
    seed = _seed(section)
    section.finish()
    return _built(section.where, LinkParameters, delay=delay, loss=loss, seed=seed)


def _seed(section: Section) -> int:
    """A section's ``seed``: a whole number >= 0, default 0."""
    seed = section.number('seed', 0, minimum=0)
    if seed != int(seed):
        raise ScenarioError(f'{section.path("seed")}: must be a whole number, got {seed:g}')
    return int(seed)


def _noise(section: Section) -> MeasurementNoise:
    angles = {name: section.number(name, 0.0, minimum=0.0, unit='rad') for name in ('q1', 'q2')}
    rates = {name: section.number(name, 0.0, minimum=0.0, unit='rad/s')
             for name in ('q1_dot', 'q2_dot')}
    seed = _seed(section)
    section.finish()
    return _built(section.where, MeasurementNoise, **angles, **rates, seed=seed)


def _torque_noise(section: Section) -> TorqueNoise:
    sigma = section.number('sigma', 0.0, minimum=0.0, unit='N m')
    seed = _seed(section)
    section.finish()
    return _built(section.where, TorqueNoise, sigma=sigma, seed=seed)
