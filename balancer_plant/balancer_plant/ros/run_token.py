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
                  qos: QoSProfile, input_name: str, *, batch: bool = False) -> Subscription:
        """A subscription whose ``callback`` sees only messages carrying the token.

        With a token the subscription is raw: a message whose frame_id differs is refused on
        its bytes (no deserialisation; one thinned report per streak, ``<input> token``), so a
        stranger's flood costs little and never reaches ``callback``.

        ``batch``: ``callback`` gets a list, the message that woke the node and every one queued
        behind it (oldest first, at most the queue's depth), taken at once: a node that fell
        behind works through its queue in one call and answers only the newest (the sensors:
        their observers need every sample, the controller only the newest estimate). One message
        in flight (lockstep): a list of one.
        """
        expected, reject = self._expected, self.rejections.reject
        refused = f'{input_name} token'
        reason = (f'{topic}: header.frame_id is not this run\'s token: a stranger\'s message, '
                  f'or another graph\'s')
        raw = bool(self.token)
        drain = qos.depth or BATCH_LIMIT

        def admit(taken: Any) -> Any:
            """The message, or None for one refused on its token."""
            if not raw:
                return taken
            if carries(taken, expected):
                return deserialize_message(taken, msg_type)
            reject(refused, reason, repeat_key='token', kept='the graph\'s own messages')
            return None

        def take(taken: Any) -> None:
            message = admit(taken)
            if not batch:
                if message is not None:
                    callback(message)
                return
            messages = [] if message is None else [message]
            for _ in range(drain):  # at most what the queue holds: a stranger's flood refills it
                if (more := queued(subscription)) is None:  # as fast as this takes, for as long
                    break  # as the flood lasts, while no other callback runs
                if (message := admit(more)) is not None:
                    messages.append(message)
            if messages:
                callback(messages)
        subscription = self.node.create_subscription(msg_type, topic, take, qos, raw=raw)
        return subscription


BATCH_LIMIT = 1000
"""Messages a batch takes at most from a keep-all queue (a keep-last one: its depth)."""


def queued(subscription: Subscription) -> Any:
    """The next message waiting in ``subscription``'s reader queue (raw bytes for a raw one),
    taken as the executor takes it; None once the queue is empty."""
    with subscription.handle:
        taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
    return None if taken is None else taken[0]
