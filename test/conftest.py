"""Test-wide settings: the tests that start rclpy run only on a loopback-only network."""

from __future__ import annotations

import os
import socket

import pytest


def loopback_only() -> bool:
    """True inside a network namespace whose only interface is lo, with LOCALHOST discovery."""
    interfaces = [name for _, name in socket.if_nameindex()]
    return interfaces == ['lo'] and os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip the tests marked ``ros`` (they start rclpy) unless the network is loopback-only."""
    del config
    if loopback_only():
        return
    skip = pytest.mark.skip(reason='starts rclpy: run it through tools/loopback-run '
                                   '(make test does)')
    for item in items:
        if 'ros' in item.keywords:
            item.add_marker(skip)
