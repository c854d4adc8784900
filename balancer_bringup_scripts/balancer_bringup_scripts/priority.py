"""The scheduling priority of a real-time run: its nodes ahead of other busy processes.

On a small machine a real-time graph shares its cores with whatever else runs; a CPU-bound
neighbour at the same priority delays a node's wake-up by whole scheduler slices, the command
watchdog (50 ms) trips and the robot falls (docs/performance.md, section 4b). A lower nice value
given to every thread of the bringup before rclpy starts reaches every thread it makes later and
every node process it starts (both inherit it). Lowering nice needs CAP_SYS_NICE (root, or a
limits.conf ``nice`` entry); without it the run goes on at the normal priority, and says so.
"""

from __future__ import annotations

import os

REALTIME_NICE = -10
"""The nice value a real-time bringup asks for by default (0 = normal, -20 = highest)."""

NICE_RANGE = (-20, 19)
"""Linux nice values."""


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
