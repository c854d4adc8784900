"""The run token: a random word the bringup hands every node of one run, carried in the
header.frame_id of every per-step message, so that a node can drop what is not its graph's
(issue 14; docs/security.md says what this protects against and what it does not).

Read straight off the serialised message (CDR), before any deserialisation: a stranger's flood
costs a node a byte comparison per message. No ROS imports.
"""

from __future__ import annotations

import secrets

from balancer_plant.parameters import Param
from balancer_plant.topics import (
    CONTROLLER_STATE,
    HIP_COMMAND,
    JOINT_STATES,
    JOINT_STATES_ESTIMATED,
    JOINT_STATES_MEASURED,
    JOINT_STATES_REFERENCE,
    PLANT_STATUS,
)

RUN_TOKEN_PARAM = Param('run_token', '', '', 'accept per-step messages only with this '
                        'header.frame_id (the bringup sets a random one per run); empty: '
                        'accept every message')
"""The parameter every node of the graph declares."""

TOKEN_TOPICS = frozenset({JOINT_STATES, JOINT_STATES_ESTIMATED, JOINT_STATES_MEASURED,
                          JOINT_STATES_REFERENCE, HIP_COMMAND, CONTROLLER_STATE, PLANT_STATUS})
"""The per-step topics whose messages carry the token (every one has a std_msgs/Header)."""

TOKEN_BYTES = 8
"""Random bytes of a token (16 hex digits)."""

_FRAME_ID = 12
"""Offset of header.frame_id's length in a CDR message that starts with a std_msgs/Header: 4
bytes of encapsulation, then stamp.sec and stamp.nanosec (4 bytes each)."""


def new_token() -> str:
    """A fresh token for one run."""
    return secrets.token_hex(TOKEN_BYTES)


def frame_id(data: bytes) -> bytes | None:
    """header.frame_id of a serialised message that starts with a std_msgs/Header (CDR, either
    byte order), without its terminating NUL; None if ``data`` is too short to hold one."""
    if len(data) < _FRAME_ID + 4:
        return None
    raw = data[_FRAME_ID:_FRAME_ID + 4]
    length = int.from_bytes(raw, 'little') if data[1] & 1 else int.from_bytes(raw, 'big')
    end = _FRAME_ID + 4 + length
    if length < 1 or end > len(data):
        return None
    return data[_FRAME_ID + 4:end - 1]


def carries(data: bytes, token: bytes) -> bool:
    """True if the serialised message's header.frame_id is ``token``."""
    return frame_id(data) == token
