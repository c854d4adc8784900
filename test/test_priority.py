"""A real-time run's priority (balancer_bringup_scripts.priority): raised where allowed, and a
warning, not a failure, where not. Each case runs in a child process: a raised priority cannot be
lowered again without the capability that raised it."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

CHILD = """
import os, sys
from balancer_bringup_scripts.priority import raise_priority
if sys.argv[1] == 'nobody':
    os.setuid(65534)  # drop root: no CAP_SYS_NICE any more
warning = raise_priority(int(sys.argv[2]))
print(os.getpriority(os.PRIO_PROCESS, 0), warning or '-', sep='|')
"""


def child(who: str, nice: int) -> tuple[int, str]:
    """(nice afterwards, warning or '-') of raise_priority(nice) in a fresh process."""
    out = subprocess.run([sys.executable, '-P', '-c', CHILD, who, str(nice)], check=True,
                         capture_output=True, text=True).stdout.strip()
    value, warning = out.split('|', 1)
    return int(value), warning


@pytest.mark.skipif(os.geteuid() != 0, reason='needs root to lower a nice value and to drop it')
def test_the_priority_is_raised_with_the_capability_and_a_warning_says_so_without() -> None:
    present = os.getpriority(os.PRIO_PROCESS, 0)
    assert child('root', -7) == (-7, '-')
    nice, warning = child('nobody', -7)
    assert nice == present
    assert 'cannot raise the priority to nice -7 (needs CAP_SYS_NICE' in warning


def test_a_priority_at_or_below_the_present_one_is_left_alone() -> None:
    present = os.getpriority(os.PRIO_PROCESS, 0)  # the child starts with it
    assert child('self', present) == (present, '-')
    assert child('self', min(present + 5, 19)) == (present, '-')  # never lowered
