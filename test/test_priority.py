"""A real-time run's priority (balancer_bringup_scripts.priority): raised where allowed, and a
warning, not a failure, where not. Each case runs in a child process: a raised priority cannot be
lowered again without the capability that raised it."""

from __future__ import annotations

import os
import shutil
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


FIFO_CHILD = """
import os, sys
from balancer_bringup_scripts.priority import realtime_priority, run_normally
if sys.argv[1] == 'nobody':
    os.setuid(65534)  # drop root: no CAP_SYS_NICE, and RLIMIT_RTPRIO is 0
warnings = realtime_priority(int(sys.argv[2]), int(sys.argv[3]))
print(os.sched_getscheduler(0), os.sched_getparam(0).sched_priority,
      os.getpriority(os.PRIO_PROCESS, 0), sep='|')
run_normally()
print(os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, 0), sep='|')
print(*warnings, sep='\\n')
"""


def fifo_child(who: str, fifo: int, nice: int, prefix: tuple[str, ...] = ()
               ) -> tuple[list[int], list[int], list[str]]:
    """(policy, real-time priority, nice) after realtime_priority(fifo, nice) in a fresh
    process (started by ``prefix``, e.g. chrt), (policy, nice) after run_normally(), and the
    warnings."""
    out = subprocess.run([*prefix, sys.executable, '-P', '-c', FIFO_CHILD, who, str(fifo),
                          str(nice)], check=True, capture_output=True, text=True
                         ).stdout.splitlines()
    return ([int(v) for v in out[0].split('|')], [int(v) for v in out[1].split('|')],
            [line for line in out[2:] if line])


@pytest.mark.skipif(os.geteuid() != 0, reason='needs root for SCHED_FIFO and to drop it')
def test_real_time_runs_under_sched_fifo_with_the_capability_and_at_nice_without() -> None:
    """With CAP_SYS_NICE every thread goes under SCHED_FIFO; run_normally() puts it back under
    the normal policy (for the report) and keeps the nice value. Without, a warning names the
    policy refused and the nice value it runs at instead, and the policy stays normal."""
    assert fifo_child('root', 10, -10) == ([os.SCHED_FIFO, 10, -10], [os.SCHED_OTHER, -10], [])
    present = os.getpriority(os.PRIO_PROCESS, 0)
    during, after, warnings = fifo_child('nobody', 10, present)
    assert during == [os.SCHED_OTHER, 0, present]
    assert after == [os.SCHED_OTHER, present]
    assert len(warnings) == 1, warnings
    assert warnings[0].startswith('cannot run the graph under SCHED_FIFO priority 10 (needs '
                                  'CAP_SYS_NICE'), warnings
    assert f'it runs at nice {present} instead' in warnings[0]
    _, _, both = fifo_child('nobody', 10, -10)  # neither granted: both said
    assert [w.split(' (')[0] for w in both] == ['cannot run the graph under SCHED_FIFO priority 10',
                                                'cannot raise the priority to nice -10'], both


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which('chrt') is None,
                    reason='needs root and chrt to start a child under SCHED_RR')
def test_a_refused_sched_fifo_leaves_the_policy_the_process_was_started_with() -> None:
    present = os.getpriority(os.PRIO_PROCESS, 0)
    during, _, warnings = fifo_child('nobody', 10, present, prefix=('chrt', '-r', '5'))
    assert during == [os.SCHED_RR, 5, present]  # as chrt gave it, not the normal policy
    assert warnings[0].startswith('cannot run the graph under SCHED_FIFO priority 10'), warnings


def test_fifo_0_asks_for_the_nice_value_alone() -> None:
    present = os.getpriority(os.PRIO_PROCESS, 0)
    policy = os.sched_getscheduler(0)
    during, _, warnings = fifo_child('self', 0, present)
    assert (during[0], during[2]) == (policy, present)
    assert warnings == []
