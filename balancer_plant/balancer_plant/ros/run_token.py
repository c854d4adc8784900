"""A node's run token (:mod:`balancer_plant.run_token`): stamped into the header.frame_id of what
it publishes per step; what it takes per step is filtered on it by DDS (a content filter), then
checked on its raw bytes."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription

from balancer_plant.ros.content_filter import set_content_filter
from balancer_plant.ros.diagnostics import Rejections
from balancer_plant.run_token import carries, filterable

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

        With a token the subscription is content-filtered on it (:func:`filter_on_token`): DDS
        drops a stranger's message before the node's reader queue. It is raw too: a message
        whose frame_id differs that passed anyway (an rmw without content filters) is refused on
        its bytes (no deserialisation; one thinned report per streak, ``<input> token``), so it
        never reaches ``callback``.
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
        subscription = self.node.create_subscription(msg_type, topic, take, qos, raw=True)
        filter_on_token(subscription, self.token)
        return subscription


def filter_on_token(subscription: Subscription, token: str) -> bool:
    """Let DDS deliver to ``subscription`` only messages whose header.frame_id is ``token``;
    True if it does. A stranger's flood then never enters the reader's keep-last queue, where it
    pushed the graph's own message out before the node took it (separate processes: lockstep
    waited for it for good, docs/failure.md). False (every message delivered, the byte check
    alone) for an empty token, one that is no plain word, or an rmw without content filters."""
    if not filterable(token):
        return False
    return set_content_filter(subscription, 'header.frame_id = %0', [f"'{token}'"])
