"""PairedCopies: one sample through two subscriptions counts once; a message sent twice, twice."""

from __future__ import annotations

from balancer_plant.copies import PairedCopies


def test_the_copy_from_the_other_subscription_is_dropped_once() -> None:
    copies = PairedCopies(window=10.0)
    assert copies.admit(0, b'a', 0.0)
    assert not copies.admit(1, b'a', 0.001)  # the same sample, through the volatile one
    assert copies.admit(1, b'a', 0.002)  # sent again: a new sample, no copy pending
    assert copies.dropped == 1


def test_a_message_sent_twice_through_one_subscription_is_kept_twice() -> None:
    copies = PairedCopies(window=10.0)
    assert copies.admit(1, b'a', 0.0)
    assert copies.admit(1, b'a', 0.1)
    assert not copies.admit(0, b'a', 0.2)  # one transient-local copy pairs with one of them
    assert copies.admit(0, b'b', 0.3)


def test_an_old_sample_waits_no_longer_than_the_window() -> None:
    copies = PairedCopies(window=1.0)
    assert copies.admit(0, b'a', 0.0)
    assert copies.admit(1, b'a', 5.0)  # too late to be the copy: a message of its own
