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

    def send(self, stamp: int, *messages: tuple[Any, Any]) -> None:
        """Publish ``messages``, (publisher, message) pairs, as the answer to ``stamp`` (ns), and
        keep them for a repeat of it (none: a stamp that got no answer, e.g. no command)."""
        for publisher, message in messages:
            publisher.publish(message)
        self.stamp, self.messages = stamp, messages

    def send_again(self, stamp: int) -> bool:
        """Publish again what was sent for ``stamp`` (ns) if it is the latest answered (True);
        False for a new stamp, to be answered."""
        if stamp != self.stamp:
            return False
        for publisher, message in self.messages:
            publisher.publish(message)
        return True
