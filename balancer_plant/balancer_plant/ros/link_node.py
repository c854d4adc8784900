"""The link relay node: the controller's commands to the plant, with a fixed delay and seeded loss.

Subscribes to /link/hip_command (the controller's /hip_command, remapped) and publishes what gets
through on /hip_command. ``balancer-bringup --link-delay/--link-loss`` starts it in real-time
mode to show how the loop degrades (docs/failure.md); ``ros2 run balancer_plant link_node`` with
``-r /hip_command:=/link/hip_command`` on the controller does the same by hand. The faults are
a :class:`~balancer_plant.link_faults.LinkFaults`, as offline. Its clock is the plant's /clock
(sim time): a command is sent at its stamp (the sample instant it answers) and released once
/clock reaches the stamp plus the delay, so the delay is the same number of plant periods
however far the plant lags behind the wall clock on a loaded machine (a wall-clock delay
shrank there to about half as many periods). ``~/status`` (balancer_msgs/LinkStatus) answers
the counts, with the publishers matched to its input and the subscriptions matched to its output
(the bringup starts the plant once both are there).
"""

from __future__ import annotations

import argparse

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from balancer_msgs.msg import HipCommand
from balancer_msgs.srv import LinkStatus
from balancer_plant.link_faults import MAX_DELAY, LinkFaults, LinkParameters
from balancer_plant.parameters import Param
from balancer_plant.ros.conversions import stamp_to_ns
from balancer_plant.ros.diagnostics import Rejections
from balancer_plant.ros.parameters import NODE_OPTIONS, ParameterTable
from balancer_plant.ros.qos import STREAM_QOS, STREAM_READER_QOS
from balancer_plant.ros.run_token import RunToken
from balancer_plant.ros.spin import run_node
from balancer_plant.run_token import RUN_TOKEN_PARAM
from balancer_plant.topics import CLOCK, HIP_COMMAND

LINK_INPUT = '/link/hip_command'
"""Where the relay listens: the controller's /hip_command remapped here."""

PARAMS = [
    Param('delay', 0.0, 's', 'fixed delay of every command that gets through', minimum=0.0,
          maximum=MAX_DELAY),
    Param('loss', 0.0, '1', 'probability that a command is lost, drawn per command',
          minimum=0.0, maximum=1.0),
    Param('seed', 0, '1', 'seed of the loss draws (the same seed loses the same commands)',
          minimum=0, maximum=2**31 - 1),
    RUN_TOKEN_PARAM,
]


class LinkNode(Node):
    """Relays /link/hip_command to /hip_command through a LinkFaults on the plant's /clock."""

    def __init__(self, name: str = 'link', **kwargs: object) -> None:
        super().__init__(name, **NODE_OPTIONS, **kwargs)  # type: ignore[arg-type]
        self.rejections = Rejections(self)
        self.table = ParameterTable(self, PARAMS, rejections=self.rejections)
        p = self.table
        self.faults: LinkFaults[HipCommand] = LinkFaults(LinkParameters(
            delay=float(p['delay']), loss=float(p['loss']), seed=int(p['seed'])))
        self.now = 0
        """The plant's latest /clock (ns of sim time)."""
        self.command_pub = self.create_publisher(HipCommand, HIP_COMMAND, STREAM_QOS)
        self.input = RunToken(self, self.rejections, str(p['run_token'])).subscribe(
            HipCommand, LINK_INPUT, self._on_command, STREAM_READER_QOS, 'link/hip_command')
        self.create_subscription(Clock, CLOCK, self._on_clock, STREAM_QOS)
        self.create_service(LinkStatus, '~/status', self._on_status)

    def _on_command(self, message: HipCommand) -> None:
        self.faults.send(stamp_to_ns(message.header.stamp), message)
        self._release()

    def _on_clock(self, message: Clock) -> None:
        self.now = max(self.now, stamp_to_ns(message.clock))
        self._release()

    def _release(self) -> None:
        """Publish every command whose delay is over by the plant's clock."""
        for message in self.faults.deliver(self.now):
            self.command_pub.publish(message)

    def _on_status(self, _request: LinkStatus.Request, response: LinkStatus.Response
                   ) -> LinkStatus.Response:
        for name, value in self.faults.counts().items():
            setattr(response, name, value)
        response.inputs = self.input.get_publisher_count()
        response.outputs = self.command_pub.get_subscription_count()
        return response

    def destroy_node(self) -> None:
        """Log the counts on the way out."""
        counts = ', '.join(f'{key} {value}' for key, value in self.faults.counts().items())
        self.get_logger().info(f'{self.faults.parameters.describe()}: {counts}')
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Run the link relay node until shut down."""
    def build(_: argparse.Namespace) -> Node:
        return LinkNode()
    return run_node(build, 'The 2D balancer link relay (delay and loss on /hip_command).', argv,
                    params=PARAMS)


if __name__ == '__main__':
    raise SystemExit(main())
