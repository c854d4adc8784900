"""The run token read off serialised messages (balancer_plant.run_token): what the nodes and
the recorder compare before they deserialise anything."""

from __future__ import annotations

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from balancer_msgs.msg import ControllerState, HipCommand, PlantStatus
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
