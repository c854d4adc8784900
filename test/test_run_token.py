"""The run token read off serialised messages (balancer_plant.run_token): what the nodes and
the recorder compare before they deserialise anything; and the DDS content filter on it that
keeps a stranger's messages out of a node's queue (balancer_plant.ros.run_token)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from balancer_msgs.msg import ControllerState, HipCommand, PlantStatus
from balancer_plant.ros.content_filter import content_filtered
from balancer_plant.ros.diagnostics import Rejections
from balancer_plant.ros.qos import STREAM_QOS
from balancer_plant.ros.run_token import RunToken
from balancer_plant.run_token import TOKEN_BYTES, carries, frame_id, new_token


@pytest.mark.parametrize('message', [JointState(name=['foot', 'hip'], position=[1.0, 2.0]),
                                     HipCommand(value=5.0, step=3), PlantStatus(step=7),
                                     ControllerState(step=2)], ids=type)
@pytest.mark.parametrize('token', ['', 'a', new_token()])
def test_the_frame_id_is_read_off_the_bytes_of_every_stamped_message(message: object,
                                                                     token: str) -> None:
    message.header.frame_id = token  # type: ignore[attr-defined]
    message.header.stamp.sec = 12  # type: ignore[attr-defined]
    data = serialize_message(message)
    assert frame_id(data) == token.encode()
    assert carries(data, token.encode())
    assert not carries(data, b'other')
    assert not carries(data, (token + 'x').encode())


def test_big_endian_and_truncated_messages() -> None:
    big = b'\x00\x00\x00\x00' + bytes(8) + (4).to_bytes(4, 'big') + b'abc\x00'
    assert frame_id(big) == b'abc'
    assert frame_id(big[:15]) is None  # no room for the length
    assert frame_id(big[:18]) is None  # the length runs past the end
    assert frame_id(b'\x00\x01\x00\x00' + bytes(8) + bytes(4)) is None  # no NUL: not a string


def test_a_new_token_per_run() -> None:
    tokens = {new_token() for _ in range(100)}
    assert len(tokens) == 100
    assert all(len(token) == 2 * TOKEN_BYTES for token in tokens)


@pytest.mark.ros
@pytest.mark.parametrize(('token', 'filtered'), [(new_token(), True), ("it's", False)],
                         ids=['a-run-token', 'a-token-no-filter-can-hold'])
def test_only_the_tokens_messages_reach_a_token_subscription(
        nodes: Callable[..., Any], ros_context: Any, token: str, filtered: bool) -> None:
    """DDS drops a message without the token before the node's queue (a content filter on the
    Fast DDS of the wheels): the node has nothing to refuse. A token no filter can hold as it is
    (a quote) leaves the byte check alone, which refuses each such message."""
    node = nodes(Node, node_name='token_probe')
    refused: list[str] = []

    class Counted(Rejections):
        def reject(self, input_name: str, reason: str, **values: Any) -> None:
            refused.append(input_name)
            super().reject(input_name, reason, **values)
    taken: list[JointState] = []
    subscription = RunToken(node, Counted(node), token).subscribe(
        JointState, '/token_probe', taken.append, STREAM_QOS, 'probe')
    assert content_filtered(subscription) is filtered
    publisher = node.create_publisher(JointState, '/token_probe', STREAM_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    deadline = time.monotonic() + 30.0
    while not publisher.get_subscription_count():
        assert time.monotonic() < deadline, 'the probe never matched'
        executor.spin_once(timeout_sec=0.01)
    for k in range(10):  # a stranger's, then the graph's: the last one is the graph's
        message = JointState(name=['hip'], position=[float(k)])
        message.header.frame_id = token if k % 2 else 'stranger'
        publisher.publish(message)
    while len(taken) < 5:  # one writer, reliable: in order, so every stranger's came before
        assert time.monotonic() < deadline, (len(taken), refused)
        executor.spin_once(timeout_sec=0.01)
    executor.shutdown()
    assert [m.position[0] for m in taken] == [1.0, 3.0, 5.0, 7.0, 9.0]
    assert refused == ([] if filtered else ['probe token'] * 5)
