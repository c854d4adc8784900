"""Every exit path of balancer-bringup: 0 a run, 1 a fall and nothing else, 2 bad input (before
any node starts), 3 a failed graph: here the disk filling up while recording, which ends the run
with a complete, readable bag (issue 14, item 6).

Starts rclpy, so it runs only inside the loopback-only network namespace of ``make test``; the
full-disk case mounts a small tmpfs and needs root (skipped otherwise).
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from balancer_bringup_scripts.bag import read_trace_bag
from balancer_bringup_scripts.ros.bringup import main

pytestmark = pytest.mark.ros

FALLING = ('duration: 1.5\nname: falling\ninitial_state: {q1: 60 deg, q2: 0}\n'
           'controller: {params: {pole: 2}}\ncommand: [{at: 0, step: 0.1}]\n')
"""Far from balance with a slow pole: the robot falls within the run (see test_cli_sim)."""


def bringup(capfd: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """balancer-bringup in this process, all nodes in one executor: (code, stdout, stderr)."""
    code = main(['--single-process', '--quiet', *args])
    out, err = capfd.readouterr()
    return code, out, err


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 3 MiB tmpfs, unmounted afterwards (root only)."""
    folder = tmp_path / 'small'
    folder.mkdir()
    if os.geteuid() != 0 or subprocess.run(
            ['mount', '-t', 'tmpfs', '-o', 'size=3m', 'tmpfs', str(folder)],
            capture_output=True, check=False).returncode != 0:
        pytest.skip('mounting a small tmpfs needs root')
    try:
        yield folder
    finally:
        subprocess.run(['umount', str(folder)], check=True)


def test_exit_0_a_run_1_a_fall_2_bad_input(capfd: pytest.CaptureFixture[str],
                                          tmp_path: Path) -> None:
    code, out, err = bringup(capfd, 'straighten', '--duration', '0.3', '--bag',
                             str(tmp_path / 'ok'))
    assert code == 0, err
    assert 'FELL' not in err
    falling = tmp_path / 'falling.yaml'
    falling.write_text(FALLING, encoding='utf-8')
    code, out, err = bringup(capfd, str(falling), '--bag', str(tmp_path / 'fell'))
    assert code == 1, err
    assert 'FELL at t = ' in err
    assert 'error:' not in err  # a fall is not a failure of the graph
    code, out, err = bringup(capfd, 'straighten', '--duration', '1e9', '--no-bag')
    assert code == 2
    assert err.startswith('error: --duration')
    assert not out  # refused before any node started


@pytest.mark.os_level
def test_exit_3_a_full_disk_stops_the_run_with_a_complete_bag(
        capfd: pytest.CaptureFixture[str], small_disk: Path) -> None:
    bag = small_disk / 'bag'
    code, out, err = bringup(capfd, 'straighten', '--bag', str(bag))
    assert code == 3
    assert 'error: the disk holding the bag is full' in err
    assert 'Traceback' not in err
    assert (bag / 'metadata.yaml').is_file()  # closed, not cut: no repair needed
    trace = read_trace_bag(bag)
    assert 0 < len(trace) < 5001  # straighten is 5 s at 1 ms: the recording stopped part-way
    assert f'({len(trace)} steps)' in out
    assert not list(small_disk.glob('.*.reserve'))  # the reserve went into closing the bag
