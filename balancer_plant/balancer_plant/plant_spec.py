"""What builds the plant stage, described once for both runners: the offline simulator and the
plant node.

A :class:`PlantSpec` is built from a scenario (``balancer_bringup_scripts.sim.stage_specs``) or
from the plant node's parameters (:meth:`PlantSpec.from_values`), and builds the
:class:`~balancer_plant.plant_stage.PlantStage` (:meth:`PlantSpec.build`). Its parameters are
:data:`PLANT_PARAMS`, which the plant node declares; :meth:`PlantSpec.values` gives the values
the bringup hands the node, and :meth:`PlantSpec.from_values` is its exact inverse (tested), so
the graph and the offline run build the same plant from the same description. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

from balancer_plant.actuated_plant import ServoPlant
from balancer_plant.link_faults import CommandLink, LinkParameters
from balancer_plant.model import (
    MAX_RATE,
    TABLE1_SIMULATOR,
    JointState,
    RobotModel,
    RobotParameters,
)
from balancer_plant.motor import ActuatorParameters
from balancer_plant.noise import TorqueNoise
from balancer_plant.param_tree import UNITS, flatten, rebuild
from balancer_plant.parameters import Param, Value
from balancer_plant.plant_stage import DrivenPlant, PlantStage, TorqueSource
from balancer_plant.watchdog import COMMAND_WATCHDOG

INITIAL = ('q1', 'q2', 'q1_dot', 'q2_dot')
"""The initial-state fields, as parameters ``initial.<field>``."""
UPRIGHT = JointState(RobotModel(TABLE1_SIMULATOR).balanced_q1(0.0), 0.0, 0.0, 0.0)
"""The true robot of Table 1 balanced upright, at rest: the plant node's default start."""


def dataclass_params(values: dict[str, Value], what: str) -> list[Param]:
    """One read-only parameter per flattened dataclass field, with its unit."""
    return [Param(name, int(value) if name.endswith('substeps') else float(value),
                  UNITS.get(name.rsplit('.', 1)[-1], ''), f'{what}: {name}', read_only=True)
            for name, value in values.items()]


PLANT_PARAMS: list[Param] = [
    Param('substeps', 1, '1', 'RK4 steps per control period (ideal torque source)', minimum=1,
          maximum=1000),
    Param('delay', False, '', 'one-period computation delay of Sect. 7.2 i'),
    Param('initial.q1', UPRIGHT.q1, 'rad', 'initial passive-joint angle from the ground '
          '(balanced: the angle at which the CoM is above the foot for initial.q2)'),
    Param('initial.q2', UPRIGHT.q2, 'rad', 'initial hip angle'),
    Param('initial.q1_dot', 0.0, 'rad/s', 'initial passive-joint velocity', minimum=-MAX_RATE,
          maximum=MAX_RATE),
    Param('initial.q2_dot', 0.0, 'rad/s', 'initial hip velocity', minimum=-MAX_RATE,
          maximum=MAX_RATE),
    Param('actuator.enabled', False, '', 'DC motor + gearbox + PI velocity servo of Sect. 7.2 v '
          '(the command is then a hip velocity)'),
    Param('torque_response', 0.0, '1', 'beyond the paper: applied torque tau = tau_prev + K '
          '(tau_des - tau_prev) each period, K in (0, 1]; 0 is off (ideal torque source)',
          minimum=0.0, maximum=1.0),
    Param('torque_noise.sigma', 0.0, 'N m', 'beyond the paper: seeded Gaussian noise on the hip '
          'torque applied (ideal torque source); 0 is off', minimum=0.0, maximum=1e3),
    Param('torque_noise.seed', 0, '1', 'seed of the torque noise', minimum=0,
          maximum=2**31 - 1),
    *dataclass_params(flatten(TABLE1_SIMULATOR, 'robot'), 'true robot, Table 1'),
    *dataclass_params(flatten(ActuatorParameters(), 'actuator'), 'actuator, Table 2'),
]
"""The parameters that build the plant stage (the plant node declares them all, read-only)."""


@dataclass(frozen=True)
class PlantSpec:
    """The true robot, its initial state, the actuator, delay and torque imperfections."""

    robot: RobotParameters = TABLE1_SIMULATOR
    initial: JointState = UPRIGHT
    substeps: int = 1
    """RK4 steps per control period (ideal torque source)."""
    delay: bool = False
    """Sect. 7.2 i: the command computed at t_k takes effect at t_{k+1}."""
    actuator: ActuatorParameters | None = None
    """Sect. 7.2 v: motor, gearbox and PI velocity servo; None is an ideal torque source."""
    torque_response: float | None = None
    """Beyond the paper: the first-order response factor K of the applied torque."""
    torque_noise: TorqueNoise | None = None
    """Beyond the paper: seeded noise on the applied hip torque."""

    def build(self, link: LinkParameters | None = None, *, period: float = 0.001,
              watchdog: float = COMMAND_WATCHDOG) -> PlantStage:
        """The plant stage this describes; offline, optionally behind a faulty ``link`` (with
        the real-time plant node's command ``watchdog``, s) at control ``period`` (s)."""
        plant: DrivenPlant
        if self.actuator is None:
            plant = TorqueSource(RobotModel(self.robot), self.initial, self.substeps)
        else:
            plant = ServoPlant(self.robot, self.actuator, self.initial)
        command_link = (None if link is None
                        else CommandLink(link, period, plant.hold_command(), watchdog))
        return PlantStage(plant, delay=self.delay, link=command_link,
                          torque_response=self.torque_response, torque_noise=self.torque_noise)

    def values(self) -> dict[str, Value]:
        """The :data:`PLANT_PARAMS` values that describe this plant (numbers as ROS doubles)."""
        noise = self.torque_noise or TorqueNoise()
        return {
            'substeps': int(self.substeps), 'delay': bool(self.delay),
            **{f'initial.{name}': float(value)
               for name, value in zip(INITIAL, self.initial, strict=True)},
            'actuator.enabled': self.actuator is not None,
            'torque_response': float(self.torque_response or 0.0),
            'torque_noise.sigma': float(noise.sigma), 'torque_noise.seed': int(noise.seed),
            **{name: float(value) for name, value in flatten(self.robot, 'robot').items()},
            **{name: int(value) if name.endswith('substeps') else float(value)
               for name, value in flatten(self.actuator or ActuatorParameters(),
                                          'actuator').items()},
        }

    @classmethod
    def from_values(cls, values: dict[str, Value]) -> PlantSpec:
        """The plant the parameter values describe (the inverse of :meth:`values`);
        ParameterError naming the parameter if they describe none."""
        sigma = float(values['torque_noise.sigma'])
        return cls(
            robot=rebuild(RobotParameters, values, 'robot'),
            initial=JointState(*(float(values[f'initial.{name}']) for name in INITIAL)),
            substeps=int(values['substeps']), delay=bool(values['delay']),
            actuator=(rebuild(ActuatorParameters, values, 'actuator')
                      if values['actuator.enabled'] else None),
            torque_response=float(values['torque_response']) or None,
            torque_noise=(TorqueNoise(sigma, int(values['torque_noise.seed'])) if sigma > 0
                          else None))
