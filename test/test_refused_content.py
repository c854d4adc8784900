"""RefusedContent: bytes refused for their fields are refused again unread; bounded; the
controller remembers field refusals only, never a law's (issue 14)."""

from __future__ import annotations

import math

import pytest

from balancer_control.refused_content import RefusedContent

ros = pytest.mark.ros


def test_the_same_bytes_get_the_same_verdict_and_others_none() -> None:
    memo = RefusedContent()
    assert memo.verdict(b'nan') is None
    memo.remember(b'nan', 'setpoint q2 must be finite, got nan', 'q2 = nan rad')
    assert memo.verdict(b'nan') == ('setpoint q2 must be finite, got nan', 'q2 = nan rad')
    assert memo.verdict(b'nan!') is None
    assert memo.hits == 1


def test_the_least_recently_seen_is_forgotten_first() -> None:
    memo = RefusedContent(size=2)
    memo.remember(b'a', 'A', 'a')
    memo.remember(b'b', 'B', 'b')
    assert memo.verdict(b'a') is not None  # seen again: now the most recent
    memo.remember(b'c', 'C', 'c')
    assert memo.verdict(b'b') is None
    assert memo.verdict(b'a') == ('A', 'a')
    assert memo.verdict(b'c') == ('C', 'c')


@ros
def test_the_controller_refuses_remembered_bytes_unread_but_not_a_laws_refusal() -> None:
    """A NaN setpoint twice: the second is refused from the memo (counted, reported); a setpoint
    outside the 2012 law's balance range is refused each time on its merits and never
    remembered (it may be valid for another law)."""
    import rclpy  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415
    from rclpy.serialization import serialize_message  # noqa: PLC0415

    from balancer_control.ros.controller_node import ControllerNode  # noqa: PLC0415
    from balancer_control.ros.reference_messages import setpoint_entry  # noqa: PLC0415
    from balancer_msgs.msg import BalanceSetpoint  # noqa: PLC0415
    context = Context()
    rclpy.init(context=context)
    try:
        node = ControllerNode(context=context, cli_args=[
            '--ros-args', '-p', 'controller:=angular_momentum_2012'])
        read = node._reference_reader(  # the reference topic's callback
            BalanceSetpoint, setpoint_entry, repr, 'balance_setpoint')
        nan = serialize_message(BalanceSetpoint(q2=math.nan))
        read(nan)
        read(nan)
        assert (node.rejected, node.refused_content.hits) == (2, 1)
        beyond = serialize_message(BalanceSetpoint(q2=2.5))  # a link would point downward
        read(beyond)
        read(beyond)
        assert (node.rejected, node.refused_content.hits) == (4, 1)
        assert node.schedule.counts() == (0, 0)
        node.destroy_node()  # type: ignore[no-untyped-call]
    finally:
        rclpy.try_shutdown(context=context)  # type: ignore[attr-defined]
