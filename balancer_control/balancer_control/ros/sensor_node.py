"""The sensor node: /joint_states (true) -> encoders and observers -> measured and estimated states.

Owns a SensorStage (Sects. 7.2 iii-iv, 7.3); its outputs carry the stamp of the true state.
/joint_states/estimated holds the encoder readings as positions (SensorSample.estimate), so the
positions-only /joint_states/measured is a duplicate, published only with publish_measured:=true
(one message fewer per step: each costs every node and the recorder time, docs/performance.md).
A /joint_states without the two joints, with too few values or a non-finite one is refused
(logged, on /diagnostics): nothing is published for it and the encoders and observers keep the
state of the last valid sample.
"""

from __future__ import annotations

import argparse

from rclpy.node import Node
from sensor_msgs.msg import JointState as JointStateMsg

from balancer_control.observer import PAPER_RHO, check_observer_gain
from balancer_control.sensor_stage import SensorStage
from balancer_plant.encoders import HIP_MOTOR_ENCODER, PASSIVE_JOINT_ENCODER, Encoder
from balancer_plant.errors import BalancerError
from balancer_plant.parameters import Param, Value
from balancer_plant.ros.conversions import joint_state, read_joint_state
from balancer_plant.ros.diagnostics import Rejections
from balancer_plant.ros.parameters import NODE_OPTIONS, ParameterTable
from balancer_plant.ros.qos import LATEST_QOS, STREAM_QOS
from balancer_plant.ros.spin import run_node
from balancer_plant.topics import (
    JOINT_NAMES,
    JOINT_STATES,
    JOINT_STATES_ESTIMATED,
    JOINT_STATES_MEASURED,
)

JOINTS = {'q1': PASSIVE_JOINT_ENCODER, 'q2': HIP_MOTOR_ENCODER}


def _encoder_params(joint: str, paper: Encoder) -> list[Param]:
    return [
        Param(f'encoders.{joint}.counts_per_rev', int(paper.counts_per_rev or 0), 'counts',
              f'{joint} encoder counts per revolution of its shaft; 0 reads exactly',
              minimum=0, maximum=2**31 - 1),
        Param(f'encoders.{joint}.gear_ratio', float(paper.gear_ratio), '1',
              f'{joint} encoder-shaft revolutions per joint revolution', minimum=0.0,
              maximum=1e6, exclusive_minimum=True),
        Param(f'encoders.{joint}.bias', 0.0, 'rad', f'{joint} encoder zero bias (Sect. 7.3)',
              minimum=-3.141592653589793, maximum=3.141592653589793),
    ]


PARAMS: list[Param] = [
    Param('control_period', 0.001, 's', 'sample period Ts of the observers', minimum=0.0,
          maximum=0.1, exclusive_minimum=True),
    Param('encoders.enabled', False, '', 'quantising, biased encoders (else the true angles)'),
    *(param for joint, paper in JOINTS.items() for param in _encoder_params(joint, paper)),
    Param('observer.enabled', False, '', 'Harnefors-Nee velocity observers (else true rates)'),
    Param('publish_measured', False, '', 'also publish the encoder readings alone on '
          '/joint_states/measured (they are the positions of /joint_states/estimated)'),
    Param('observer.rho', PAPER_RHO, '1/s', 'observer gain rho (0 < rho Ts < 2)', minimum=0.0,
          maximum=1e6, exclusive_minimum=True),
]


def build_sensors(values: dict[str, Value]) -> SensorStage:
    """The SensorStage the parameters describe (as sim.build_stages builds it)."""
    period = float(values['control_period'])
    encoders = None
    if values['encoders.enabled']:
        encoders = tuple(Encoder(counts_per_rev=int(values[f'encoders.{j}.counts_per_rev'])
                                 or None,
                                 gear_ratio=float(values[f'encoders.{j}.gear_ratio']),
                                 bias=float(values[f'encoders.{j}.bias']), name=f'encoders.{j}')
                         for j in JOINTS)
    rho = None
    if values['observer.enabled']:
        rho = check_observer_gain(float(values['observer.rho']), period)
    return SensorStage(encoders, rho, period)  # type: ignore[arg-type]


class SensorNode(Node):
    """Owns a SensorStage: one measured and one estimated JointState per true one."""

    def __init__(self, name: str = 'sensors', **kwargs: object) -> None:
        super().__init__(name, **NODE_OPTIONS, **kwargs)  # type: ignore[arg-type]
        self.rejections = Rejections(self)
        self.table = ParameterTable(self, PARAMS, rejections=self.rejections, check=self._check)
        self.stage = build_sensors(self.table.values)
        self.measured_pub = (self.create_publisher(JointStateMsg, JOINT_STATES_MEASURED,
                                                   STREAM_QOS)
                             if self.table['publish_measured'] else None)
        self.estimated_pub = self.create_publisher(JointStateMsg, JOINT_STATES_ESTIMATED,
                                                   STREAM_QOS)
        self.create_subscription(JointStateMsg, JOINT_STATES, self._on_state, LATEST_QOS)

    @staticmethod
    def _check(values: dict[str, Value]) -> str:
        try:
            build_sensors(values)
        except BalancerError as error:
            return str(error)
        return ''

    def _on_state(self, message: JointStateMsg) -> None:
        state = self.rejections.admit('joint_states',
                                      lambda: read_joint_state(message, JOINT_NAMES),
                                      kept='no measured or estimated state for this stamp; '
                                           'encoders and observers as after the last valid one')
        if state is None:
            return
        sample = self.stage.sample(state)
        ns = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        estimate = sample.estimate
        if self.measured_pub is not None:
            self.measured_pub.publish(joint_state(ns, JOINT_NAMES,
                                                  (sample.q1_measured, sample.q2_measured)))
        self.estimated_pub.publish(joint_state(ns, JOINT_NAMES, (estimate.q1, estimate.q2),
                                               (estimate.q1_dot, estimate.q2_dot)))


def main(argv: list[str] | None = None) -> int:
    """Run the sensor node until shut down."""
    def build(_: argparse.Namespace) -> Node:
        return SensorNode()
    return run_node(build, 'The 2D balancer sensor node (encoders, observers).', argv,
                    params=PARAMS)


if __name__ == '__main__':
    raise SystemExit(main())
