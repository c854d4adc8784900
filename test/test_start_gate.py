"""A node started by a bringup waits at its start gate (balancer_plant.lifetime): its modules
imported, off the ROS domain, until the bringup writes ``go``; a bringup that stops first closes
the gate and the node ends quietly. The bringup looks for another graph meanwhile."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from functools import partial
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from balancer_plant.lifetime import START_GATE_ENV, wait_at_start_gate

TIMEOUT = 60.0
"""s: bound of every wait (a node's imports take seconds on a loaded machine)."""

READ = {'x86_64': '0', 'aarch64': '63'}
"""The read(2) syscall number by machine (the first field of /proc/PID/syscall)."""


def test_the_gate_is_open_without_the_variable_and_opens_on_go_alone() -> None:
    assert wait_at_start_gate({}, io.StringIO(''))  # a node started by hand does not wait
    assert wait_at_start_gate({START_GATE_ENV: '1'}, io.StringIO('go\n'))
    assert not wait_at_start_gate({START_GATE_ENV: '1'}, io.StringIO(''))  # closed: no start


def wait_until(condition: Callable[[], bool], what: str) -> None:
    """Poll ``condition`` every 20 ms; fail after TIMEOUT s."""
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.02)


def reading_stdin(pid: int) -> bool:
    """Whether process ``pid`` is blocked in read(2) on its stdin (fd 0)."""
    fields = Path(f'/proc/{pid}/syscall').read_text().split()
    return fields[:2] == [READ.get(os.uname().machine, '0'), '0x0']


@pytest.fixture
def probe() -> Iterator[Node]:
    """The test's own node, to see who is on the domain."""
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('gate_probe', context=context)
    try:
        yield node
    finally:
        node.destroy_node()  # type: ignore[no-untyped-call]
        rclpy.try_shutdown(context=context)  # type: ignore[attr-defined]


@pytest.mark.ros
@pytest.mark.skipif(os.uname().machine not in READ, reason='reads /proc/PID/syscall')
def test_a_gated_plant_waits_off_the_domain_until_go_and_ends_quietly_if_closed(
        probe: Node) -> None:
    env = {**os.environ, START_GATE_ENV: '1'}
    command = [sys.executable, '-P', '-m', 'balancer_plant.ros.plant_node']
    closed = subprocess.Popen(command, env=env, stdin=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    opened = subprocess.Popen(command, env=env, stdin=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    try:
        for process in (closed, opened):
            wait_until(partial(reading_stdin, process.pid), 'the node to wait at its gate')
        assert probe.count_services('/plant/start') == 0  # neither started rclpy: not on it
        assert closed.stdin is not None
        assert opened.stdin is not None
        closed.stdin.close()
        assert closed.wait(TIMEOUT) == 0
        assert closed.stderr is not None
        assert closed.stderr.read() == ''
        opened.stdin.write('go\n')
        opened.stdin.close()
        wait_until(lambda: probe.count_services('/plant/start') == 1, 'the plant on the domain')
        opened.send_signal(signal.SIGTERM)
        assert opened.wait(TIMEOUT) == 0
        assert opened.stderr is not None
        assert 'Traceback' not in opened.stderr.read()
    finally:
        for process in (closed, opened):
            if process.poll() is None:
                process.kill()
                process.wait()
