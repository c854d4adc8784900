"""The sensor node: /joint_states (true) -> encoders and observers -> measured and estimated states.

Owns a SensorStage (Sects. 7.2 iii-iv, 7.3); its outputs carry the stamp of the true state.
/joint_states/estimated holds the encoder readings as positions (SensorSample.estimate), so the
positions-only /joint_states/measured is a duplicate, published only with publish_measured:=true
(one message fewer per step: each costs every node and the recorder time, docs/performance.md).
A /joint_states without the two joints, with too few values or a non-finite one is refused
(logged, on /diagnostics): nothing is published for it and the encoders and observers keep the
state of the last valid sample.
A /joint_states with the stamp just answered (the lockstep plant sends a state again while it
waits, ``resend_after``) gets the same messages again; the stage does not sample it twice.
"""

from __future__ import annotations

import argparse
from functools import partial

from rclpy.node import Node
from sensor_msgs.msg import JointState as JointStateMsg

from balancer_control.sensor_stage import SensorSample
from balancer_control.stage_specs import SENSOR_PARAMS, SensorSpec
from balancer_plant.answers import LastAnswer
from balancer_plant.errors import BalancerError
from balancer_plant.parameters import Param, Value
from balancer_plant.ros.conversions import joint_state, read_joint_state, stamp_to_ns
from balancer_plant.ros.diagnostics import Rejections
from balancer_plant.ros.parameters import NODE_OPTIONS, ParameterTable
from balancer_plant.ros.qos import LATEST_ONLY, STREAM_QOS, state_qos
from balancer_plant.ros.run_token import RunToken
from balancer_plant.ros.spin import run_node
from balancer_plant.run_token import RUN_TOKEN_PARAM
from balancer_plant.topics import (
    JOINT_NAMES,
    JOINT_STATES,
    JOINT_STATES_ESTIMATED,
    JOINT_STATES_MEASURED,
)

PARAMS: list[Param] = [
    *SENSOR_PARAMS,
    Param('publish_measured', False, '', 'also publish the encoder readings alone on '
          '/joint_states/measured (they are the positions of /joint_states/estimated)'),
    RUN_TOKEN_PARAM,
    LATEST_ONLY,
]
"""The sensor stage's parameters, then the node's own."""


class SensorNode(Node):
    """Owns a SensorStage: a measured and an estimated JointState per true one (per the newest
    of those queued, when it fell behind)."""

    def __init__(self, name: str = 'sensors', **kwargs: object) -> None:
        super().__init__(name, **NODE_OPTIONS, **kwargs)  # type: ignore[arg-type]
        self.rejections = Rejections(self)
        self.table = ParameterTable(self, PARAMS, rejections=self.rejections, check=self._check)
        self.run_token = RunToken(self, self.rejections, str(self.table['run_token']))
        self.stage = SensorSpec.from_values(self.table.values).build()
        self.measured_pub = (self.create_publisher(JointStateMsg, JOINT_STATES_MEASURED,
                                                   STREAM_QOS)
                             if self.table['publish_measured'] else None)
        self.estimated_pub = self.create_publisher(JointStateMsg, JOINT_STATES_ESTIMATED,
                                                   STREAM_QOS)
        self.answer = LastAnswer()
        """The messages sent for the latest stamp: a repeat of it gets them again."""
        self.run_token.subscribe(JointStateMsg, JOINT_STATES, self._on_states,
                                 state_qos(bool(self.table['latest_only'])), 'joint_states',
                                 batch=True)

    @staticmethod
    def _check(values: dict[str, Value]) -> str:
        try:
            SensorSpec.from_values(values).build()
        except BalancerError as error:
            return str(error)
        return ''

    def _on_states(self, messages: list[JointStateMsg]) -> None:
        """Every queued true state through the encoders and observers (each is one sample of
        their filters, none may be skipped); the estimate of the newest alone is published.

        Lockstep has one state in flight: one sample, one estimate, as offline. In real time a
        sensor node that fell behind (a busy core) catches up in one call instead of publishing
        an estimate per stale state, which the controller (newest only) would drop unread: the
        loop's work per step then shrinks as it falls behind, instead of a queue growing at every
        node (docs/ros_graph.md, real time). A state for the stamp sampled last (the lockstep
        plant's resend) is not sampled again; alone, it gets the same messages again.
        """
        newest: tuple[int, SensorSample] | None = None
        for message in messages:
            ns = stamp_to_ns(message.header.stamp)
            if ns == (self.answer.stamp if newest is None else newest[0]):
                continue
            state = self.rejections.admit('joint_states', partial(read_joint_state, message,
                                                                  JOINT_NAMES),
                                          kept='no measured or estimated state for this stamp; '
                                               'encoders and observers as after the last valid '
                                               'one')
            if state is not None:
                newest = ns, self.stage.sample(state)
        if newest is None:
            self.answer.send_again(ns)  # the plant sent this state again: unsampled
            return
        ns, sample = newest
        estimate = sample.estimate
        answer = [(self.estimated_pub, self.run_token.mark(joint_state(
            ns, JOINT_NAMES, (estimate.q1, estimate.q2), (estimate.q1_dot, estimate.q2_dot))))]
        if self.measured_pub is not None:
            answer.insert(0, (self.measured_pub, self.run_token.mark(joint_state(
                ns, JOINT_NAMES, (sample.q1_measured, sample.q2_measured)))))
        self.answer.send(ns, *answer)


def main(argv: list[str] | None = None) -> int:
    """Run the sensor node until shut down."""
    def build(_: argparse.Namespace) -> Node:
        return SensorNode()
    return run_node(build, 'The 2D balancer sensor node (encoders, observers).', argv,
                    params=PARAMS)


if __name__ == '__main__':
    raise SystemExit(main())
