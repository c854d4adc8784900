"""What builds the sensor and control stages, described once for both runners: the offline
simulator and the sensor and controller nodes (as :mod:`balancer_plant.plant_spec` does for the
plant).

Each spec is built from a scenario (``balancer_bringup_scripts.sim.stage_specs``) or from its
node's parameters (``from_values``), and builds its stage (``build``). ``SENSOR_PARAMS`` and
:func:`control_params` are the parameters the nodes declare; ``values()`` gives the values the
bringup hands a node and ``from_values`` is its exact inverse (tested). Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from balancer_control.actuator_path import ActuatorPath
from balancer_control.control_stage import ControlStage
from balancer_control.controllers.base import Controller, ParameterSpec
from balancer_control.observer import PAPER_RHO, check_observer_gain
from balancer_control.registry import CONTROLLERS, make_controller
from balancer_control.sensor_stage import SensorStage
from balancer_plant.encoders import HIP_MOTOR_ENCODER, PASSIVE_JOINT_ENCODER, Encoder
from balancer_plant.model import TABLE1_SIMULATOR, RobotModel, RobotParameters
from balancer_plant.noise import MeasurementNoise
from balancer_plant.param_tree import UNITS, flatten, rebuild
from balancer_plant.parameters import Param, Value

PERIOD = Param('control_period', 0.001, 's', 'control period Ts (the sample period of the '
               'encoders, observers and controller)', minimum=0.0, maximum=0.1,
               exclusive_minimum=True)
"""The control period, a parameter of every node (the plant steps at it too)."""
PAPER_ENCODERS = {'q1': PASSIVE_JOINT_ENCODER, 'q2': HIP_MOTOR_ENCODER}
"""Sect. 7.2 iii: the encoders of the paper, by joint: the parameters' defaults."""
NOISE_FIELDS = {'q1': 'rad', 'q2': 'rad', 'q1_dot': 'rad/s', 'q2_dot': 'rad/s'}
"""The measurement-noise standard deviations, as parameters ``noise.<field>``."""


def _encoder_params(joint: str, paper: Encoder) -> list[Param]:
    return [
        Param(f'encoders.{joint}.counts_per_rev', int(paper.counts_per_rev or 0), 'counts',
              f'{joint} encoder counts per revolution of its shaft; 0 reads exactly',
              minimum=0, maximum=2**31 - 1),
        Param(f'encoders.{joint}.gear_ratio', float(paper.gear_ratio), '1',
              f'{joint} encoder-shaft revolutions per joint revolution', minimum=0.0,
              maximum=1e6, exclusive_minimum=True),
        Param(f'encoders.{joint}.bias', 0.0, 'rad', f'{joint} encoder zero bias (Sect. 7.3)',
              minimum=-math.pi, maximum=math.pi),
    ]


SENSOR_PARAMS: list[Param] = [
    PERIOD,
    Param('encoders.enabled', False, '', 'quantising, biased encoders (else the true angles)'),
    *(param for joint, paper in PAPER_ENCODERS.items() for param in _encoder_params(joint, paper)),
    Param('observer.enabled', False, '', 'Harnefors-Nee velocity observers (else true rates)'),
    Param('observer.rho', PAPER_RHO, '1/s', 'observer gain rho (0 < rho Ts < 2)', minimum=0.0,
          maximum=1e6, exclusive_minimum=True),
    *(Param(f'noise.{name}', 0.0, unit, f'beyond the paper: seeded Gaussian noise (standard '
            f'deviation) on the measured {name} handed to the controller; 0 is none',
            minimum=0.0, maximum=1e3) for name, unit in NOISE_FIELDS.items()),
    Param('noise.seed', 0, '1', 'seed of the measurement noise', minimum=0, maximum=2**31 - 1),
]
"""The parameters that build the sensor stage (the sensor node declares them, read-only)."""


@dataclass(frozen=True)
class SensorSpec:
    """Encoders, velocity observers and measurement noise (Sects. 7.2 iii-iv, 7.3)."""

    period: float = 0.001
    encoders: tuple[Encoder, Encoder] | None = None
    """None reads the true angles."""
    observer_rho: float | None = None
    """rho of the Harnefors-Nee observers (1/s); None gives the true velocities."""
    noise: MeasurementNoise | None = None

    def build(self) -> SensorStage:
        """The sensor stage this describes."""
        return SensorStage(self.encoders, self.observer_rho, self.period, self.noise)

    def values(self) -> dict[str, Value]:
        """The :data:`SENSOR_PARAMS` values that describe these sensors."""
        encoders = self.encoders or tuple(PAPER_ENCODERS.values())
        noise = self.noise or MeasurementNoise()
        out: dict[str, Value] = {'control_period': float(self.period),
                                 'encoders.enabled': self.encoders is not None}
        for joint, encoder in zip(PAPER_ENCODERS, encoders, strict=True):
            out[f'encoders.{joint}.counts_per_rev'] = int(encoder.counts_per_rev or 0)
            out[f'encoders.{joint}.gear_ratio'] = float(encoder.gear_ratio)
            out[f'encoders.{joint}.bias'] = float(encoder.bias)
        out['observer.enabled'] = self.observer_rho is not None
        out['observer.rho'] = float(self.observer_rho or PAPER_RHO)
        out.update({f'noise.{name}': float(getattr(noise, name)) for name in NOISE_FIELDS})
        out['noise.seed'] = int(noise.seed)
        return out

    @classmethod
    def from_values(cls, values: dict[str, Value]) -> SensorSpec:
        """The sensors the parameter values describe (the inverse of :meth:`values`);
        ParameterError naming the parameter if they describe none."""
        period = float(values['control_period'])
        encoders = None
        if values['encoders.enabled']:
            q1, q2 = (Encoder(counts_per_rev=int(values[f'encoders.{j}.counts_per_rev']) or None,
                              gear_ratio=float(values[f'encoders.{j}.gear_ratio']),
                              bias=float(values[f'encoders.{j}.bias']), name=f'encoders.{j}')
                      for j in PAPER_ENCODERS)
            encoders = (q1, q2)
        rho = (check_observer_gain(float(values['observer.rho']), period)
               if values['observer.enabled'] else None)
        sigmas = {name: float(values[f'noise.{name}']) for name in NOISE_FIELDS}
        noise = (MeasurementNoise(**sigmas, seed=int(values['noise.seed']))
                 if any(sigmas.values()) else None)
        return cls(period, encoders, rho, noise)


def gain_param(controller: str, spec: ParameterSpec) -> Param:
    """A controller's tunable as the node parameter ``<controller>.<name>`` (run-time tunable)."""
    return replace(spec, name=f'{controller}.{spec.name}', default=float(spec.default),
                   description=f'{controller}: {spec.description}', read_only=False)


def control_params(default_controller: str = 'angular_momentum') -> list[Param]:
    """The parameters that build the control stage: the law, the period, the controller's model,
    every registered law's gains (the controller node declares them all)."""
    return [
        Param('controller', default_controller, '', 'registry name of the control law; may be '
              'changed while running', choices=tuple(CONTROLLERS), read_only=False),
        PERIOD,
        Param('velocity_command', False, '', 'send hip velocity commands through the actuator '
              'path of Fig. 7 (a plant with a servo) instead of torques'),
        *(Param(name, float(value), UNITS.get(name.rsplit('.', 1)[-1], ''),
                f"controller's robot model: {name}")
          for name, value in flatten(TABLE1_SIMULATOR, 'model').items()),
        *(gain_param(name, spec) for name, cls in CONTROLLERS.items() for spec in cls.parameters),
    ]


@dataclass(frozen=True)
class ControlSpec:
    """The control law with its gains, the controller's own robot model, the actuator path."""

    controller: str = 'angular_momentum'
    """Registry name of the law."""
    model: RobotParameters = TABLE1_SIMULATOR
    """The controller's model of the robot (Table 1's estimate under Sect. 7.2 ii)."""
    gains: dict[str, float] = field(default_factory=dict)
    """The law's parameters; the ones not given take the law's defaults."""
    period: float = 0.001
    velocity_command: bool = False
    """Hip velocity commands through the actuator path of Fig. 7 (a plant with a servo)."""

    def build(self) -> ControlStage:
        """The control stage this describes (no reference yet: the runner retargets it)."""
        controller = self.make_law()
        path = (ActuatorPath(controller.model, self.period) if self.velocity_command
                else None)
        return ControlStage(controller, path)

    def make_law(self, model: RobotModel | None = None) -> Controller:
        """The control law with its gains and period (on ``model``, if given, else a model of
        :attr:`model`); ParameterError for an unknown law or a bad gain."""
        controller = make_controller(self.controller, model or RobotModel(self.model),
                                     self.gains)
        controller.period = self.period
        return controller

    def values(self) -> dict[str, Value]:
        """The :func:`control_params` values that describe this control stage."""
        return {'controller': self.controller, 'control_period': float(self.period),
                'velocity_command': bool(self.velocity_command),
                **{name: float(value) for name, value in flatten(self.model, 'model').items()},
                **{f'{self.controller}.{name}': float(value)
                   for name, value in self.gains.items()}}

    @classmethod
    def from_values(cls, values: dict[str, Value]) -> ControlSpec:
        """The control stage the values describe: the active law with its gains (the inverse
        of :meth:`values` for the law's own parameters); ParameterError if they describe none."""
        name = str(values['controller'])
        prefix = f'{name}.'
        gains = {key[len(prefix):]: float(value) for key, value in values.items()
                 if key.startswith(prefix)}
        return cls(name, rebuild(RobotParameters, values, 'model'), gains,
                   float(values['control_period']), bool(values['velocity_command']))
