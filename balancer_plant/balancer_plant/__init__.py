"""The 2D balancer robot: rigid-body model, plant integrator, actuator and encoders (no ROS)."""

from balancer_plant.errors import BalancerError, ParameterError, TargetError
from balancer_plant.model import (
    TABLE1_CONTROLLER,
    TABLE1_SIMULATOR,
    JointState,
    RobotModel,
    RobotParameters,
)

__all__ = [
    'TABLE1_CONTROLLER',
    'TABLE1_SIMULATOR',
    'BalancerError',
    'JointState',
    'ParameterError',
    'RobotModel',
    'RobotParameters',
    'TargetError',
]
