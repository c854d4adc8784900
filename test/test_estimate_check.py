"""A second, different estimate for a stamp is flagged (balancer_control.estimate_check)."""

from __future__ import annotations

from balancer_control.estimate_check import SameStampCheck


def test_a_differing_second_estimate_for_a_stamp_is_flagged_and_a_repeat_is_not() -> None:
    check = SameStampCheck(remembered=3)
    assert check.conflict(0, (1.5, 0.0, 0.0, 0.0)) == ''
    assert check.conflict(0, (1.5, 0.0, 0.0, 0.0)) == ''  # the same message twice
    reason = check.conflict(0, (2.5, 0.0, 0.0, 0.0))
    assert 'a second estimate for stamp 0 ns disagrees with the one used' in reason
    assert '[2.5, 0.0, 0.0, 0.0] instead of [1.5, 0.0, 0.0, 0.0]' in reason
    assert check.conflict(0, (1.5, 0.0, 0.0, 0.0)) == ''  # the one used stays the reference


def test_only_the_latest_stamps_are_remembered() -> None:
    check = SameStampCheck(remembered=3)
    for ns in range(4):
        assert check.conflict(ns, (float(ns),)) == ''
    assert check.conflict(0, (9.0,)) == ''  # forgotten: taken as a first estimate
    assert check.conflict(3, (9.0,)) != ''
