"""The reference node: plays a command profile as /balance_setpoint and /hip_trajectory messages.

Everything is published once, ahead of time, with transient-local durability: the controller's
schedule holds the whole profile before the plant's first step, so a lockstep run is deterministic.
"""

from __future__ import annotations

import argparse
import json

from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from balancer_bringup_scripts.fields import ScenarioError
from balancer_bringup_scripts.reference_plan import SINE_SPACING, profile_entries
from balancer_bringup_scripts.scenario import parse_command
from balancer_control.ros.reference_messages import entry_message
from balancer_msgs.msg import BalanceSetpoint
from balancer_plant.errors import BalancerError
from balancer_plant.parameters import Param, Value
from balancer_plant.ros.diagnostics import Rejections
from balancer_plant.ros.parameters import NODE_OPTIONS, ParameterTable
from balancer_plant.ros.qos import SCHEDULE_QOS
from balancer_plant.ros.spin import run_node
from balancer_plant.run_token import RUN_TOKEN_PARAM
from balancer_plant.topics import BALANCE_SETPOINT, HIP_TRAJECTORY

PARAMS = [
    Param('initial', 0.0, 'rad', 'q2d before the first segment (the initial hip angle)',
          minimum=-3.141592653589793, maximum=3.141592653589793),
    Param('segments', '[]', '', 'the command profile: a JSON list of scenario command segments '
          '(docs/scenarios.md; angles in rad)'),
    Param('sine_spacing', SINE_SPACING, 's', 'time between the trajectory points of a sine',
          minimum=1e-4, maximum=1.0),
    RUN_TOKEN_PARAM,
]


def plan(values: dict[str, Value]) -> list[BalanceSetpoint | JointTrajectory]:
    """The messages of the profile the parameters describe, in time order."""
    try:
        data = json.loads(str(values['segments']))
    except json.JSONDecodeError as error:
        raise ScenarioError(f'segments: not JSON: {error}') from None
    profile = parse_command(data, float(values['initial']))
    return [entry_message(entry)
            for entry in profile_entries(profile, float(values['sine_spacing']))]


class ReferenceNode(Node):
    """Publishes the profile's setpoints and trajectories once, transient local."""

    def __init__(self, name: str = 'reference', **kwargs: object) -> None:
        super().__init__(name, **NODE_OPTIONS, **kwargs)  # type: ignore[arg-type]
        self.table = ParameterTable(self, PARAMS, rejections=Rejections(self), check=self._check)
        messages = plan(self.table.values)
        setpoints = self.create_publisher(BalanceSetpoint, BALANCE_SETPOINT, SCHEDULE_QOS)
        trajectories = self.create_publisher(JointTrajectory, HIP_TRAJECTORY, SCHEDULE_QOS)
        for message in messages:  # the token: the controller tells its graph's refusals apart
            message.header.frame_id = str(self.table['run_token'])
            (setpoints if isinstance(message, BalanceSetpoint) else trajectories).publish(message)
        count = sum(isinstance(m, BalanceSetpoint) for m in messages)
        self.get_logger().info(f'published {count} setpoint(s) and {len(messages) - count} '
                               f'trajectory(ies)')

    @staticmethod
    def _check(values: dict[str, Value]) -> str:
        try:
            plan(values)
        except BalancerError as error:
            return str(error)
        return ''


def main(argv: list[str] | None = None) -> int:
    """Run the reference node until shut down."""
    def build(_: argparse.Namespace) -> Node:
        return ReferenceNode()
    return run_node(build, 'The 2D balancer reference player.', argv, params=PARAMS)


if __name__ == '__main__':
    raise SystemExit(main())
