"""The link relay node: the controller's commands to the plant, with a fixed delay and seeded loss.

Subscribes to /link/hip_command (the controller's /hip_command, remapped) and publishes what gets
through on /hip_command. ``balancer-bringup --link-delay/--link-loss`` starts it in real-time
mode to show how the loop degrades (docs/failure.md); ``ros2 run balancer_plant link_node`` with
``-r /hip_command:=/link/hip_command`` on the controller does the same by hand. The faults are
a :class:`~balancer_plant.link_faults.LinkFaults` on the wall clock (the offline simulator runs
the same class on the sim clock); ``~/status`` (std_srvs/Trigger) answers its counts as JSON.
"""

from __future__ import annotations

import argparse
import json
import time

from rclpy.node import Node
from std_srvs.srv import Trigger

from balancer_msgs.msg import HipCommand
from balancer_plant.link_faults import MAX_DELAY, LinkFaults, LinkParameters
from balancer_plant.node_support import STREAM_QOS, Param, ParameterTable, run_node

LINK_INPUT = '/link/hip_command'
"""Where the relay listens: the controller's /hip_command remapped here."""

PARAMS = [
    Param('delay', 0.0, 's', 'fixed delay of every command that gets through', minimum=0.0,
          maximum=MAX_DELAY),
    Param('loss', 0.0, '1', 'probability that a command is lost, drawn per command',
          minimum=0.0, maximum=1.0),
    Param('seed', 0, '1', 'seed of the loss draws (the same seed loses the same commands)',
          minimum=0, maximum=2**31 - 1),
    Param('release_period', 0.0005, 's', 'how often delayed commands are checked for release: '
          'the most a command is held beyond its delay', minimum=0.0, exclusive_minimum=True,
          maximum=0.1),
]


class LinkNode(Node):
    """Relays /link/hip_command to /hip_command through a LinkFaults (wall clock)."""

    def __init__(self, name: str = 'link', **kwargs: object) -> None:
        super().__init__(name, **kwargs)  # type: ignore[arg-type]
        self.table = ParameterTable(self, PARAMS)
        p = self.table
        self.faults: LinkFaults[HipCommand] = LinkFaults(LinkParameters(
            delay=float(p['delay']), loss=float(p['loss']), seed=int(p['seed'])))
        self.command_pub = self.create_publisher(HipCommand, '/hip_command', STREAM_QOS)
        self.create_subscription(HipCommand, LINK_INPUT, self._on_command, STREAM_QOS)
        self.create_service(Trigger, '~/status', self._on_status)
        if self.faults.delay_ns:
            self.create_timer(float(p['release_period']), self._release)

    def _on_command(self, message: HipCommand) -> None:
        now = time.monotonic_ns()
        self.faults.send(now, message)
        self._release(now)

    def _release(self, now: int | None = None) -> None:
        """Publish every command whose delay is over."""
        for message in self.faults.deliver(time.monotonic_ns() if now is None else now):
            self.command_pub.publish(message)

    def _on_status(self, _request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        response.success = True
        response.message = json.dumps(self.faults.counts())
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
    return run_node(build, 'The 2D balancer link relay (delay and loss on /hip_command).', argv)


if __name__ == '__main__':
    raise SystemExit(main())
