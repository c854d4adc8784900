"""A node's answer to the latest stamp, given again to a repeat of that stamp (issue 14).

In lockstep the plant sends a step's /joint_states again while it waits for the step's command
(``resend_after``): one of the messages of the loop may have been pushed out of a reader's queue
by a stranger's flood. The sensors and the controller answer a stamp they have answered with the
same messages, without sampling or stepping again: their encoders, observers and laws are
per-sample filters, and a second step would change every later result. Pure: no ROS imports.
"""

from __future__ import annotations

from typing import Any


class LastAnswer:
    """The messages (with the publisher of each) a node sent for the latest stamp it answered."""

    def __init__(self) -> None:
        self.stamp: int | None = None
        self.messages: tuple[tuple[Any, Any], ...] = ()

    def repeat(self, stamp: int) -> tuple[tuple[Any, Any], ...] | None:
        """The (publisher, message) pairs sent for ``stamp`` (ns) if it is the latest answered
        (possibly none: a stamp that got no command), else None: a new stamp, to be answered."""
        return self.messages if stamp == self.stamp else None

    def remember(self, stamp: int, *messages: tuple[Any, Any]) -> None:
        """``stamp`` (ns) is answered with ``messages``, (publisher, message) pairs."""
        self.stamp, self.messages = stamp, messages
