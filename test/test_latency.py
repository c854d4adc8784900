"""The plant's command-latency bookkeeping (balancer_plant.latency)."""

from __future__ import annotations

import pytest

from balancer_plant.latency import CommandLatency


def test_each_arrival_is_reported_once_late_ones_included() -> None:
    latency = CommandLatency()
    latency.published(0, 10.0)
    latency.published(1, 10.001)
    latency.answered(1, 10.0013)
    assert latency.take() == pytest.approx([0.0003])
    assert latency.take() == []
    latency.answered(0, 10.0025)  # late: still measured from its own step's state
    assert latency.take() == pytest.approx([0.0025])


def test_repeats_and_unknown_steps_record_nothing() -> None:
    latency = CommandLatency()
    latency.published(5, 1.0)
    latency.answered(7, 1.5)  # never published
    latency.answered(5, 1.2)
    latency.answered(5, 1.9)  # a repeat of step 5
    assert latency.take() == pytest.approx([0.2])


def test_memory_is_bounded_by_the_window() -> None:
    latency = CommandLatency(window=10)
    for step in range(1000):
        latency.published(step, float(step))
    latency.answered(989, 2000.0)  # fell out of the window
    latency.answered(990, 990.5)
    assert latency.take() == pytest.approx([0.5])
    assert len(latency._published) == 9
    with pytest.raises(ValueError, match='window'):
        CommandLatency(window=0)
