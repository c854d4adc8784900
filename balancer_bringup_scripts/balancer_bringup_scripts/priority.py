"""The scheduling priority of a real-time run: its nodes ahead of other busy processes.

On a small machine a real-time graph shares its cores with whatever else runs; a CPU-bound
neighbour at the same priority delays a node's wake-up by whole scheduler slices, the command
watchdog (50 ms) trips and the robot falls (docs/performance.md, section 4b). A real-time bringup
therefore puts every thread of its own under the real-time policy SCHED_FIFO before rclpy starts:
every thread it makes later and every node process it starts inherit it, and a thread of the
graph that is ready to run then always runs before any normal process. A nice value alone was
not enough: at nice -10 a CPU-bound neighbour still got a tenth of a core, and the graph in
separate processes fell in 5 of 5 runs beside one (it balanced in 5 of 5 under SCHED_FIFO).
SCHED_FIFO needs CAP_SYS_NICE (root) or an ``rtprio`` entry in limits.conf; nice -10, the
fallback, a ``nice`` entry. Without either the run goes on at the normal priority, and says so.
The kernel's real-time throttling (``kernel.sched_rt_runtime_us``, 95 % by default) keeps a
share of every core for normal processes, so a graph that spun could not lock the machine up.
"""

from __future__ import annotations

import os

REALTIME_NICE = -10
"""The nice value a real-time bringup asks for by default (0 = normal, -20 = highest)."""

NICE_RANGE = (-20, 19)
"""Linux nice values."""

REALTIME_FIFO = 10
"""The SCHED_FIFO priority a real-time bringup asks for by default (1 lowest .. 99 highest):
above every normal process, below the kernel's own real-time threads (50 and up on PREEMPT_RT)."""

FIFO_RANGE = (1, 99)
"""Linux SCHED_FIFO priorities."""


def this_process_threads() -> list[int]:
    """The thread ids of this process (those numpy's BLAS pool started at import included);
    just this process where /proc is not there."""
    try:
        return sorted(int(name) for name in os.listdir('/proc/self/task'))
    except OSError:
        return [0]


def raise_priority(nice: int) -> str:
    """Set the nice value of this process's threads to ``nice`` (if that is above its priority
    now); '' when done or not needed, else a warning saying why it was not."""
    current = os.getpriority(os.PRIO_PROCESS, 0)
    if nice >= current:
        return ''
    try:
        for thread in this_process_threads():  # Linux: a nice value is per thread
            os.setpriority(os.PRIO_PROCESS, thread, nice)
    except PermissionError:
        return (f'cannot raise the priority to nice {nice} (needs CAP_SYS_NICE: root, or a '
                f'limits.conf nice entry): the nodes run at nice {current}, and real time may '
                f'miss steps beside other busy processes')
    return ''


def run_first(priority: int) -> str:
    """Put this process's threads under SCHED_FIFO at ``priority``; '' when done, else a
    warning saying why not (the threads keep the policy they had, e.g. one given by ``chrt``)."""
    before = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    try:
        set_policy(os.SCHED_FIFO, priority)
    except PermissionError:
        set_policy(*before)  # those already switched go back (going back is always allowed)
        return (f'cannot run the graph under SCHED_FIFO priority {priority} (needs CAP_SYS_NICE: '
                f'root, or a limits.conf rtprio entry)')
    return ''


def run_normally() -> None:
    """Put this process's threads back under the normal policy (SCHED_OTHER), e.g. for the
    report after a real-time run: its plotting must not hold a core ahead of everything else.
    The nice value stays as it is."""
    set_policy(os.SCHED_OTHER, 0)


def set_policy(policy: int, priority: int) -> None:
    """Give every thread of this process the scheduling ``policy`` at ``priority`` (a thread
    that ended meanwhile is skipped); PermissionError where not allowed."""
    for thread in this_process_threads():  # Linux: a scheduling policy is per thread
        try:
            os.sched_setscheduler(thread, policy, os.sched_param(priority))
        except ProcessLookupError:
            continue


def realtime_priority(fifo: int, nice: int) -> list[str]:
    """The priority of a real-time graph: SCHED_FIFO at ``fifo`` (0: not asked for) and the
    nice value ``nice`` (in effect should the policy be normal); the warnings of what was not
    granted ([] when all was, or when the nice value alone was asked for and granted)."""
    fifo_warning = run_first(fifo) if fifo else ''
    nice_warning = raise_priority(nice)
    if fifo_warning and not nice_warning:
        return [f'{fifo_warning}: it runs at nice {nice} instead, and real time may miss steps '
                f'beside other busy processes']
    return [warning for warning in (fifo_warning, nice_warning) if warning]
