"""A node's run token (:mod:`balancer_plant.run_token`): stamped into the header.frame_id of what
it publishes per step, checked on the raw bytes of what it takes per step."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription

from balancer_plant.ros.diagnostics import Rejections
from balancer_plant.run_token import carries

M = TypeVar('M')


class RunToken:
    """The node's ``run_token`` parameter at work. Empty (a node started by hand): every message
    is taken and published with an empty frame_id, as before the token existed."""

    def __init__(self, node: Node, rejections: Rejections, token: str) -> None:
        self.node = node
        self.rejections = rejections
        self.token = token
        self._expected = token.encode()

    def mark(self, message: M) -> M:
        """``message`` with the token in its header.frame_id (returned for chaining)."""
        message.header.frame_id = self.token  # type: ignore[attr-defined]
        return message

    def subscribe(self, msg_type: Any, topic: str, callback: Callable[[Any], None],
                  qos: QoSProfile, input_name: str) -> Subscription:
        """A subscription whose ``callback`` sees only messages carrying the token.

        With a token the subscription is raw: a message whose frame_id differs is refused on
        its bytes (no deserialisation; one thinned report per streak, ``<input> token``), so a
        stranger's flood costs little and never reaches ``callback``.
        """
        if not self.token:
            return self.node.create_subscription(msg_type, topic, callback, qos)
        expected, reject = self._expected, self.rejections.reject
        refused = f'{input_name} token'
        reason = (f'{topic}: header.frame_id is not this run\'s token: a stranger\'s message, '
                  f'or another graph\'s')

        def take(data: bytes) -> None:
            if carries(data, expected):
                callback(deserialize_message(data, msg_type))
            else:
                reject(refused, reason, repeat_key='token', kept='the graph\'s own messages')
        return self.node.create_subscription(msg_type, topic, take, qos, raw=True)
