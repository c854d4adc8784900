"""The plant's command-latency bookkeeping (balancer_plant.latency)."""

from __future__ import annotations

import math

import pytest

from balancer_plant.latency import CommandLatency


def test_latency_is_arrival_minus_publish_of_the_same_step() -> None:
    latency = CommandLatency()
    latency.published(0, 10.0)
    latency.published(1, 10.001)
    assert latency.answered(1, 10.0013) == pytest.approx(0.0003)
    assert latency.answered(0, 10.0025) == pytest.approx(0.0025)  # late: still its own step's
    assert latency.of(1) == pytest.approx(0.0003)


def test_unanswered_and_unknown_steps_are_nan_and_the_first_answer_counts() -> None:
    latency = CommandLatency()
    latency.published(5, 1.0)
    assert math.isnan(latency.of(5))
    assert math.isnan(latency.answered(7, 1.5))  # never published
    assert latency.answered(5, 1.2) == pytest.approx(0.2)
    assert latency.answered(5, 1.9) == pytest.approx(0.2)


def test_memory_is_bounded_by_the_window() -> None:
    latency = CommandLatency(window=10)
    for step in range(1000):
        latency.published(step, float(step))
        latency.answered(step, step + 0.5)
    assert math.isnan(latency.of(989))
    assert latency.of(990) == pytest.approx(0.5)
    assert len(latency._published) == len(latency._latency) == 10
    with pytest.raises(ValueError, match='window'):
        CommandLatency(window=0)
