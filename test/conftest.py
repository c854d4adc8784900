"""Test-wide settings: the tests that start rclpy run only on a loopback-only network; the
fixtures the rclpy tests share."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest


def loopback_only() -> bool:
    """True inside a network namespace whose only interface is lo, with LOCALHOST discovery."""
    interfaces = [name for _, name in socket.if_nameindex()]
    return interfaces == ['lo'] and os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip the tests marked ``ros`` (they start rclpy) or ``dask`` (they start Dask servers on
    127.0.0.1) unless the network is loopback-only."""
    del config
    if loopback_only():
        return
    for marker, what in (('ros', 'starts rclpy'), ('dask', 'starts Dask servers')):
        skip = pytest.mark.skip(reason=f'{what}: run it through tools/loopback-run '
                                       '(make test does)')
        for item in items:
            if marker in item.keywords:
                item.add_marker(skip)


@pytest.fixture
def ros_context() -> Iterator[Any]:
    """An rclpy context of the test's own, shut down afterwards (only in ``ros`` tests)."""
    from rclpy import init  # noqa: PLC0415 (the tests that need no ROS do not import rclpy)
    from rclpy.context import Context  # noqa: PLC0415

    context = Context()
    init(context=context)
    yield context
    context.try_shutdown()


@pytest.fixture
def nodes(ros_context: Any) -> Iterator[Callable[..., Any]]:
    """``make(cls, **kwargs)``: a node of class ``cls`` in the test's context, destroyed after."""
    made: list[Any] = []

    def make(cls: type[Any], **kwargs: Any) -> Any:
        node = cls(context=ros_context, **kwargs)
        made.append(node)
        return node
    yield make
    for node in made:
        node.destroy_node()


@pytest.fixture
def run_bringup() -> Callable[..., subprocess.CompletedProcess[str]]:
    """``run(*args, cwd=PATH)``: balancer-bringup in a process of its own, as a user runs it."""
    def run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, '-P', '-m', 'balancer_bringup_scripts.ros.bringup',
                               *args, '--quiet'], capture_output=True, text=True, cwd=cwd,
                              timeout=180, check=False)
    return run
